#include "strokes/contours.h"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <unordered_map>

namespace inkray::strokes {

namespace {

uint64_t edgeKey(uint32_t a, uint32_t b) { return (uint64_t(std::min(a, b)) << 32) | std::max(a, b); }

struct EdgeUse {
    uint32_t tri;
    bool forward;  // the triangle runs the edge from its smaller to its larger vertex
};

// Every edge of the mesh with the triangles that use it, in first-seen order.
struct EdgeTable {
    std::vector<std::pair<uint32_t, uint32_t>> ends;  // smaller, larger vertex
    std::vector<std::vector<EdgeUse>> uses;
    std::unordered_map<uint64_t, uint32_t> id;

    EdgeTable(const std::vector<uint32_t>& indices, size_t vertices) {
        const size_t nt = indices.size() / 3;
        id.reserve(nt * 2);
        for (uint32_t t = 0; t < nt; ++t) {
            const uint32_t* v = &indices[3 * size_t(t)];
            if (v[0] >= vertices || v[1] >= vertices || v[2] >= vertices) continue;
            for (int e = 0; e < 3; ++e) {
                const uint32_t a = v[e], b = v[(e + 1) % 3];
                if (a == b) continue;
                auto [it, added] = id.emplace(edgeKey(a, b), uint32_t(ends.size()));
                if (added) ends.push_back({std::min(a, b), std::max(a, b)}), uses.emplace_back();
                uses[it->second].push_back({t, a < b});
            }
        }
    }
};

V3f faceNormal(const std::vector<V3f>& P, const uint32_t* v) {
    return (P[v[1]] - P[v[0]]).cross(P[v[2]] - P[v[0]]);
}

}  // namespace

std::vector<Streamline> chainSegments(const std::vector<std::pair<uint32_t, uint32_t>>& segments,
                                      const std::vector<uint32_t>& segmentTriangle, size_t nodes,
                                      const std::function<V3f(uint32_t)>& where, const ChainOptions& options) {
    // Each node's segments, in segment order (compressed rows).
    std::vector<uint32_t> start(nodes + 1, 0);
    for (const auto& sg : segments) ++start[sg.first + 1], ++start[sg.second + 1];
    for (size_t i = 0; i < nodes; ++i) start[i + 1] += start[i];
    std::vector<uint32_t> incident(segments.size() * 2);
    {
        std::vector<uint32_t> fill(start.begin(), start.end() - 1);
        for (uint32_t sg = 0; sg < segments.size(); ++sg)
            incident[fill[segments[sg].first]++] = sg, incident[fill[segments[sg].second]++] = sg;
    }
    auto degree = [&](uint32_t n) { return start[n + 1] - start[n]; };
    std::vector<char> used(segments.size(), 0);
    std::vector<Streamline> out;
    auto walk = [&](uint32_t node, uint32_t seg) {
        Streamline line;
        line.points.push_back(where(node));
        line.triangles.push_back(segmentTriangle[seg]);
        for (;;) {
            used[seg] = 1;
            const auto [a, b] = segments[seg];
            node = a == node ? b : a;
            const V3f p = where(node);
            if (!options.mergeRepeats || p != line.points.back()) {
                line.points.push_back(p);
                line.triangles.push_back(segmentTriangle[seg]);
            }
            if (degree(node) != 2) break;
            const uint32_t x = incident[start[node]], y = incident[start[node] + 1];
            const uint32_t next = x == seg ? y : x;
            if (used[next]) break;  // back at the start of a loop
            seg = next;
        }
        if (line.points.size() >= 2) out.push_back(std::move(line));
    };
    auto nodeAt = [&](uint32_t i) { return options.startOrder ? (*options.startOrder)[i] : i; };
    for (uint32_t i = 0; i < nodes; ++i) {
        const uint32_t n = nodeAt(i);
        if (degree(n) != 2)
            for (uint32_t k = start[n]; k < start[n + 1]; ++k)
                if (!used[incident[k]]) walk(n, incident[k]);
    }
    // The closed loops that remain.
    if (options.startOrder) {
        for (uint32_t i = 0; i < nodes; ++i) {
            const uint32_t n = nodeAt(i);
            for (uint32_t k = start[n]; k < start[n + 1]; ++k)
                if (!used[incident[k]]) walk(n, incident[k]);
        }
    } else {
        for (uint32_t sg = 0; sg < segments.size(); ++sg)
            if (!used[sg]) walk(segments[sg].first, sg);
    }
    return out;
}

std::vector<uint32_t> weldByPosition(const std::vector<V3f>& P) {
    // Sorted by position (bit patterns, with -0 as +0): equal positions are
    // neighbours, and the first vertex of each run represents it.
    std::vector<std::array<uint32_t, 3>> bits(P.size());
    for (size_t v = 0; v < P.size(); ++v)
        for (int c = 0; c < 3; ++c) {
            const float x = P[v][c] == 0 ? 0.f : P[v][c];
            std::memcpy(&bits[v][size_t(c)], &x, 4);
        }
    std::vector<uint32_t> order(P.size());
    for (uint32_t v = 0; v < P.size(); ++v) order[v] = v;
    tbb::parallel_sort(order.begin(), order.end(),  // a total order: the same for any thread count
                       [&](uint32_t a, uint32_t b) { return bits[a] != bits[b] ? bits[a] < bits[b] : a < b; });
    std::vector<uint32_t> weld(P.size());
    for (size_t i = 0; i < order.size();) {
        size_t j = i;
        while (j < order.size() && bits[order[j]] == bits[order[i]]) weld[order[j++]] = order[i];
        i = j;
    }
    return weld;
}

std::vector<uint32_t> weldedIndices(const std::vector<V3f>& P, const std::vector<uint32_t>& indices) {
    const std::vector<uint32_t> weld = weldByPosition(P);
    std::vector<uint32_t> out(indices);
    for (uint32_t& i : out)
        if (i < weld.size()) i = weld[i];
    return out;
}

std::vector<Streamline> featureEdges(const std::vector<V3f>& P, const std::vector<uint32_t>& rawIndices,
                                     const FeatureOptions& options) {
    if (!options.creases && !options.borders) return {};
    const std::vector<uint32_t> indices = weldedIndices(P, rawIndices);
    const EdgeTable edges(indices, P.size());
    const float cosLimit = std::cos(std::clamp(options.creaseAngle, 0.f, 180.f) * float(M_PI) / 180);
    std::vector<std::pair<uint32_t, uint32_t>> segments;
    std::vector<uint32_t> tri;
    for (size_t e = 0; e < edges.ends.size(); ++e) {
        const auto& u = edges.uses[e];
        bool feature = false;
        if (u.size() != 2) {
            feature = options.borders;  // a border, or a non-manifold edge
        } else if (options.creases) {
            V3f n0 = faceNormal(P, &indices[3 * size_t(u[0].tri)]).normalized();
            V3f n1 = faceNormal(P, &indices[3 * size_t(u[1].tri)]).normalized();
            // Consistently oriented neighbours run a shared edge in opposite directions.
            if (u[0].forward == u[1].forward) n1 = -n1;
            feature = n0.length2() > 0 && n1.length2() > 0 && n0.dot(n1) < cosLimit;
        }
        if (!feature) continue;
        segments.push_back(edges.ends[e]);
        tri.push_back(u[0].tri);
    }
    return chainSegments(segments, tri, P.size(), [&](uint32_t v) { return P[v]; });
}

std::vector<Streamline> facetSilhouettes(const std::vector<V3f>& P, const std::vector<uint32_t>& rawIndices,
                                         const V3f& eye, bool perspective, const V3f& viewDir) {
    const std::vector<uint32_t> indices = weldedIndices(P, rawIndices);
    const EdgeTable edges(indices, P.size());
    auto facing = [&](uint32_t t) {
        const uint32_t* v = &indices[3 * size_t(t)];
        const V3f c = (P[v[0]] + P[v[1]] + P[v[2]]) * (1.f / 3);
        return faceNormal(P, v).dot(perspective ? eye - c : -viewDir);
    };
    std::vector<std::pair<uint32_t, uint32_t>> segments;
    std::vector<uint32_t> tri;
    for (size_t e = 0; e < edges.ends.size(); ++e) {
        const auto& u = edges.uses[e];
        if (u.size() != 2) continue;
        float f0 = facing(u[0].tri), f1 = facing(u[1].tri);
        if (u[0].forward == u[1].forward) f1 = -f1;  // orientations disagree: compare as if they agreed
        if ((f0 < 0) == (f1 < 0)) continue;
        segments.push_back(edges.ends[e]);
        tri.push_back(f0 >= 0 ? u[0].tri : u[1].tri);  // the front face's
    }
    return chainSegments(segments, tri, P.size(), [&](uint32_t v) { return P[v]; });
}

Streamline resampled(const Streamline& line, float step) {
    if (!(step > 0) || line.points.size() < 2) return line;
    Streamline out;
    for (size_t k = 0; k + 1 < line.points.size(); ++k) {
        const V3f a = line.points[k], b = line.points[k + 1];
        const int pieces = std::clamp(int(std::ceil((b - a).length() / step)), 1, 100000);
        for (int i = 0; i < pieces; ++i) {
            out.points.push_back(a + (b - a) * (float(i) / float(pieces)));
            out.triangles.push_back(line.triangles[k + 1]);  // the segment's triangle
        }
    }
    out.points.push_back(line.points.back());
    out.triangles.push_back(line.triangles.back());
    return out;
}

std::vector<Streamline> smoothSilhouettes(const std::vector<V3f>& P, const std::vector<uint32_t>& rawIndices,
                                          const std::vector<V3f>& N, const V3f& eye, bool perspective,
                                          const V3f& viewDir) {
    const std::vector<uint32_t> indices = weldedIndices(P, rawIndices);
    const size_t nv = P.size(), nt = indices.size() / 3;
    std::vector<V3f> normals = N;
    if (normals.size() != nv) {
        normals.assign(nv, V3f(0, 0, 0));
        for (size_t t = 0; t < nt; ++t) {
            const uint32_t* v = &indices[3 * t];
            if (v[0] >= nv || v[1] >= nv || v[2] >= nv) continue;
            const V3f n = faceNormal(P, v);
            for (int c = 0; c < 3; ++c) normals[v[c]] += n;
        }
    }
    // g >= 0 is the front side; exactly zero counts as front, so a crossing is
    // always between a strictly negative and a non-negative value.
    std::vector<float> g(nv);
    for (size_t i = 0; i < nv; ++i) g[i] = normals[i].dot(perspective ? eye - P[i] : -viewDir);
    const EdgeTable edges(indices, nv);
    auto crosses = [&](uint32_t e) {
        const auto [a, b] = edges.ends[e];
        return (g[a] < 0) != (g[b] < 0);
    };
    std::vector<std::pair<uint32_t, uint32_t>> segments;
    std::vector<uint32_t> tri;
    for (uint32_t t = 0; t < nt; ++t) {
        const uint32_t* v = &indices[3 * size_t(t)];
        if (v[0] >= nv || v[1] >= nv || v[2] >= nv) continue;
        uint32_t hit[3], k = 0;
        for (int c = 0; c < 3; ++c) {
            const uint32_t a = v[c], b = v[(c + 1) % 3];
            if (a == b) continue;
            const uint32_t e = edges.id.at(edgeKey(a, b));
            if (crosses(e)) hit[k++] = e;
        }
        if (k == 2) segments.push_back({hit[0], hit[1]}), tri.push_back(t);
    }
    return chainSegments(segments, tri, edges.ends.size(), [&](uint32_t e) {
        const auto [a, b] = edges.ends[e];
        const float s = g[a] / (g[a] - g[b]);
        return P[a] + (P[b] - P[a]) * s;
    });
}

}  // namespace inkray::strokes

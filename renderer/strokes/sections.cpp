#include "strokes/sections.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <unordered_map>

#include "strokes/contours.h"

namespace inkray::strokes {

namespace {

uint64_t edgeKey(uint32_t a, uint32_t b) { return (uint64_t(std::min(a, b)) << 32) | std::max(a, b); }

}  // namespace

SectionMesh::SectionMesh(const std::vector<V3f>& P, const std::vector<uint32_t>& indices) : P_(P) {
    // Welded by position, so a soup's duplicated vertices and a seam join. Edges
    // are named by their two welded ends (no edge table to build).
    const std::vector<uint32_t> weld = weldByPosition(P);
    const size_t nt = indices.size() / 3;
    triVerts_.assign(nt * 3, ~0u);
    for (size_t t = 0; t < nt; ++t) {
        uint32_t v[3];
        bool ok = true;
        for (int c = 0; c < 3; ++c) {
            ok &= indices[3 * t + c] < P.size();
            v[c] = ok ? weld[indices[3 * t + c]] : 0;
        }
        if (!ok || v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;  // degenerate: no area
        for (int c = 0; c < 3; ++c) triVerts_[3 * t + c] = v[c];
    }
    bounds_.resize(nt);
    for (size_t t = 0; t < nt; ++t) {
        const uint32_t* v = &triVerts_[3 * t];
        if (v[0] == ~0u) {
            bounds_[t] = {V3f(0, 0, 0), -1};
            continue;
        }
        const V3f c = (P[v[0]] + P[v[1]] + P[v[2]]) / 3.f;
        float r = 0;
        for (int k = 0; k < 3; ++k) r = std::max(r, (P[v[k]] - c).length());
        bounds_[t] = {c, r * 1.001f + 1e-5f * (std::fabs(c.x) + std::fabs(c.y) + std::fabs(c.z)) + 1e-30f};
    }
}

// Cuts one plane's triangles.
struct SectionCutter {
    const SectionMesh& m;
    // Signed distances of the welded vertices for this plane (only the ones the
    // triangles use are read).
    template <typename Dist>
    std::vector<Streamline> cut(const uint32_t* trisBegin, const uint32_t* trisEnd, Dist dist) const {
        // Segments between crossed edges, with local node ids.
        std::unordered_map<uint64_t, uint32_t> node;  // edge (its ends) -> local node
        node.reserve(size_t(trisEnd - trisBegin) * 2);
        std::vector<uint64_t> nodeEdge;
        std::vector<std::pair<uint32_t, uint32_t>> segs;
        std::vector<uint32_t> segTri;
        auto local = [&](uint64_t e) {
            auto [it, added] = node.emplace(e, uint32_t(nodeEdge.size()));
            if (added) nodeEdge.push_back(e);
            return it->second;
        };
        for (const uint32_t* it = trisBegin; it != trisEnd; ++it) {
            const uint32_t t = *it;
            const uint32_t* v = &m.triVerts_[3 * size_t(t)];
            if (v[0] == ~0u) continue;
            bool neg[3];
            for (int c = 0; c < 3; ++c) neg[c] = dist(v[c]) < 0;
            if (neg[0] == neg[1] && neg[1] == neg[2]) continue;
            uint64_t hit[2];
            int k = 0;
            for (int c = 0; c < 3; ++c)
                if (neg[c] != neg[(c + 1) % 3]) hit[k++] = edgeKey(v[c], v[(c + 1) % 3]);
            segs.push_back({local(hit[0]), local(hit[1])});
            segTri.push_back(t);
        }
        const size_t nodes = nodeEdge.size();
        auto where = [&](uint32_t n) {
            const uint32_t a = uint32_t(nodeEdge[n] >> 32), b = uint32_t(nodeEdge[n] & 0xffffffffu);
            const double da = dist(a), db = dist(b);
            const double s = da / (da - db);
            const V3f& pa = m.P_[a];
            const V3f& pb = m.P_[b];
            return V3f(float(pa.x + (double(pb.x) - pa.x) * s), float(pa.y + (double(pb.y) - pa.y) * s),
                       float(pa.z + (double(pb.z) - pa.z) * s));
        };
        // Chains start in the order of their nodes' edges, so the result does not
        // depend on the order the triangles came in; a vertex on the plane gives
        // several nodes at one point, kept once.
        std::vector<uint32_t> order(nodes);
        for (uint32_t i = 0; i < nodes; ++i) order[i] = i;
        std::sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return nodeEdge[x] < nodeEdge[y]; });
        ChainOptions chain;
        chain.startOrder = &order;
        chain.mergeRepeats = true;
        return chainSegments(segs, segTri, nodes, where, chain);
    }
};

namespace {

// Keeps the chains that come nearest to the plane's origin.
void keepNearChains(std::vector<Streamline>& chains, const V3f& origin, float factor) {
    if (chains.size() < 2) return;
    std::vector<float> d(chains.size(), INFINITY);
    for (size_t i = 0; i < chains.size(); ++i)
        for (const V3f& p : chains[i].points) d[i] = std::min(d[i], (p - origin).length());
    const float nearest = *std::min_element(d.begin(), d.end());
    const float limit = nearest * factor + 0.1f * nearest + 1e-30f;
    size_t w = 0;
    for (size_t i = 0; i < chains.size(); ++i)
        if (d[i] <= limit) {
            if (w != i) chains[w] = std::move(chains[i]);  // (a self-move would empty it)
            ++w;
        }
    chains.resize(w);
}

// The smallest closed chain around the origin, alone; false (chains unchanged)
// when none winds around it.
bool keepChainAround(std::vector<Streamline>& chains, const Plane& plane) {
    size_t best = SIZE_MAX;
    double bestArea = INFINITY;
    for (size_t i = 0; i < chains.size(); ++i) {
        if (!isClosed(chains[i])) continue;
        const LoopShape shape = loopShape(chains[i], plane.origin, plane.normal);
        if (shape.winding != 0 && std::fabs(shape.area) < bestArea) best = i, bestArea = std::fabs(shape.area);
    }
    if (best == SIZE_MAX) return false;
    Streamline keep = std::move(chains[best]);
    chains.clear();
    chains.push_back(std::move(keep));
    return true;
}

}  // namespace

LoopShape loopShape(const Streamline& loop, const V3f& p, const V3f& n) {
    LoopShape out;
    V3f e1 = std::fabs(n.x) < 0.9f ? V3f(1, 0, 0) : V3f(0, 1, 0);
    e1 = normalizedOr(e1 - n * n.dot(e1), V3f(1, 0, 0));
    const V3f e2 = n.cross(e1);
    const auto& q = loop.points;
    double area2 = 0, cx = 0, cy = 0;
    for (size_t i = 0; i + 1 < q.size(); ++i) {
        const V3f a = q[i] - p, b = q[i + 1] - p;
        const double ax = a.dot(e1), ay = a.dot(e2), bx = b.dot(e1), by = b.dot(e2);
        const double cr = ax * by - bx * ay;
        area2 += cr, cx += (ax + bx) * cr, cy += (ay + by) * cr;
        // Crossings of the ray from p along e1, signed by direction.
        if (ay <= 0 && by > 0 && cr > 0) ++out.winding;
        if (ay > 0 && by <= 0 && cr < 0) --out.winding;
    }
    out.area = area2 / 2;
    if (area2 != 0) out.centroid = p + e1 * float(cx / (3 * area2)) + e2 * float(cy / (3 * area2));
    else out.centroid = p;
    return out;
}

std::vector<std::vector<Streamline>> meshSections(const SectionMesh& mesh, const std::vector<Plane>& planes,
                                                  const SectionOptions& options) {
    std::vector<std::vector<Streamline>> out(planes.size());
    const size_t nt = mesh.triangleCount(), nv = mesh.P_.size();
    // Planes grouped by their normal (bit-equal), in first-seen order.
    std::map<std::tuple<float, float, float>, std::vector<uint32_t>> groups;
    std::vector<std::vector<uint32_t>*> groupOrder;
    for (uint32_t i = 0; i < planes.size(); ++i) {
        const V3f& n = planes[i].normal;
        auto [it, added] = groups.try_emplace({n.x, n.y, n.z});
        if (added) groupOrder.push_back(&it->second);
        it->second.push_back(i);
    }
    const SectionCutter cutter{mesh};
    auto finish = [&](std::vector<Streamline>& chains, const Plane& pl) {
        if (!(options.aroundOrigin && keepChainAround(chains, pl)) && options.keepNear > 0)
            keepNearChains(chains, pl.origin, options.keepNear);
    };
    // A plane alone on its normal (planes along a curve) is cut by one pass over
    // the triangles, the planes in parallel: projecting every vertex and bucketing
    // for one plane would cost more than the cut. The distances are the same
    // numbers as the grouped path's, so the chains are too.
    std::vector<uint32_t> singles;
    for (std::vector<uint32_t>* group : groupOrder)
        if (group->size() == 1) singles.push_back((*group)[0]);
    tbb::parallel_for(size_t(0), singles.size(), [&](size_t k) {
        const Plane& pl = planes[singles[k]];
        const V3f n = pl.normal;
        const double d = pl.offset;
        auto dist = [&](uint32_t v) {
            const V3f& p = mesh.P_[v];
            return double(n.x) * p.x + double(n.y) * p.y + double(n.z) * p.z - d;
        };
        std::vector<uint32_t> crossed;
        const float df = pl.offset;
        for (uint32_t t = 0; t < nt; ++t) {
            const SectionMesh::Sphere& bound = mesh.bounds_[t];
            if (std::fabs(n.dot(bound.centre) - df) > bound.radius) continue;  // (degenerate: radius -1)
            const uint32_t* v = &mesh.triVerts_[3 * size_t(t)];
            const bool a = dist(v[0]) < 0, b = dist(v[1]) < 0, c = dist(v[2]) < 0;
            if (a != b || b != c) crossed.push_back(t);
        }
        std::vector<Streamline> chains = cutter.cut(crossed.data(), crossed.data() + crossed.size(), dist);
        finish(chains, pl);
        out[singles[k]] = std::move(chains);
    });
    for (std::vector<uint32_t>* group : groupOrder) {
        if (group->size() == 1) continue;
        const V3f n = planes[(*group)[0]].normal;
        // Projections of the vertices on the normal, in double (the crossing points
        // are interpolated from them).
        std::vector<double> s(nv);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t v = r.begin(); v != r.end(); ++v) {
                const V3f& p = mesh.P_[v];
                s[v] = double(n.x) * p.x + double(n.y) * p.y + double(n.z) * p.z;
            }
        });
        // The group's planes by offset, and each triangle in the buckets of the
        // planes that cross it: smin < offset <= smax.
        std::vector<uint32_t> byOffset = *group;
        std::stable_sort(byOffset.begin(), byOffset.end(),
                         [&](uint32_t a, uint32_t b) { return planes[a].offset < planes[b].offset; });
        std::vector<double> offsets(byOffset.size());
        for (size_t k = 0; k < byOffset.size(); ++k) offsets[k] = planes[byOffset[k]].offset;
        std::vector<uint32_t> lo(nt), hi(nt);  // per triangle, its range [lo, hi) of planes
        tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 4096), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t t = r.begin(); t != r.end(); ++t) {
                lo[t] = hi[t] = 0;
                const uint32_t* v = &mesh.triVerts_[3 * t];
                if (v[0] == ~0u) continue;
                const double a = std::min({s[v[0]], s[v[1]], s[v[2]]}), b = std::max({s[v[0]], s[v[1]], s[v[2]]});
                // Planes with a < offset <= b.
                lo[t] = uint32_t(std::upper_bound(offsets.begin(), offsets.end(), a) - offsets.begin());
                hi[t] = uint32_t(std::upper_bound(offsets.begin(), offsets.end(), b) - offsets.begin());
            }
        });
        std::vector<uint32_t> bucketStart(byOffset.size() + 1, 0);
        for (size_t t = 0; t < nt; ++t)
            for (uint32_t k = lo[t]; k < hi[t]; ++k) ++bucketStart[k + 1];
        for (size_t k = 0; k < byOffset.size(); ++k) bucketStart[k + 1] += bucketStart[k];
        std::vector<uint32_t> bucket(bucketStart.back());
        {
            std::vector<uint32_t> fill(bucketStart.begin(), bucketStart.end() - 1);
            for (uint32_t t = 0; t < nt; ++t)  // in triangle order: deterministic
                for (uint32_t k = lo[t]; k < hi[t]; ++k) bucket[fill[k]++] = t;
        }
        tbb::parallel_for(size_t(0), byOffset.size(), [&](size_t k) {
            const Plane& pl = planes[byOffset[k]];
            const double d = offsets[k];
            std::vector<Streamline> chains = cutter.cut(bucket.data() + bucketStart[k], bucket.data() + bucketStart[k + 1],
                                                        [&](uint32_t v) { return s[v] - d; });
            finish(chains, pl);
            out[byOffset[k]] = std::move(chains);
        });
    }
    return out;
}

float polylineLength(const std::vector<V3f>& points) {
    double len = 0;
    for (size_t i = 1; i < points.size(); ++i) len += double((points[i] - points[i - 1]).length());
    return float(len);
}

std::vector<AxisFrame> axisFrames(const std::vector<V3f>& axis, const std::vector<float>& at) {
    std::vector<AxisFrame> out;
    if (axis.size() < 2) return out;
    std::vector<double> cum(axis.size(), 0);
    for (size_t i = 1; i < axis.size(); ++i) cum[i] = cum[i - 1] + double((axis[i] - axis[i - 1]).length());
    for (float s : at) {
        const double t = std::clamp(double(s), 0.0, cum.back());
        size_t i = size_t(std::upper_bound(cum.begin(), cum.end(), t) - cum.begin());
        i = std::clamp<size_t>(i, 1, axis.size() - 1);
        const double segment = cum[i] - cum[i - 1];
        const float u = segment > 0 ? float((t - cum[i - 1]) / segment) : 0.f;
        AxisFrame f;
        f.point = axis[i - 1] + (axis[i] - axis[i - 1]) * u;
        // The tangent blends the neighbouring segments' directions near a joint, so
        // planes turn smoothly along a polyline.
        auto dir = [&](size_t k) { return normalizedOr(axis[k] - axis[k - 1], V3f(0, 0, 1)); };
        V3f tan = dir(i);
        if (u < 0.5f && i > 1) tan = normalizedOr(dir(i - 1) * (0.5f - u) + dir(i) * (0.5f + u), tan);
        if (u > 0.5f && i + 1 < axis.size()) tan = normalizedOr(dir(i) * (1.5f - u) + dir(i + 1) * (u - 0.5f), tan);
        f.tangent = tan;
        out.push_back(f);
    }
    return out;
}

}  // namespace inkray::strokes

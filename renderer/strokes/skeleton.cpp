#include "strokes/skeleton.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <queue>

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <Eigen/Sparse>

#include "strokes/contours.h"
#include "strokes/sections.h"
#include "util/hash.h"

namespace inkray::strokes {

namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct V3d {
    double x = 0, y = 0, z = 0;
    V3d& operator+=(const V3d& o) {
        x += o.x, y += o.y, z += o.z;
        return *this;
    }
};

// The mesh the collapse works on: welded, without degenerate triangles, holes
// closed by fans to their borders' centroids.
struct ClosedMesh {
    std::vector<V3f> P;
    std::vector<std::array<uint32_t, 3>> faces;
};

ClosedMesh closedMesh(const std::vector<V3f>& P, const std::vector<uint32_t>& indices) {
    ClosedMesh out;
    const std::vector<uint32_t> welded = weldedIndices(P, indices);
    std::vector<uint32_t> compact(P.size(), ~0u);
    for (size_t t = 0; t + 2 < welded.size(); t += 3) {
        const uint32_t a = welded[t], b = welded[t + 1], c = welded[t + 2];
        if (a >= P.size() || b >= P.size() || c >= P.size() || a == b || b == c || a == c) continue;
        std::array<uint32_t, 3> f{};
        const uint32_t abc[3] = {a, b, c};
        for (int k = 0; k < 3; ++k) {
            uint32_t& id = compact[abc[k]];
            if (id == ~0u) id = uint32_t(out.P.size()), out.P.push_back(P[abc[k]]);
            f[size_t(k)] = id;
        }
        out.faces.push_back(f);
    }
    // Border edges: used by one face only (orientation ignored: soups).
    std::vector<std::pair<uint64_t, uint32_t>> edges;
    edges.reserve(out.faces.size() * 3);
    for (const auto& f : out.faces)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = f[size_t(k)], b = f[size_t((k + 1) % 3)];
            edges.push_back({(uint64_t(std::min(a, b)) << 32) | std::max(a, b), 0});
        }
    std::sort(edges.begin(), edges.end());
    std::vector<std::vector<uint32_t>> borderNext(out.P.size());
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].first == edges[i].first) ++j;
        if (j - i == 1) {
            const uint32_t a = uint32_t(edges[i].first >> 32), b = uint32_t(edges[i].first);
            borderNext[a].push_back(b), borderNext[b].push_back(a);
        }
        i = j;
    }
    // Walk each border loop (where several borders meet at a vertex, the first
    // unused edge) and close it with a fan.
    auto take = [&](uint32_t a, uint32_t b) {
        auto& l = borderNext[a];
        auto it = std::find(l.begin(), l.end(), b);
        if (it != l.end()) l.erase(it);
    };
    const size_t originalVertices = out.P.size();
    for (uint32_t start = 0; start < originalVertices; ++start) {
        while (!borderNext[start].empty()) {
            std::vector<uint32_t> loop{start};
            uint32_t at = start;
            bool closed = false;
            while (!borderNext[at].empty()) {
                const uint32_t next = borderNext[at].front();
                take(at, next), take(next, at);
                if (next == start) {
                    closed = true;
                    break;
                }
                loop.push_back(next);
                at = next;
            }
            if (!closed || loop.size() < 3) continue;
            V3d c;
            for (uint32_t v : loop) c += V3d{out.P[v].x, out.P[v].y, out.P[v].z};
            const double n = double(loop.size());
            const uint32_t centre = uint32_t(out.P.size());
            out.P.push_back(V3f(float(c.x / n), float(c.y / n), float(c.z / n)));
            for (size_t i = 0; i < loop.size(); ++i) out.faces.push_back({loop[i], loop[(i + 1) % loop.size()], centre});
        }
    }
    return out;
}

// Deussen's collapse: edges shortest first, each vertex carrying the centroid of
// the original vertices merged into it. Run twice: first as a decimation (to a
// vertex count, only collapses that keep the surface's topology: the two ends share
// no neighbours but the corners of their common faces), so that contraction
// solves a small system; then, on the contracted positions, until no face is left,
// recording every edge that loses its last face.
class Collapser {
public:
    explicit Collapser(const ClosedMesh& mesh) : P_(mesh.P), F_(mesh.faces) {
        const size_t nv = P_.size(), nf = F_.size();
        faceAlive_.assign(nf, 1);
        vertFaces_.resize(nv);
        mass_.assign(nv, 0);
        double totalArea = 0;
        for (uint32_t f = 0; f < nf; ++f) {
            const V3f &a = P_[F_[f][0]], &b = P_[F_[f][1]], &c = P_[F_[f][2]];
            const double area = 0.5 * double((b - a).cross(c - a).length());
            totalArea += area;
            for (uint32_t v : F_[f]) vertFaces_[v].push_back(f), mass_[v] += area / 3;
        }
        // Every vertex weighs a little, so zero-area fans still average.
        const double floorMass = 1e-6 * (totalArea > 0 ? totalArea : 1) / double(std::max<size_t>(nv, 1)) + 1e-300;
        sum_.resize(nv), shrunkSum_.resize(nv);
        for (size_t v = 0; v < nv; ++v) {
            mass_[v] += floorMass;
            sum_[v] = V3d{P_[v].x * mass_[v], P_[v].y * mass_[v], P_[v].z * mass_[v]};
            shrunkSum_[v] = sum_[v];
        }
        parent_.resize(nv);
        for (uint32_t v = 0; v < nv; ++v) parent_[v] = v;
        version_.assign(nv, 0);
        alive_.assign(nv, 1);
        liveVertices_ = 0;
        for (uint32_t v = 0; v < nv; ++v) liveVertices_ += !vertFaces_[v].empty();
    }

    size_t liveVertices() const { return liveVertices_; }
    size_t collapses() const { return collapses_; }

    // Collapses until `target` vertices with faces are left (topology kept), or
    // until no face is left (target 0). False when the time limit stopped it.
    bool run(size_t target, double timeLimitMs, Clock::time_point t0) {
        const bool keepTopology = target > 0;
        queue_ = {};
        std::vector<uint64_t> edges;
        for (uint32_t f = 0; f < F_.size(); ++f) {
            if (!faceAlive_[f]) continue;
            for (int k = 0; k < 3; ++k) {
                const uint32_t a = F_[f][size_t(k)], b = F_[f][size_t((k + 1) % 3)];
                edges.push_back((uint64_t(std::min(a, b)) << 32) | std::max(a, b));
            }
        }
        std::sort(edges.begin(), edges.end());
        edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
        for (uint64_t e : edges) push(uint32_t(e >> 32), uint32_t(e));
        std::vector<uint32_t> before, after;
        while (!queue_.empty() && liveVertices_ > target) {
            const Entry e = queue_.top();
            queue_.pop();
            if (!alive_[e.a] || !alive_[e.b] || version_[e.a] != e.va || version_[e.b] != e.vb) continue;
            size_t shared = 0;
            for (uint32_t f : liveFaces(e.a)) shared += F_[f][0] == e.b || F_[f][1] == e.b || F_[f][2] == e.b;
            if (shared == 0) continue;
            if (timeLimitMs > 0 && (collapses_ & 1023) == 0 && msSince(t0) > timeLimitMs) return false;
            before.clear(), after.clear();
            neighbours(e.a, before);
            std::sort(before.begin(), before.end());
            before.erase(std::unique(before.begin(), before.end()), before.end());
            if (keepTopology) {
                neighbours(e.b, after);
                std::sort(after.begin(), after.end());
                after.erase(std::unique(after.begin(), after.end()), after.end());
                size_t common = 0;
                for (uint32_t w : after) common += w != e.a && std::binary_search(before.begin(), before.end(), w);
                if (common != shared) continue;  // would pinch the surface; retried if a neighbour changes
                after.clear();
            }
            // Keep the vertex with more faces (fewer to move).
            const bool keepA = vertFaces_[e.a].size() >= vertFaces_[e.b].size();
            const uint32_t u = keepA ? e.a : e.b, v = keepA ? e.b : e.a;
            neighbours(e.b, before);
            for (uint32_t f : vertFaces_[v]) {
                auto& tri = F_[f];
                if (tri[0] == u || tri[1] == u || tri[2] == u) {
                    faceAlive_[f] = 0;  // the faces of edge (u, v) lose their area
                    continue;
                }
                for (uint32_t& w : tri)
                    if (w == v) w = u;
                vertFaces_[u].push_back(f);
            }
            std::vector<uint32_t>().swap(vertFaces_[v]);
            alive_[v] = 0, parent_[v] = u;
            mass_[u] += mass_[v], sum_[u] += sum_[v], shrunkSum_[u] += shrunkSum_[v];
            ++version_[u];
            ++collapses_;
            --liveVertices_;
            neighbours(u, after);
            std::sort(before.begin(), before.end());
            before.erase(std::unique(before.begin(), before.end()), before.end());
            std::sort(after.begin(), after.end());
            after.erase(std::unique(after.begin(), after.end()), after.end());
            for (uint32_t w : before)
                if (w != u && w != v && !std::binary_search(after.begin(), after.end(), w)) {
                    segments_.push_back({u, w});
                    if (liveFaces(w).empty()) --liveVertices_;
                }
            if (liveFaces(u).empty()) --liveVertices_;
            for (uint32_t w : after) push(u, w);
        }
        return true;
    }

    // The vertices that still have faces and those faces, over new indices, at
    // their centroids; `ids` maps each new index back.
    ClosedMesh liveMesh(std::vector<uint32_t>& ids) {
        ClosedMesh out;
        std::vector<uint32_t> index(P_.size(), ~0u);
        for (uint32_t f = 0; f < F_.size(); ++f) {
            if (!faceAlive_[f]) continue;
            std::array<uint32_t, 3> tri{};
            for (int k = 0; k < 3; ++k) {
                const uint32_t v = F_[f][size_t(k)];
                if (index[v] == ~0u) index[v] = uint32_t(out.P.size()), out.P.push_back(position(v)), ids.push_back(v);
                tri[size_t(k)] = index[v];
            }
            out.faces.push_back(tri);
        }
        return out;
    }
    void setShrunk(uint32_t v, const V3f& p) {
        shrunkSum_[v] = V3d{p.x * mass_[v], p.y * mass_[v], p.z * mass_[v]};
    }

    // The segments between the vertices their ends were merged into, at the
    // centroids of the original vertices merged into them.
    void graph(std::vector<V3f>& nodes, std::vector<std::pair<uint32_t, uint32_t>>& segments) {
        std::vector<uint64_t> keys;
        for (auto [a, b] : segments_) {
            a = find(a), b = find(b);
            if (a == b) continue;
            keys.push_back((uint64_t(std::min(a, b)) << 32) | std::max(a, b));
        }
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        std::vector<uint32_t> node(P_.size(), ~0u);
        for (uint64_t k : keys) {
            const uint32_t ab[2] = {uint32_t(k >> 32), uint32_t(k)};
            for (uint32_t v : ab)
                if (node[v] == ~0u) node[v] = uint32_t(nodes.size()), nodes.push_back(position(v));
            segments.push_back({node[ab[0]], node[ab[1]]});
        }
    }

private:
    struct Entry {
        float length;
        uint32_t a, b, va, vb;
        bool operator>(const Entry& o) const {
            if (length != o.length) return length > o.length;
            if (a != o.a) return a > o.a;
            return b > o.b;
        }
    };
    V3f position(uint32_t v) const {
        return V3f(float(sum_[v].x / mass_[v]), float(sum_[v].y / mass_[v]), float(sum_[v].z / mass_[v]));
    }
    V3f shrunkPosition(uint32_t v) const {
        return V3f(float(shrunkSum_[v].x / mass_[v]), float(shrunkSum_[v].y / mass_[v]),
                   float(shrunkSum_[v].z / mass_[v]));
    }
    void push(uint32_t a, uint32_t b) {
        if (a > b) std::swap(a, b);
        queue_.push({(shrunkPosition(a) - shrunkPosition(b)).length(), a, b, version_[a], version_[b]});
    }
    std::vector<uint32_t>& liveFaces(uint32_t v) {
        auto& l = vertFaces_[v];
        l.erase(std::remove_if(l.begin(), l.end(), [&](uint32_t f) { return !faceAlive_[f]; }), l.end());
        return l;
    }
    void neighbours(uint32_t v, std::vector<uint32_t>& out) {
        for (uint32_t f : liveFaces(v))
            for (uint32_t w : F_[f])
                if (w != v) out.push_back(w);
    }
    uint32_t find(uint32_t v) {
        while (parent_[v] != v) v = parent_[v] = parent_[parent_[v]];
        return v;
    }

    const std::vector<V3f>& P_;
    std::vector<std::array<uint32_t, 3>> F_;
    std::vector<uint8_t> faceAlive_, alive_;
    std::vector<std::vector<uint32_t>> vertFaces_;
    std::vector<double> mass_;
    std::vector<V3d> sum_, shrunkSum_;  // centroids of the merged set: original, and contracted (edge lengths)
    std::vector<uint32_t> parent_, version_;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue_;
    std::vector<std::pair<uint32_t, uint32_t>> segments_;
    size_t liveVertices_ = 0, collapses_ = 0;
};

// Mesh contraction (Au et al., "Skeleton extraction by mesh contraction", 2008),
// before the collapse: implicit steps of mean-curvature flow with attraction,
// (H + s K) V' = H V, where K is the cotangent stiffness matrix (weights clamped
// at zero, so the system stays positive definite on any mesh), H = diag(sqrt(A0 /
// A)) holds parts that have already shrunk where they are, and s doubles each step.
// Thin parts shrink to curves first, so shortest-first collapse then cuts across
// them (on the uncontracted mesh a finger collapses into a point). Stops when the
// area is below `areaRatio` of the original, after `steps` steps, or (`inTime`
// false) when the time limit has passed.
std::vector<V3f> contractedPositions(const ClosedMesh& mesh, int steps, double areaRatio, double timeLimitMs,
                                     Clock::time_point t0, bool& inTime) {
    const size_t n = mesh.P.size();
    Eigen::MatrixX3d V(n, 3);
    for (size_t i = 0; i < n; ++i) V.row(Eigen::Index(i)) << mesh.P[i].x, mesh.P[i].y, mesh.P[i].z;
    auto vertexAreas = [&](std::vector<double>& area) {
        area.assign(n, 0);
        double total = 0;
        for (const auto& f : mesh.faces) {
            const Eigen::Vector3d a = V.row(f[0]), b = V.row(f[1]), c = V.row(f[2]);
            const double A = 0.5 * (b - a).cross(c - a).norm();
            total += A;
            for (uint32_t v : f) area[v] += A / 3;
        }
        return total;
    };
    std::vector<double> area0, area;
    const double total0 = vertexAreas(area0);
    if (!(total0 > 0)) return mesh.P;
    const double floorArea = 1e-12 * total0 / double(n);
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
    bool analysed = false;
    double s = 1;
    std::vector<Eigen::Triplet<double>> triplets;
    for (int step = 0; step < steps; ++step) {
        if (timeLimitMs > 0 && msSince(t0) > timeLimitMs) {
            inTime = false;
            break;
        }
        const double total = vertexAreas(area);
        if (total < areaRatio * total0) break;
        triplets.clear();
        // Half the cotangent of each corner on the opposite edge; a vertex's own
        // weight carries H.
        for (const auto& f : mesh.faces)
            for (int k = 0; k < 3; ++k) {
                const uint32_t o = f[size_t(k)], i = f[size_t((k + 1) % 3)], j = f[size_t((k + 2) % 3)];
                const Eigen::Vector3d u = V.row(i) - V.row(o), w = V.row(j) - V.row(o);
                const double cross = u.cross(w).norm();
                double cot = cross > 1e-300 ? u.dot(w) / cross : 0;
                cot = std::clamp(0.5 * cot, 0.0, 1e4);
                triplets.push_back({int(i), int(j), -s * cot});
                triplets.push_back({int(j), int(i), -s * cot});
                triplets.push_back({int(i), int(i), s * cot});
                triplets.push_back({int(j), int(j), s * cot});
            }
        Eigen::VectorXd h(n);
        for (size_t i = 0; i < n; ++i) {
            h[Eigen::Index(i)] = std::clamp(std::sqrt((area0[i] + floorArea) / (area[i] + floorArea)), 1.0, 1e4);
            triplets.push_back({int(i), int(i), h[Eigen::Index(i)]});
        }
        Eigen::SparseMatrix<double> A;
        A.resize(Eigen::Index(n), Eigen::Index(n));
        A.setFromTriplets(triplets.begin(), triplets.end());
        if (!analysed) solver.analyzePattern(A), analysed = true;
        solver.factorize(A);
        if (solver.info() != Eigen::Success) break;
        const Eigen::MatrixX3d rhs = h.asDiagonal() * V;
        Eigen::MatrixX3d next = solver.solve(rhs);
        if (solver.info() != Eigen::Success || !next.allFinite()) break;
        V = std::move(next);
        s *= 2;
    }
    std::vector<V3f> out(n);
    for (size_t i = 0; i < n; ++i)
        out[i] = V3f(float(V(Eigen::Index(i), 0)), float(V(Eigen::Index(i), 1)), float(V(Eigen::Index(i), 2)));
    return out;
}

// A path of the graph between nodes of degree other than two (or a cycle).
struct Branch {
    std::vector<uint32_t> nodes;
    std::vector<uint32_t> edges;
    bool closed = false;
    double length = 0;
};

std::vector<Branch> branchesOf(const std::vector<V3f>& nodes, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                               const std::vector<uint8_t>& removed, std::vector<uint32_t>& degree) {
    const size_t n = nodes.size();
    std::vector<std::vector<std::pair<uint32_t, uint32_t>>> adj(n);  // (neighbour, edge)
    degree.assign(n, 0);
    for (uint32_t e = 0; e < edges.size(); ++e) {
        if (removed[e]) continue;
        adj[edges[e].first].push_back({edges[e].second, e});
        adj[edges[e].second].push_back({edges[e].first, e});
        ++degree[edges[e].first], ++degree[edges[e].second];
    }
    std::vector<uint8_t> used(edges.size(), 0);
    std::vector<Branch> out;
    auto walk = [&](uint32_t start, uint32_t firstEdge) {
        Branch b;
        b.nodes.push_back(start);
        uint32_t at = start, e = firstEdge;
        while (true) {
            used[e] = 1;
            b.edges.push_back(e);
            const uint32_t next = edges[e].first == at ? edges[e].second : edges[e].first;
            b.length += double((nodes[next] - nodes[at]).length());
            at = next;
            if (at == start && degree[at] == 2) {
                b.closed = true;
                break;
            }
            b.nodes.push_back(at);
            if (degree[at] != 2) break;
            uint32_t nextEdge = ~0u;
            for (auto [w, f] : adj[at])
                if (!used[f]) nextEdge = f;
            if (nextEdge == ~0u) break;
            e = nextEdge;
        }
        out.push_back(std::move(b));
    };
    for (uint32_t v = 0; v < n; ++v)
        if (degree[v] != 2 && degree[v] > 0)
            for (auto [w, e] : adj[v])
                if (!used[e]) walk(v, e);
    for (uint32_t v = 0; v < n; ++v)  // cycles without a junction
        for (auto [w, e] : adj[v])
            if (!used[e]) walk(v, e);
    return out;
}

// Independent cycles of the graph: edges - nodes + components.
size_t cycleRank(size_t nodeCount, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                 const std::vector<uint8_t>& removed) {
    std::vector<uint32_t> parent(nodeCount);
    for (uint32_t i = 0; i < nodeCount; ++i) parent[i] = i;
    auto find = [&](uint32_t v) {
        while (parent[v] != v) v = parent[v] = parent[parent[v]];
        return v;
    };
    size_t rank = 0;
    for (size_t e = 0; e < edges.size(); ++e) {
        if (removed[e]) continue;
        const uint32_t a = find(edges[e].first), b = find(edges[e].second);
        if (a == b) ++rank;
        else parent[a] = b;
    }
    return rank;
}

// The surface's genus summed over its components: (2 C - (V - E + F)) / 2.
size_t meshGenus(const ClosedMesh& mesh) {
    std::vector<uint64_t> edges;
    for (const auto& f : mesh.faces)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = f[size_t(k)], b = f[size_t((k + 1) % 3)];
            edges.push_back((uint64_t(std::min(a, b)) << 32) | std::max(a, b));
        }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (uint64_t e : edges) pairs.push_back({uint32_t(e >> 32), uint32_t(e)});
    std::vector<uint8_t> none(pairs.size(), 0);
    std::vector<uint8_t> used(mesh.P.size(), 0);
    for (const auto& f : mesh.faces)
        for (uint32_t v : f) used[v] = 1;
    size_t vertices = 0;
    for (uint8_t u : used) vertices += u;
    // Components = vertices - (edges - cycle rank of the edge graph).
    const size_t components = vertices - (pairs.size() - cycleRank(mesh.P.size(), pairs, none));
    const long long chi = (long long)vertices - (long long)pairs.size() + (long long)mesh.faces.size();
    return size_t(std::max(0LL, (2 * (long long)components - chi) / 2));
}

// Loops beyond the object's genus are collapse artefacts (a bubble where a
// body flattened into a sheet): the shortest branch on a cycle goes, one at a
// time, until the graph has as many independent cycles as the surface has handles.
// Then short spurs off junctions, short loops at a junction and the longer of two
// short parallel paths go; a junction never loses all its branches at once.
std::vector<Branch> prunedBranches(const std::vector<V3f>& nodes,
                                   const std::vector<std::pair<uint32_t, uint32_t>>& edges, double minLength,
                                   size_t genus, std::vector<uint32_t>& degree) {
    std::vector<uint8_t> removed(edges.size(), 0);
    for (int pass = 0; pass < 10000; ++pass) {
        std::vector<Branch> branches = branchesOf(nodes, edges, removed, degree);
        const size_t rank = cycleRank(nodes.size(), edges, removed);
        if (rank > genus) {
            size_t best = SIZE_MAX;
            for (size_t i = 0; i < branches.size(); ++i) {
                // On a cycle: without it the graph has one cycle fewer (a bridge's
                // removal only splits a component).
                for (uint32_t e : branches[i].edges) removed[e] = 1;
                const bool onCycle = cycleRank(nodes.size(), edges, removed) < rank;
                for (uint32_t e : branches[i].edges) removed[e] = 0;
                if (onCycle && (best == SIZE_MAX || branches[i].length < branches[best].length)) best = i;
            }
            if (best != SIZE_MAX) {
                for (uint32_t e : branches[best].edges) removed[e] = 1;
                continue;
            }
        }
        std::vector<uint8_t> drop(branches.size(), 0);
        std::map<std::pair<uint32_t, uint32_t>, size_t> shortest;  // parallel paths: the shortest kept
        for (size_t i = 0; i < branches.size(); ++i) {
            const Branch& b = branches[i];
            if (b.closed || b.length >= minLength) continue;
            const uint32_t s = b.nodes.front(), t = b.nodes.back();
            const bool leaf = (degree[s] == 1) != (degree[t] == 1);
            if (leaf) drop[i] = 1;
            else if (s == t) drop[i] = 1;
            else if (degree[s] != 1) {
                auto key = std::minmax(s, t);
                auto [it, fresh] = shortest.insert({key, i});
                if (!fresh) {
                    const size_t keep = branches[it->second].length <= b.length ? it->second : i;
                    drop[keep == i ? it->second : i] = 1;
                    it->second = keep;
                }
            }
        }
        // A junction whose branches would all go keeps its longest.
        std::map<uint32_t, std::pair<size_t, size_t>> atJunction;  // node -> (kept count, longest dropped)
        for (size_t i = 0; i < branches.size(); ++i) {
            const Branch& b = branches[i];
            if (b.closed) continue;
            for (uint32_t end : {b.nodes.front(), b.nodes.back()}) {
                if (degree[end] < 3) continue;
                auto& [kept, longest] = atJunction.try_emplace(end, 0, SIZE_MAX).first->second;
                if (!drop[i]) ++kept;
                else if (longest == SIZE_MAX || branches[longest].length < b.length)
                    longest = i;
            }
        }
        for (auto& [node, kl] : atJunction)
            if (kl.first == 0 && kl.second != SIZE_MAX) drop[kl.second] = 0;
        bool any = false;
        for (size_t i = 0; i < branches.size(); ++i)
            if (drop[i]) {
                any = true;
                for (uint32_t e : branches[i].edges) removed[e] = 1;
            }
        if (!any) return branches;
    }
    return branchesOf(nodes, edges, removed, degree);
}

// `count` points at uniform arc length (a closed polyline's last point does not
// repeat its first; an open one keeps its ends).
std::vector<V3f> resampledPolyline(const std::vector<V3f>& p, bool closed, size_t count) {
    std::vector<V3f> pts = p;
    if (closed) pts.push_back(p.front());
    const double length = polylineLength(pts);
    const size_t segments = closed ? count : std::max<size_t>(count, 2) - 1;
    std::vector<float> at;
    for (size_t i = 0; i < (closed ? segments : segments + 1); ++i)
        at.push_back(float(length * double(i) / double(segments)));
    std::vector<V3f> out;
    for (const AxisFrame& f : axisFrames(pts, at)) out.push_back(f.point);
    if (!closed && !out.empty()) out.back() = p.back(), out.front() = p.front();
    return out;
}

std::vector<V3f> tangents(const std::vector<V3f>& p, bool closed) {
    const size_t n = p.size();
    std::vector<V3f> t(n);
    for (size_t i = 0; i < n; ++i) {
        const size_t a = closed ? (i + n - 1) % n : (i > 0 ? i - 1 : i);
        const size_t b = closed ? (i + 1) % n : std::min(i + 1, n - 1);
        t[i] = normalizedOr(p[b] - p[a], V3f(0, 0, 1));
    }
    return t;
}

// The section loop around `p` in the plane through it with normal `t`: its area
// centroid, equivalent radius (sqrt(area / pi)) and largest distance from the
// centroid, for the smallest loop that winds around p. False when no loop does.
struct Loop {
    V3f centroid{0, 0, 0};
    float radius = 0, reach = 0;
};
bool loopAround(const std::vector<Streamline>& chains, const V3f& p, const V3f& t, Loop& loop) {
    double best = INFINITY;
    for (const Streamline& c : chains) {
        if (!isClosed(c)) continue;
        const LoopShape shape = loopShape(c, p, t);
        if (shape.winding == 0 || shape.area == 0 || std::fabs(shape.area) >= best) continue;
        best = std::fabs(shape.area);
        loop.centroid = shape.centroid;
        loop.radius = float(std::sqrt(std::fabs(shape.area) / M_PI));
        loop.reach = 0;
        for (const V3f& x : c.points) loop.reach = std::max(loop.reach, (x - loop.centroid).length());
    }
    return best < INFINITY;
}

// Pulls the free samples (not the ends of an open branch) towards the centroids
// of their section loops. The planes' normals are the tangents of the smoothed
// branch and stay fixed (a body's section centroid swings with the plane, so
// tangents taken from the moving samples would feed back into waves). Only round
// loops (no point further than twice the equivalent radius) that are near (the
// centroid within a quarter of the radius) count: where a branch crosses a body or
// a junction, a section cuts a long loop whose centroid says nothing about the
// branch. The moves are smoothed along the branch, so a sample that does not move
// holds its neighbours back.
void centre(std::vector<V3f>& p, bool closed, const SectionMesh& mesh, int passes, int smoothing);

void centre(std::vector<V3f>& p, bool closed, const SectionMesh& mesh, int passes, int smoothing) {
    const size_t n = p.size();
    if (n < 3 || passes <= 0) return;
    // The smoothed branch, resampled back to the samples' arc lengths for its tangents.
    const std::vector<V3f> smooth = chaikinSubdivide(chaikinReverse(p, smoothing, closed), smoothing + 1, closed);
    const std::vector<V3f> t = tangents(resampledPolyline(smooth, closed, n), closed);
    if (t.size() != n) return;
    std::vector<Plane> planes(n);
    for (int pass = 0; pass < passes; ++pass) {
        for (size_t i = 0; i < n; ++i) planes[i] = {t[i], t[i].dot(p[i]), p[i]};
        const std::vector<std::vector<Streamline>> cut = meshSections(mesh, planes);
        std::vector<V3f> move(n, V3f(0, 0, 0));
        for (size_t i = closed ? 0 : 1; i + (closed ? 0 : 1) < n; ++i) {
            Loop loop;
            if (!loopAround(cut[i], p[i], t[i], loop)) continue;
            const V3f d = loop.centroid - p[i];
            if (loop.reach <= 2 * loop.radius && d.length() <= loop.radius / 4) move[i] = d;
        }
        // Smoothed moves: eight [1 2 1] passes (a Gaussian of two samples).
        for (int k = 0; k < 8; ++k) {
            std::vector<V3f> smoothed = move;
            for (size_t i = closed ? 0 : 1; i + (closed ? 0 : 1) < n; ++i) {
                const V3f& a = move[closed ? (i + n - 1) % n : i - 1];
                const V3f& b = move[closed ? (i + 1) % n : i + 1];
                smoothed[i] = (a + move[i] * 2 + b) * 0.25f;
            }
            move = std::move(smoothed);
        }
        for (size_t i = 0; i < n; ++i) p[i] += move[i];
    }
}

// Distance along the ray to the nearest face of the mesh in front of `o` (INFINITY: none).
float rayToMesh(const ClosedMesh& mesh, const V3f& o, const V3f& d) {
    float best = INFINITY;
    for (const auto& f : mesh.faces) {
        const V3f &a = mesh.P[f[0]], &b = mesh.P[f[1]], &c = mesh.P[f[2]];
        const V3f e1 = b - a, e2 = c - a, h = d.cross(e2);
        const float det = e1.dot(h);
        if (std::fabs(det) < 1e-20f) continue;
        const float inv = 1 / det;
        const V3f s = o - a;
        const float u = s.dot(h) * inv;
        if (u < 0 || u > 1) continue;
        const V3f q = s.cross(e1);
        const float v = d.dot(q) * inv;
        if (v < 0 || u + v > 1) continue;
        const float t = e2.dot(q) * inv;
        if (t > 0 && t < best) best = t;
    }
    return best;
}

}  // namespace

std::vector<AxisFrame> branchFrames(const SkeletonBranch& branch, const std::vector<float>& at) {
    std::vector<V3f> axis = branch.points;
    if (branch.closed && !axis.empty()) axis.push_back(axis.front());
    std::vector<AxisFrame> out = axisFrames(axis, at);
    const size_t n = axis.size();
    if (n < 2 || branch.radius.size() != branch.points.size()) return out;
    // Segment midpoints' arc lengths, directions and lengths.
    std::vector<double> mid(n - 1);
    std::vector<V3f> dir(n - 1);
    std::vector<float> len(n - 1);
    double arc = 0;
    for (size_t i = 0; i + 1 < n; ++i) {
        const V3f d = axis[i + 1] - axis[i];
        len[i] = d.length();
        dir[i] = normalizedOr(d, V3f(0, 0, 1));
        mid[i] = arc + 0.5 * len[i];
        arc += len[i];
    }
    const double total = arc;
    for (size_t k = 0; k < out.size(); ++k) {
        // The radius at this arc length (the nearest sample's).
        size_t j = 0;
        float best = INFINITY;
        for (size_t i = 0; i < branch.points.size(); ++i)
            if (float d = (branch.points[i] - out[k].point).length(); d < best) best = d, j = i;
        const double sigma = std::max(double(branch.radius[j]), 1e-12 * total);
        V3f sum(0, 0, 0);
        for (size_t i = 0; i + 1 < n; ++i) {
            double d = std::fabs(mid[i] - double(at[k]));
            if (branch.closed) d = std::min(d, total - d);
            if (d > 3 * sigma) continue;
            sum += dir[i] * float(len[i] * std::exp(-0.5 * d * d / (sigma * sigma)));
        }
        out[k].tangent = normalizedOr(sum, out[k].tangent);
    }
    return out;
}

Nearest nearestOnPolyline(const V3f& p, const std::vector<V3f>& line, bool closed) {
    Nearest best;
    const size_t n = line.size();
    if (n == 1) return {(p - line[0]).length(), 0};
    float arc = 0;
    for (size_t i = 0; i + (closed ? 0 : 1) < n; ++i) {
        const V3f &a = line[i], &b = line[(i + 1) % n];
        const V3f ab = b - a;
        const float len2 = ab.dot(ab), len = std::sqrt(len2);
        const float u = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.f, 1.f) : 0.f;
        const float d = (p - (a + ab * u)).length();
        if (d < best.distance) best = {d, arc + u * len};
        arc += len;
    }
    return best;
}

Skeleton meshSkeleton(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const SkeletonOptions& options) {
    const auto t0 = Clock::now();
    Skeleton out;
    const ClosedMesh mesh = closedMesh(P, indices);
    if (mesh.faces.empty()) return out;
    // Decimate (topology kept), contract the coarse mesh, collapse it to the skeleton.
    Collapser collapser(mesh);
    out.complete = collapser.run(std::max<size_t>(options.contractionVertices, 4), options.timeLimitMs, t0);
    if (!out.complete) return out;
    std::vector<uint32_t> ids;
    const ClosedMesh coarse = collapser.liveMesh(ids);
    bool inTime = true;
    const std::vector<V3f> shrunk =
        contractedPositions(coarse, options.contractionSteps, 1e-3, options.timeLimitMs, t0, inTime);
    if (!(out.complete = inTime)) return out;
    for (size_t i = 0; i < ids.size(); ++i) collapser.setShrunk(ids[i], shrunk[i]);
    out.contractMs = msSince(t0);
    out.complete = out.complete && collapser.run(0, options.timeLimitMs, t0);
    out.collapseMs = msSince(t0) - out.contractMs;
    out.collapses = collapser.collapses();
    collapser.graph(out.nodes, out.segments);
    if (!out.complete) return out;
    const auto t1 = Clock::now();
    V3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (const V3f& p : mesh.P)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    const double diag = std::max(double((hi - lo).length()), 1e-30);
    // Branches are centred on sections of the decimated mesh (its vertices are
    // centroids of the original ones: the same loops, a fraction of the faces).
    std::vector<uint32_t> flat;
    flat.reserve(coarse.faces.size() * 3);
    for (const auto& f : coarse.faces) flat.insert(flat.end(), f.begin(), f.end());
    const SectionMesh sections(coarse.P, flat);
    std::vector<uint32_t> degree;
    const std::vector<Branch> branches =
        prunedBranches(out.nodes, out.segments, options.minBranch * diag, out.genus = meshGenus(mesh), degree);
    for (const Branch& b : branches) {
        if (b.length < 1e-6 * diag) continue;
        std::vector<V3f> pts;
        for (uint32_t n : b.nodes) pts.push_back(out.nodes[n]);
        pts = resampledPolyline(pts, b.closed, std::max<size_t>(b.closed ? 8 : 4, size_t(std::ceil(b.length / (diag / 100)))));
        centre(pts, b.closed, sections, options.centring, options.smoothing);
        pts = chaikinSubdivide(chaikinReverse(pts, options.smoothing, b.closed), options.smoothing + 1, b.closed);
        if (!b.closed) {
            // Open ends run on to the surface along their tangents, so the planes
            // reach the tips of the object (ends at junctions stay).
            auto extend = [&](bool atFront) {
                if (pts.size() < 2) return;
                const V3f end = atFront ? pts.front() : pts.back();
                const V3f prev = atFront ? pts[1] : pts[pts.size() - 2];
                const V3f dir = normalizedOr(end - prev, V3f(0, 0, 1));
                const float d = rayToMesh(mesh, end, dir);
                if (!(d < INFINITY) || d <= 0) return;
                if (atFront) pts.insert(pts.begin(), end + dir * d);
                else pts.push_back(end + dir * d);
            };
            if (degree[b.nodes.front()] == 1) extend(true);
            if (degree[b.nodes.back()] == 1) extend(false);
        }
        // The local radius: distance to the nearest vertex of the decimated surface.
        std::vector<float> radius(pts.size(), INFINITY);
        tbb::parallel_for(size_t(0), pts.size(), [&](size_t i) {
            for (const V3f& q : coarse.P) radius[i] = std::min(radius[i], (q - pts[i]).length());
        });
        out.branches.push_back({std::move(pts), std::move(radius), b.closed});
    }
    out.branchMs = msSince(t1);
    return out;
}

std::shared_ptr<const Skeleton> SkeletonMemory::skeleton(const std::vector<V3f>& P,
                                                         const std::vector<uint32_t>& indices,
                                                         const SkeletonOptions& options) {
    Fnv1a h;
    h.vec(P), h.vec(indices);
    h.value(options.minBranch), h.value(options.contractionSteps), h.value(uint64_t(options.contractionVertices)),
        h.value(options.centring), h.value(options.smoothing), h.value(options.timeLimitMs);
    {
        std::lock_guard<std::mutex> lock(mutex_);
        auto it = entries_.find(h.h);
        if (it != entries_.end()) {
            it->second.lastUse = ++clock_;
            return it->second.skeleton;
        }
    }
    auto made = std::make_shared<const Skeleton>(meshSkeleton(P, indices, options));
    std::lock_guard<std::mutex> lock(mutex_);
    entries_[h.h] = {made, ++clock_};
    while (entries_.size() > capacity_) {
        auto oldest = entries_.begin();
        for (auto it = entries_.begin(); it != entries_.end(); ++it)
            if (it->second.lastUse < oldest->second.lastUse) oldest = it;
        entries_.erase(oldest);
    }
    return made;
}

size_t SkeletonMemory::size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return entries_.size();
}

}  // namespace inkray::strokes

#include "strokes/fluid.h"

#include "strokes/contours.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

namespace inkray::strokes {

namespace {

// The 3-D quartic (Lucy) kernel with support radius H: W = a (1 + 3q)(1 - q)^3,
// q = r / H < 1, a = 105 / (16 pi H^3); dW/dr = -315 q (1 - q)^2 / (4 pi H^4).
struct Kernel {
    float H, a, g;
    explicit Kernel(float support)
        : H(support), a(float(105 / (16 * M_PI)) / (support * support * support)),
          g(float(-315 / (4 * M_PI)) / (support * support * support * support)) {}
    float W(float r) const {
        const float q = r / H;
        if (q >= 1) return 0;
        const float u = 1 - q;
        return a * (1 + 3 * q) * u * u * u;
    }
    float dW(float r) const {
        const float q = r / H;
        if (q >= 1) return 0;
        const float u = 1 - q;
        return g * q * u * u;
    }
};

// A uniform grid of cell size `cell` over points: the points sorted by (cell, index)
// (a spatial order, which the solver also runs in for memory locality) and an
// open-addressing table from a cell's key to its run in that order.
class Grid {
public:
    Grid(const std::vector<V3f>& points, float cell) : cell_(cell) {
        const size_t n = points.size();
        std::vector<uint64_t> key(n);
        order_.resize(n);
        tbb::parallel_for(size_t(0), n, [&](size_t i) { key[i] = keyOf(coord(points[i])), order_[i] = uint32_t(i); });
        tbb::parallel_sort(order_.begin(), order_.end(), [&](uint32_t a, uint32_t b) {
            return key[a] != key[b] ? key[a] < key[b] : a < b;
        });
        size_t cells = 0;
        for (size_t k = 0; k < n; ++k) cells += k == 0 || key[order_[k]] != key[order_[k - 1]];
        size_t capacity = 16;
        shift_ = 60;
        while (capacity < 2 * cells) capacity *= 2, --shift_;
        mask_ = capacity - 1;
        slots_.assign(capacity, Slot{kEmpty, 0, 0});
        for (size_t k = 0; k < n;) {
            size_t e = k;
            const uint64_t c = key[order_[k]];
            while (e < n && key[order_[e]] == c) ++e;
            size_t h = hash(c);
            while (slots_[h].key != kEmpty) h = (h + 1) & mask_;
            slots_[h] = {c, uint32_t(k), uint32_t(e)};
            k = e;
        }
    }
    const std::vector<uint32_t>& order() const { return order_; }

    // The runs in order() of the 27 cells around a cell, in a fixed order.
    struct Runs {
        uint32_t begin[27], end[27];
        int count = 0;
        template <class F>
        void each(F f) const {  // f(k) for every position k of the runs
            for (int r = 0; r < count; ++r)
                for (uint32_t k = begin[r]; k < end[r]; ++k) f(k);
        }
    };

    // Calls f(q, runs) for every query point q, with the runs of the cells
    // around it. Queries are visited cell by cell (in parallel), so each cell's
    // 27 look-ups serve all its queries.
    template <class F>
    void aroundEach(const std::vector<V3f>& queries, F f) const {
        const size_t n = queries.size();
        std::vector<uint64_t> key(n);
        std::vector<uint32_t> order(n);
        tbb::parallel_for(size_t(0), n, [&](size_t i) { key[i] = keyOf(coord(queries[i])), order[i] = uint32_t(i); });
        tbb::parallel_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
            return key[a] != key[b] ? key[a] < key[b] : a < b;
        });
        std::vector<uint32_t> start;
        for (size_t k = 0; k < n; ++k)
            if (k == 0 || key[order[k]] != key[order[k - 1]]) start.push_back(uint32_t(k));
        start.push_back(uint32_t(n));
        tbb::parallel_for(size_t(0), start.size() - 1, [&](size_t c) {
            const Runs runs = runsAround(coord(queries[order[start[c]]]));
            for (uint32_t k = start[c]; k < start[c + 1]; ++k) f(order[k], runs);
        });
    }

private:
    struct Slot {
        uint64_t key;
        uint32_t begin, end;
    };
    static constexpr uint64_t kEmpty = ~uint64_t(0);  // keys use 63 bits
    Runs runsAround(const std::array<int, 3>& c) const {
        Runs runs;
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const uint64_t k = keyOf({c[0] + dx, c[1] + dy, c[2] + dz});
                    for (size_t h = hash(k); slots_[h].key != kEmpty; h = (h + 1) & mask_)
                        if (slots_[h].key == k) {
                            runs.begin[runs.count] = slots_[h].begin, runs.end[runs.count++] = slots_[h].end;
                            break;
                        }
                }
        return runs;
    }
    std::array<int, 3> coord(const V3f& p) const {
        return {int(std::floor(p.x / cell_)), int(std::floor(p.y / cell_)), int(std::floor(p.z / cell_))};
    }
    static uint64_t keyOf(const std::array<int, 3>& c) {
        return (uint64_t(uint32_t(c[0]) & 0x1fffff) << 42) | (uint64_t(uint32_t(c[1]) & 0x1fffff) << 21) |
               uint64_t(uint32_t(c[2]) & 0x1fffff);
    }
    // Fibonacci hashing: the product's top bits depend on all of the key's.
    size_t hash(uint64_t k) const { return size_t((k * 0x9E3779B97F4A7C15ull) >> shift_); }
    float cell_;
    std::vector<uint32_t> order_;
    std::vector<Slot> slots_;
    size_t mask_ = 0;
    int shift_ = 60;
};

struct Surface {
    const std::vector<V3f>& P;
    const std::vector<uint32_t>& indices;
    std::vector<V3f> normal;  // per triangle (any orientation)
    std::vector<float> area;
    double totalArea = 0;
    std::vector<V3f> vertexNormal;  // area-weighted, each face turned to agree with the vertex's first
    Surface(const std::vector<V3f>& p, const std::vector<uint32_t>& idx) : P(p), indices(idx) {
        const size_t nt = indices.size() / 3;
        normal.resize(nt), area.resize(nt);
        vertexNormal.assign(P.size(), V3f(0, 0, 0));
        std::vector<V3f> first(P.size(), V3f(0, 0, 0));
        for (size_t t = 0; t < nt; ++t) {
            const V3f &a = P[indices[3 * t]], &b = P[indices[3 * t + 1]], &c = P[indices[3 * t + 2]];
            const V3f n = (b - a).cross(c - a);
            area[t] = 0.5f * n.length();
            normal[t] = normalizedOr(n, V3f(0, 0, 1));
            totalArea += area[t];
            for (int k = 0; k < 3; ++k) {
                const uint32_t v = indices[3 * t + k];
                if (first[v].length2() == 0) first[v] = normal[t];
                vertexNormal[v] += normal[t].dot(first[v]) < 0 ? -n : n;
            }
        }
        for (size_t v = 0; v < P.size(); ++v) vertexNormal[v] = normalizedOr(vertexNormal[v], first[v]);
    }
    // The smooth (Phong) normal at point x of triangle t: the corners' normals,
    // turned to the face's side, blended by x's barycentrics.
    V3f normalAt(uint32_t t, const V3f& x) const {
        const V3f &a = P[indices[3 * t]], &b = P[indices[3 * t + 1]], &c = P[indices[3 * t + 2]];
        const V3f v0 = b - a, v1 = c - a, v2 = x - a;
        const float d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
        const float den = d00 * d11 - d01 * d01;
        if (!(std::fabs(den) > 0)) return normal[t];
        const float w1 = (d11 * d20 - d01 * d21) / den, w2 = (d00 * d21 - d01 * d20) / den, w0 = 1 - w1 - w2;
        V3f s(0, 0, 0);
        const float w[3] = {w0, w1, w2};
        for (int k = 0; k < 3; ++k) {
            const V3f& nv = vertexNormal[indices[3 * t + k]];
            s += (nv.dot(normal[t]) < 0 ? -nv : nv) * std::clamp(w[k], 0.f, 1.f);
        }
        return normalizedOr(s, normal[t]);
    }
};

// The kernel's support: the option, or 2.5 x the mean particle spacing.
float supportOf(const Surface& surf, size_t particles, const FluidOptions& o) {
    V3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (const V3f& p : surf.P)
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
    const float H = o.smoothing > 0 ? o.smoothing
                                    : float(2.5 * std::sqrt(surf.totalArea / double(std::max<size_t>(particles, 1))));
    return std::max(H, 1e-6f * (hi - lo).length());
}

FluidParticles simulate(const Surface& surf, const FluidOptions& o) {
    FluidParticles fp;
    const std::vector<V3f>& P = surf.P;
    const std::vector<uint32_t>& indices = surf.indices;
    const size_t nt = indices.size() / 3;
    // Particles: the vertices, then Gauss points by triangle size.
    const size_t nv = P.size();
    fp.position = P;
    fp.triangle.assign(nv, ~0u);
    for (uint32_t t = 0; t < nt; ++t)
        for (int k = 0; k < 3; ++k)
            if (fp.triangle[indices[3 * t + k]] == ~0u) fp.triangle[indices[3 * t + k]] = t;
    fp.vertexParticles = nv;
    const double spacing2 = surf.totalArea / double(std::max<size_t>(nv, 1));  // area per vertex
    static const float gauss4[4][2] = {{0.33f, 0.33f}, {0.73f, 0.13f}, {0.13f, 0.73f}, {0.13f, 0.13f}};
    for (uint32_t t = 0; t < nt; ++t) {
        const V3f &a = P[indices[3 * t]], &b = P[indices[3 * t + 1]], &c = P[indices[3 * t + 2]];
        const double A = surf.area[t];
        if (A < spacing2) continue;
        if (A < 4 * spacing2) {
            fp.position.push_back((a + b + c) / 3.f), fp.triangle.push_back(t);
        } else {
            for (const auto& g : gauss4)
                fp.position.push_back(a + (b - a) * g[0] + (c - a) * g[1]), fp.triangle.push_back(t);
        }
    }
    const size_t n = fp.position.size();
    fp.velocity.assign(n, V3f(0, 0, 0));
    fp.density.assign(n, o.restDensity);
    if (n == 0 || nt == 0 || o.steps <= 0) return fp;
    V3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (const V3f& p : P)
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
    const V3f ext = hi - lo;
    const double diag = std::max(double(ext.length()), 1e-20);
    const Kernel K(supportOf(surf, n, o));
    // A flat or thin box still has a volume for the mass.
    const double volume = std::max(double(ext.x), 1e-3 * diag) * std::max(double(ext.y), 1e-3 * diag) *
                          std::max(double(ext.z), 1e-3 * diag);
    const float m = float(o.massFraction * volume * o.restDensity / double(n));
    const float c2 = o.soundSpeed * o.soundSpeed;
    const float gLen = o.gravity.length();
    // For the collision: the triangles around each triangle's corners (welded by
    // position, so a soup's faces reach each other). A particle moves far less than a
    // triangle in the few steps of the run, so its new nearest triangle is among these.
    const std::vector<uint32_t> weld = weldByPosition(P);
    std::vector<uint32_t> cornerStart(P.size() + 1, 0), cornerTris;
    for (size_t i = 0; i < nt * 3; ++i) ++cornerStart[weld[indices[i]] + 1];
    for (size_t v = 0; v < P.size(); ++v) cornerStart[v + 1] += cornerStart[v];
    cornerTris.resize(cornerStart.back());
    {
        std::vector<uint32_t> fill(cornerStart.begin(), cornerStart.end() - 1);
        for (size_t i = 0; i < nt * 3; ++i) cornerTris[fill[weld[indices[i]]]++] = uint32_t(i / 3);
    }
    // The run works in the grid's spatial order (neighbours near in memory),
    // sorted particle k being particle perm[k]; neighbour lists reach a margin
    // past H and are rebuilt (and the particles re-sorted) when the particles
    // have moved far enough for a pair to come from outside it.
    const float reach = K.H * 1.1f, reach2 = reach * reach;
    std::vector<V3f> x = fp.position, v(n, V3f(0, 0, 0)), accel(n), corrected(n);
    std::vector<float> rho(n, o.restDensity), pressure(n), drho(n), moved2(n, 0);
    std::vector<uint32_t> tri = fp.triangle, perm(n), nbStart(n + 1, 0), nb;
    for (size_t k = 0; k < n; ++k) perm[k] = uint32_t(k);
    auto relist = [&] {
        const Grid grid(x, reach);
        const std::vector<uint32_t>& ord = grid.order();
        auto reorder = [&](auto& a) {
            auto b = a;
            for (size_t k = 0; k < n; ++k) b[k] = a[ord[k]];
            a.swap(b);
        };
        reorder(x), reorder(v), reorder(rho), reorder(tri), reorder(perm);
        // Sorted indices, in the grid's fixed order: counted, then filled.
        grid.aroundEach(x, [&](uint32_t i, const Grid::Runs& runs) {
            uint32_t count = 0;
            runs.each([&](uint32_t j) { count += j != i && (x[j] - x[i]).length2() < reach2; });
            nbStart[i + 1] = count;
        });
        for (size_t i = 0; i < n; ++i) nbStart[i + 1] += nbStart[i];
        nb.resize(nbStart.back());
        grid.aroundEach(x, [&](uint32_t i, const Grid::Runs& runs) {
            uint32_t at = nbStart[i];
            runs.each([&](uint32_t j) {
                if (j != i && (x[j] - x[i]).length2() < reach2) nb[at++] = j;
            });
        });
    };
    relist();
    float moved = 0;  // the largest distance a particle has gone since the lists were made
    const float H2 = K.H * K.H;
    for (int step = 0; step < o.steps; ++step) {
        float vmax = 0;
        for (const V3f& u : v) vmax = std::max(vmax, u.length());
        float dt = 0.4f * K.H / (o.soundSpeed + vmax);
        if (gLen > 0) dt = std::min(dt, 0.25f * std::sqrt(K.H / gLen));
        if (2 * moved > reach - K.H) relist(), moved = 0;
        for (size_t i = 0; i < n; ++i) pressure[i] = c2 * (rho[i] - o.restDensity);
        // Continuity and momentum (the symmetric pressure term), neighbours in grid order.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            const V3f xi = x[i], vi = v[i];
            const float ri = rho[i], pi = pressure[i] / (ri * ri);
            float dr = 0;
            V3f a = o.gravity;
            for (uint32_t k = nbStart[i]; k < nbStart[i + 1]; ++k) {
                const uint32_t j = nb[k];
                const V3f d = xi - x[j];
                const float r2 = d.length2();
                if (r2 >= H2 || r2 <= 0) continue;
                const float r = std::sqrt(r2);
                const V3f gradW = d * (K.dW(r) / r);
                const float rj = rho[j];
                dr += m / rj * (vi - v[j]).dot(gradW);
                a -= gradW * (m * (pi + pressure[j] / (rj * rj)));
            }
            drho[i] = ri * dr;
            accel[i] = a;
        });
        for (size_t i = 0; i < n; ++i) {
            v[i] += accel[i] * dt;
            rho[i] = std::max(rho[i] + drho[i] * dt, 0.5f * o.restDensity);
        }
        // XSPH: each velocity drawn towards its neighbours' mean.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            const V3f xi = x[i], vi = v[i];
            V3f s(0, 0, 0);
            for (uint32_t k = nbStart[i]; k < nbStart[i + 1]; ++k) {
                const uint32_t j = nb[k];
                const float r2 = (xi - x[j]).length2();
                if (r2 >= H2) continue;
                s += (v[j] - vi) * (m / (rho[i] + rho[j]) * K.W(std::sqrt(r2)));
            }
            corrected[i] = vi + s * o.xsph;
        });
        v.swap(corrected);
        // Move, and stay on the surface: the nearest triangle among those around
        // the old one's corners (walking on while that finds a nearer one); the
        // velocity keeps its tangential part.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            if (tri[i] == ~0u) return;  // a vertex no triangle uses
            const V3f to = x[i] + v[i] * dt;
            uint32_t best = tri[i];
            V3f bestP = closestOnTriangle(to, P[indices[3 * best]], P[indices[3 * best + 1]], P[indices[3 * best + 2]]);
            float bestD = (bestP - to).length2();
            auto hasCorner = [&](uint32_t t, uint32_t w) {
                return weld[indices[3 * t]] == w || weld[indices[3 * t + 1]] == w || weld[indices[3 * t + 2]] == w;
            };
            for (int walk = 0; walk < 4; ++walk) {
                const uint32_t from = best;
                uint32_t corner[3];
                for (int c = 0; c < 3; ++c) corner[c] = weld[indices[3 * from + c]];
                for (int c = 0; c < 3; ++c)
                    for (uint32_t k = cornerStart[corner[c]]; k < cornerStart[corner[c] + 1]; ++k) {
                        const uint32_t t = cornerTris[k];
                        // Each triangle once: not the own one, nor one an earlier corner has.
                        if (t == from || (c > 0 && hasCorner(t, corner[0])) || (c > 1 && hasCorner(t, corner[1])))
                            continue;
                        const V3f q = closestOnTriangle(to, P[indices[3 * t]], P[indices[3 * t + 1]], P[indices[3 * t + 2]]);
                        const float d = (q - to).length2();
                        if (d < bestD || (d == bestD && t < best)) bestD = d, bestP = q, best = t;
                    }
                if (best == from) break;
            }
            moved2[i] = (bestP - x[i]).length2();
            x[i] = bestP;
            tri[i] = best;
            const V3f nT = surf.normalAt(best, bestP);
            v[i] -= nT * v[i].dot(nT);
        });
        float most = 0;
        for (float d2 : moved2) most = std::max(most, d2);
        moved += std::sqrt(most);
    }
    for (size_t k = 0; k < n; ++k) {
        const uint32_t i = perm[k];
        fp.position[i] = x[k], fp.velocity[i] = v[k], fp.density[i] = rho[k], fp.triangle[i] = tri[k];
    }
    return fp;
}

bool indicesValid(const std::vector<V3f>& P, const std::vector<uint32_t>& indices) {
    for (uint32_t i : indices)
        if (i >= P.size()) return false;
    return true;
}

}  // namespace

FluidParticles runFluid(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const FluidOptions& o) {
    if (!indicesValid(P, indices)) return {};
    return simulate(Surface(P, indices), o);
}

DirectionField fluidField(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const FluidOptions& o) {
    DirectionField f;
    const size_t nv = P.size();
    f.direction.assign(nv, V3f(0, 0, 0));
    f.normal.assign(nv, V3f(0, 0, 1));
    f.kept.assign(nv, 1);
    if (!indicesValid(P, indices)) return f;
    const Surface surf(P, indices);
    const FluidParticles fp = simulate(surf, o);
    const size_t n = fp.position.size();
    if (n == 0) return f;
    const Kernel K(supportOf(surf, n, o));
    // Each particle's smooth normal and tangential velocity, once.
    std::vector<V3f> nT(n, V3f(0, 0, 0)), vT(n, V3f(0, 0, 0));
    tbb::parallel_for(size_t(0), n, [&](size_t j) {
        if (fp.triangle[j] == ~0u) return;
        nT[j] = surf.normalAt(fp.triangle[j], fp.position[j]);
        vT[j] = fp.velocity[j] - nT[j] * fp.velocity[j].dot(nT[j]);
    });
    const Grid grid(fp.position, K.H);
    const float m = 1;  // (a constant mass cancels in the normalized sums)
    // SPH interpolation at each vertex: the tangential velocity and the smoothed
    // normal (the triangles' normals turned to agree with the vertex's own
    // triangle's, for soups with flipped faces).
    grid.aroundEach(P, [&](uint32_t v, const Grid::Runs& runs) {
        const uint32_t own = v < fp.vertexParticles ? fp.triangle[v] : ~0u;
        if (own == ~0u) return;
        const V3f ref = surf.vertexNormal[v];
        V3f vt(0, 0, 0), ns(0, 0, 0);
        runs.each([&](uint32_t k) {
            const uint32_t j = grid.order()[k];
            const float w = K.W((P[v] - fp.position[j]).length());
            if (w <= 0 || fp.triangle[j] == ~0u) return;
            const float wj = m / fp.density[j] * w;
            vt += vT[j] * wj;
            ns += (nT[j].dot(ref) < 0 ? -nT[j] : nT[j]) * wj;
        });
        ns = normalizedOr(ns, ref);
        f.normal[v] = ns;
        f.direction[v] = vt - ns * vt.dot(ns);
    });
    // Unit directions; where the flow stands still, the neighbours' mean (a few
    // passes over the mesh's edges).
    std::vector<uint32_t> adjStart(nv + 1, 0), adj;
    for (size_t t = 0; t + 2 < indices.size(); t += 3)
        for (int k = 0; k < 3; ++k) ++adjStart[indices[t + k] + 1], ++adjStart[indices[t + (k + 1) % 3] + 1];
    for (size_t v = 0; v < nv; ++v) adjStart[v + 1] += adjStart[v];
    adj.resize(adjStart.back());
    {
        std::vector<uint32_t> fill(adjStart.begin(), adjStart.end() - 1);
        for (size_t t = 0; t + 2 < indices.size(); t += 3)
            for (int k = 0; k < 3; ++k) {
                const uint32_t a = indices[t + k], b = indices[t + (k + 1) % 3];
                adj[fill[a]++] = b, adj[fill[b]++] = a;
            }
    }
    float typical = 0;
    for (const V3f& d : f.direction) typical = std::max(typical, d.length());
    const float still = 1e-4f * typical + 1e-30f;
    std::vector<uint8_t> ok(nv);
    for (size_t v = 0; v < nv; ++v) ok[v] = f.direction[v].length() > still;
    for (size_t v = 0; v < nv; ++v)
        if (ok[v]) f.direction[v] = f.direction[v].normalized();
    for (int pass = 0; pass < 50; ++pass) {
        bool changed = false;
        for (size_t v = 0; v < nv; ++v) {
            if (ok[v]) continue;
            V3f s(0, 0, 0);
            for (uint32_t k = adjStart[v]; k < adjStart[v + 1]; ++k)
                if (ok[adj[k]]) s += f.direction[adj[k]];
            s -= f.normal[v] * s.dot(f.normal[v]);
            if (s.length() > 0) f.direction[v] = s.normalized(), ok[v] = 1, changed = true;
        }
        if (!changed) break;
    }
    for (size_t v = 0; v < nv; ++v)
        if (!ok[v]) {  // nothing to go by: any tangent
            const V3f& nn = f.normal[v];
            f.direction[v] = normalizedOr(std::fabs(nn.x) < 0.9f ? V3f(1, 0, 0).cross(nn) : V3f(0, 1, 0).cross(nn),
                                          V3f(1, 0, 0));
        }
    return f;
}

}  // namespace inkray::strokes

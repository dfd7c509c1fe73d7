#include "strokes/fluid.h"

#include "strokes/contours.h"

#include <tbb/parallel_for.h>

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

// A uniform grid of cell size H over points, as sorted (cell, index) pairs.
class Grid {
public:
    Grid(const std::vector<V3f>& points, float cell) : cell_(cell) {
        order_.resize(points.size());
        std::vector<uint64_t> key(points.size());
        for (size_t i = 0; i < points.size(); ++i) key[i] = keyOf(coord(points[i])), order_[i] = uint32_t(i);
        std::sort(order_.begin(), order_.end(), [&](uint32_t a, uint32_t b) {
            return key[a] != key[b] ? key[a] < key[b] : a < b;
        });
        for (size_t k = 0; k < order_.size();) {
            size_t e = k;
            while (e < order_.size() && key[order_[e]] == key[order_[k]]) ++e;
            cells_[key[order_[k]]] = {uint32_t(k), uint32_t(e)};
            k = e;
        }
    }
    // Calls f(j) for the points in the 27 cells around p, in a fixed order.
    template <class F>
    void around(const V3f& p, F f) const {
        const auto c = coord(p);
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    auto it = cells_.find(keyOf({c[0] + dx, c[1] + dy, c[2] + dz}));
                    if (it == cells_.end()) continue;
                    for (uint32_t k = it->second.first; k < it->second.second; ++k) f(order_[k]);
                }
    }

private:
    std::array<int, 3> coord(const V3f& p) const {
        return {int(std::floor(p.x / cell_)), int(std::floor(p.y / cell_)), int(std::floor(p.z / cell_))};
    }
    static uint64_t keyOf(const std::array<int, 3>& c) {
        return (uint64_t(uint32_t(c[0]) & 0x1fffff) << 42) | (uint64_t(uint32_t(c[1]) & 0x1fffff) << 21) |
               uint64_t(uint32_t(c[2]) & 0x1fffff);
    }
    float cell_;
    std::vector<uint32_t> order_;
    std::unordered_map<uint64_t, std::pair<uint32_t, uint32_t>> cells_;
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

}  // namespace

FluidParticles runFluid(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const FluidOptions& o) {
    FluidParticles fp;
    const size_t nt = indices.size() / 3;
    for (size_t i = 0; i < indices.size(); ++i)
        if (indices[i] >= P.size()) return fp;
    const Surface surf(P, indices);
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
    if (n == 0 || nt == 0) return fp;
    V3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (const V3f& p : P)
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
    const V3f ext = hi - lo;
    const double diag = std::max(double(ext.length()), 1e-20);
    const float H = o.smoothing > 0 ? o.smoothing : float(2.5 * std::sqrt(surf.totalArea / double(n)));
    const Kernel K(std::max(H, float(1e-6 * diag)));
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
    std::vector<float> pressure(n), drho(n);
    std::vector<V3f> accel(n), corrected(n);
    // Neighbour lists, found once through the hash grid (in its fixed order) with a
    // margin: the particles move a small part of H in the run.
    std::vector<uint32_t> nbStart(n + 1, 0), nb;
    {
        const Grid grid(fp.position, K.H * 1.1f);
        std::vector<std::vector<uint32_t>> lists(n);
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            grid.around(fp.position[i], [&](uint32_t j) {
                if (j != i && (fp.position[j] - fp.position[i]).length() < K.H * 1.1f) lists[i].push_back(j);
            });
        });
        for (size_t i = 0; i < n; ++i) nbStart[i + 1] = nbStart[i] + uint32_t(lists[i].size());
        nb.reserve(nbStart.back());
        for (const auto& l : lists) nb.insert(nb.end(), l.begin(), l.end());
    }
    auto neighbours = [&](size_t i, auto f) {
        for (uint32_t k = nbStart[i]; k < nbStart[i + 1]; ++k) f(nb[k]);
    };
    for (int step = 0; step < o.steps; ++step) {
        float vmax = 0;
        for (const V3f& v : fp.velocity) vmax = std::max(vmax, v.length());
        float dt = 0.4f * K.H / (o.soundSpeed + vmax);
        if (gLen > 0) dt = std::min(dt, 0.25f * std::sqrt(K.H / gLen));
        for (size_t i = 0; i < n; ++i) pressure[i] = c2 * (fp.density[i] - o.restDensity);
        // Continuity and momentum (the symmetric pressure term), neighbours in grid order.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            const V3f xi = fp.position[i], vi = fp.velocity[i];
            const float ri = fp.density[i], pi = pressure[i] / (ri * ri);
            float dr = 0;
            V3f a = o.gravity;
            neighbours(i, [&](uint32_t j) {
                const V3f d = xi - fp.position[j];
                const float r = d.length();
                if (r >= K.H || r <= 0) return;
                const V3f gradW = d * (K.dW(r) / r);
                const float rj = fp.density[j];
                dr += m / rj * (vi - fp.velocity[j]).dot(gradW);
                a -= gradW * (m * (pi + pressure[j] / (rj * rj)));
            });
            drho[i] = ri * dr;
            accel[i] = a;
        });
        for (size_t i = 0; i < n; ++i) {
            fp.velocity[i] += accel[i] * dt;
            fp.density[i] = std::max(fp.density[i] + drho[i] * dt, 0.5f * o.restDensity);
        }
        // XSPH: each velocity drawn towards its neighbours' mean.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            const V3f xi = fp.position[i], vi = fp.velocity[i];
            V3f s(0, 0, 0);
            neighbours(i, [&](uint32_t j) {
                const float r = (xi - fp.position[j]).length();
                if (r >= K.H) return;
                s += (fp.velocity[j] - vi) * (m / (fp.density[i] + fp.density[j]) * K.W(r));
            });
            corrected[i] = vi + s * o.xsph;
        });
        fp.velocity = corrected;
        // Move, and stay on the surface: the nearest triangle among those binned
        // around the new position (the old one if none is near); the velocity keeps
        // its tangential part.
        tbb::parallel_for(size_t(0), n, [&](size_t i) {
            if (fp.triangle[i] == ~0u) return;  // a vertex no triangle uses
            const V3f x = fp.position[i] + fp.velocity[i] * dt;
            uint32_t best = fp.triangle[i];
            V3f bestP = closestOnTriangle(x, P[indices[3 * best]], P[indices[3 * best + 1]], P[indices[3 * best + 2]]);
            float bestD = (bestP - x).length2();
            const uint32_t around = best;
            for (int c = 0; c < 3; ++c) {
                const uint32_t w = weld[indices[3 * around + c]];
                for (uint32_t k = cornerStart[w]; k < cornerStart[w + 1]; ++k) {
                    const uint32_t t = cornerTris[k];
                    const V3f q = closestOnTriangle(x, P[indices[3 * t]], P[indices[3 * t + 1]], P[indices[3 * t + 2]]);
                    const float d = (q - x).length2();
                    if (d < bestD || (d == bestD && t < best)) bestD = d, bestP = q, best = t;
                }
            }
            fp.position[i] = bestP;
            fp.triangle[i] = best;
            const V3f nT = surf.normalAt(best, bestP);
            fp.velocity[i] -= nT * fp.velocity[i].dot(nT);
        });
    }
    return fp;
}

DirectionField fluidField(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const FluidOptions& o) {
    DirectionField f;
    const FluidParticles fp = runFluid(P, indices, o);
    const size_t nv = P.size(), n = fp.position.size();
    f.direction.assign(nv, V3f(0, 0, 0));
    f.normal.assign(nv, V3f(0, 0, 1));
    f.kept.assign(nv, 1);
    if (n == 0) return f;
    const Surface surf(P, indices);
    V3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
    for (const V3f& p : P)
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
    const float H = o.smoothing > 0 ? o.smoothing : float(2.5 * std::sqrt(surf.totalArea / double(n)));
    const Kernel K(std::max(H, 1e-6f * (hi - lo).length()));
    const Grid grid(fp.position, K.H);
    const float m = 1;  // (a constant mass cancels in the normalized sums)
    // SPH interpolation at each vertex: the tangential velocity and the smoothed
    // normal (the triangles' normals turned to agree with the vertex's own
    // triangle's, for soups with flipped faces).
    tbb::parallel_for(size_t(0), nv, [&](size_t v) {
        const uint32_t own = v < fp.vertexParticles ? fp.triangle[v] : ~0u;
        if (own == ~0u) return;
        const V3f ref = surf.vertexNormal[v];
        V3f vt(0, 0, 0), ns(0, 0, 0);
        grid.around(P[v], [&](uint32_t j) {
            const float w = K.W((P[v] - fp.position[j]).length());
            if (w <= 0 || fp.triangle[j] == ~0u) return;
            const float wj = m / fp.density[j] * w;
            V3f nT = surf.normalAt(fp.triangle[j], fp.position[j]);
            if (nT.dot(ref) < 0) nT = -nT;
            const V3f vj = fp.velocity[j] - nT * fp.velocity[j].dot(nT);
            vt += vj * wj, ns += nT * wj;
        });
        ns = normalizedOr(ns, ref);
        f.normal[v] = ns;
        f.direction[v] = vt - ns * vt.dot(ns);
    });
    // Unit directions; where the flow stands still, the neighbours' mean (a few
    // passes over the mesh's edges).
    std::vector<std::vector<uint32_t>> adj(nv);
    for (size_t t = 0; t + 2 < indices.size(); t += 3)
        for (int k = 0; k < 3; ++k) adj[indices[t + k]].push_back(indices[t + (k + 1) % 3]), adj[indices[t + (k + 1) % 3]].push_back(indices[t + k]);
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
            for (uint32_t w : adj[v])
                if (ok[w]) s += f.direction[w];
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

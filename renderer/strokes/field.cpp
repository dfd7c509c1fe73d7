#include "strokes/field.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "util/math.h"
#include "util/spin_team.h"

#include <algorithm>
#include <cmath>

namespace inkray::strokes {

namespace {

struct Frame {
    V3f u, v, n;
};

// The tangent frame of a vertex: u from its curvature direction d1.
Frame frameOf(const VertexCurvature& c) {
    Frame f;
    f.n = c.normal;
    f.u = normalizedOr(c.d1 - f.n * c.d1.dot(f.n), std::fabs(f.n.x) < 0.9f ? f.n.cross(V3f(1, 0, 0)).normalized()
                                                                             : f.n.cross(V3f(0, 1, 0)).normalized());
    f.v = f.n.cross(f.u);
    return f;
}

// The angle of j's frame u axis, carried to i's tangent plane by the smallest
// rotation, measured in i's frame.
// Per vertex, its edges: the neighbour and the rotation (cos, sin of 2 phi) that
// brings the neighbour's doubled angle into this vertex's frame, in edge order.
struct Ring {
    std::vector<uint32_t> start, other;
    std::vector<double> c, s;
    size_t degree(size_t i) const { return start[i + 1] - start[i]; }
};

// A sum over [0, n) in fixed chunks added in order: the same bits for any thread count.
constexpr size_t kSumChunk = 4096;
template <class F>
double deterministicSum(size_t n, F term) {
    constexpr size_t kChunk = kSumChunk;
    const size_t chunks = (n + kChunk - 1) / kChunk;
    std::vector<double> part(chunks, 0.0);
    tbb::parallel_for(size_t(0), chunks, [&](size_t k) {
        double acc = 0;
        for (size_t i = k * kChunk, e = std::min(n, i + kChunk); i < e; ++i) acc += term(i);
        part[k] = acc;
    });
    double total = 0;
    for (double v : part) total += v;
    return total;
}

// The vertices in the order of a Morton curve through their bounding box (ties
// by index). The smoothing passes below are split by index between threads, and
// a neighbour that the other thread wrote in the pass before is a cache line
// fetched from its core: in a mesh whose vertices are numbered far from their
// neighbours (a scanned model), that made two threads slower than one.
std::vector<uint32_t> spatialOrder(const std::vector<V3f>& P) {
    Box3f box;
    for (const V3f& p : P) box.extendBy(p);
    const V3f lo = box.min, hi = box.max;
    auto spread = [](uint64_t x) {  // 21 bits, two zeros after each
        x &= 0x1fffff;
        x = (x | x << 32) & 0x1f00000000ffffull;
        x = (x | x << 16) & 0x1f0000ff0000ffull;
        x = (x | x << 8) & 0x100f00f00f00f00full;
        x = (x | x << 4) & 0x10c30c30c30c30c3ull;
        x = (x | x << 2) & 0x1249249249249249ull;
        return x;
    };
    std::vector<std::pair<uint64_t, uint32_t>> keyed(P.size());
    tbb::parallel_for(size_t(0), P.size(), [&](size_t i) {
        uint64_t code = 0;
        for (int a = 0; a < 3; ++a) {
            const float extent = hi[a] - lo[a];
            const float u = extent > 0 && std::isfinite(P[i][a]) ? (P[i][a] - lo[a]) / extent : 0.f;
            code |= spread(uint64_t(std::clamp(u, 0.f, 1.f) * 2097151.f)) << a;
        }
        keyed[i] = {code, uint32_t(i)};
    });
    tbb::parallel_sort(keyed.begin(), keyed.end());  // distinct pairs: one order
    std::vector<uint32_t> order(P.size());
    for (size_t i = 0; i < P.size(); ++i) order[i] = keyed[i].second;
    return order;
}

double transportAngle(const Frame& fi, const Frame& fj) {
    V3f u = fj.u;
    const float d = fj.n.dot(fi.n);
    if (d > -0.9999f) {
        const V3f perp = fi.n - fj.n * d;
        const V3f step = (fj.n + fi.n) * (1.f / (1 + d));
        u -= step * u.dot(perp);
    }
    return std::atan2(double(u.dot(fi.v)), double(u.dot(fi.u)));
}

}  // namespace

DirectionField curvatureField(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const std::vector<V3f>& N,
                              const FieldOptions& o) {
    DirectionField out;
    out.curvature = vertexCurvatures(P, indices, N);
    const size_t nv = P.size();
    std::vector<Frame> frame(nv);
    // Each vertex's line direction as the angle theta in its frame, doubled into
    // z = e^{2 i theta}, the representation of a line (d ~ -d).
    std::vector<double> theta(nv, 0.0), aniso(nv, 0.0), spread(nv, 0.0);
    // (Loops whose iterations are independent run in parallel; sums stay in order.)
    tbb::parallel_for(size_t(0), nv, [&](size_t i) {
        const VertexCurvature& c = out.curvature[i];
        frame[i] = frameOf(c);
        // The larger |k| by the sign of the mean curvature: d1 where H >= 0, else d2.
        const V3f d = (c.k1 + c.k2) >= 0 ? c.d1 : c.d2;
        theta[i] = std::atan2(double(d.dot(frame[i].v)), double(d.dot(frame[i].u)));
        const double sum = std::fabs(c.k1) + std::fabs(c.k2);
        aniso[i] = sum > 1e-12 ? double(c.k1 - c.k2) / sum : 0.0;
        spread[i] = double(c.k1 - c.k2);
    });
    // Edges, once each, as sorted vertex pairs (a < b): bucketed by a, each
    // bucket's b sorted and made unique (a few per vertex: cheaper than sorting
    // every pair at once).
    std::vector<uint64_t> keys;
    {
        std::vector<uint32_t> start(nv + 1, 0);
        auto forEachPair = [&](auto&& f) {
            for (size_t t = 0; t + 2 < indices.size(); t += 3)
                for (int k = 0; k < 3; ++k) {
                    const uint32_t a = indices[t + size_t(k)], b = indices[t + size_t((k + 1) % 3)];
                    if (a == b || a >= nv || b >= nv) continue;
                    f(std::min(a, b), std::max(a, b));
                }
        };
        forEachPair([&](uint32_t a, uint32_t) { ++start[a + 1]; });
        for (size_t i = 0; i < nv; ++i) start[i + 1] += start[i];
        std::vector<uint32_t> other(start[nv]), fill(start.begin(), start.end() - 1), distinct(nv + 1, 0);
        forEachPair([&](uint32_t a, uint32_t b) { other[fill[a]++] = b; });
        tbb::parallel_for(size_t(0), nv, [&](size_t a) {
            uint32_t* const first = other.data() + start[a];
            uint32_t* const last = other.data() + start[a + 1];
            std::sort(first, last);
            distinct[a + 1] = uint32_t(std::unique(first, last) - first);
        });
        for (size_t i = 0; i < nv; ++i) distinct[i + 1] += distinct[i];
        keys.resize(distinct[nv]);
        tbb::parallel_for(size_t(0), nv, [&](size_t a) {
            for (uint32_t k = 0; k < distinct[a + 1] - distinct[a]; ++k)
                keys[distinct[a] + k] = uint64_t(a) << 32 | other[start[a] + k];
        });
    }
    struct Edge {
        uint32_t i, j;
        double phi;  // transport angle of j's frame into i's
    };
    std::vector<Edge> edges(keys.size());
    tbb::parallel_for(size_t(0), keys.size(), [&](size_t e) {
        const uint32_t a = uint32_t(keys[e] >> 32), b = uint32_t(keys[e] & 0xffffffffu);
        edges[e] = {a, b, transportAngle(frame[a], frame[b])};
    });
    // The rings: j's doubled angle in i's frame is rotated by 2 phi, i's in j's by -2 phi.
    // The smoothing solves below number the vertices in spatial order (`order`:
    // position -> vertex, `rank` the reverse); every ring keeps its edge order, so
    // every per-vertex sum is the same.
    const std::vector<uint32_t> order = spatialOrder(P);
    std::vector<uint32_t> rank(nv);
    for (size_t k = 0; k < nv; ++k) rank[order[k]] = uint32_t(k);
    Ring ring;
    ring.start.assign(nv + 1, 0);
    for (const Edge& e : edges) ++ring.start[rank[e.i] + 1], ++ring.start[rank[e.j] + 1];
    for (size_t i = 0; i < nv; ++i) ring.start[i + 1] += ring.start[i];
    ring.other.resize(ring.start[nv]), ring.c.resize(ring.start[nv]), ring.s.resize(ring.start[nv]);
    {
        std::vector<uint32_t> fill(ring.start.begin(), ring.start.end() - 1);
        std::vector<double> cs(2 * edges.size());
        tbb::parallel_for(size_t(0), edges.size(), [&](size_t e) {
            cs[2 * e] = std::cos(2 * edges[e].phi), cs[2 * e + 1] = std::sin(2 * edges[e].phi);
        });
        for (size_t ei = 0; ei < edges.size(); ++ei) {
            const Edge& e = edges[ei];
            const double c = cs[2 * ei], sn = cs[2 * ei + 1];
            const uint32_t a = rank[e.i], b = rank[e.j];
            uint32_t k = fill[a]++;
            ring.other[k] = b, ring.c[k] = c, ring.s[k] = sn;
            k = fill[b]++;
            ring.other[k] = a, ring.c[k] = c, ring.s[k] = -sn;
        }
    }
    // Homogeneity: agreement with the neighbours, as the mean of cos 2(difference).
    std::vector<double> agree(nv, 0.0), count(nv, 0.0);
    {
        std::vector<double> cosDiff(edges.size());
        tbb::parallel_for(size_t(0), edges.size(), [&](size_t e) {
            cosDiff[e] = std::cos(2 * (theta[edges[e].i] - (theta[edges[e].j] + edges[e].phi)));
        });
        for (size_t ei = 0; ei < edges.size(); ++ei) {
            const Edge& e = edges[ei];
            const double c = cosDiff[ei];
            agree[e.i] += c, agree[e.j] += c, count[e.i] += 1, count[e.j] += 1;
        }
    }
    for (size_t i = 0; i < nv; ++i) agree[i] = count[i] > 0 ? agree[i] / count[i] : 0;
    if (o.smoothRadius > 0 && !edges.empty()) {
        // Jacobi averaging of z = (k1 - k2) e^{2 i theta} over the one-ring, as many
        // times as a random walk needs to reach the radius ((r / edge)^2 steps):
        // tensor smoothing at the scale of the lines instead of the triangles.
        double meanEdge = 0;
        for (const Edge& e : edges) meanEdge += double((P[e.i] - P[e.j]).length());
        meanEdge /= double(edges.size());
        const double ratio = double(o.smoothRadius) / std::max(meanEdge, 1e-30);
        const int steps = int(std::clamp(ratio * ratio, 0.0, 400.0));
        std::vector<double> zx(nv), zy(nv), mag(nv), nx(nv), ny(nv), nm(nv);
        tbb::parallel_for(size_t(0), nv, [&](size_t i) {
            const uint32_t v = order[i];
            const VertexCurvature& c = out.curvature[v];
            const double w = double(c.k1 - c.k2);
            zx[i] = w * std::cos(2 * theta[v]), zy[i] = w * std::sin(2 * theta[v]), mag[i] = std::fabs(w);
        });
        for (int it = 0; it < steps; ++it) {
            // Each vertex gathers its ring (in parallel; every sum in ring order).
            tbb::parallel_for(size_t(0), nv, [&](size_t i) {
                double x = zx[i], y = zy[i], m = mag[i];
                for (uint32_t k = ring.start[i]; k < ring.start[i + 1]; ++k) {
                    const uint32_t j = ring.other[k];
                    x += ring.c[k] * zx[j] - ring.s[k] * zy[j], y += ring.s[k] * zx[j] + ring.c[k] * zy[j];
                    m += mag[j];
                }
                const double inv = 1.0 / (1.0 + double(ring.degree(i)));
                nx[i] = x * inv, ny[i] = y * inv, nm[i] = m * inv;
            });
            zx.swap(nx), zy.swap(ny), mag.swap(nm);
        }
        tbb::parallel_for(size_t(0), nv, [&](size_t i) {
            const uint32_t v = order[i];
            if (zx[i] * zx[i] + zy[i] * zy[i] > 0) theta[v] = 0.5 * std::atan2(zy[i], zx[i]);
            agree[v] = mag[i] > 0 ? std::sqrt(zx[i] * zx[i] + zy[i] * zy[i]) / mag[i] : 0;
            spread[v] = std::sqrt(zx[i] * zx[i] + zy[i] * zy[i]);
        });
    }
    out.kept.assign(nv, 0);
    size_t keptCount = 0, best = 0;
    for (size_t i = 0; i < nv; ++i) {
        const double a = agree[i];
        out.kept[i] = aniso[i] > o.anisotropy && a > o.homogeneity && spread[i] >= double(o.flatCurvature);
        keptCount += out.kept[i];
        if (aniso[i] > aniso[best]) best = i;
    }
    // Nothing is trustworthy (a sphere, a plane): anchor the most anisotropic vertex
    // so the smoothest field has a direction to grow from.
    if (!keptCount && nv) out.kept[best] = 1;
    // Least squares: sum over edges |z_i - r_ij z_j|^2 + w sum over kept |z_i - z_i0|^2,
    // z = x + i y per vertex. Its normal equations have, per vertex, the diagonal
    // (degree + w) and, per edge, the block -R(2 phi) (its transpose the other way):
    // applied without forming the matrix, a vertex gathering its ring (in parallel,
    // in ring order), and solved by conjugate gradients with the diagonal as the
    // preconditioner, from the raw field.
    std::vector<double> diag(nv), rhs(2 * nv), z(2 * nv);
    tbb::parallel_for(size_t(0), nv, [&](size_t i) {
        // A little of every vertex's own direction keeps the system well posed
        // where parts of the mesh have no kept vertex. (In spatial order.)
        const uint32_t v = order[i];
        const double w = out.kept[v] ? double(o.fitWeight) : 1e-6;
        diag[i] = double(ring.degree(i)) + w;
        rhs[2 * i] = w * std::cos(2 * theta[v]), rhs[2 * i + 1] = w * std::sin(2 * theta[v]);
        z[2 * i] = std::cos(2 * theta[v]), z[2 * i + 1] = std::sin(2 * theta[v]);
    });
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        tbb::parallel_for(size_t(0), nv, [&](size_t i) {
            double ax = diag[i] * x[2 * i], ay = diag[i] * x[2 * i + 1];
            for (uint32_t k = ring.start[i]; k < ring.start[i + 1]; ++k) {
                const uint32_t j = ring.other[k];
                const double c = ring.c[k], sn = ring.s[k];
                ax -= c * x[2 * j] - sn * x[2 * j + 1], ay -= sn * x[2 * j] + c * x[2 * j + 1];
            }
            y[2 * i] = ax, y[2 * i + 1] = ay;
        });
    };
    {
        const size_t n2 = 2 * nv;
        std::vector<double> r(n2), q(n2), p(n2), t(n2);
        apply(z, t);
        for (size_t k = 0; k < n2; ++k) r[k] = rhs[k] - t[k];
        const double rhsNorm2 = deterministicSum(n2, [&](size_t k) { return rhs[k] * rhs[k]; });
        const double threshold = std::max(1e-10 * rhsNorm2, 1e-300);  // tolerance 1e-5, relative
        double rNorm2 = deterministicSum(n2, [&](size_t k) { return r[k] * r[k]; });
        for (size_t k = 0; k < n2; ++k) p[k] = r[k] / diag[k / 2];
        double rq = deterministicSum(n2, [&](size_t k) { return r[k] * p[k]; });
        // Each iteration is three passes over fixed chunks of vertices, by a team of
        // threads meeting at spin barriers (hundreds of short passes). Partial sums
        // are per chunk, each pass its own, and every member adds them in chunk order
        // (the chunks and orders of deterministicSum): the same bits for any team
        // size, and every member takes the same branches.
        constexpr size_t kChunkV = kSumChunk / 2;
        const size_t chunks = (nv + kChunkV - 1) / kChunkV;
        std::vector<double> partPT(chunks), partRR(chunks), partRQ(chunks);
        auto total = [](const std::vector<double>& part) {
            double sum = 0;
            for (double v : part) sum += v;
            return sum;
        };
        util::SpinTeam team(util::SpinTeam::size(chunks, 2));
        const double rNorm2Start = rNorm2, rqStart = rq;
        team.run([&](int member) {
            int sense = 0;
            const std::pair<size_t, size_t> mine = team.share(chunks, member);
            const size_t c0 = mine.first, c1 = mine.second;  // (a lambda may not capture a structured binding in C++17)
            auto each = [&](auto&& body) {
                for (size_t c = c0; c < c1; ++c) body(c, 2 * c * kChunkV, 2 * std::min(nv, (c + 1) * kChunkV));
            };
            double rNorm2Now = rNorm2Start, rqNow = rqStart;
            for (int it = 0; it < o.iterations && rNorm2Now >= threshold; ++it) {
                // t = A p, and p . t.
                each([&](size_t c, size_t k0, size_t k1) {
                    double acc = 0;
                    for (size_t k = k0; k < k1; k += 2) {
                        const size_t i = k / 2;
                        double ax = diag[i] * p[k], ay = diag[i] * p[k + 1];
                        for (uint32_t e = ring.start[i]; e < ring.start[i + 1]; ++e) {
                            const uint32_t j = ring.other[e];
                            const double cc = ring.c[e], sn = ring.s[e];
                            ax -= cc * p[2 * j] - sn * p[2 * j + 1], ay -= sn * p[2 * j] + cc * p[2 * j + 1];
                        }
                        t[k] = ax, t[k + 1] = ay;
                        acc += p[k] * t[k];
                        acc += p[k + 1] * t[k + 1];
                    }
                    partPT[c] = acc;
                });
                team.barrier(sense);
                const double pt = total(partPT);
                if (!(std::fabs(pt) > 0)) break;
                const double alpha = rqNow / pt;
                // The step; r . r; the preconditioned residual q and r . q.
                each([&](size_t c, size_t k0, size_t k1) {
                    double accR = 0, accQ = 0;
                    for (size_t k = k0; k < k1; ++k) {
                        z[k] += alpha * p[k], r[k] -= alpha * t[k];
                        accR += r[k] * r[k];
                        q[k] = r[k] / diag[k / 2];
                        accQ += r[k] * q[k];
                    }
                    partRR[c] = accR, partRQ[c] = accQ;
                });
                team.barrier(sense);
                rNorm2Now = total(partRR);
                if (rNorm2Now < threshold) break;
                const double rqNew = total(partRQ);
                const double beta = rqNew / rqNow;
                rqNow = rqNew;
                each([&](size_t, size_t k0, size_t k1) {
                    for (size_t k = k0; k < k1; ++k) p[k] = q[k] + beta * p[k];
                });
                team.barrier(sense);  // p whole before the next product reads its neighbours
            }
        });
    }
    out.direction.resize(nv);
    out.normal.resize(nv);
    tbb::parallel_for(size_t(0), nv, [&](size_t v) {
        const size_t i = rank[v];
        double x = z[2 * i], y = z[2 * i + 1];
        if (!(x * x + y * y > 1e-30) || !std::isfinite(x) || !std::isfinite(y)) x = std::cos(2 * theta[v]), y = std::sin(2 * theta[v]);
        const double th = 0.5 * std::atan2(y, x);
        out.direction[v] = normalizedOr(frame[v].u * float(std::cos(th)) + frame[v].v * float(std::sin(th)), frame[v].u);
        out.normal[v] = frame[v].n;
    });
    return out;
}

V3f fieldAt(const DirectionField& f, const std::vector<uint32_t>& indices, uint32_t tri, float b1, float b2) {
    const uint32_t* t = &indices[3 * size_t(tri)];
    const V3f d0 = f.direction[t[0]];
    V3f d1 = f.direction[t[1]], d2 = f.direction[t[2]];
    // Lines: flip the other corners to the first one's side before blending.
    if (d1.dot(d0) < 0) d1 = -d1;
    if (d2.dot(d0) < 0) d2 = -d2;
    return normalizedOr(d0 * (1 - b1 - b2) + d1 * b1 + d2 * b2, d0);
}

}  // namespace inkray::strokes

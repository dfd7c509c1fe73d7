#include "strokes/field.h"

#include <Eigen/Sparse>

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
    for (size_t i = 0; i < nv; ++i) {
        const VertexCurvature& c = out.curvature[i];
        frame[i] = frameOf(c);
        // The larger |k| by the sign of the mean curvature: d1 where H >= 0, else d2.
        const V3f d = (c.k1 + c.k2) >= 0 ? c.d1 : c.d2;
        theta[i] = std::atan2(double(d.dot(frame[i].v)), double(d.dot(frame[i].u)));
        const double sum = std::fabs(c.k1) + std::fabs(c.k2);
        aniso[i] = sum > 1e-12 ? double(c.k1 - c.k2) / sum : 0.0;
        spread[i] = double(c.k1 - c.k2);
    }
    // Edges, once each (sorted vertex pairs).
    std::vector<uint64_t> keys;
    keys.reserve(indices.size());
    for (size_t f = 0; f + 2 < indices.size(); f += 3)
        for (int k = 0; k < 3; ++k) {
            uint32_t a = indices[f + size_t(k)], b = indices[f + size_t((k + 1) % 3)];
            if (a == b || a >= nv || b >= nv) continue;
            if (a > b) std::swap(a, b);
            keys.push_back(uint64_t(a) << 32 | b);
        }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    struct Edge {
        uint32_t i, j;
        double phi;  // transport angle of j's frame into i's
    };
    std::vector<Edge> edges;
    edges.reserve(keys.size());
    for (uint64_t k : keys) {
        const uint32_t a = uint32_t(k >> 32), b = uint32_t(k & 0xffffffffu);
        edges.push_back({a, b, transportAngle(frame[a], frame[b])});
    }
    // Homogeneity: agreement with the neighbours, as the mean of cos 2(difference).
    std::vector<double> agree(nv, 0.0), count(nv, 0.0);
    for (const Edge& e : edges) {
        const double c = std::cos(2 * (theta[e.i] - (theta[e.j] + e.phi)));
        agree[e.i] += c, agree[e.j] += c, count[e.i] += 1, count[e.j] += 1;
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
        for (size_t i = 0; i < nv; ++i) {
            const VertexCurvature& c = out.curvature[i];
            const double w = double(c.k1 - c.k2);
            zx[i] = w * std::cos(2 * theta[i]), zy[i] = w * std::sin(2 * theta[i]), mag[i] = std::fabs(w);
        }
        std::vector<double> c2(edges.size()), s2(edges.size());
        for (size_t k = 0; k < edges.size(); ++k) c2[k] = std::cos(2 * edges[k].phi), s2[k] = std::sin(2 * edges[k].phi);
        for (int it = 0; it < steps; ++it) {
            nx = zx, ny = zy, nm = mag;
            for (size_t k = 0; k < edges.size(); ++k) {
                const Edge& e = edges[k];
                // j's value in i's frame: rotate by 2 phi; i's in j's: by -2 phi.
                nx[e.i] += c2[k] * zx[e.j] - s2[k] * zy[e.j], ny[e.i] += s2[k] * zx[e.j] + c2[k] * zy[e.j];
                nx[e.j] += c2[k] * zx[e.i] + s2[k] * zy[e.i], ny[e.j] += -s2[k] * zx[e.i] + c2[k] * zy[e.i];
                nm[e.i] += mag[e.j], nm[e.j] += mag[e.i];
            }
            for (size_t i = 0; i < nv; ++i) {
                const double inv = 1.0 / (1.0 + count[i]);
                zx[i] = nx[i] * inv, zy[i] = ny[i] * inv, mag[i] = nm[i] * inv;
            }
        }
        for (size_t i = 0; i < nv; ++i) {
            if (zx[i] * zx[i] + zy[i] * zy[i] > 0) theta[i] = 0.5 * std::atan2(zy[i], zx[i]);
            agree[i] = mag[i] > 0 ? std::sqrt(zx[i] * zx[i] + zy[i] * zy[i]) / mag[i] : 0;
            spread[i] = std::sqrt(zx[i] * zx[i] + zy[i] * zy[i]);
        }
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
    // z = x + i y as two real unknowns per vertex.
    using Triplet = Eigen::Triplet<double>;
    std::vector<Triplet> t;
    t.reserve(edges.size() * 8 + nv * 2);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(Eigen::Index(2 * nv));
    for (const Edge& e : edges) {
        const double c = std::cos(2 * e.phi), s = std::sin(2 * e.phi);
        const int xi = int(2 * e.i), yi = xi + 1, xj = int(2 * e.j), yj = xj + 1;
        // Residual (x_i - (c x_j - s y_j), y_i - (s x_j + c y_j)): A^T A blocks.
        t.push_back({xi, xi, 1}), t.push_back({yi, yi, 1});
        t.push_back({xj, xj, 1}), t.push_back({yj, yj, 1});
        t.push_back({xi, xj, -c}), t.push_back({xi, yj, s}), t.push_back({yi, xj, -s}), t.push_back({yi, yj, -c});
        t.push_back({xj, xi, -c}), t.push_back({yj, xi, s}), t.push_back({xj, yi, -s}), t.push_back({yj, yi, -c});
    }
    for (size_t i = 0; i < nv; ++i) {
        // A little of every vertex's own direction keeps the system well posed
        // where parts of the mesh have no kept vertex.
        const double w = out.kept[i] ? double(o.fitWeight) : 1e-6;
        t.push_back({int(2 * i), int(2 * i), w}), t.push_back({int(2 * i + 1), int(2 * i + 1), w});
        rhs(Eigen::Index(2 * i)) += w * std::cos(2 * theta[i]);
        rhs(Eigen::Index(2 * i + 1)) += w * std::sin(2 * theta[i]);
    }
    Eigen::SparseMatrix<double> A(Eigen::Index(2 * nv), Eigen::Index(2 * nv));
    A.setFromTriplets(t.begin(), t.end());
    // Conjugate gradients from the raw field: the system is symmetric positive
    // definite, and a few hundred iterations settle the directions.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> solver;
    solver.setMaxIterations(o.iterations);
    solver.setTolerance(1e-5);
    solver.compute(A);
    Eigen::VectorXd guess(Eigen::Index(2 * nv));
    for (size_t i = 0; i < nv; ++i) guess(Eigen::Index(2 * i)) = std::cos(2 * theta[i]), guess(Eigen::Index(2 * i + 1)) = std::sin(2 * theta[i]);
    Eigen::VectorXd z = solver.solveWithGuess(rhs, guess);
    out.direction.resize(nv);
    out.normal.resize(nv);
    for (size_t i = 0; i < nv; ++i) {
        double x = z(Eigen::Index(2 * i)), y = z(Eigen::Index(2 * i + 1));
        if (!(x * x + y * y > 1e-30) || !std::isfinite(x) || !std::isfinite(y)) x = std::cos(2 * theta[i]), y = std::sin(2 * theta[i]);
        const double th = 0.5 * std::atan2(y, x);
        out.direction[i] = normalizedOr(frame[i].u * float(std::cos(th)) + frame[i].v * float(std::sin(th)), frame[i].u);
        out.normal[i] = frame[i].n;
    }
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

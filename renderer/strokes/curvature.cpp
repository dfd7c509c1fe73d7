#include "strokes/curvature.h"

#include <tbb/parallel_for.h>

#include <Eigen/Dense>

#include <cmath>

namespace inkray::strokes {

namespace {

// Turns the tangent frame (u, v) of normal `from` into the frame of normal `to` by
// the smallest rotation (u, v stay orthonormal and perpendicular to `to`).
void rotateFrame(V3f& u, V3f& v, const V3f& from, const V3f& to) {
    const float d = from.dot(to);
    if (d <= -0.9999f) {
        u = -u, v = -v;
        return;
    }
    const V3f perp = to - from * d;                 // the part of `to` the rotation adds
    const V3f step = (from + to) * (1.f / (1 + d));
    u -= step * u.dot(perp);
    v -= step * v.dot(perp);
}

}  // namespace

std::vector<VertexCurvature> vertexCurvatures(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                              const std::vector<V3f>& N) {
    const size_t nv = P.size(), nf = indices.size() / 3;
    std::vector<VertexCurvature> out(nv);
    // Vertex normals: given, else area-weighted face normals.
    std::vector<V3f> normal(nv, V3f(0, 0, 0));
    if (N.size() == nv) {
        for (size_t i = 0; i < nv; ++i) normal[i] = normalizedOr(N[i], V3f(0, 0, 1));
    } else {
        for (size_t f = 0; f < nf; ++f) {
            const uint32_t* t = &indices[3 * f];
            if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
            const V3f n = (P[t[1]] - P[t[0]]).cross(P[t[2]] - P[t[0]]);
            for (int k = 0; k < 3; ++k) normal[t[k]] += n;
        }
        for (V3f& n : normal) n = normalizedOr(n, V3f(0, 0, 1));
    }
    // A tangent frame per vertex, from its first edge.
    std::vector<V3f> fu(nv), fv(nv);
    std::vector<bool> framed(nv, false);
    for (size_t f = 0; f < nf; ++f) {
        const uint32_t* t = &indices[3 * f];
        if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
        for (int k = 0; k < 3; ++k) {
            const uint32_t i = t[k];
            if (framed[i]) continue;
            const V3f e = P[t[(k + 1) % 3]] - P[i];
            const V3f u = e - normal[i] * e.dot(normal[i]);
            if (!(u.length2() > 0)) continue;
            fu[i] = u.normalized();
            fv[i] = normal[i].cross(fu[i]);
            framed[i] = true;
        }
    }
    for (size_t i = 0; i < nv; ++i)
        if (!framed[i]) {
            const V3f a = std::fabs(normal[i].x) < 0.9f ? V3f(1, 0, 0) : V3f(0, 1, 0);
            fu[i] = normal[i].cross(a).normalized();
            fv[i] = normal[i].cross(fu[i]);
        }
    // Per face: the second fundamental form in the face's frame, least squares over
    // the three edges (II e = dN along e); then into each corner's vertex frame.
    // The faces are independent and run in parallel; their corners' shares are then
    // added to the vertices in face order, so the sums are the same for any thread
    // count.
    struct Corners {
        Eigen::Vector3d share[3];
        double w = 0;  // 0: the face adds nothing (degenerate, or a bad index)
    };
    std::vector<Corners> corners(nf);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t f = r.begin(); f < r.end(); ++f) {
            const uint32_t* t = &indices[3 * f];
            if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;  // a bad index: the face is skipped
            const V3f p[3] = {P[t[0]], P[t[1]], P[t[2]]};
            const V3f n[3] = {normal[t[0]], normal[t[1]], normal[t[2]]};
            const V3f e[3] = {p[2] - p[1], p[0] - p[2], p[1] - p[0]};  // edge k is opposite vertex k
            const V3f cross = e[2].cross(-e[1]);
            const float area2 = cross.length();
            if (!(area2 > 1e-20f) || !std::isfinite(area2)) continue;  // degenerate
            const V3f nf3 = cross / area2;
            const V3f u = e[0].normalized(), v = nf3.cross(u);
            Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
            Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
            for (int k = 0; k < 3; ++k) {
                const V3f dn = n[(k + 2) % 3] - n[(k + 1) % 3];  // along edge k: from vertex k+1 to k+2
                const double eu = e[k].dot(u), ev = e[k].dot(v), nu = dn.dot(u), nvv = dn.dot(v);
                // rows [eu ev 0] . (a b c) = nu and [0 eu ev] . (a b c) = nv
                A(0, 0) += eu * eu, A(0, 1) += eu * ev;
                A(1, 0) += eu * ev, A(1, 1) += ev * ev + eu * eu, A(1, 2) += eu * ev;
                A(2, 1) += eu * ev, A(2, 2) += ev * ev;
                rhs(0) += nu * eu;
                rhs(1) += nu * ev + nvv * eu;
                rhs(2) += nvv * ev;
            }
            const Eigen::Vector3d abc = A.ldlt().solve(rhs);
            if (!abc.allFinite()) continue;
            const double w = 0.5 * double(area2) / 3;  // a third of the face's area to each corner
            Corners& c = corners[f];
            c.w = w;
            for (int k = 0; k < 3; ++k) {
                const uint32_t i = t[k];
                V3f pu = fu[i], pv = fv[i];
                rotateFrame(pu, pv, normal[i], nf3);
                const double ku[2] = {pu.dot(u), pu.dot(v)}, kv[2] = {pv.dot(u), pv.dot(v)};
                auto form = [&](const double x[2], const double y[2]) {
                    return x[0] * (abc(0) * y[0] + abc(1) * y[1]) + x[1] * (abc(1) * y[0] + abc(2) * y[1]);
                };
                c.share[k] = w * Eigen::Vector3d(form(ku, ku), form(ku, kv), form(kv, kv));
            }
        }
    });
    std::vector<Eigen::Vector3d> tensor(nv, Eigen::Vector3d::Zero());  // (a, b, c) of [[a, b], [b, c]]
    std::vector<double> weight(nv, 0.0);
    for (size_t f = 0; f < nf; ++f) {
        const Corners& c = corners[f];
        if (!(c.w > 0)) continue;
        for (int k = 0; k < 3; ++k) {
            const uint32_t i = indices[3 * f + size_t(k)];
            tensor[i] += c.share[k];
            weight[i] += c.w;
        }
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            VertexCurvature& c = out[i];
            c.normal = normal[i];
            if (weight[i] <= 0) {
                c.d1 = fu[i], c.d2 = fv[i];
                continue;
            }
            const Eigen::Vector3d k = tensor[i] / weight[i];
            Eigen::Matrix2d m;
            m << k(0), k(1), k(1), k(2);
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(m);
            // Eigenvalues come in increasing order: k1 (the larger) is the second.
            c.k1 = float(es.eigenvalues()(1)), c.k2 = float(es.eigenvalues()(0));
            const Eigen::Vector2d a = es.eigenvectors().col(1), b = es.eigenvectors().col(0);
            c.d1 = normalizedOr(fu[i] * float(a(0)) + fv[i] * float(a(1)), fu[i]);
            c.d2 = normalizedOr(fu[i] * float(b(0)) + fv[i] * float(b(1)), fv[i]);
        }
    });
    return out;
}

}  // namespace inkray::strokes

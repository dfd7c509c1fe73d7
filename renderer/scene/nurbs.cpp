#include "scene/nurbs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "scene/tessellate.h"
#include "util/diagnostics.h"

namespace inkray::scene {

namespace {
// A number as a message shows it: "0.5", "1e+30".
std::string formatNumber(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
}
}  // namespace

using rib::Param;
using rib::ParamClass;
using rib::ParamList;

int findKnotSpan(int n, int order, double t, const std::vector<double>& k) {
    const int p = order - 1;
    // The last span with room: t at the very end belongs to the last nonempty span.
    if (t >= k[size_t(n)]) {
        int i = n - 1;
        while (i > p && k[size_t(i)] >= k[size_t(i) + 1]) --i;
        return i;
    }
    if (t < k[size_t(p)]) t = k[size_t(p)];
    int lo = p, hi = n;  // k[lo] <= t < k[hi]
    while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (t < k[size_t(mid)]) hi = mid;
        else lo = mid;
    }
    return lo;
}

namespace {

// The degree-d basis functions nonzero on `span` at t (Cox-de Boor, built up one
// degree at a time): N[0..d] for control points span-d .. span.
void basisOfDegree(int span, double t, int d, const std::vector<double>& k, double* N) {
    double left[kMaxNurbsOrder + 1], right[kMaxNurbsOrder + 1];
    N[0] = 1;
    for (int j = 1; j <= d; ++j) {
        left[j] = t - k[size_t(span + 1 - j)];
        right[j] = k[size_t(span + j)] - t;
        double carry = 0;
        for (int r = 0; r < j; ++r) {
            const double den = right[r + 1] + left[j - r];
            const double share = den != 0 ? N[r] / den : 0;
            N[r] = carry + right[r + 1] * share;
            carry = left[j - r] * share;
        }
        N[j] = carry;
    }
}

}  // namespace

void bsplineBasis(int span, double t, int order, const std::vector<double>& k, double* N, double* dN) {
    const int p = order - 1;
    basisOfDegree(span, t, p, k, N);
    if (!dN) return;
    if (p == 0) {
        dN[0] = 0;
        return;
    }
    // N'_{a,p} = p (N_{a,p-1} / (k[a+p] - k[a]) - N_{a+1,p-1} / (k[a+p+1] - k[a+1])),
    // with the degree p-1 functions of the same span (control points span-p+1 .. span).
    double lower[kMaxNurbsOrder + 1];
    basisOfDegree(span, t, p - 1, k, lower);
    for (int r = 0; r <= p; ++r) {
        const int a = span - p + r;
        double d = 0;
        if (r >= 1) {
            const double den = k[size_t(a + p)] - k[size_t(a)];
            if (den != 0) d += lower[r - 1] / den;
        }
        if (r <= p - 1) {
            const double den = k[size_t(a + p + 1)] - k[size_t(a + 1)];
            if (den != 0) d -= lower[r] / den;
        }
        dN[r] = p * d;
    }
}

namespace {

// Checks a knot vector of n + order nondecreasing finite values; returns it in double.
std::vector<double> checkedKnots(const SourceLoc& loc, const std::string& what, int n, int order,
                                 const float* knots, size_t count) {
    if (order < 2 || order > kMaxNurbsOrder)
        sceneError(loc, what + ": order " + std::to_string(order) + " is out of range (2 to " +
                            std::to_string(kMaxNurbsOrder) + ")");
    if (n < order)
        sceneError(loc, what + ": " + std::to_string(n) + " control points are too few for order " +
                            std::to_string(order));
    if (count != size_t(n) + size_t(order))
        sceneError(loc, what + ": needs " + std::to_string(n + order) + " knots (control points + order), got " +
                            std::to_string(count));
    std::vector<double> k(knots, knots + count);
    for (size_t i = 0; i < k.size(); ++i) {
        if (!std::isfinite(k[i])) sceneError(loc, what + ": knot " + std::to_string(i) + " is not a finite number");
        if (i > 0 && k[i] < k[i - 1])
            sceneError(loc, what + ": knots must not decrease (knot " + std::to_string(i) + " is " +
                                formatNumber(k[i]) + " after " + formatNumber(k[i - 1]) + ")");
    }
    if (!(k[size_t(order - 1)] < k[size_t(n)]))
        sceneError(loc, what + ": the knots leave no parameter range (knot " + std::to_string(order - 1) +
                            " equals knot " + std::to_string(n) + ")");
    return k;
}

// Parameter samples over [t0, t1]: every knot inside and `per` steps per nonempty
// span. Returned with, for each sample, the knot span it is evaluated in.
void sampleKnots(const std::vector<double>& k, int n, int order, double t0, double t1, int per,
                 std::vector<double>& ts) {
    ts.clear();
    for (int i = order - 1; i < n; ++i) {
        const double a = std::max(t0, k[size_t(i)]), b = std::min(t1, k[size_t(i) + 1]);
        if (!(a < b)) continue;
        for (int s = 0; s < per; ++s) ts.push_back(a + (b - a) * s / per);
    }
    ts.push_back(t1);
}

}  // namespace

Mesh tessellateNuPatch(const SourceLoc& loc, const NuPatchArgs& a, int segments,
                       const std::shared_ptr<const TrimRegion>& trim, const ParamList& params) {
    const std::string request = "NuPatch";
    const std::vector<double> ku = checkedKnots(loc, request + " (u)", a.nu, a.uorder, a.uknot.data(), a.uknot.size());
    const std::vector<double> kv = checkedKnots(loc, request + " (v)", a.nv, a.vorder, a.vknot.data(), a.vknot.size());
    // The range drawn: [umin, umax] within the knots' valid range.
    auto clampRange = [&](const char* dir, const std::vector<double>& k, int n, int order, float lo, float hi,
                          double& t0, double& t1) {
        if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi))
            sceneError(loc, request + ": " + dir + "min " + formatNumber(lo) + " must be less than " + dir + "max " +
                                formatNumber(hi));
        t0 = std::max(double(lo), k[size_t(order - 1)]);
        t1 = std::min(double(hi), k[size_t(n)]);
        if (!(t0 < t1))
            sceneError(loc, request + ": [" + formatNumber(lo) + ", " + formatNumber(hi) + "] lies outside the " + dir +
                                " knots' range [" + formatNumber(k[size_t(order - 1)]) + ", " +
                                formatNumber(k[size_t(n)]) + "]");
    };
    double u0, u1, v0, v1;
    clampRange("u", ku, a.nu, a.uorder, a.umin, a.umax, u0, u1);
    clampRange("v", kv, a.nv, a.vorder, a.vmin, a.vmax, v0, v1);

    // Control points, homogeneous.
    const size_t ncp = size_t(a.nu) * size_t(a.nv);
    std::vector<double> cp(4 * ncp);
    if (const Param* pw = params.find("Pw")) {
        checkPrimvarCount(loc, request, *pw, ncp);
        if (pw->decl.valuesPerItem() != 4) sceneError(pw->loc.line ? pw->loc : loc, request + ": \"Pw\" must be an hpoint");
        for (size_t i = 0; i < 4 * ncp; ++i) cp[i] = pw->floats[i];
    } else if (const Param* p = params.find("P")) {
        checkPrimvarCount(loc, request, *p, ncp);
        for (size_t i = 0; i < ncp; ++i) {
            for (int c = 0; c < 3; ++c) cp[4 * i + size_t(c)] = p->floats[3 * i + size_t(c)];
            cp[4 * i + 3] = 1;
        }
    } else {
        sceneError(loc, request + ": requires a \"P\" or \"Pw\" parameter");
    }
    for (size_t i = 0; i < ncp; ++i) {
        for (int c = 0; c < 4; ++c)
            if (!std::isfinite(cp[4 * i + size_t(c)]))
                sceneError(loc, request + ": control point " + std::to_string(i) + " has a NaN or infinite value");
        if (!(cp[4 * i + 3] > 0))
            sceneError(loc, request + ": control point " + std::to_string(i) + " has weight " +
                                formatNumber(cp[4 * i + 3]) + " (weights must be positive)");
    }

    // Samples: along each direction, `segments` shared among its nonempty spans; a
    // linear direction (order 2) is flat between knots but may twist across them.
    auto nonempty = [](const std::vector<double>& k, int n, int order, double t0, double t1) {
        int c = 0;
        for (int i = order - 1; i < n; ++i)
            if (std::max(t0, k[size_t(i)]) < std::min(t1, k[size_t(i) + 1])) ++c;
        return std::max(c, 1);
    };
    auto perSpan = [&](int order, int spans) {
        const int want = int(std::ceil(double(segments) / spans));
        return order == 2 ? std::clamp(want / 4, 1, 8) : std::clamp(want, 4, 256);
    };
    std::vector<double> us, vs;
    sampleKnots(ku, a.nu, a.uorder, u0, u1, perSpan(a.uorder, nonempty(ku, a.nu, a.uorder, u0, u1)), us);
    sampleKnots(kv, a.nv, a.vorder, v0, v1, perSpan(a.vorder, nonempty(kv, a.nv, a.vorder, v0, v1)), vs);
    const size_t gu = us.size(), gv = vs.size();
    if (double(gu) * double(gv) > double(kMaxQuadricTriangles) / 2)
        sceneError(loc, request + ": too many samples (" + std::to_string(gu) + " x " + std::to_string(gv) + ")");

    // Basis values per sample, per direction.
    struct Basis1 {
        int span;
        double N[kMaxNurbsOrder], dN[kMaxNurbsOrder];
    };
    auto basisAt = [](const std::vector<double>& ts, const std::vector<double>& k, int n, int order) {
        std::vector<Basis1> out(ts.size());
        for (size_t i = 0; i < ts.size(); ++i) {
            out[i].span = findKnotSpan(n, order, ts[i], k);
            bsplineBasis(out[i].span, ts[i], order, k, out[i].N, out[i].dN);
        }
        return out;
    };
    const std::vector<Basis1> bu = basisAt(us, ku, a.nu, a.uorder), bv = basisAt(vs, kv, a.nv, a.vorder);

    Mesh mesh;
    mesh.kind = request;
    mesh.loc = loc;
    mesh.derivedNormals = true;
    mesh.P.resize(gu * gv);
    mesh.N.resize(gu * gv);
    mesh.dPdu.resize(gu * gv);
    mesh.dPdv.resize(gu * gv);
    mesh.uv.resize(gu * gv);
    // Rational surface S = A / W with A = sum N_i N_j w P, W = sum N_i N_j w; its
    // derivative S_u = (A_u - W_u S) / W.
    auto evaluate = [&](const Basis1& eu, const Basis1& ev, V3d& S, V3d& Su, V3d& Sv) {
        double A[4] = {0, 0, 0, 0}, Au[4] = {0, 0, 0, 0}, Av[4] = {0, 0, 0, 0};
        for (int j = 0; j < a.vorder; ++j) {
            const size_t row = size_t(ev.span - a.vorder + 1 + j) * size_t(a.nu);
            for (int i = 0; i < a.uorder; ++i) {
                const double* c = &cp[4 * (row + size_t(eu.span - a.uorder + 1 + i))];
                const double w = eu.N[i] * ev.N[j], wu = eu.dN[i] * ev.N[j], wv = eu.N[i] * ev.dN[j];
                for (int q = 0; q < 4; ++q) A[q] += w * c[q], Au[q] += wu * c[q], Av[q] += wv * c[q];
            }
        }
        const double W = A[3];
        S = V3d(A[0], A[1], A[2]) / W;
        Su = (V3d(Au[0], Au[1], Au[2]) - S * Au[3]) / W;
        Sv = (V3d(Av[0], Av[1], Av[2]) - S * Av[3]) / W;
    };
    for (size_t j = 0; j < gv; ++j)
        for (size_t i = 0; i < gu; ++i) {
            V3d S, Su, Sv;
            evaluate(bu[i], bv[j], S, Su, Sv);
            V3d n = Su.cross(Sv);
            if (n.length() < 1e-9 * (1 + Su.length() * Sv.length())) {
                // A degenerate edge (the pole of a surface of revolution): the normal a
                // little way into the patch.
                const double ui = us[i] + (i + 1 < gu ? 1e-4 : -1e-4) * (u1 - u0);
                const double vi = vs[j] + (j + 1 < gv ? 1e-4 : -1e-4) * (v1 - v0);
                Basis1 eu, ev;
                eu.span = findKnotSpan(a.nu, a.uorder, ui, ku);
                bsplineBasis(eu.span, ui, a.uorder, ku, eu.N, eu.dN);
                ev.span = findKnotSpan(a.nv, a.vorder, vi, kv);
                bsplineBasis(ev.span, vi, a.vorder, kv, ev.N, ev.dN);
                V3d S2, Su2, Sv2;
                evaluate(eu, ev, S2, Su2, Sv2);
                n = Su2.cross(Sv2);
            }
            const size_t k = j * gu + i;
            mesh.P[k] = V3f(float(S.x), float(S.y), float(S.z));
            const V3d nn = n.length() > 0 ? n / n.length() : V3d(0, 0, 1);
            mesh.N[k] = V3f(float(nn.x), float(nn.y), float(nn.z));
            mesh.dPdu[k] = V3f(float(Su.x), float(Su.y), float(Su.z));
            mesh.dPdv[k] = V3f(float(Sv.x), float(Sv.y), float(Sv.z));
            mesh.uv[k] = V2f(float(us[i]), float(vs[j]));
        }

    // Cells: kept whole, dropped whole (trimmed away) or tested at hits.
    std::vector<uint8_t> crossed;
    if (trim) trim->markCrossedCells(us, vs, crossed);
    for (size_t j = 0; j + 1 < gv; ++j)
        for (size_t i = 0; i + 1 < gu; ++i) {
            uint8_t tested = 0;
            if (trim) {
                if (crossed[j * (gu - 1) + i]) tested = 1;
                else if (!trim->kept(float(0.5 * (us[i] + us[i + 1])), float(0.5 * (vs[j] + vs[j + 1]))))
                    continue;
            }
            const uint32_t c00 = uint32_t(j * gu + i), c10 = c00 + 1, c01 = c00 + uint32_t(gu), c11 = c01 + 1;
            // dPdu x dPdv is the RenderMan normal; keep that winding.
            mesh.indices.insert(mesh.indices.end(), {c00, c10, c11, c00, c11, c01});
            if (trim) mesh.trimTested.insert(mesh.trimTested.end(), {tested, tested});
        }
    if (trim) {
        if (std::find(mesh.trimTested.begin(), mesh.trimTested.end(), uint8_t(1)) == mesh.trimTested.end())
            mesh.trimTested.clear();  // no triangle needs the hit test
        else
            mesh.trim = trim;
    }

    // Primitive variables: vertex ones interpolate like P (with its weights),
    // varying ones bilinearly between the knots of their segment, uniform ones hold
    // per segment. Segments are counted as RenderMan does: n - order + 1 per direction.
    const int segU = a.nu - a.uorder + 1, segV = a.nv - a.vorder + 1;
    auto segmentOf = [](int span, int order) { return span - (order - 1); };
    addParametricPrimvars(
        mesh, loc, request, params, size_t(segU) * size_t(segV), size_t(segU + 1) * size_t(segV + 1), ncp,
        [&](const Param& p, const std::vector<float>& raw, size_t vi, float* out) {
            const size_t per = size_t(p.decl.valuesPerItem());
            const size_t i = vi % gu, j = vi / gu;
            const int su = segmentOf(bu[i].span, a.uorder), sv = segmentOf(bv[j].span, a.vorder);
            if (p.decl.cls == ParamClass::Uniform) {
                for (size_t c = 0; c < per; ++c) out[c] = raw[(size_t(sv) * size_t(segU) + size_t(su)) * per + c];
                return;
            }
            if (p.decl.cls == ParamClass::Vertex) {
                double W = 0;
                std::vector<double> sum(per, 0.0);
                for (int jj = 0; jj < a.vorder; ++jj) {
                    const size_t row = size_t(bv[j].span - a.vorder + 1 + jj) * size_t(a.nu);
                    for (int ii = 0; ii < a.uorder; ++ii) {
                        const size_t c = row + size_t(bu[i].span - a.uorder + 1 + ii);
                        const double w = bu[i].N[ii] * bv[j].N[jj] * cp[4 * c + 3];
                        W += w;
                        for (size_t q = 0; q < per; ++q) sum[q] += w * raw[c * per + q];
                    }
                }
                for (size_t q = 0; q < per; ++q) out[q] = float(sum[q] / W);
                return;
            }
            // Varying (and face-varying, which a patch treats alike): the segment's corners.
            auto frac = [](double t, const std::vector<double>& k, int span) {
                const double a0 = k[size_t(span)], a1 = k[size_t(span) + 1];
                return a1 > a0 ? std::clamp((t - a0) / (a1 - a0), 0.0, 1.0) : 0.0;
            };
            const double fu = frac(us[i], ku, bu[i].span), fv = frac(vs[j], kv, bv[j].span);
            for (size_t c = 0; c < per; ++c) {
                auto at = [&](int x, int y) { return double(raw[(size_t(y) * size_t(segU + 1) + size_t(x)) * per + c]); };
                out[c] = float((1 - fv) * ((1 - fu) * at(su, sv) + fu * at(su + 1, sv)) +
                               fv * ((1 - fu) * at(su, sv + 1) + fu * at(su + 1, sv + 1)));
            }
        });
    return mesh;
}

std::shared_ptr<const TrimRegion> buildTrimRegion(const SourceLoc& loc, const TrimCurveArgs& a, bool keepInside) {
    const std::string request = "TrimCurve";
    size_t curves = 0;
    for (int c : a.ncurves) {
        if (c < 1) sceneError(loc, request + ": every loop needs at least one curve, got " + std::to_string(c));
        curves += size_t(c);
    }
    auto need = [&](const char* what, size_t have, size_t want) {
        if (have != want)
            sceneError(loc, request + ": needs " + std::to_string(want) + " " + what + ", got " + std::to_string(have));
    };
    need("orders (one per curve)", a.order.size(), curves);
    need("control point counts (one per curve)", a.n.size(), curves);
    need("min values (one per curve)", a.min.size(), curves);
    need("max values (one per curve)", a.max.size(), curves);
    size_t knots = 0, points = 0;
    for (size_t c = 0; c < curves; ++c) {
        if (a.order[c] < 2 || a.order[c] > kMaxNurbsOrder)
            sceneError(loc, request + ": curve " + std::to_string(c) + ": order " + std::to_string(a.order[c]) +
                                " is out of range (2 to " + std::to_string(kMaxNurbsOrder) + ")");
        if (a.n[c] < 1) sceneError(loc, request + ": curve " + std::to_string(c) + " has no control points");
        knots += size_t(a.n[c]) + size_t(a.order[c]);
        points += size_t(a.n[c]);
    }
    need("knots (control points + order per curve)", a.knot.size(), knots);
    need("u values (one per control point)", a.u.size(), points);
    need("v values (one per control point)", a.v.size(), points);
    need("w values (one per control point)", a.w.size(), points);

    std::vector<std::vector<V2f>> loops;
    size_t curve = 0, knot = 0, point = 0;
    for (int inLoop : a.ncurves) {
        std::vector<V2f> loop;
        for (int c = 0; c < inLoop; ++c, ++curve) {
            const int n = a.n[curve], order = a.order[curve];
            const std::string what = request + " (curve " + std::to_string(curve) + ")";
            const std::vector<double> k = checkedKnots(loc, what, n, order, a.knot.data() + knot, size_t(n + order));
            knot += size_t(n + order);
            const size_t first = point;
            point += size_t(n);
            for (size_t i = first; i < point; ++i) {
                if (!std::isfinite(a.u[i]) || !std::isfinite(a.v[i]) || !std::isfinite(a.w[i]))
                    sceneError(loc, what + ": control point " + std::to_string(i - first) + " is not finite");
                if (!(a.w[i] > 0))
                    sceneError(loc, what + ": control point " + std::to_string(i - first) + " has weight " +
                                        formatNumber(a.w[i]) + " (weights must be positive)");
            }
            double t0 = std::max(double(a.min[curve]), k[size_t(order - 1)]);
            double t1 = std::min(double(a.max[curve]), k[size_t(n)]);
            if (!(t0 < t1)) t0 = k[size_t(order - 1)], t1 = k[size_t(n)];  // an empty range: the whole curve
            // Linear pieces are exact; curved ones get 32 chords per span.
            std::vector<double> ts;
            sampleKnots(k, n, order, t0, t1, order == 2 ? 1 : 32, ts);
            for (double t : ts) {
                const int span = findKnotSpan(n, order, t, k);
                double N[kMaxNurbsOrder];
                bsplineBasis(span, t, order, k, N, nullptr);
                double su = 0, sv = 0, sw = 0;
                for (int i = 0; i < order; ++i) {
                    const size_t q = first + size_t(span - order + 1 + i);
                    su += N[i] * a.u[q], sv += N[i] * a.v[q], sw += N[i] * a.w[q];
                }
                const V2f p(float(su / sw), float(sv / sw));
                if (loop.empty() || !(loop.back() == p)) loop.push_back(p);
            }
        }
        if (loop.size() >= 3) loops.push_back(std::move(loop));
    }
    return std::make_shared<const TrimRegion>(std::move(loops), keepInside);
}

}  // namespace inkray::scene

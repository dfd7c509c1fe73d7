// Curves and Points, made into triangles the renderer already traces: a curve is a
// ribbon of its width that faces the camera (RenderMan's flat curves) or lies
// across its normals; a point is a disc facing the camera. The camera is known
// when the scene is built, so this is exact for the camera rays; shadow and
// reflection rays see the same ribbons.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "scene/tessellate.h"
#include "util/diagnostics.h"

namespace inkray::scene {

using rib::Param;
using rib::ParamClass;
using rib::ParamList;

namespace {

// One curve's parameter layout: control points, segments, varying values.
struct CurveLayout {
    int first = 0;     // index of its first control point
    int count = 0;     // its control points
    int segments = 0;
    int varyingFirst = 0, varyingCount = 0;
};

// A primitive variable read at (curve c, segment s, parameter t): vertex class
// through the curve's basis, varying linearly between segment ends, uniform per
// curve, constant for all.
struct CurveValue {
    const Param* p;
    int comps;
    bool cubic;
    bool periodic;
    const PatchBasis* basis;
    void at(const CurveLayout& L, int curve, int seg, double t, float* out) const {
        const std::vector<float>& f = p->floats;
        auto item = [&](int i) { return &f[size_t(i) * size_t(comps)]; };
        switch (p->decl.cls) {
            case ParamClass::Constant:
                std::copy(item(0), item(0) + comps, out);
                return;
            case ParamClass::Uniform:
                std::copy(item(curve), item(curve) + comps, out);
                return;
            case ParamClass::Varying: {
                const int a = L.varyingFirst + seg;
                const int b = L.varyingFirst + (periodic ? (seg + 1) % L.varyingCount : seg + 1);
                for (int c = 0; c < comps; ++c) out[c] = float(item(a)[c] * (1 - t) + item(b)[c] * t);
                return;
            }
            default: {  // vertex
                if (!cubic) {
                    const int a = L.first + seg, b = L.first + (seg + 1) % L.count;
                    for (int c = 0; c < comps; ++c) out[c] = float(item(a)[c] * (1 - t) + item(b)[c] * t);
                    return;
                }
                double w[4];
                cubicWeights(*basis, t, w);
                for (int c = 0; c < comps; ++c) {
                    double v = 0;
                    for (int k = 0; k < 4; ++k) v += w[k] * item(L.first + (seg * basis->step + k) % L.count)[c];
                    out[c] = float(v);
                }
            }
        }
    }
};

bool floatLike(const Param& p) {
    return !p.isStringType() && !p.isIntType() && p.decl.type != rib::ParamType::Matrix;
}

}  // namespace

Mesh tessellateCurves(const SourceLoc& loc, const std::string& type, const std::vector<int>& nvertices,
                      const std::string& wrap, const PatchBasis& vbasis, const ViewInObject& view, int samples,
                      const ParamList& params) {
    const std::string request = "Curves";
    auto bad = [&](const std::string& m) { sceneError(loc, request + ": " + m); };
    if (type != "linear" && type != "cubic") bad("unknown type '" + type + "' (linear or cubic)");
    if (wrap != "periodic" && wrap != "nonperiodic") bad("unknown wrap '" + wrap + "' (periodic or nonperiodic)");
    const bool cubic = type == "cubic", periodic = wrap == "periodic";
    const Param* P = params.find("P");
    if (!P) bad("requires a \"P\" parameter");
    if (P->decl.type != rib::ParamType::Point) bad("\"P\" must be a point, got " + P->decl.str());
    const int step = std::max(1, vbasis.step);
    // The layout of every curve, checked against RISpec's counts.
    std::vector<CurveLayout> curves;
    int totalVertices = 0, totalVarying = 0;
    for (size_t c = 0; c < nvertices.size(); ++c) {
        CurveLayout L;
        L.first = totalVertices, L.count = nvertices[c];
        const int minimum = cubic ? 4 : 2;
        if (L.count < minimum)
            bad("curve " + std::to_string(c) + " has " + std::to_string(L.count) + " vertices; a " + type +
                " curve needs at least " + std::to_string(minimum));
        if (cubic && !periodic && (L.count - 4) % step != 0)
            bad("curve " + std::to_string(c) + ": " + std::to_string(L.count) +
                " vertices do not fit the basis step " + std::to_string(step) + " (4 + k x step)");
        if (cubic && periodic && L.count % step != 0)
            bad("curve " + std::to_string(c) + ": a periodic curve's " + std::to_string(L.count) +
                " vertices are not a multiple of the basis step " + std::to_string(step));
        L.segments = cubic ? (periodic ? L.count / step : (L.count - 4) / step + 1) : (periodic ? L.count : L.count - 1);
        L.varyingFirst = totalVarying;
        L.varyingCount = periodic ? L.segments : L.segments + 1;
        if (totalVertices > (1 << 28) - L.count) bad("too many vertices");
        totalVertices += L.count, totalVarying += L.varyingCount;
        curves.push_back(L);
    }
    if (P->floats.size() != size_t(totalVertices) * 3)
        bad("\"P\" has " + std::to_string(P->floats.size() / 3) + " points; the curves' vertex counts add up to " +
            std::to_string(totalVertices));
    for (float f : P->floats)
        if (!std::isfinite(f)) bad("\"P\" must be finite");
    // Counts of the other primitive variables.
    auto expected = [&](const Param& p) -> size_t {
        switch (p.decl.cls) {
            case ParamClass::Constant: return 1;
            case ParamClass::Uniform: return curves.size();
            case ParamClass::Varying: return size_t(totalVarying);
            case ParamClass::Vertex: return size_t(totalVertices);
            default: bad("\"" + p.name + "\": " + rib::paramClassName(p.decl.cls) + " is not a class curves have");
        }
        return 0;
    };
    std::vector<CurveValue> values;
    std::vector<const Param*> carried;
    const Param* width = nullptr;
    const Param* normals = params.find("N");
    for (const Param& p : params.params) {
        if (p.name == "P" || !floatLike(p)) continue;
        if (p.name == "constantwidth") continue;
        checkPrimvarCount(loc, request, p, expected(p));
        if (p.name == "width") {
            if (p.decl.type != rib::ParamType::Float) bad("\"width\" must be a float");
            width = &p;
            continue;
        }
        if (p.name == "N") continue;
        carried.push_back(&p);
    }
    if (normals && normals->decl.type != rib::ParamType::Normal) bad("\"N\" must be a normal");
    const float constantWidth = params.getFloat("constantwidth", 1.f);
    if (!(constantWidth >= 0) || !std::isfinite(constantWidth)) bad("\"constantwidth\" must be a finite number, 0 or more");
    auto valueOf = [&](const Param* p) {
        return CurveValue{p, p->decl.valuesPerItem(), cubic, periodic, &vbasis};
    };
    const CurveValue pos = valueOf(P);
    Mesh m;
    m.kind = request;
    m.loc = loc;
    std::vector<std::vector<float>> carriedData(carried.size());
    const int perSegment = cubic ? std::max(2, samples) : 1;
    for (size_t c = 0; c < curves.size(); ++c) {
        const CurveLayout& L = curves[c];
        const int points = L.segments * perSegment + (periodic ? 0 : 1);
        const uint32_t base = uint32_t(m.P.size());
        Mesh::CurveLine centre;
        const int quadsOfCurve = periodic ? points : points - 1;
        for (int k = 0; k < points; ++k) {
            const int seg = std::min(k / perSegment, L.segments - 1);
            const double t = double(k - seg * perSegment) / perSegment;
            float c0[3], c1[3];
            pos.at(L, int(c), seg, t, c0);
            // The tangent by a small step along the segment (either side at its ends).
            const double dt = 1e-3;
            const double t1 = t + dt <= 1 ? t + dt : t - dt;
            pos.at(L, int(c), seg, t1, c1);
            V3f C(c0[0], c0[1], c0[2]), T = V3f(c1[0], c1[1], c1[2]) - C;
            if (t1 < t) T = -T;
            T = T.length() > 0 ? T.normalized() : V3f(0, 0, 1);
            float w = constantWidth;
            if (width) valueOf(width).at(L, int(c), seg, t, &w);
            V3f across;
            if (normals) {
                float n[3];
                valueOf(normals).at(L, int(c), seg, t, n);
                across = T.cross(V3f(n[0], n[1], n[2]));
            } else {
                across = T.cross(view.toward(C));
            }
            if (across.length() < 1e-12f) across = T.cross(std::fabs(T.x) < 0.9f ? V3f(1, 0, 0) : V3f(0, 1, 0));
            across.normalize();
            const V3f normal = across.cross(T).normalized();
            const float v = float((seg + t) / L.segments);
            centre.points.push_back(C);
            centre.widths.push_back(w);
            // The first triangle of the quad that starts here (the last quad's at the end).
            centre.triangles.push_back(uint32_t(m.indices.size() / 3) + 2 * uint32_t(std::min(k, quadsOfCurve - 1)));
            for (int side = 0; side < 2; ++side) {
                m.P.push_back(C + across * (w * (side ? 0.5f : -0.5f)));
                m.N.push_back(normal);
                m.uv.push_back(V2f(float(side), v));
                m.dPdu.push_back(across * w);
                m.dPdv.push_back(T);
            }
            for (size_t q = 0; q < carried.size(); ++q) {
                const CurveValue cv = valueOf(carried[q]);
                float tmp[16] = {};
                cv.at(L, int(c), seg, t, tmp);
                for (int side = 0; side < 2; ++side)
                    carriedData[q].insert(carriedData[q].end(), tmp, tmp + std::min(cv.comps, 16));
            }
        }
        for (int k = 0; k < quadsOfCurve; ++k) {
            const uint32_t a = base + 2 * uint32_t(k), b = base + 2 * uint32_t((k + 1) % points);
            m.indices.insert(m.indices.end(), {a, a + 1, b + 1, a, b + 1, b});
        }
        // A periodic curve's line closes on its first point.
        if (periodic && !centre.points.empty()) {
            centre.points.push_back(centre.points.front());
            centre.widths.push_back(centre.widths.front());
            centre.triangles.push_back(centre.triangles.front());
        }
        m.curveLines.push_back(std::move(centre));
    }
    for (size_t q = 0; q < carried.size(); ++q) {
        Primvar pv;
        pv.name = carried[q]->name;
        pv.type = carried[q]->decl.type;
        pv.components = std::min(carried[q]->decl.valuesPerItem(), 16);
        pv.storage = PrimvarStorage::Vertex;
        pv.data = std::move(carriedData[q]);
        m.primvars.push_back(std::move(pv));
    }
    return m;
}

Mesh tessellatePoints(const SourceLoc& loc, const ViewInObject& view,
                      const std::function<int(const V3f&, float)>& sidesFor, const ParamList& params) {
    const std::string request = "Points";
    auto bad = [&](const std::string& msg) { sceneError(loc, request + ": " + msg); };
    const Param* P = params.find("P");
    if (!P) bad("requires a \"P\" parameter");
    if (P->decl.type != rib::ParamType::Point) bad("\"P\" must be a point, got " + P->decl.str());
    const size_t n = P->floats.size() / 3;
    for (float f : P->floats)
        if (!std::isfinite(f)) bad("\"P\" must be finite");
    const float constantWidth = params.getFloat("constantwidth", 1.f);
    if (!(constantWidth >= 0) || !std::isfinite(constantWidth)) bad("\"constantwidth\" must be a finite number, 0 or more");
    const Param* width = nullptr;
    std::vector<const Param*> carried;
    for (const Param& p : params.params) {
        if (p.name == "P" || p.name == "constantwidth" || !floatLike(p)) continue;
        // Points are one primitive: constant and uniform values are one for all.
        const bool perPoint = p.decl.cls == ParamClass::Varying || p.decl.cls == ParamClass::Vertex;
        if (!perPoint && p.decl.cls != ParamClass::Constant && p.decl.cls != ParamClass::Uniform)
            bad("\"" + p.name + "\": " + rib::paramClassName(p.decl.cls) + " is not a class points have");
        checkPrimvarCount(loc, request, p, perPoint ? n : 1);
        if (p.name == "width") {
            if (p.decl.type != rib::ParamType::Float) bad("\"width\" must be a float");
            width = &p;
        } else {
            carried.push_back(&p);
        }
    }
    Mesh m;
    m.kind = request;
    m.loc = loc;
    std::vector<std::vector<float>> carriedData(carried.size());
    for (size_t i = 0; i < n; ++i) {
        const V3f C(P->floats[3 * i], P->floats[3 * i + 1], P->floats[3 * i + 2]);
        auto perPoint = [](const Param& p) { return p.decl.cls == ParamClass::Varying || p.decl.cls == ParamClass::Vertex; };
        const float w = width ? width->floats[perPoint(*width) ? i : 0] : constantWidth;
        const V3f facing = view.toward(C);
        const V3f a = facing.cross(std::fabs(facing.x) < 0.9f ? V3f(1, 0, 0) : V3f(0, 1, 0)).normalized();
        const V3f b = facing.cross(a);
        const int sides = std::clamp(sidesFor(C, 0.5f * w), 3, 64);
        const uint32_t base = uint32_t(m.P.size());
        for (int k = 0; k <= sides; ++k) {  // the centre, then the rim
            const float ang = float(2 * M_PI) * float(k - 1) / float(sides);
            const V3f off = k == 0 ? V3f(0, 0, 0) : (a * std::cos(ang) + b * std::sin(ang)) * (0.5f * w);
            m.P.push_back(C + off);
            m.N.push_back(facing);
            m.uv.push_back(k == 0 ? V2f(0.5f, 0.5f) : V2f(0.5f + std::cos(ang) * 0.5f, 0.5f + std::sin(ang) * 0.5f));
            for (size_t q = 0; q < carried.size(); ++q) {
                const Param& p = *carried[q];
                const size_t per = size_t(p.decl.valuesPerItem()), item = perPoint(p) ? i : 0;
                carriedData[q].insert(carriedData[q].end(), p.floats.begin() + long(item * per),
                                      p.floats.begin() + long((item + 1) * per));
            }
        }
        for (int k = 1; k <= sides; ++k)
            m.indices.insert(m.indices.end(), {base, base + uint32_t(k), base + uint32_t(k % sides + 1)});
    }
    for (size_t q = 0; q < carried.size(); ++q) {
        Primvar pv;
        pv.name = carried[q]->name;
        pv.type = carried[q]->decl.type;
        pv.components = carried[q]->decl.valuesPerItem();
        pv.storage = PrimvarStorage::Vertex;
        pv.data = std::move(carriedData[q]);
        m.primvars.push_back(std::move(pv));
    }
    return m;
}

}  // namespace inkray::scene

#include "rib/catrib.h"

#include <cmath>
#include <cstdio>

namespace inkray::rib {

namespace {

std::string num(double v) {
    if (std::isinf(v)) return v > 0 ? "1e999" : "-1e999";  // parses back to infinity
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

std::string quote(const std::string& s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        if (c == '\n') {
            out += "\\n";
            continue;
        }
        out += c;
    }
    return out + "\"";
}

template <class T>
std::string array(const std::vector<T>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) {
        if (i) s += ' ';
        if constexpr (std::is_same_v<T, std::string>) s += quote(v[i]);
        else s += num(double(v[i]));
    }
    return s + "]";
}

std::string handle(const Handle& h) { return h.isString ? quote(h.name) : std::to_string(h.number); }

std::string basisText(const Basis& b) {
    if (!b.name.empty()) return quote(b.name);
    return array(std::vector<float>(b.matrix.begin(), b.matrix.end()));
}

}  // namespace

std::ostream& CatribTarget::line() {
    for (int i = 0; i < depth_ && i < 32; ++i) out_ << "  ";
    return out_;
}

void CatribTarget::params(const ParamList& p) {
    for (const Param& q : p.params) {
        out_ << ' ' << quote(q.decl.str() + " " + q.name) << ' ';
        if (q.decl.type == ParamType::String) out_ << array(q.strings);
        else if (q.decl.type == ParamType::Integer) out_ << array(q.ints);
        else out_ << array(q.floats);
    }
    out_ << '\n';
}

void CatribTarget::open(const char* request) {
    line() << request << '\n';
    ++depth_;
}
void CatribTarget::close(const char* request) {
    if (depth_ > 0) --depth_;
    line() << request << '\n';
}

void CatribTarget::version(const Loc&, float v) { line() << "version " << num(v) << '\n'; }
void CatribTarget::declare(const Loc&, const std::string& n, const std::string& d) {
    line() << "Declare " << quote(n) << ' ' << quote(d) << '\n';
}
void CatribTarget::option(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Option " << quote(n);
    params(p);
}
void CatribTarget::attribute(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Attribute " << quote(n);
    params(p);
}
void CatribTarget::frameBegin(const Loc&, int f) {
    line() << "FrameBegin " << f << '\n';
    ++depth_;
}
void CatribTarget::frameEnd(const Loc&) { close("FrameEnd"); }
void CatribTarget::worldBegin(const Loc&) { open("WorldBegin"); }
void CatribTarget::worldEnd(const Loc&) { close("WorldEnd"); }
void CatribTarget::attributeBegin(const Loc&) { open("AttributeBegin"); }
void CatribTarget::attributeEnd(const Loc&) { close("AttributeEnd"); }
void CatribTarget::transformBegin(const Loc&) { open("TransformBegin"); }
void CatribTarget::transformEnd(const Loc&) { close("TransformEnd"); }
void CatribTarget::format(const Loc&, int x, int y, float a) {
    line() << "Format " << x << ' ' << y << ' ' << num(a) << '\n';
}
void CatribTarget::frameAspectRatio(const Loc&, float a) { line() << "FrameAspectRatio " << num(a) << '\n'; }
void CatribTarget::screenWindow(const Loc&, float l, float r, float b, float t) {
    line() << "ScreenWindow " << num(l) << ' ' << num(r) << ' ' << num(b) << ' ' << num(t) << '\n';
}
void CatribTarget::cropWindow(const Loc&, float x0, float x1, float y0, float y1) {
    line() << "CropWindow " << num(x0) << ' ' << num(x1) << ' ' << num(y0) << ' ' << num(y1) << '\n';
}
void CatribTarget::clipping(const Loc&, float n, float f) {
    line() << "Clipping " << num(n) << ' ' << num(f) << '\n';
}
void CatribTarget::projection(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Projection " << quote(n);
    params(p);
}
void CatribTarget::pixelSamples(const Loc&, float x, float y) {
    line() << "PixelSamples " << num(x) << ' ' << num(y) << '\n';
}
void CatribTarget::pixelFilter(const Loc&, const std::string& n, float x, float y) {
    line() << "PixelFilter " << quote(n) << ' ' << num(x) << ' ' << num(y) << '\n';
}
void CatribTarget::exposure(const Loc&, float g, float gm) {
    line() << "Exposure " << num(g) << ' ' << num(gm) << '\n';
}
void CatribTarget::quantize(const Loc&, const std::string& t, int one, int mn, int mx, float d) {
    line() << "Quantize " << quote(t) << ' ' << one << ' ' << mn << ' ' << mx << ' ' << num(d) << '\n';
}
void CatribTarget::display(const Loc&, const std::string& n, const std::string& t, const std::string& m,
                           const ParamList& p) {
    line() << "Display " << quote(n) << ' ' << quote(t) << ' ' << quote(m);
    params(p);
}
void CatribTarget::displayChannel(const Loc&, const std::string& c, const ParamList& p) {
    line() << "DisplayChannel " << quote(c);
    params(p);
}
void CatribTarget::hider(const Loc&, const std::string& t, const ParamList& p) {
    line() << "Hider " << quote(t);
    params(p);
}
void CatribTarget::shadingRate(const Loc&, float r) { line() << "ShadingRate " << num(r) << '\n'; }
void CatribTarget::shadingInterpolation(const Loc&, const std::string& t) {
    line() << "ShadingInterpolation " << quote(t) << '\n';
}
void CatribTarget::pixelVariance(const Loc&, float v) { line() << "PixelVariance " << num(v) << '\n'; }
void CatribTarget::shutter(const Loc&, float o, float c) { line() << "Shutter " << num(o) << ' ' << num(c) << '\n'; }
void CatribTarget::depthOfField(const Loc&, float f, float l, float d) {
    if (!std::isfinite(f)) {  // the pinhole form, without arguments
        line() << "DepthOfField\n";
        return;
    }
    line() << "DepthOfField " << num(f) << ' ' << num(l) << ' ' << num(d) << '\n';
}
void CatribTarget::camera(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Camera " << quote(n);
    params(p);
}
void CatribTarget::imager(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Imager " << quote(n);
    params(p);
}
void CatribTarget::matte(const Loc&, bool on) { line() << "Matte " << (on ? 1 : 0) << '\n'; }
void CatribTarget::bound(const Loc&, const std::array<float, 6>& b) {
    line() << "Bound " << array(std::vector<float>(b.begin(), b.end())) << '\n';
}
void CatribTarget::geometricApproximation(const Loc&, const std::string& t, float v) {
    line() << "GeometricApproximation " << quote(t) << ' ' << num(v) << '\n';
}
void CatribTarget::identity(const Loc&) { line() << "Identity\n"; }
void CatribTarget::transform(const Loc&, const Matrix16& m) {
    line() << "Transform " << array(std::vector<float>(m.begin(), m.end())) << '\n';
}
void CatribTarget::concatTransform(const Loc&, const Matrix16& m) {
    line() << "ConcatTransform " << array(std::vector<float>(m.begin(), m.end())) << '\n';
}
void CatribTarget::translate(const Loc&, float x, float y, float z) {
    line() << "Translate " << num(x) << ' ' << num(y) << ' ' << num(z) << '\n';
}
void CatribTarget::rotate(const Loc&, float a, float x, float y, float z) {
    line() << "Rotate " << num(a) << ' ' << num(x) << ' ' << num(y) << ' ' << num(z) << '\n';
}
void CatribTarget::scale(const Loc&, float x, float y, float z) {
    line() << "Scale " << num(x) << ' ' << num(y) << ' ' << num(z) << '\n';
}
void CatribTarget::skew(const Loc&, float a, float x1, float y1, float z1, float x2, float y2, float z2) {
    line() << "Skew " << array(std::vector<float>{a, x1, y1, z1, x2, y2, z2}) << '\n';
}
void CatribTarget::coordinateSystem(const Loc&, const std::string& n) {
    line() << "CoordinateSystem " << quote(n) << '\n';
}
void CatribTarget::coordSysTransform(const Loc&, const std::string& n) {
    line() << "CoordSysTransform " << quote(n) << '\n';
}
void CatribTarget::color(const Loc&, const V3f& c) {
    line() << "Color " << array(std::vector<float>{c.x, c.y, c.z}) << '\n';
}
void CatribTarget::opacity(const Loc&, const V3f& c) {
    line() << "Opacity " << array(std::vector<float>{c.x, c.y, c.z}) << '\n';
}
void CatribTarget::sides(const Loc&, int s) { line() << "Sides " << s << '\n'; }
void CatribTarget::orientation(const Loc&, const std::string& o) { line() << "Orientation " << quote(o) << '\n'; }
void CatribTarget::reverseOrientation(const Loc&) { line() << "ReverseOrientation\n"; }
void CatribTarget::surface(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Surface " << quote(n);
    params(p);
}
void CatribTarget::displacement(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Displacement " << quote(n);
    params(p);
}
void CatribTarget::atmosphere(const Loc&, const std::string& n, const ParamList& p) {
    line() << "Atmosphere " << quote(n);
    params(p);
}
void CatribTarget::lightSource(const Loc&, const std::string& n, const Handle& h, const ParamList& p) {
    line() << "LightSource " << quote(n) << ' ' << handle(h);
    params(p);
}
void CatribTarget::illuminate(const Loc&, const Handle& h, bool on) {
    line() << "Illuminate " << handle(h) << ' ' << (on ? 1 : 0) << '\n';
}
void CatribTarget::sphere(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) {
    line() << "Sphere " << num(r) << ' ' << num(z0) << ' ' << num(z1) << ' ' << num(tm);
    params(p);
}
void CatribTarget::cylinder(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) {
    line() << "Cylinder " << num(r) << ' ' << num(z0) << ' ' << num(z1) << ' ' << num(tm);
    params(p);
}
void CatribTarget::cone(const Loc&, float h, float r, float tm, const ParamList& p) {
    line() << "Cone " << num(h) << ' ' << num(r) << ' ' << num(tm);
    params(p);
}
void CatribTarget::disk(const Loc&, float h, float r, float tm, const ParamList& p) {
    line() << "Disk " << num(h) << ' ' << num(r) << ' ' << num(tm);
    params(p);
}
void CatribTarget::torus(const Loc&, float R, float r, float p0, float p1, float tm, const ParamList& p) {
    line() << "Torus " << num(R) << ' ' << num(r) << ' ' << num(p0) << ' ' << num(p1) << ' ' << num(tm);
    params(p);
}
void CatribTarget::paraboloid(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) {
    line() << "Paraboloid " << num(r) << ' ' << num(z0) << ' ' << num(z1) << ' ' << num(tm);
    params(p);
}
void CatribTarget::hyperboloid(const Loc&, const V3f& a, const V3f& b, float tm, const ParamList& p) {
    line() << "Hyperboloid " << num(a.x) << ' ' << num(a.y) << ' ' << num(a.z) << ' ' << num(b.x) << ' '
           << num(b.y) << ' ' << num(b.z) << ' ' << num(tm);
    params(p);
}
void CatribTarget::polygon(const Loc&, int, const ParamList& p) {
    line() << "Polygon";
    params(p);
}
void CatribTarget::generalPolygon(const Loc&, const std::vector<int>& n, const ParamList& p) {
    line() << "GeneralPolygon " << array(n);
    params(p);
}
void CatribTarget::pointsPolygons(const Loc&, const std::vector<int>& n, const std::vector<int>& v,
                                  const ParamList& p) {
    line() << "PointsPolygons " << array(n) << ' ' << array(v);
    params(p);
}
void CatribTarget::pointsGeneralPolygons(const Loc&, const std::vector<int>& l, const std::vector<int>& n,
                                         const std::vector<int>& v, const ParamList& p) {
    line() << "PointsGeneralPolygons " << array(l) << ' ' << array(n) << ' ' << array(v);
    params(p);
}
void CatribTarget::curves(const Loc&, const std::string& type, const std::vector<int>& n, const std::string& wrap,
                          const ParamList& p) {
    line() << "Curves " << quote(type) << ' ' << array(n) << ' ' << quote(wrap);
    params(p);
}
void CatribTarget::points(const Loc&, int, const ParamList& p) {
    line() << "Points";
    params(p);
}
void CatribTarget::blobby(const Loc&, int nleaf, const std::vector<int>& code, const std::vector<float>& floats,
                          const std::vector<std::string>& strings, const ParamList& p) {
    line() << "Blobby " << nleaf << ' ' << array(code) << ' ' << array(floats) << ' ' << array(strings);
    params(p);
}
void CatribTarget::basis(const Loc&, const Basis& u, int us, const Basis& v, int vs) {
    line() << "Basis " << basisText(u) << ' ' << us << ' ' << basisText(v) << ' ' << vs << '\n';
}
void CatribTarget::patch(const Loc&, const std::string& t, const ParamList& p) {
    line() << "Patch " << quote(t);
    params(p);
}
void CatribTarget::patchMesh(const Loc&, const std::string& t, int nu, const std::string& uw, int nv,
                             const std::string& vw, const ParamList& p) {
    line() << "PatchMesh " << quote(t) << ' ' << nu << ' ' << quote(uw) << ' ' << nv << ' ' << quote(vw);
    params(p);
}
void CatribTarget::subdivisionMesh(const Loc&, const std::string& s, const std::vector<int>& nv,
                                   const std::vector<int>& v, const std::vector<std::string>& tags,
                                   const std::vector<int>& nargs, const std::vector<int>& intargs,
                                   const std::vector<float>& floatargs, const ParamList& p) {
    line() << "SubdivisionMesh " << quote(s) << ' ' << array(nv) << ' ' << array(v);
    if (!tags.empty())
        out_ << ' ' << array(tags) << ' ' << array(nargs) << ' ' << array(intargs) << ' ' << array(floatargs);
    params(p);
}
void CatribTarget::nuPatch(const Loc&, const NuPatchArgs& a, const ParamList& p) {
    line() << "NuPatch " << a.nu << ' ' << a.uorder << ' ' << array(a.uknot) << ' ' << num(a.umin) << ' '
           << num(a.umax) << ' ' << a.nv << ' ' << a.vorder << ' ' << array(a.vknot) << ' ' << num(a.vmin) << ' '
           << num(a.vmax);
    params(p);
}
void CatribTarget::trimCurve(const Loc&, const TrimCurveArgs& a) {
    line() << "TrimCurve " << array(a.ncurves) << ' ' << array(a.order) << ' ' << array(a.knot) << ' '
           << array(a.min) << ' ' << array(a.max) << ' ' << array(a.n) << ' ' << array(a.u) << ' ' << array(a.v)
           << ' ' << array(a.w) << '\n';
}
void CatribTarget::geometry(const Loc&, const std::string& t, const ParamList& p) {
    line() << "Geometry " << quote(t);
    params(p);
}
void CatribTarget::objectBegin(const Loc&, const Handle& h) {
    line() << "ObjectBegin " << handle(h) << '\n';
    ++depth_;
}
void CatribTarget::objectEnd(const Loc&) { close("ObjectEnd"); }
void CatribTarget::objectInstance(const Loc&, const Handle& h) { line() << "ObjectInstance " << handle(h) << '\n'; }
void CatribTarget::readArchive(const Loc&, const std::string& n) { line() << "ReadArchive " << quote(n) << '\n'; }
void CatribTarget::procedural(const Loc&, const std::string& t, const std::vector<std::string>& a,
                              const std::array<float, 6>& b) {
    line() << "Procedural " << quote(t) << ' ' << array(a) << ' '
           << array(std::vector<float>(b.begin(), b.end())) << '\n';
}
void CatribTarget::motionBegin(const Loc&, const std::vector<float>& t) {
    line() << "MotionBegin " << array(t) << '\n';
    ++depth_;
}
void CatribTarget::motionEnd(const Loc&) { close("MotionEnd"); }

}  // namespace inkray::rib

// A RibTarget that pretty-prints RIB: `render --catrib`. Parameters are written
// with inline declarations and floats with 9 significant digits, so printing and
// parsing again round-trips exactly.
#pragma once
#include <ostream>

#include "rib/rib_target.h"

namespace inkray::rib {

class CatribTarget : public RibTarget {
public:
    explicit CatribTarget(std::ostream& out) : out_(out) {}

    void version(const Loc&, float v) override;
    void declare(const Loc&, const std::string& name, const std::string& decl) override;
    void option(const Loc&, const std::string& name, const ParamList& p) override;
    void attribute(const Loc&, const std::string& name, const ParamList& p) override;
    void frameBegin(const Loc&, int frame) override;
    void frameEnd(const Loc&) override;
    void worldBegin(const Loc&) override;
    void worldEnd(const Loc&) override;
    void attributeBegin(const Loc&) override;
    void attributeEnd(const Loc&) override;
    void transformBegin(const Loc&) override;
    void transformEnd(const Loc&) override;
    void format(const Loc&, int x, int y, float a) override;
    void frameAspectRatio(const Loc&, float a) override;
    void screenWindow(const Loc&, float l, float r, float b, float t) override;
    void cropWindow(const Loc&, float x0, float x1, float y0, float y1) override;
    void clipping(const Loc&, float n, float f) override;
    void projection(const Loc&, const std::string& name, const ParamList& p) override;
    void pixelSamples(const Loc&, float x, float y) override;
    void pixelFilter(const Loc&, const std::string& name, float x, float y) override;
    void exposure(const Loc&, float gain, float gamma) override;
    void quantize(const Loc&, const std::string& type, int one, int mn, int mx, float d) override;
    void display(const Loc&, const std::string& name, const std::string& type,
                 const std::string& mode, const ParamList& p) override;
    void displayChannel(const Loc&, const std::string& channel, const ParamList& p) override;
    void hider(const Loc&, const std::string& type, const ParamList& p) override;
    void shadingRate(const Loc&, float rate) override;
    void shadingInterpolation(const Loc&, const std::string& type) override;
    void pixelVariance(const Loc&, float v) override;
    void shutter(const Loc&, float open, float close) override;
    void depthOfField(const Loc&, float fstop, float focalLength, float focalDistance) override;
    void camera(const Loc&, const std::string& name, const ParamList& p) override;
    void imager(const Loc&, const std::string& name, const ParamList& p) override;
    void matte(const Loc&, bool on) override;
    void bound(const Loc&, const std::array<float, 6>& b) override;
    void geometricApproximation(const Loc&, const std::string& type, float value) override;
    void identity(const Loc&) override;
    void transform(const Loc&, const Matrix16& m) override;
    void concatTransform(const Loc&, const Matrix16& m) override;
    void translate(const Loc&, float x, float y, float z) override;
    void rotate(const Loc&, float a, float x, float y, float z) override;
    void scale(const Loc&, float x, float y, float z) override;
    void skew(const Loc&, float a, float x1, float y1, float z1, float x2, float y2, float z2) override;
    void coordinateSystem(const Loc&, const std::string& name) override;
    void coordSysTransform(const Loc&, const std::string& name) override;
    void color(const Loc&, const V3f& c) override;
    void opacity(const Loc&, const V3f& c) override;
    void sides(const Loc&, int s) override;
    void orientation(const Loc&, const std::string& o) override;
    void reverseOrientation(const Loc&) override;
    void surface(const Loc&, const std::string& name, const ParamList& p) override;
    void displacement(const Loc&, const std::string& name, const ParamList& p) override;
    void atmosphere(const Loc&, const std::string& name, const ParamList& p) override;
    void lightSource(const Loc&, const std::string& name, const Handle& h, const ParamList& p) override;
    void illuminate(const Loc&, const Handle& h, bool on) override;
    void sphere(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) override;
    void cylinder(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) override;
    void cone(const Loc&, float h, float r, float tm, const ParamList& p) override;
    void disk(const Loc&, float h, float r, float tm, const ParamList& p) override;
    void torus(const Loc&, float R, float r, float p0, float p1, float tm, const ParamList& p) override;
    void paraboloid(const Loc&, float r, float z0, float z1, float tm, const ParamList& p) override;
    void hyperboloid(const Loc&, const V3f& a, const V3f& b, float tm, const ParamList& p) override;
    void polygon(const Loc&, int n, const ParamList& p) override;
    void generalPolygon(const Loc&, const std::vector<int>& n, const ParamList& p) override;
    void curves(const Loc&, const std::string& type, const std::vector<int>& n, const std::string& wrap,
                const ParamList& p) override;
    void points(const Loc&, int npoints, const ParamList& p) override;
    void blobby(const Loc&, int nleaf, const std::vector<int>& code, const std::vector<float>& floats,
                const std::vector<std::string>& strings, const ParamList& p) override;
    void pointsPolygons(const Loc&, const std::vector<int>& n, const std::vector<int>& v,
                        const ParamList& p) override;
    void pointsGeneralPolygons(const Loc&, const std::vector<int>& l, const std::vector<int>& n,
                               const std::vector<int>& v, const ParamList& p) override;
    void basis(const Loc&, const Basis& u, int us, const Basis& v, int vs) override;
    void patch(const Loc&, const std::string& type, const ParamList& p) override;
    void patchMesh(const Loc&, const std::string& type, int nu, const std::string& uw, int nv,
                   const std::string& vw, const ParamList& p) override;
    void nuPatch(const Loc&, const NuPatchArgs& a, const ParamList& p) override;
    void trimCurve(const Loc&, const TrimCurveArgs& a) override;
    void subdivisionMesh(const Loc&, const std::string& scheme, const std::vector<int>& nv,
                         const std::vector<int>& v, const std::vector<std::string>& tags,
                         const std::vector<int>& nargs, const std::vector<int>& intargs,
                         const std::vector<float>& floatargs, const ParamList& p) override;
    void geometry(const Loc&, const std::string& type, const ParamList& p) override;
    void objectBegin(const Loc&, const Handle& h) override;
    void objectEnd(const Loc&) override;
    void objectInstance(const Loc&, const Handle& h) override;
    void readArchive(const Loc&, const std::string& name) override;
    void procedural(const Loc&, const std::string& type, const std::vector<std::string>& args,
                    const std::array<float, 6>& bound) override;
    void motionBegin(const Loc&, const std::vector<float>& times) override;
    void motionEnd(const Loc&) override;

private:
    std::ostream& line();  // starts an indented line
    void params(const ParamList& p);
    void open(const char* request);
    void close(const char* request);
    std::ostream& out_;
    int depth_ = 0;
};

}  // namespace inkray::rib

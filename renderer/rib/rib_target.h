// The abstract target of the RIB parser: one virtual per RenderMan request, each
// given the request's source location. The scene builder (scene/scene_builder.h)
// is one implementation, the pretty-printer behind `render --catrib`
// (rib/catrib.h) another. Arguments arrive already type-checked.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "rib/params.h"
#include "inkray/source_loc.h"

namespace inkray::rib {

using Loc = SourceLoc;
using Matrix16 = std::array<float, 16>;

// Light and object handles may be numbers (RIB 3.2) or strings (3.3+).
struct Handle {
    bool isString = false;
    int number = 0;
    std::string name;
    std::string key() const { return isString ? "s:" + name : "n:" + std::to_string(number); }
    std::string display() const { return isString ? "\"" + name + "\"" : std::to_string(number); }
};

// A basis is either a standard name or an explicit 4x4 matrix.
struct Basis {
    std::string name;  // "bezier", "bspline", "catmull-rom", "hermite", "power", or "" for explicit
    Matrix16 matrix{};
};

// NuPatch's positional arguments (the control points come in the parameter list).
struct NuPatchArgs {
    int nu = 0, uorder = 0;
    std::vector<float> uknot;
    float umin = 0, umax = 1;
    int nv = 0, vorder = 0;
    std::vector<float> vknot;
    float vmin = 0, vmax = 1;
};

// TrimCurve's arguments: loops of rational B-spline curves in (u, v) parameter space.
struct TrimCurveArgs {
    std::vector<int> ncurves;     // curves per loop
    std::vector<int> order;       // per curve
    std::vector<float> knot;      // n + order per curve
    std::vector<float> min, max;  // parameter range per curve
    std::vector<int> n;           // control points per curve
    std::vector<float> u, v, w;   // homogeneous control points (u*w, v*w, w)
};

class RibTarget {
public:
    virtual ~RibTarget() = default;

    // --- structure and options
    virtual void version(const Loc&, float version) = 0;
    virtual void declare(const Loc&, const std::string& name, const std::string& declaration) = 0;
    virtual void option(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void attribute(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void frameBegin(const Loc&, int frame) = 0;
    virtual void frameEnd(const Loc&) = 0;
    virtual void worldBegin(const Loc&) = 0;
    virtual void worldEnd(const Loc&) = 0;
    virtual void attributeBegin(const Loc&) = 0;
    virtual void attributeEnd(const Loc&) = 0;
    virtual void transformBegin(const Loc&) = 0;
    virtual void transformEnd(const Loc&) = 0;

    // --- camera and image
    virtual void format(const Loc&, int xres, int yres, float pixelAspect) = 0;
    virtual void frameAspectRatio(const Loc&, float aspect) = 0;
    virtual void screenWindow(const Loc&, float left, float right, float bottom, float top) = 0;
    virtual void cropWindow(const Loc&, float xmin, float xmax, float ymin, float ymax) = 0;
    virtual void clipping(const Loc&, float hither, float yon) = 0;
    virtual void projection(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void pixelSamples(const Loc&, float xsamples, float ysamples) = 0;
    virtual void pixelFilter(const Loc&, const std::string& name, float xwidth, float ywidth) = 0;
    virtual void exposure(const Loc&, float gain, float gamma) = 0;
    virtual void quantize(const Loc&, const std::string& type, int one, int min, int max,
                          float dither) = 0;
    virtual void display(const Loc&, const std::string& name, const std::string& type,
                         const std::string& mode, const ParamList& params) = 0;
    virtual void displayChannel(const Loc&, const std::string& channel, const ParamList& params) = 0;
    virtual void hider(const Loc&, const std::string& type, const ParamList& params) = 0;
    virtual void shadingRate(const Loc&, float rate) = 0;
    virtual void shadingInterpolation(const Loc&, const std::string& type) = 0;
    virtual void pixelVariance(const Loc&, float variance) = 0;
    virtual void shutter(const Loc&, float open, float close) = 0;
    virtual void depthOfField(const Loc&, float fstop, float focalLength, float focalDistance) = 0;
    virtual void camera(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void imager(const Loc&, const std::string& name, const ParamList& params) = 0;

    // --- transformations
    virtual void identity(const Loc&) = 0;
    virtual void transform(const Loc&, const Matrix16& m) = 0;
    virtual void concatTransform(const Loc&, const Matrix16& m) = 0;
    virtual void translate(const Loc&, float dx, float dy, float dz) = 0;
    virtual void rotate(const Loc&, float angle, float dx, float dy, float dz) = 0;
    virtual void scale(const Loc&, float sx, float sy, float sz) = 0;
    virtual void skew(const Loc&, float angle, float dx1, float dy1, float dz1, float dx2, float dy2,
                      float dz2) = 0;
    virtual void coordinateSystem(const Loc&, const std::string& name) = 0;
    virtual void coordSysTransform(const Loc&, const std::string& name) = 0;

    // --- attributes and shaders
    virtual void color(const Loc&, const V3f& c) = 0;
    virtual void opacity(const Loc&, const V3f& c) = 0;
    virtual void sides(const Loc&, int sides) = 0;
    virtual void orientation(const Loc&, const std::string& orientation) = 0;
    virtual void reverseOrientation(const Loc&) = 0;
    virtual void matte(const Loc&, bool on) = 0;
    virtual void bound(const Loc&, const std::array<float, 6>& bound) = 0;
    virtual void geometricApproximation(const Loc&, const std::string& type, float value) = 0;
    virtual void surface(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void displacement(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void atmosphere(const Loc&, const std::string& name, const ParamList& params) = 0;
    virtual void lightSource(const Loc&, const std::string& name, const Handle& handle,
                             const ParamList& params) = 0;
    virtual void illuminate(const Loc&, const Handle& light, bool on) = 0;

    // --- quadrics
    virtual void sphere(const Loc&, float radius, float zmin, float zmax, float thetamax,
                        const ParamList& params) = 0;
    virtual void cylinder(const Loc&, float radius, float zmin, float zmax, float thetamax,
                          const ParamList& params) = 0;
    virtual void cone(const Loc&, float height, float radius, float thetamax,
                      const ParamList& params) = 0;
    virtual void disk(const Loc&, float height, float radius, float thetamax,
                      const ParamList& params) = 0;
    virtual void torus(const Loc&, float majorRadius, float minorRadius, float phimin, float phimax,
                       float thetamax, const ParamList& params) = 0;
    virtual void paraboloid(const Loc&, float rmax, float zmin, float zmax, float thetamax,
                            const ParamList& params) = 0;
    virtual void hyperboloid(const Loc&, const V3f& point1, const V3f& point2, float thetamax,
                             const ParamList& params) = 0;

    // --- polygons, patches, subdivision, meshes
    virtual void polygon(const Loc&, int nvertices, const ParamList& params) = 0;
    virtual void generalPolygon(const Loc&, const std::vector<int>& nverticesPerLoop,
                                const ParamList& params) = 0;
    virtual void pointsPolygons(const Loc&, const std::vector<int>& nvertices,
                                const std::vector<int>& vertices, const ParamList& params) = 0;
    virtual void pointsGeneralPolygons(const Loc&, const std::vector<int>& nloops,
                                       const std::vector<int>& nvertices,
                                       const std::vector<int>& vertices,
                                       const ParamList& params) = 0;
    virtual void curves(const Loc&, const std::string& type, const std::vector<int>& nvertices,
                        const std::string& wrap, const ParamList& params) = 0;
    virtual void points(const Loc&, int npoints, const ParamList& params) = 0;
    virtual void blobby(const Loc&, int nleaf, const std::vector<int>& code, const std::vector<float>& floats,
                        const std::vector<std::string>& strings, const ParamList& params) = 0;
    virtual void basis(const Loc&, const Basis& ubasis, int ustep, const Basis& vbasis,
                       int vstep) = 0;
    virtual void patch(const Loc&, const std::string& type, const ParamList& params) = 0;
    virtual void patchMesh(const Loc&, const std::string& type, int nu, const std::string& uwrap,
                           int nv, const std::string& vwrap, const ParamList& params) = 0;
    virtual void nuPatch(const Loc&, const NuPatchArgs& args, const ParamList& params) = 0;
    virtual void trimCurve(const Loc&, const TrimCurveArgs& args) = 0;
    virtual void subdivisionMesh(const Loc&, const std::string& scheme,
                                 const std::vector<int>& nvertices, const std::vector<int>& vertices,
                                 const std::vector<std::string>& tags,
                                 const std::vector<int>& nargs, const std::vector<int>& intargs,
                                 const std::vector<float>& floatargs, const ParamList& params) = 0;
    virtual void geometry(const Loc&, const std::string& type, const ParamList& params) = 0;

    // --- instancing, archives, procedurals, motion
    virtual void objectBegin(const Loc&, const Handle& handle) = 0;
    virtual void objectEnd(const Loc&) = 0;
    virtual void objectInstance(const Loc&, const Handle& handle) = 0;
    virtual void readArchive(const Loc&, const std::string& name) = 0;
    virtual void procedural(const Loc&, const std::string& type,
                            const std::vector<std::string>& args, const std::array<float, 6>& bound) = 0;
    virtual void motionBegin(const Loc&, const std::vector<float>& times) = 0;
    virtual void motionEnd(const Loc&) = 0;

    // Called once when the input (top-level file) is exhausted.
    virtual void endOfInput(const Loc&) {}
    // A request inside the current frame failed (batches, docs/animation.md): drop
    // what the frame built and restore the state from before its FrameBegin.
    virtual void abandonFrame(const Loc&) {}
};

}  // namespace inkray::rib

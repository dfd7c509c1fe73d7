// Turns RenderMan primitives into triangle meshes (scene_desc.h), in object space.
// Every function validates its input and throws sceneError with the request's
// location and name on bad counts or indices.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "rib/params.h"
#include "rib/rib_target.h"
#include "scene/scene_desc.h"

namespace inkray::scene {

// Polygons: `nloops[f]` loops per face (1 for simple polygons; the first loop is the
// outline, the others holes), `nverts` vertices per loop, `verts` indices into "P".
// Primvar classes follow RenderMan: constant 1, uniform per face, varying/vertex per
// point, facevarying per face-vertex.
Mesh buildPolygonMesh(const SourceLoc& loc, const std::string& request, const std::vector<int>& nloops,
                      const std::vector<int>& nverts, const std::vector<int>& verts,
                      const rib::ParamList& params);

// Triangulates one planar polygon with holes given as loops of 3-D points; returns
// indices into the concatenated loops. Exposed for tests.
std::vector<uint32_t> triangulatePolygon(const std::vector<std::vector<V3f>>& loops);

enum class Quadric { Sphere, Cylinder, Cone, Disk, Torus, Paraboloid, Hyperboloid };

struct QuadricArgs {
    Quadric kind = Quadric::Sphere;
    float radius = 1, zmin = -1, zmax = 1, thetamax = 360;  // sphere, cylinder, paraboloid (radius=rmax)
    float height = 0;                                       // cone, disk
    float majorRadius = 1, minorRadius = 0.25f, phimin = 0, phimax = 360;  // torus
    V3f point1, point2;                                     // hyperboloid
};

// The most triangles one quadric is tessellated into (whatever the segment count).
constexpr int64_t kMaxQuadricTriangles = 4'000'000;

// `segments` is the number of segments for a full 360-degree turn.
Mesh tessellateQuadric(const SourceLoc& loc, const std::string& request, const QuadricArgs& q,
                       int segments, const rib::ParamList& params);

struct PatchBasis {
    double matrix[4][4];
    int step = 3;
};
PatchBasis basisFromRib(const rib::Basis& b, int step);
// Weights of a cubic segment's four control points at parameter t (T * M).
void cubicWeights(const PatchBasis& b, double t, double w[4]);

// Where the camera is, in the object space of a primitive: Curves without normals
// turn their ribbons, and Points their discs, to face it.
struct ViewInObject {
    bool perspective = true;
    V3f eye{0, 0, 0};  // perspective: the camera's position
    V3f dir{0, 0, 1};  // orthographic: the direction it looks
    V3f toward(const V3f& p) const {
        const V3f d = perspective ? eye - p : -dir;
        const float l = d.length();
        return l > 0 ? d / l : V3f(0, 0, -1);
    }
};

// Curves "linear"/"cubic" (the v basis and step for cubic), as ribbons of their
// "width" (varying) or "constantwidth" facing the camera, or across their "N";
// `samples` points per cubic segment. u runs across a ribbon, v along it. Vertex,
// varying, uniform and constant primitive variables become per-vertex ones.
Mesh tessellateCurves(const SourceLoc& loc, const std::string& type, const std::vector<int>& nvertices,
                      const std::string& wrap, const PatchBasis& vbasis, const ViewInObject& view, int samples,
                      const rib::ParamList& params);
// Points as discs of their "width" (varying) or "constantwidth" facing the camera,
// sidesFor(centre, radius) sides each; a point's primitive variables hold over its disc.
Mesh tessellatePoints(const SourceLoc& loc, const ViewInObject& view,
                      const std::function<int(const V3f&, float)>& sidesFor, const rib::ParamList& params);

// Patch "bilinear"/"bicubic" and PatchMesh. `segments` per patch edge.
Mesh tessellatePatchMesh(const SourceLoc& loc, const std::string& request, const std::string& type,
                         int nu, bool uperiodic, int nv, bool vperiodic, const PatchBasis& ubasis,
                         const PatchBasis& vbasis, int segments, const rib::ParamList& params);

// Adds the primvars of `params` (other than P, Pw and N) of a parametric primitive
// to a mesh, checking RenderMan's counts (1 constant, `uniformItems`, `varyingItems`
// or `vertexItems` values); `interpolate` writes a primvar's value at a mesh vertex
// from its raw values.
void addParametricPrimvars(Mesh& mesh, const SourceLoc& loc, const std::string& request,
                           const rib::ParamList& params, size_t uniformItems, size_t varyingItems,
                           size_t vertexItems,
                           const std::function<void(const rib::Param&, const std::vector<float>&, size_t vertex,
                                                    float* out)>& interpolate);

// Checks that a primvar has `expectedItems` items (sceneError otherwise).
void checkPrimvarCount(const SourceLoc& loc, const std::string& request, const rib::Param& p,
                       size_t expectedItems);

}  // namespace inkray::scene

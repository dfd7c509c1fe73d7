// Non-uniform rational B-splines: NuPatch surfaces and the TrimCurve loops that cut
// them (RISpec 3.2 section 5.5). A patch becomes a triangle mesh whose vertices lie
// on the surface, with exact normals and derivatives from the rational basis; its
// u, v are the knot parameters, so trim loops (given in the same space) apply as is.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "rib/params.h"
#include "rib/rib_target.h"
#include "scene/scene_desc.h"
#include "scene/trim.h"

namespace inkray::scene {

// The order (degree + 1) of one direction of a patch or of a trim curve is at most this.
constexpr int kMaxNurbsOrder = 16;

using rib::NuPatchArgs;
using rib::TrimCurveArgs;

// `segments`: about how many segments the whole patch gets along its longer
// direction (from its size on screen); every curved knot span gets at least 4.
// `trim`: the current trim loops, or null. Triangles wholly trimmed away are left
// out; those a loop crosses are flagged in Mesh::trimTested for the hit test.
// "P" (point) or "Pw" (hpoint: x*w, y*w, z*w, w) holds nu*nv control points;
// primitive variables follow RenderMan's counts for NuPatch.
Mesh tessellateNuPatch(const SourceLoc& loc, const NuPatchArgs& a, int segments,
                       const std::shared_ptr<const TrimRegion>& trim, const rib::ParamList& params);


// Checks the counts and values and samples each loop into a closed polyline.
std::shared_ptr<const TrimRegion> buildTrimRegion(const SourceLoc& loc, const TrimCurveArgs& a, bool keepInside);

// Exposed for tests: the B-spline basis functions of `order` nonzero at t (N[0..order-1]
// for control points span-order+1 .. span) and their derivatives; `span` as found by
// findKnotSpan for n control points.
int findKnotSpan(int n, int order, double t, const std::vector<double>& knots);
void bsplineBasis(int span, double t, int order, const std::vector<double>& knots, double* N, double* dN);

}  // namespace inkray::scene

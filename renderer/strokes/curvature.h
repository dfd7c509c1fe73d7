// Principal curvatures and directions per vertex of a triangle mesh, by
// Rusinkiewicz's per-face tensor fit ("Estimating Curvatures and Their Derivatives
// on Triangle Meshes", 3DPVT 2004): each face's second fundamental form is fitted
// from the normal differences along its edges, re-expressed in each vertex's
// tangent frame and accumulated with Voronoi-area weights. The first brick of the
// object-space streamline pass (docs/strokes.md, issue 5).
#pragma once
#include <cstdint>
#include <vector>

#include "util/math.h"

namespace inkray::strokes {

struct VertexCurvature {
    float k1 = 0, k2 = 0;  // principal curvatures, k1 >= k2 (positive where the surface bends away from N)
    V3f d1, d2;            // unit principal directions (tangent), for k1 and k2
    V3f normal;            // the vertex normal the frame used
};

// `P` vertices, `indices` three per triangle; `N` per-vertex normals (empty: area-
// weighted face normals). Degenerate faces are skipped; a vertex no face reaches
// gets zero curvature and an arbitrary frame.
std::vector<VertexCurvature> vertexCurvatures(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                              const std::vector<V3f>& N = {});

}  // namespace inkray::strokes

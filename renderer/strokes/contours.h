// Feature lines of a triangle mesh, as polylines in object space for the stroke
// pass (docs/strokes.md "Contours"): smooth silhouettes, the zero set of N . V
// interpolated from the vertices over the faces (Hertzmann and Zorin,
// "Illustrating smooth surfaces", 2000), which depend on the eye; and creases
// (edges whose faces meet at more than a dihedral angle) and borders (edges with
// one face, or more than two), which do not.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "strokes/streamlines.h"
#include "util/math.h"

namespace inkray::strokes {

struct FeatureOptions {
    bool creases = true, borders = true;
    float creaseAngle = 30;  // degrees between the two faces' normals
};

// Creases and borders chained into polylines through vertices where exactly two
// feature edges meet (closed loops end where they start). Each point's triangle is
// one the edge to the next point belongs to. Faces whose orientation disagrees
// across an edge (triangle soups) are compared as if they agreed.
std::vector<Streamline> featureEdges(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                     const FeatureOptions& options);

// Smooth silhouettes for an eye at `eye` (perspective) or looking along `viewDir`
// (orthographic, `perspective` false), all in object space. `N` are the vertex
// normals (empty: area-weighted face normals). Each point lies on a mesh edge
// where g = N . (eye - P) changes sign, interpolated linearly; segments are
// chained across the faces into polylines and loops.
std::vector<Streamline> smoothSilhouettes(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                          const std::vector<V3f>& N, const V3f& eye, bool perspective,
                                          const V3f& viewDir);

// Silhouettes of a faceted mesh (one without vertex normals, which RenderMan
// shades flat): the edges between a face turned towards the eye and one turned
// away, chained like featureEdges.
std::vector<Streamline> facetSilhouettes(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                         const V3f& eye, bool perspective, const V3f& viewDir);

// Chains segments (pairs of node ids, each with a triangle) into polylines: from
// every node where a chain cannot go on uniquely (degree other than 2: a border, a
// non-manifold edge), then the closed loops that remain, which end where they
// start. `where(node)` gives a node's position; each point's triangle is its
// segment's.
struct ChainOptions {
    // Nodes in this order (chain starts, then loops); default: by index for the
    // starts, and the loops from the segments in their order.
    const std::vector<uint32_t>* startOrder = nullptr;
    bool mergeRepeats = false;  // a node at the previous point's position adds no point
};
std::vector<Streamline> chainSegments(const std::vector<std::pair<uint32_t, uint32_t>>& segments,
                                      const std::vector<uint32_t>& segmentTriangle, size_t nodes,
                                      const std::function<V3f(uint32_t)>& where, const ChainOptions& options = {});

// Each vertex's first vertex at the same position (exactly; +0 and -0 alike), so
// that tessellation seams and triangle soups (duplicated vertices) join: feature
// lines, silhouettes and sections run across them, and a seam is no border.
std::vector<uint32_t> weldByPosition(const std::vector<V3f>& P);
// `indices` with every vertex replaced by its weldByPosition representative.
std::vector<uint32_t> weldedIndices(const std::vector<V3f>& P, const std::vector<uint32_t>& indices);

// The polyline with points inserted so that no step is longer than `step` (each
// new point in the triangle of the segment it splits).
Streamline resampled(const Streamline& line, float step);

}  // namespace inkray::strokes

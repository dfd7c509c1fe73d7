// Evenly spaced streamlines of a direction field, traced on the mesh itself
// (issue 5): a point walks through the triangles along the field with RK4
// steps, a vertex is inserted at every edge crossing (lines never cut through the
// mesh), and a line stops at a boundary, at a sharp turn (a singularity), or where
// it comes nearer than `stopDistance` to another line. Seeds start beside finished
// lines at `spacing`, then at face centroids (Jobard and Lefer's strategy), so
// lines fill the surface at an even spacing.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "strokes/field.h"

namespace inkray::strokes {

// Triangle adjacency: neighbor[3 t + k] is the triangle across edge k of t (from
// corner k to corner k + 1), or -1 at a boundary or a non-manifold edge.
std::vector<int32_t> triangleNeighbors(const std::vector<uint32_t>& indices);

// Whether every pair of neighbouring triangles runs their shared edge in opposite
// directions (their normals agree); a soup with flipped faces is not.
bool consistentlyOriented(const std::vector<uint32_t>& indices, const std::vector<int32_t>& neighbors);

struct StreamlineOptions {
    float spacing = 0.05f;      // distance between neighbouring lines (object units)
    float stopDistance = 0.8f;  // a line stops this close to another, times `spacing`
    float step = 0.25f;         // integration step, times `spacing`
    float minLength = 3;        // shorter lines are dropped, times `spacing`
    float rotation = 0;         // degrees: the field turned about the normal (cross-hatching layers)
    // Near another line's tip (within a spacing of its end) a growing line may come
    // this much closer (x stopDistance). 1 by default: lower values fill the gaps at
    // tips but put more samples under 0.8 x spacing from their neighbours.
    float tipApproach = 1;
    size_t maxPoints = 4000;    // per line
    // step and minLength are in units of min(spacing, unitCap): the coarse levels of
    // a hierarchy are sampled as finely as a middle one (they are drawn close up too).
    float unitCap = INFINITY;
};

struct Streamline {
    // Its level in a hierarchy (line_cache.h): 0 for the coarsest lines; each level
    // halves the spacing. A single set's lines are all level 0.
    uint32_t level = 0;
    std::vector<V3f> points;
    std::vector<uint32_t> triangles;  // the triangle each point lies in
    std::vector<float> curvature;     // max(|k1|, |k2|) at each point
    std::vector<float> rule;          // contouring layers: the emphasis rules' width at each point, pixels
    bool feature = false;             // a silhouette drawn by a layer of another kind (seen as contours are)
};

// A mesh whose indices point past its vertices, or a spacing that is not a
// positive number, gives no lines.
// `existing` lines (a coarser level of a hierarchy) stay as they are: the new lines
// keep `stopDistance` from them as from each other, and are seeded first a spacing
// beside them (in their order), then at face centroids. Only the new lines come back.
// `neighbors`: triangleNeighbors(indices), when the caller has it (one per level
// of a hierarchy otherwise).
std::vector<Streamline> traceStreamlines(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                         const DirectionField& field, const StreamlineOptions& options = {},
                                         const std::vector<Streamline>& existing = {},
                                         const std::vector<int32_t>* neighbors = nullptr);

}  // namespace inkray::strokes

namespace inkray::strokes {

// Tapering (Zander et al.): at each point of each line, the plane orthogonal to the
// line's local direction; the nearest point where another line crosses it, within
// `reach`. gaps[line][point] is that distance, or `reach` when no line crosses near.
// Only the first `count` lines take part (a hierarchy's coarser levels).
std::vector<std::vector<float>> neighbourGaps(const std::vector<Streamline>& lines, float reach,
                                              size_t count = SIZE_MAX);

}  // namespace inkray::strokes

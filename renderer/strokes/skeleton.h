// The geometric skeleton of a triangle mesh by edge collapse (Deussen et al.,
// "An illustration technique using hardware-based intersections and skeletons",
// GI 1999, section 5.2; issue 13): edges are collapsed shortest first until no
// face with three distinct corners is left, and the edges that lose their last
// face on the way are the skeleton's segments. Section layers with
// `"string planes" "skeleton"` put planes perpendicular to each branch
// (docs/sections.md).
//
// What the paper leaves open, decided here:
//   - a collapse moves the kept vertex to the area-weighted centroid of every
//     original vertex merged into it, so a ring of a tube collapses to the ring's
//     centre, not to a point on the surface;
//   - vertices at the same position are welded first and holes are closed by a fan
//     to their border's centroid, so triangle soups and open meshes collapse like
//     the closed objects they describe (a border would otherwise leave a loop);
//   - the graph is cut into branches at nodes of degree other than two; leaf
//     branches shorter than `minBranch` times the object's size are pruned (the
//     collapse leaves short spurs at bumps), repeatedly;
//   - each branch is resampled and pulled to the centroids of its own sections
//     (the plane through a sample, perpendicular to the branch: the section loop
//     around the sample), then smoothed by Chaikin reverse subdivision into a
//     quadratic B-spline, and its open ends are extended along their tangents to
//     the surface so planes reach the ends of the object.
#pragma once
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "strokes/sections.h"
#include "util/math.h"

namespace inkray::strokes {

struct SkeletonOptions {
    float minBranch = 0.1f;    // leaf branches shorter than this x the bounding box diagonal are pruned
    int contractionSteps = 12;  // mesh contraction before the collapse (0: Deussen's plain collapse)
    size_t contractionVertices = 12000;  // the mesh is decimated to this many vertices for the contraction
    int centring = 3;          // passes that pull branch samples to their sections' centroids
    int smoothing = 2;         // Chaikin reverse-subdivision passes on each branch
    double timeLimitMs = 0;    // > 0: the collapse gives up after this long (`complete` false)
};

struct SkeletonBranch {
    std::vector<V3f> points;  // object space; a closed branch does not repeat its first point
    std::vector<float> radius;  // at each point: the distance to the nearest vertex of the surface
    bool closed = false;
};

// Plane frames along a branch for sections: the point at each arc length and a
// normal that turns no faster than the object is thick (the branch's direction
// averaged over a Gaussian window as wide as the local radius), so that the
// planes of a branch through a fat body do not cross inside it.
std::vector<AxisFrame> branchFrames(const SkeletonBranch& branch, const std::vector<float>& at);

struct Skeleton {
    // The collapse's graph: node positions and segments (before pruning).
    std::vector<V3f> nodes;
    std::vector<std::pair<uint32_t, uint32_t>> segments;
    std::vector<SkeletonBranch> branches;  // pruned, centred, smoothed
    bool complete = true;                  // false: the time limit stopped the collapse
    size_t collapses = 0;
    size_t genus = 0;                      // of the welded, hole-closed surface (loops kept)
    double contractMs = 0, collapseMs = 0, branchMs = 0;
};

// The skeleton of the mesh (`indices`: three per triangle into `P`). Deterministic:
// the same mesh gives the same bits (the collapse is sequential; ties in edge
// length are broken by vertex index). A mesh with no triangles has no branches.
Skeleton meshSkeleton(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                      const SkeletonOptions& options = {});

// Skeletons kept for a render session (the collapse takes about a second on a
// 70k-face mesh; an animation or a --watch session asks for the same one every
// frame): by the mesh's points, indices and the options, the most recently used
// `capacity` kept. Thread-safe; a skeleton asked for by two layers at once is
// computed by each (the same bits).
class SkeletonMemory {
public:
    explicit SkeletonMemory(size_t capacity = 16) : capacity_(capacity) {}
    std::shared_ptr<const Skeleton> skeleton(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                             const SkeletonOptions& options);
    size_t size() const;

private:
    struct Entry {
        std::shared_ptr<const Skeleton> skeleton;
        uint64_t lastUse = 0;
    };
    mutable std::mutex mutex_;
    std::map<uint64_t, Entry> entries_;
    uint64_t clock_ = 0;
    size_t capacity_;
};

// The point of the polyline nearest to `p` (closed: the last point joins the
// first): its distance and its arc length from the first point.
struct Nearest {
    float distance = INFINITY, arc = 0;
};
Nearest nearestOnPolyline(const V3f& p, const std::vector<V3f>& line, bool closed);
inline float distanceToPolyline(const V3f& p, const std::vector<V3f>& line, bool closed) {
    return nearestOnPolyline(p, line, closed).distance;
}

}  // namespace inkray::strokes

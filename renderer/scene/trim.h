// Trim curves (RenderMan's TrimCurve): closed loops in the (u, v) parameter space of
// the NuPatches that follow them in an attribute block. A point of a patch is kept
// where it lies inside an odd number of loops (the even-odd rule, as Aqsis), or,
// with Attribute "trimcurve" "string sense" ["outside"], where it lies inside an
// even number. The loops are polylines sampled from the rational B-spline curves;
// ray hits are tested against them exactly (accel/embree_scene.cpp), so a trimmed
// edge is as sharp as the pixel samples, whatever the tessellation.
#pragma once
#include <cstdint>
#include <vector>

#include "util/math.h"

namespace inkray::scene {

class TrimRegion {
public:
    // Closed polylines (the last point joins the first).
    TrimRegion(std::vector<std::vector<V2f>> loops, bool keepInside);

    // Whether the patch point with parameters (u, v) is kept.
    bool kept(float u, float v) const;
    // For the grid of cells between the sorted cell edges `us` x `vs`, sets
    // crossed[j * (us.size() - 1) + i] to 1 for every cell a loop may pass through
    // (conservative: the cells of each short piece's bounding box).
    void markCrossedCells(const std::vector<double>& us, const std::vector<double>& vs,
                          std::vector<uint8_t>& crossed) const;

    const std::vector<std::vector<V2f>>& loops() const { return loops_; }
    bool keepInside() const { return keepInside_; }

private:
    struct Segment {
        V2f a, b;
    };
    std::vector<std::vector<V2f>> loops_;
    bool keepInside_ = true;
    // Segments bucketed by horizontal band of v, for the crossing count.
    float v0_ = 0, bandHeight_ = 1;
    std::vector<std::vector<Segment>> bands_;
    std::vector<Segment> all_;
};

}  // namespace inkray::scene

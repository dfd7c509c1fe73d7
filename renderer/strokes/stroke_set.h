// The strokes of one frame as plain data, in raster space: what the stroke pass
// (render/passes/stroke_pass.h) produces and the drawing (output/stroke_draw.h) consumes.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "util/math.h"

namespace inkray::strokes {

// One drawn piece, raster coordinates (y down): a solid run (two or more points,
// a full width per point, zero at tips that end inside a segment) or a dot.
struct StrokePiece {
    std::vector<V2f> points;
    std::vector<float> widths;  // pixels, >= 0
    uint32_t layer = 0;         // index into StrokeSet::layers
    bool dot = false;           // one point: a disc of diameter widths[0]
    // Prioritized drawing (Deussen et al.): within a layer, priority 0 is drawn
    // first, then 1, then 2; a piece with a halo first clears `halo` pixels of paper
    // on each side of itself (over the layer's earlier lines), then is drawn.
    uint8_t priority = 0;
    float halo = 0;
};

struct StrokeSetLayer {
    V3f color;
    uint32_t mesh = 0, layer = 0;  // which mesh and which of its layers
};

struct StrokeStats {
    size_t lines = 0, samples = 0, visibleSamples = 0, pieces = 0, dots = 0, rays = 0;
    double fieldMs = 0, streamlinesMs = 0;  // this render's share (0 when cached)
    double evalMs = 0;                      // visibility + shading + pieces
    size_t cachedLayers = 0, tracedLayers = 0;
};

struct StrokeSet {
    int width = 0, height = 0;  // the full raster the points refer to
    V3f background{1, 1, 1};
    std::vector<StrokeSetLayer> layers;
    std::vector<StrokePiece> pieces;  // layer order, then line order
    StrokeStats stats;
    bool empty() const { return pieces.empty(); }
};

}  // namespace inkray::strokes

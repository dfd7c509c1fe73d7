// The pen-and-ink pass, run by the renderer on the filtered image (not by an
// external compositor): outlines from the gradients of the edge buffer (the `edge`
// AOV the shaders write: facing ratio, depth, object) and from creases (the shading
// normal turning by more than the crease angle between neighbouring pixels),
// widened to a pen width and softened a little; paper (a colour, an image, a procedural grain); and the
// beauty composited as paper x hatching x outlines. docs/penink.md.
#pragma once
#include <vector>

#include "scene/scene_desc.h"

namespace inkray::render {

struct PeninkLayers {
    std::vector<float> hatch;    // W*H: ink coverage
    std::vector<float> outline;  // W*H: 0..1
    std::vector<float> paper;    // W*H*3
    std::vector<Diagnostic> warnings;  // for the caller to report (an unreadable paper texture)
};

// `image` is W x H pixels of C floats; the offsets say where Ci (3), alpha (1),
// edge (3), ink (1) and the shading normal N (3; -1: no crease term) are.
// Rewrites Ci and alpha with the composite and returns the layers.
PeninkLayers peninkPass(const scene::PeninkOptions& o, float* image, int W, int H, int C, int ciOffset, int alphaOffset,
                        int edgeOffset, int inkOffset, int normalOffset = -1);

}  // namespace inkray::render

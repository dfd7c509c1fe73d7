// The passes that run on the reconstructed frame, after the tiles are merged, in
// this order: exposure, the pen-and-ink pass, object-space strokes; then the
// output files are assembled from the frame and the layers the passes add. Each
// pass is a function over one FrameBuffer: a new post pass is a new function here
// (or a file beside it) and one call in Renderer::render.
#pragma once
#include <string>
#include <vector>

#include "output/image.h"
#include "render/aov.h"
#include "render/camera.h"
#include "render/passes/penink_pass.h"
#include "render/passes/stroke_pass.h"
#include "scene/scene_desc.h"
#include "strokes/stroke_set.h"

namespace inkray::render {

// The combined AOV buffer of the sampled region: every AOV of the table, pixel
// by pixel (`channels` floats a pixel, AovSpec::offset within one).
struct FrameBuffer {
    float* pixels = nullptr;
    int width = 0, height = 0, channels = 0;
    PixelRange region;  // the raster pixels it covers
    const AovTable* aovs = nullptr;

    // The AOV named `name` (its table index), or -1.
    int aovIndex(const std::string& name) const;
    // The offset of its first channel in a pixel, or -1.
    int aovOffset(const std::string& name) const;
};

// A layer a pass adds to the main output file: `data[pixel * stride]` per pixel of
// the frame buffer. `unlessAov`: left out when the file already has that AOV.
struct ExtraLayer {
    std::string name;
    const float* data = nullptr;
    size_t stride = 1;
    output::ChannelFormat format = output::ChannelFormat::Half;
    int unlessAov = -1;
};

// The tone images the scene's stroke layers read (`tone`, half-toning): for every
// layer's tone source ("Ci", the beauty, or an AOV by name) found in the frame,
// 1 minus its luminance (a float AOV: 1 minus its value), unpremultiplied by
// alpha, 0 where nothing was hit. Taken after exposure and before the pen-and-ink
// composite, so sections half-tone the shading, not the hatching.
std::map<std::string, ToneImage> toneImages(const scene::SceneDesc& scene, const FrameBuffer& frame);

// Exposure on the colour: (gain * Ci) ^ (1 / gamma).
void exposurePass(const scene::Options& options, FrameBuffer& frame);

// The pen-and-ink pass (penink_pass.h) when Option "penink" "composite" is on: it
// rewrites Ci and alpha and returns its layers, and `extras` gets hatch, outline,
// paper (and the edge buffer unless a Display asked for it).
PeninkLayers peninkPostPass(const scene::Options& options, FrameBuffer& frame, std::vector<ExtraLayer>& extras,
                            Diagnostics& diag);

// Object-space strokes, already drawn as a premultiplied RGBA raster of the frame
// (4 floats a pixel), composited into Ci and alpha by Option "strokes"
// "composite"; `extras` gets strokes.RGBA.
void strokesPostPass(const scene::Options& options, const output::FloatBuffer& strokeRaster, FrameBuffer& frame,
                     std::vector<ExtraLayer>& extras);

// One image per output file over `out` (inside the frame's region): its AOVs'
// channels, then (main file only) the extra layers. The common single file with
// every AOV in table order and no extras takes `buffer` as it is.
std::vector<output::Image> assembleOutputs(const scene::Options& options, const FrameBuffer& frame,
                                           output::FloatBuffer&& buffer, const PixelRange& out,
                                           const std::vector<ExtraLayer>& extras);

}  // namespace inkray::render

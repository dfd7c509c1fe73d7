// The renderer: camera rays in 16-wide packets over 16x16-pixel tiles (TBB), hits
// gathered into shading batches, samples reconstructed with the pixel filter into
// every AOV. Deterministic: tiles are independent and merged in a fixed order.
#pragma once
#include <cstdint>
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "output/image.h"
#include "render/aov.h"
#include "scene/scene_desc.h"
#include "shading/shading_points.h"
#include "strokes/stroke_set.h"

namespace inkray::render {

struct Session;

struct RenderSettings {
    int threads = 0;          // 0 = all cores
    int samplesOverride = 0;  // --spp: total samples per pixel (0 = PixelSamples)
    std::string mainOutput;   // -o: replaces the first Display's file name
    // Called with 0..100 as tiles complete (from worker threads, serialized).
    std::function<void(int)> progress;
    // Makes the shading stage for each worker; default: the built-in surface.
    std::function<std::unique_ptr<shading::ShadingStage>()> makeStage;
    // Set from another thread to stop a render early (live sessions): the tiles
    // still to do are skipped and render() returns no images.
    const std::atomic<bool>* cancel = nullptr;
    // What outlives the render: caches and the message sink (render/session.h),
    // owned by the caller. Null: the render makes a session of its own, so nothing
    // it caches or reports is seen by another render.
    Session* session = nullptr;
};

struct RenderStats {
    double buildMs = 0, renderMs = 0;
    uint64_t primaryRays = 0, shadowRays = 0, hits = 0;
    size_t triangles = 0;
    int threads = 1;
    int xsamples = 1, ysamples = 1;
    // Camera samples per sampled pixel (adaptive sampling, PixelVariance: fewer
    // than xsamples x ysamples where the pixel converged).
    double samplesPerPixel = 0;
    int minPixelSamples = 0, maxPixelSamples = 0;
    // Pixels that took footprint samples (one sample per pixel elsewhere).
    uint64_t footprintPixels = 0;
    // Points shaded for the camera: the hits, or fewer where samples share shading
    // (ShadingRate given; centre rays of the shading cells count as primary rays).
    uint64_t shadedPoints = 0;
    strokes::StrokeStats strokes;
};

class Renderer {
public:
    Renderer(const scene::SceneDesc& scene, RenderSettings settings);
    ~Renderer();
    // Renders and returns one image per output file (same order as aovs().files).
    std::vector<output::Image> render(RenderStats* stats = nullptr);
    const AovTable& aovs() const { return aovs_; }
    // The last render's strokes in raster space (for SVG and PDF output).
    const strokes::StrokeSet& strokes() const { return strokes_; }
    // The shader files the last render looked at or read (for watchers).
    const std::vector<std::string>& shaderFiles() const { return shaderFiles_; }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    AovTable aovs_;
    strokes::StrokeSet strokes_;
    std::vector<std::string> shaderFiles_;
};

// A sample's raster coordinate: stratum `stratum` of 1/invStrata in the pixel,
// jittered by u in [0, 1); always inside [pixel, pixel + 1).
float stratumPosition(int pixel, float stratum, float invStrata, float u);

// Total samples -> strata (x, y) as close to square as possible.
void samplesToStrata(int total, int& xs, int& ys);

}  // namespace inkray::render

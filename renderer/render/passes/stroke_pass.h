// The object-space stroke pass (issue 5, docs/strokes.md): for every mesh with
// Attribute "strokes", the cached streamlines of each layer are placed in the
// world, each line vertex gets its symbols (light, rim, facing, curvature, depth,
// spacing, along, gap), the layer's width and density formulas run on them in the
// shading VM, hidden parts are removed by rays through the Embree scene, and the
// visible parts become raster-space pieces with a width per vertex: solid runs
// and stipple dots, ready for the Cairo drawing (output/stroke_draw.h).
#pragma once
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "accel/embree_scene.h"
#include "render/camera.h"
#include "scene/scene_desc.h"
#include "shading/sl_shading.h"
#include "strokes/stroke_set.h"

namespace inkray::render {

using strokes::StrokePiece;
using strokes::StrokeSet;
using strokes::StrokeSetLayer;
using strokes::StrokeStats;

struct Session;
struct CompiledFormula;

// The tone of the shaded frame for the `tone` symbol (half-toning, docs/sections.md):
// per pixel of `region` (raster pixels), 0 for paper to 1 for black: 1 minus the
// luminance of the beauty (unpremultiplied; 0 where nothing was hit), or of
// another AOV by name. Empty: every tone is 0.
struct ToneImage {
    PixelRange region;
    std::vector<float> tone;
    // Bilinear, at a raster position (pixel centres at +0.5), clamped to the region.
    float at(const V2f& raster) const;
};

// Compiled width/density formulas by their text (a Session keeps one across renders).
struct FormulaCache {
    std::mutex mutex;
    std::map<std::string, std::shared_ptr<CompiledFormula>> byKey;
};

// True when some mesh of the scene has stroke layers.
bool sceneHasStrokes(const scene::SceneDesc& scene);

// Runs the pass. `sl` supplies the shader search path and the VM services (the
// renderer's, or null: one is made). Lines and compiled formulas come from and go
// to the session's caches; problems with a layer (a formula that does not compile,
// a missing stroke shader) are reported to its diagnostics as errors, in every
// render, and the layer is skipped.
// `tones`: the frame's tone images by source name ("Ci", or an AOV's name), for the
// layers' `tone` symbol; a name not there gives tone 0.
StrokeSet strokePass(const scene::SceneDesc& scene, const accel::EmbreeScene& embree, const CameraModel& camera,
                     std::shared_ptr<shading::SlScene> sl, int threads, Session& session,
                     const std::map<std::string, ToneImage>* tones = nullptr);

// The source slc compiles for a layer's width and density formulas (public for
// the docs and tests): a surface shader with a varying float parameter per symbol
// and output parameters width and density.
std::string strokeFormulaSource(const std::string& width, const std::string& density);

// Symbol names a formula can use, in parameter order.
const std::vector<std::string>& strokeSymbols();

}  // namespace inkray::render

// A render session: what outlives one render, owned by the command that renders
// (one `render` run, a batch of frames, a --watch/live session, a test) and passed
// down through RenderSettings. Nothing else is process-wide, so two renders see
// each other's caches and messages only when they share a Session.
//
//   diagnostics  messages and their counts (the exit code)
//   shaders      compiled programs by content, last good versions (--watch), textures looked up
//   lines        streamline hierarchies in memory (bounded by points, least recently used out)
//   skeletons    mesh skeletons for section layers with planes "skeleton" (16 most recent)
//   formulas     stroke width/density formulas compiled at render time
//   meshes       mesh files read by Geometry "mesh" (16 most recent)
//   geometry     per-mesh BVHs kept across frames (null: one flat BVH per frame)
#pragma once
#include <memory>

#include "render/passes/stroke_pass.h"
#include "scene/mesh_io.h"
#include "shading/sl_shading.h"
#include "strokes/line_cache.h"
#include "strokes/skeleton.h"
#include "util/diagnostics.h"

namespace inkray::accel {
class GeometryCache;
}

namespace inkray::render {

struct Session {
    Diagnostics diagnostics;
    shading::ShaderMemory shaders;
    strokes::LineMemory lines;
    strokes::SkeletonMemory skeletons;
    FormulaCache formulas;
    scene::MeshFileCache meshes;
    std::shared_ptr<accel::GeometryCache> geometry;
};

}  // namespace inkray::render

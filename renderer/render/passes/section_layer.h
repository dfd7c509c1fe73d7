// Section layers (Attribute "strokes" "string lines" ["sections"]; issue 13,
// docs/sections.md): the curves where a family of planes cuts a mesh, as a line
// hierarchy in the mesh's object space that the stroke pass draws like streamlines
// (symbols, formulas, visibility, level of detail, SVG/PDF).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "scene/scene_desc.h"
#include "strokes/line_cache.h"
#include "strokes/skeleton.h"

namespace inkray::render {

// More planes than this in one layer is an error (a spacing far too small for the object).
constexpr size_t kMaxSectionPlanes = 100000;

// The layer's sections of mesh `m` (object-space points `P`): level 0 planes
// `baseSpacing` apart, each further level halfway between the coarser ones, for
// `levels` levels, polylines resampled to steps of at most L.step times
// min(the level's spacing, unitCap). Planes "skeleton" follow the branches of
// `skeleton` (the mesh's, in object space; each branch its own set of planes).
// Null, with `problem` set, when the layer cannot be drawn (too many planes, no
// skeleton).
std::shared_ptr<const strokes::LineSet> sectionLines(const scene::Mesh& m, const std::vector<V3f>& P,
                                                     const scene::StrokeLayer& L, float baseSpacing,
                                                     uint32_t levels, float unitCap, std::string& problem,
                                                     const strokes::Skeleton* skeleton = nullptr);

// The skeleton options a layer asks for (render time: the collapse gives up after
// a minute).
strokes::SkeletonOptions skeletonOptions(const scene::StrokeLayer& L);

}  // namespace inkray::render

// Perspective contouring (Attribute "strokes" "string lines" ["contouring"];
// issue 14, docs/contouring.md; after "Perspective Contouring in Illustrative
// Visualization"): sections perpendicular to an axis curve, placed and weighted by
// the illustrator's emphasis rules around regions of interest (ROIs), plus the
// object's silhouette, thinner near the ROIs' horizons. The sections are exact mesh
// sections (strokes/sections.h) and are fixed to the object; the rules give each
// line its width (`rule`, pixels), which the layer's width formula draws.
//
// The rules, with d the distance along the axis from a ROI's centre (its internal
// horizon), h its half length and s = roiscale x h:
//   contour width   = horizonwidth x (s - d) / s                   (pixels)
//   contour spacing = horizonspacing x spacing x (s - d) / s       (object units)
//   silhouette      = silhouette x d / h                           (value = s d, scaled
//                                                                   to `silhouette` at the border)
// Lines are placed from the horizon outwards by the paper's steps: new width,
// advance half of it, place the section, advance the other half, new spacing,
// advance by it. Beyond a ROI's border, up to the axis's end or halfway to the
// next ROI, the values at the border are multiplied by the user's function curves
// (x from 0 at the border to 1 at the end of that stretch).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "render/camera.h"
#include "scene/scene_desc.h"
#include "strokes/line_cache.h"

namespace inkray::render {

// A ROI along the axis, in arc length (object units).
struct RoiSpan {
    double lo = 0, hi = 0;            // the ROI
    double outerLo = 0, outerHi = 0;  // the stretches its rules reach beyond it
    bool highlight = false;           // from the ROI curve: its lines are shortened by the curve
    double centre() const { return 0.5 * (lo + hi); }
    double half() const { return 0.5 * (hi - lo); }
};

// The ROIs' stretches for an axis of `length`, from ROIs sorted and apart.
std::vector<RoiSpan> roiSpans(std::vector<RoiSpan> rois, double length);

// One contour line: where along the axis (arc length) and how wide (pixels, with
// the seeded jitter), and which ROI placed it (-1: an axis without ROIs).
struct ContourPlacement {
    double arc = 0;
    float width = 0;
    int roi = -1;
    bool inside = false;  // within the ROI itself (not its outer stretch)
};

// The contour lines for an axis of `length`: `spacing` is the layer's spacing and
// `pixel` the size of a pixel, both in object units. At most `limit` lines.
std::vector<ContourPlacement> contourPlacements(const scene::ContouringRules& rules, const std::vector<RoiSpan>& spans,
                                                double length, double spacing, double pixel, size_t limit = 100000);

// The silhouette's width (pixels) at arc length `arc` along the axis.
float silhouetteWidth(const scene::ContouringRules& rules, const std::vector<RoiSpan>& spans, double length,
                      double arc);

// A function curve ((x, y) pairs, x increasing) at x: linear between its points,
// its end values beyond them; empty: 1.
float functionCurve(const std::vector<float>& curve, float x);

// The layer's lines in the mesh's object space: contour sections with their rule
// widths, and (when the silhouette width is not 0) the silhouettes seen by
// `camera`, each point's width from the nearest axis point. `spacing` and `pixel`
// in object units. Null, with `problem` set, when it cannot be drawn.
std::shared_ptr<const strokes::LineSet> contouringLines(const scene::Mesh& m, const std::vector<V3f>& P,
                                                        const std::vector<V3f>& N, const scene::StrokeLayer& L,
                                                        const CameraModel& camera, double spacing, double pixel,
                                                        std::string& problem);

// The axis a contouring layer draws along, in the mesh's object space: the RIB's
// points smoothed by `axissmoothing` passes of Chaikin reverse subdivision (a
// quadratic B-spline's control points), refined by corner cutting into the curve.
std::vector<V3f> contouringAxis(const scene::Mesh& m, const scene::StrokeLayer& L);

}  // namespace inkray::render

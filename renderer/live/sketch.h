// Sketching on the live page (issue 14, docs/contouring.md "Sketching"): the user
// draws an axis or a ROI curve over the image; the page sends its raster points;
// they are smoothed (three levels of Chaikin reverse subdivision, the paper's
// choice, then corner cutting), cast onto the scene's surfaces, and written into
// the scene's sketch file, "<scene>.sketch.rib" beside it, which the scene reads
// with ReadArchive. The file is plain RIB (anyone can render the scene again) and
// keeps every curve drawn as a "# sketch" line, so the last can be undone.
#pragma once
#include <string>
#include <vector>

#include "scene/scene_desc.h"
#include "util/math.h"

namespace inkray::live {

struct SketchCurve {
    std::string kind;         // "axis" or "roi"
    std::vector<V3f> points;  // world space
};

// "<dir>/<stem>.sketch.rib" for "<dir>/<stem>.rib".
std::string sketchPath(const std::string& scenePath);

// The curves of a sketch file, oldest first (none when it is missing).
std::vector<SketchCurve> readSketches(const std::string& path);

// The sketch file for these curves: their "# sketch" lines, then the RIB that
// sets the newest axis ("point axis") and the newest ROI curve ("point
// roicurve") on the layers of the attribute block that reads it, in world space.
// Written to a temporary file and renamed into place.
void writeSketches(const std::string& path, const std::vector<SketchCurve>& curves);

// The points of a stroke drawn at raster positions `raster` (the frame's full
// resolution, y down), smoothed and cast onto the scene: the hits, in world
// space (a closed stroke, for a ROI, stays closed). Points over nothing are left out.
std::vector<V3f> castStroke(const scene::SceneDesc& scene, const std::vector<V2f>& raster, bool closed);

// The page's request: {"kind": "axis" | "roi", "points": [x0, y0, x1, y1, ...]}.
// False, with `error` set, for anything else.
bool parseSketchRequest(const std::string& body, std::string& kind, std::vector<V2f>& points, std::string& error);

}  // namespace inkray::live

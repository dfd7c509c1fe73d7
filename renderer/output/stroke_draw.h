// Drawing strokes with Cairo: each piece becomes one filled outline (its two
// sides offset by the half width at every vertex, round caps, round joins where
// the line turns, non-zero winding), so the width can change at every vertex, in
// the raster layer as in SVG and PDF (docs/strokes.md).
#pragma once
#include <string>
#include <vector>

#include "output/image.h"
#include "strokes/stroke_set.h"

namespace inkray::output {

// The strokes over the pixels [x0, x0 + w) x [y0, y0 + h) of the frame, antialiased:
// w*h*4 floats, premultiplied RGBA, layers composited in order, each in its colour.
FloatBuffer rasterizeStrokes(const strokes::StrokeSet& set, int x0, int y0, int w, int h);

enum class VectorFormat { Svg, Pdf };

// The strokes as vectors over the background: one path per piece, filled with its
// layer's colour, in pixel units (one pixel = 1 pt in PDF). Written to a temporary
// file renamed into place; throws InkrayError(kExitIO) on failure.
// The same strokes give the same bytes in any process: SVG ids are numbered per
// file and PDF carries no creation date.
void writeStrokeVectors(const strokes::StrokeSet& set, const std::string& path,
                        VectorFormat format);

// Cairo's process-wide surface numbers in an SVG's ids (and the references to
// them) renumbered 1, 2, ... by first appearance.
std::string stableSvgIds(const std::string& svg);

}  // namespace inkray::output

// Streamlines depend only on the mesh (in its own object space) and the layer's
// field and line parameters, so they are cached: in memory for the process (an
// animation, a redraw) and on disk, keyed by a 64-bit content hash, so a new
// camera or frame redoes only visibility, shading and drawing (docs/strokes.md).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "strokes/field.h"
#include "strokes/streamlines.h"

namespace inkray::strokes {

struct LineSet {
    std::vector<Streamline> lines;  // object space
    // neighbourGaps(lines, 2 x spacing): kept with the lines (not on disk).
    std::vector<std::vector<float>> gaps;
    bool closed = false;  // every mesh edge joins two triangles (kept with the lines, not on disk)
    double fieldMs = 0, streamlinesMs = 0;  // streamlines include the gaps
    bool fromCache = false;
};

// The folder of the disk cache: `option` if set ("off" disables: returns ""),
// else $INKRAY_CACHE, else $XDG_CACHE_HOME/inkray, else $HOME/.cache/inkray.
std::string cacheDirectory(const std::string& option);

// The key of a mesh and its parameters.
uint64_t lineKey(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                 const std::vector<V3f>& N, const FieldOptions& fo, const StreamlineOptions& so);

// Lines for the key: from memory, else from `dir` (when not empty; a corrupt or
// foreign file is ignored and rewritten), else computed and stored in both.
// `traced` (optional) is set when this call computed them.
std::shared_ptr<const LineSet> cachedLines(const std::vector<V3f>& P,
                                           const std::vector<uint32_t>& indices,
                                           const std::vector<V3f>& N, const FieldOptions& fo,
                                           const StreamlineOptions& so, const std::string& dir,
                                           bool* traced = nullptr);

// Forgets the in-memory cache (tests, benchmarks measuring cold runs).
void clearLineMemoryCache();

}  // namespace inkray::strokes

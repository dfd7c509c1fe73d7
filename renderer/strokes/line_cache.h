// Streamlines depend only on the mesh (in its own object space) and the layer's
// field and line parameters, so they are cached: in memory for the render session
// (an animation, a redraw: LineMemory) and on disk, keyed by a 64-bit content hash, so a new
// camera or frame redoes only visibility, shading and drawing (docs/strokes.md).
#pragma once
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "strokes/field.h"
#include "strokes/streamlines.h"

namespace inkray::strokes {

// A hierarchy of streamlines (issue 11): level 0 at `baseSpacing`, each further
// level traced between the lines of the coarser ones at half their spacing, so the
// lines of levels 0..l are an evenly spaced set at baseSpacing / 2^l and a finer
// set only adds lines. Drawing fades the finest level in by width (stroke_pass.cpp),
// so a zoom never lays the lines out anew.
// Level kMaxLevels - 1 is the finest a hierarchy gets.
constexpr uint32_t kMaxLevels = 10;

struct LineSet {
    std::vector<Streamline> lines;  // object space, level by level, coarse first
    float baseSpacing = 0;          // level l's spacing is baseSpacing / 2^l
    uint32_t levels = 1;
    // gaps[i]: for each level m from line i's own to levels - 1, n values: the gap
    // (neighbourGaps) among the lines of levels <= m, in units of level m's spacing
    // (at most 2). Kept with the lines, not on disk.
    std::vector<std::vector<float>> gaps;
    bool closed = false;  // every mesh edge joins two consistently oriented triangles (not on disk)
    std::shared_ptr<const DirectionField> field;  // to add levels (memory only)
    double fieldMs = 0, streamlinesMs = 0;  // streamlines include the gaps
    bool fromCache = false;

    float levelSpacing(uint32_t level) const { return std::ldexp(baseSpacing, -int(level)); }
    // The number of lines of levels <= level.
    size_t levelEnd(uint32_t level) const;
    // Line i's gap at point k among the lines of levels <= m (2 where unknown).
    float gap(size_t i, uint32_t m, size_t k) const;
};

// Fills set.gaps for levels from..levels-1 (the tapering's neighbour distances,
// per level among the lines of the levels up to it).
void addLevelGaps(LineSet& set, uint32_t from);

// The folder of the disk cache: `option` if set ("off" disables: returns ""),
// else $INKRAY_CACHE, else $XDG_CACHE_HOME/inkray, else $HOME/.cache/inkray.
std::string cacheDirectory(const std::string& option);

// The key of a mesh and its parameters (so.spacing is level 0's); the number of
// levels is not part of it.
uint64_t lineKey(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                 const std::vector<V3f>& N, const FieldOptions& fo, const StreamlineOptions& so);

// The in-memory cache keeps sets up to this many line points in all (about 20
// bytes a point with its gaps), dropping the least recently used first; the set
// just asked for always stays. 16M points by default.
constexpr size_t kDefaultLineMemoryBudget = size_t(16) << 20;

// Streamline hierarchies in memory, owned by a render Session (so renders share
// lines only when they share a session), with a bound on the points held.
// Thread-safe.
class LineMemory {
public:
    explicit LineMemory(size_t budgetPoints = kDefaultLineMemoryBudget) : budget_(budgetPoints) {}

    // The hierarchy for the key with at least `levels` levels (so.spacing is level
    // 0's): from memory, else from `dir` (when not empty; a corrupt or foreign file is
    // ignored and rewritten), else computed and stored in both. A cached hierarchy with
    // fewer levels gets the missing ones traced on top (the same lines a fresh trace
    // gives), and is stored again. `traced` (optional) is set when this call traced.
    std::shared_ptr<const LineSet> lines(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                         const std::vector<V3f>& N, const FieldOptions& fo,
                                         const StreamlineOptions& so, uint32_t levels, const std::string& dir,
                                         bool* traced = nullptr);
    void clear();
    void setBudget(size_t points);
    size_t points() const;  // held now

private:
    struct Entry {
        std::shared_ptr<const LineSet> set;
        uint64_t lastUse = 0;
        size_t points = 0;
    };
    void evict(uint64_t keep);  // with mutex_ held
    mutable std::mutex mutex_;
    std::map<uint64_t, Entry> entries_;
    uint64_t clock_ = 0;
    size_t points_ = 0, budget_;
};

}  // namespace inkray::strokes

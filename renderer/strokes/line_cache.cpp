#include "strokes/line_cache.h"

#include "strokes/fluid.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>

#include "util/hash.h"

namespace inkray::strokes {

namespace fs = std::filesystem;

size_t LineSet::levelEnd(uint32_t level) const {
    return size_t(std::partition_point(lines.begin(), lines.end(),
                                       [&](const Streamline& l) { return l.level <= level; }) -
                  lines.begin());
}

float LineSet::gap(size_t i, uint32_t m, size_t k) const {
    if (i >= gaps.size() || i >= lines.size()) return 2;
    const uint32_t own = lines[i].level;
    const size_t n = lines[i].points.size(), at = size_t(std::max(m, own) - own) * n + k;
    return k < n && at < gaps[i].size() ? gaps[i][at] : 2.f;
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr char kMagic[8] = {'I', 'N', 'K', 'L', 'I', 'N', 'E', 'S'};
// Part of every key: bump it whenever curvature.cpp, field.cpp or streamlines.cpp
// change the lines they produce, or caches keep serving the old lines.
constexpr uint32_t kFormatVersion = 5;  // 4: levels; 5: fluid fields

size_t pointsOf(const LineSet& s) {
    size_t n = 0;
    for (const Streamline& l : s.lines) n += l.points.size();
    return n;
}

bool readFile(const fs::path& path, uint64_t key, LineSet& out) {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    bool ok = false;
    char magic[8];
    uint32_t version = 0, levels = 0;
    uint64_t fileKey = 0, count = 0;
    float base = 0;
    if (std::fread(magic, 1, 8, f) == 8 && std::memcmp(magic, kMagic, 8) == 0 &&
        std::fread(&version, 4, 1, f) == 1 && version == kFormatVersion &&
        std::fread(&fileKey, 8, 1, f) == 1 && fileKey == key && std::fread(&base, 4, 1, f) == 1 &&
        base > 0 && std::fread(&levels, 4, 1, f) == 1 && levels >= 1 && levels <= kMaxLevels &&
        std::fread(&count, 8, 1, f) == 1 && count < (1u << 26)) {
        ok = true;
        out.baseSpacing = base, out.levels = levels;
        out.lines.resize(size_t(count));
        uint32_t previous = 0;
        for (Streamline& l : out.lines) {
            uint32_t n = 0;
            // Levels come in order, coarse first.
            if (std::fread(&l.level, 4, 1, f) != 1 || l.level < previous || l.level >= levels ||
                std::fread(&n, 4, 1, f) != 1 || n > (1u << 24)) {
                ok = false;
                break;
            }
            previous = l.level;
            l.points.resize(n), l.triangles.resize(n), l.curvature.resize(n);
            if (n && (std::fread(l.points.data(), sizeof(V3f), n, f) != n ||
                      std::fread(l.triangles.data(), 4, n, f) != n ||
                      std::fread(l.curvature.data(), 4, n, f) != n)) {
                ok = false;
                break;
            }
        }
        // Nothing may follow: a longer file is not ours.
        ok = ok && std::fgetc(f) == EOF;
    }
    std::fclose(f);
    if (!ok) out = LineSet();
    return ok;
}

void writeFile(const fs::path& path, uint64_t key, const LineSet& s) {
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    const fs::path tmp =
        path.string() + ".tmp" +
        std::to_string(uint64_t(std::chrono::steady_clock::now().time_since_epoch().count()));
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) return;  // an unwritable cache only costs time
    const uint64_t count = s.lines.size();
    bool ok = std::fwrite(kMagic, 1, 8, f) == 8 && std::fwrite(&kFormatVersion, 4, 1, f) == 1 &&
              std::fwrite(&key, 8, 1, f) == 1 && std::fwrite(&s.baseSpacing, 4, 1, f) == 1 &&
              std::fwrite(&s.levels, 4, 1, f) == 1 && std::fwrite(&count, 8, 1, f) == 1;
    for (const Streamline& l : s.lines) {
        const uint32_t n = uint32_t(l.points.size());
        ok = ok && std::fwrite(&l.level, 4, 1, f) == 1 && std::fwrite(&n, 4, 1, f) == 1;
        if (n)
            ok = ok && l.curvature.size() == n &&
                 std::fwrite(l.points.data(), sizeof(V3f), n, f) == n &&
                 std::fwrite(l.triangles.data(), 4, n, f) == n &&
                 std::fwrite(l.curvature.data(), 4, n, f) == n;
    }
    ok = std::fclose(f) == 0 && ok;
    if (ok) fs::rename(tmp, path, ec);
    if (!ok || ec) fs::remove(tmp, ec);
}

}  // namespace

// The gaps of the levels from `from` on, appended to each line's (in level order).
void addLevelGaps(LineSet& s, uint32_t from) {
    s.gaps.resize(s.lines.size());
    for (uint32_t m = from; m < s.levels; ++m) {
        const float spacing = s.levelSpacing(m);
        const size_t end = s.levelEnd(m);
        const auto g = neighbourGaps(s.lines, 2 * spacing, end);
        for (size_t i = 0; i < end; ++i)
            for (float v : g[i]) s.gaps[i].push_back(std::min(v / spacing, 2.f));
    }
}

std::string cacheDirectory(const std::string& option) {
    if (option == "off") return "";
    if (!option.empty()) return option;
    if (const char* e = std::getenv("INKRAY_CACHE"); e && *e)
        return std::strcmp(e, "off") == 0 ? "" : e;
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
        return (fs::path(x) / "inkray").string();
    if (const char* h = std::getenv("HOME"); h && *h)
        return (fs::path(h) / ".cache" / "inkray").string();
    return "";
}

uint64_t lineKey(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                 const std::vector<V3f>& N, const FieldOptions& fo, const StreamlineOptions& so) {
    Fnv1a h;
    h.value(kFormatVersion);
    h.vec(P), h.vec(indices), h.vec(N);
    h.value(fo.anisotropy), h.value(fo.homogeneity), h.value(fo.fitWeight), h.value(fo.iterations),
        h.value(fo.smoothRadius), h.value(fo.flatCurvature);
    h.value(uint32_t(fo.fluid));
    if (fo.fluid) h.value(fo.gravity.x), h.value(fo.gravity.y), h.value(fo.gravity.z), h.value(fo.fluidSmoothing),
        h.value(fo.fluidSteps);
    h.value(so.spacing), h.value(so.stopDistance), h.value(so.step), h.value(so.minLength),
        h.value(so.rotation), h.value(so.tipApproach), h.value(so.unitCap);
    h.value(uint64_t(so.maxPoints));
    return h.h;
}

// Drops least recently used sets (never `keep`) until the budget holds.
void LineMemory::evict(uint64_t keep) {
    while (points_ > budget_ && entries_.size() > 1) {
        auto oldest = entries_.end();
        for (auto it = entries_.begin(); it != entries_.end(); ++it)
            if (it->first != keep && (oldest == entries_.end() || it->second.lastUse < oldest->second.lastUse))
                oldest = it;
        if (oldest == entries_.end()) return;
        points_ -= oldest->second.points;
        entries_.erase(oldest);
    }
}

std::shared_ptr<const LineSet> LineMemory::lines(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                                 const std::vector<V3f>& N, const FieldOptions& fo,
                                                 const StreamlineOptions& so, uint32_t levels,
                                                 const std::string& dir, bool* traced) {
    if (traced) *traced = false;
    levels = std::clamp<uint32_t>(levels, 1, kMaxLevels);
    const uint64_t key = lineKey(P, indices, N, fo, so);
    std::shared_ptr<const LineSet> have;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        auto it = entries_.find(key);
        if (it != entries_.end()) have = it->second.set, it->second.lastUse = ++clock_;
    }
    if (have && have->levels >= levels) return have;
    auto set = std::make_shared<LineSet>();
    char name[32];
    std::snprintf(name, sizeof name, "%016llx.lines", static_cast<unsigned long long>(key));
    const fs::path file = dir.empty() ? fs::path() : fs::path(dir) / "strokes" / name;
    uint32_t gapsFrom = 0;
    if (have) {
        *set = *have;  // more levels on top of the ones in memory
        set->fromCache = false;
        gapsFrom = set->levels;
    } else if (!dir.empty() && readFile(file, key, *set)) {
        set->fromCache = true;
    } else {
        set->baseSpacing = so.spacing, set->levels = 0;
    }
    // Triangle adjacency: for the tracer's walks and whether the mesh is closed.
    std::vector<int32_t> neighbors;
    if (set->levels < levels || !have) neighbors = triangleNeighbors(indices);
    const bool trace = set->levels < levels;
    Clock::time_point t1;
    if (trace) {
        if (traced) *traced = true;
        const auto t0 = Clock::now();
        if (!set->field) {
            if (fo.fluid) {
                FluidOptions flo;
                flo.gravity = fo.gravity, flo.smoothing = fo.fluidSmoothing, flo.steps = fo.fluidSteps;
                set->field = std::make_shared<DirectionField>(fluidField(P, indices, flo));
            } else {
                set->field = std::make_shared<DirectionField>(curvatureField(P, indices, N, fo));
            }
        }
        t1 = Clock::now();
        if (gapsFrom > set->levels) gapsFrom = set->levels;
        for (uint32_t l = set->levels; l < levels; ++l) {
            StreamlineOptions at = so;
            at.spacing = set->levelSpacing(l);
            for (Streamline& line : traceStreamlines(P, indices, *set->field, at, set->lines, &neighbors)) {
                line.level = l;
                set->lines.push_back(std::move(line));
            }
        }
        set->levels = levels;
        if (!dir.empty()) writeFile(file, key, *set);
        set->fieldMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
    }
    addLevelGaps(*set, gapsFrom);
    if (trace) set->streamlinesMs = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
    if (!have) {
        set->closed = true;
        for (int32_t nb : neighbors) set->closed &= nb >= 0;
        // (A soup's flipped faces are not back faces: it is not culled like a closed mesh.)
        set->closed = set->closed && consistentlyOriented(indices, neighbors);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    Entry& slot = entries_[key];
    if (!slot.set || slot.set->levels < set->levels) {
        points_ -= slot.points;
        slot.points = pointsOf(*set);
        slot.set = std::move(set);
        points_ += slot.points;
    }
    slot.lastUse = ++clock_;
    std::shared_ptr<const LineSet> out = slot.set;
    evict(key);
    return out;
}

void LineMemory::clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.clear();
    points_ = 0;
}

void LineMemory::setBudget(size_t points) {
    std::lock_guard<std::mutex> lock(mutex_);
    budget_ = points;
    evict(0);
}

size_t LineMemory::points() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return points_;
}

}  // namespace inkray::strokes

#include "strokes/line_cache.h"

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

namespace {

using Clock = std::chrono::steady_clock;
constexpr char kMagic[8] = {'I', 'N', 'K', 'L', 'I', 'N', 'E', 'S'};
// Part of every key: bump it whenever curvature.cpp, field.cpp or streamlines.cpp
// change the lines they produce, or caches keep serving the old lines.
constexpr uint32_t kFormatVersion = 3;

std::mutex memoryMutex;
std::map<uint64_t, std::shared_ptr<const LineSet>>& memory() {
    static std::map<uint64_t, std::shared_ptr<const LineSet>> m;
    return m;
}

bool readFile(const fs::path& path, uint64_t key, LineSet& out) {
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    bool ok = false;
    char magic[8];
    uint32_t version = 0;
    uint64_t fileKey = 0, count = 0;
    if (std::fread(magic, 1, 8, f) == 8 && std::memcmp(magic, kMagic, 8) == 0 &&
        std::fread(&version, 4, 1, f) == 1 && version == kFormatVersion &&
        std::fread(&fileKey, 8, 1, f) == 1 && fileKey == key && std::fread(&count, 8, 1, f) == 1 &&
        count < (1u << 26)) {
        ok = true;
        out.lines.resize(size_t(count));
        for (Streamline& l : out.lines) {
            uint32_t n = 0;
            if (std::fread(&n, 4, 1, f) != 1 || n > (1u << 24)) {
                ok = false;
                break;
            }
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
    if (!ok) out.lines.clear();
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
    bool ok = std::fwrite(kMagic, 1, 8, f) == 8 && std::fwrite(&kFormatVersion, 4, 1, f) == 1 &&
              std::fwrite(&key, 8, 1, f) == 1;
    const uint64_t count = s.lines.size();
    ok = ok && std::fwrite(&count, 8, 1, f) == 1;
    for (const Streamline& l : s.lines) {
        const uint32_t n = uint32_t(l.points.size());
        ok = ok && std::fwrite(&n, 4, 1, f) == 1;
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
    h.value(so.spacing), h.value(so.stopDistance), h.value(so.step), h.value(so.minLength),
        h.value(so.rotation), h.value(so.tipApproach);
    h.value(uint64_t(so.maxPoints));
    return h.h;
}

std::shared_ptr<const LineSet> cachedLines(const std::vector<V3f>& P,
                                           const std::vector<uint32_t>& indices,
                                           const std::vector<V3f>& N, const FieldOptions& fo,
                                           const StreamlineOptions& so, const std::string& dir,
                                           bool* traced) {
    if (traced) *traced = false;
    const uint64_t key = lineKey(P, indices, N, fo, so);
    {
        std::lock_guard<std::mutex> lock(memoryMutex);
        auto it = memory().find(key);
        if (it != memory().end()) return it->second;
    }
    auto set = std::make_shared<LineSet>();
    char name[32];
    std::snprintf(name, sizeof name, "%016llx.lines", static_cast<unsigned long long>(key));
    const fs::path file = dir.empty() ? fs::path() : fs::path(dir) / "strokes" / name;
    if (!dir.empty() && readFile(file, key, *set)) {
        set->fromCache = true;
    } else {
        if (traced) *traced = true;
        const auto t0 = std::chrono::steady_clock::now();
        const DirectionField field = curvatureField(P, indices, N, fo);
        const auto t1 = std::chrono::steady_clock::now();
        set->lines = traceStreamlines(P, indices, field, so);
        const auto t2 = std::chrono::steady_clock::now();
        set->fieldMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
        if (!dir.empty()) writeFile(file, key, *set);
        set->gaps = neighbourGaps(set->lines, 2 * so.spacing);
        set->streamlinesMs = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
        (void)t2;
    }
    if (set->fromCache) set->gaps = neighbourGaps(set->lines, 2 * so.spacing);
    set->closed = true;
    for (int32_t nb : triangleNeighbors(indices)) set->closed &= nb >= 0;
    std::lock_guard<std::mutex> lock(memoryMutex);
    return memory().emplace(key, std::move(set)).first->second;
}

void clearLineMemoryCache() {
    std::lock_guard<std::mutex> lock(memoryMutex);
    memory().clear();
}

}  // namespace inkray::strokes

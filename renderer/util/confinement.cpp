#include "util/confinement.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

namespace fs = std::filesystem;

namespace inkray {

const char* const kRootsAdvice = "pass --allow-path with its folder to allow it";

std::vector<std::string> splitPathList(const std::string& list) {
    std::vector<std::string> out;
    for (size_t start = 0; start <= list.size();) {
        size_t c = list.find(':', start);
        if (c == std::string::npos) c = list.size();
        if (c > start) out.push_back(list.substr(start, c - start));
        start = c + 1;
    }
    return out;
}

std::string canonicalPath(const std::string& p) {
    std::error_code ec;
    fs::path a = fs::absolute(fs::path(p), ec);
    if (ec) return p;
    fs::path c = fs::weakly_canonical(a, ec);
    return ec ? a.lexically_normal().string() : c.string();
}

bool isUnderRoot(const std::string& path, const std::string& root) {
    if (root.empty()) return false;
    if (path == root) return true;
    std::string r = root;
    if (r.back() != '/') r += '/';
    return path.compare(0, r.size(), r) == 0;
}

void PathRoots::add(const std::string& dir) {
    const std::string c = canonicalPath(dir);
    if (std::find(dirs.begin(), dirs.end(), c) == dirs.end()) dirs.push_back(c);
}

bool PathRoots::contains(const std::string& path) const {
    const std::string c = canonicalPath(path);
    return std::any_of(dirs.begin(), dirs.end(), [&](const std::string& r) { return isUnderRoot(c, r); });
}

std::string whyWriteRefused(const std::string& name, const PathRoots& allowed) {
    const fs::path p(name);
    if (p.is_relative()) {
        const fs::path n = p.lexically_normal();
        if (n.empty() || *n.begin() != "..") return "";
    }
    if (allowed.contains(name)) return "";
    return p.is_absolute() ? "is an absolute path outside the folders a scene may write (the current folder and "
                             "--allow-path folders)"
                           : "leads out of the current folder";
}

namespace {
bool endsWithNoCase(const std::string& s, const char* suffix) {
    const size_t n = std::char_traits<char>::length(suffix);
    if (s.size() < n) return false;
    for (size_t i = 0; i < n; ++i)
        if (std::tolower(static_cast<unsigned char>(s[s.size() - n + i])) != suffix[i]) return false;
    return true;
}
}  // namespace

bool isRibFileName(const std::string& name) {
    for (const char* e : {".rib", ".rib.gz", ".ribz", ".rib.z"})
        if (endsWithNoCase(name, e)) return true;
    return false;
}

bool isShaderSourceName(const std::string& name) {
    for (const char* e : {".sl", ".h", ".slh", ".sli"})
        if (endsWithNoCase(name, e)) return true;
    return false;
}

}  // namespace inkray

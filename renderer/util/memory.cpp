#include "util/memory.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <sys/resource.h>
#include <unistd.h>

namespace inkray::util {

namespace {

// A "Key:   1234 kB" line of /proc/meminfo (not its first), in bytes; 0 when absent.
uint64_t meminfoField(const std::string& text, const std::string& key) {
    const size_t at = text.find("\n" + key + ":");
    if (at == std::string::npos) return 0;
    return std::strtoull(text.c_str() + at + key.size() + 2, nullptr, 10) * 1024;
}

std::string readSmallFile(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// The headroom under the cgroup v2 limits of this process: the least of
// memory.max - memory.current from its own group up to the root.
uint64_t cgroupHeadroom() {
    uint64_t least = UINT64_MAX;
    std::string line, path;
    std::ifstream cg("/proc/self/cgroup");
    while (std::getline(cg, line))
        if (line.rfind("0::", 0) == 0) path = line.substr(3);
    if (path.empty()) return least;
    for (;;) {
        const std::string dir = "/sys/fs/cgroup" + (path == "/" ? std::string() : path);
        const std::string max = readSmallFile(dir + "/memory.max");
        if (!max.empty() && max.rfind("max", 0) != 0) {
            const uint64_t limit = std::strtoull(max.c_str(), nullptr, 10);
            const uint64_t used = std::strtoull(readSmallFile(dir + "/memory.current").c_str(), nullptr, 10);
            least = std::min(least, limit > used ? limit - used : 0);
        }
        if (path == "/") break;
        const size_t slash = path.rfind('/');
        path = slash == 0 || slash == std::string::npos ? "/" : path.substr(0, slash);
    }
    return least;
}

// The headroom under the address-space limit (ulimit -v), if there is one.
uint64_t addressSpaceHeadroom() {
    rlimit lim{};
    if (getrlimit(RLIMIT_AS, &lim) != 0 || lim.rlim_cur == RLIM_INFINITY) return UINT64_MAX;
    const uint64_t pages = std::strtoull(readSmallFile("/proc/self/statm").c_str(), nullptr, 10);
    const uint64_t mapped = pages * uint64_t(sysconf(_SC_PAGESIZE));
    return uint64_t(lim.rlim_cur) > mapped ? uint64_t(lim.rlim_cur) - mapped : 0;
}

}  // namespace

uint64_t availableMemoryBytes() {
    if (const char* v = std::getenv("INKRAY_MEMORY_AVAILABLE_MB")) {
        char* end = nullptr;
        const unsigned long long mb = std::strtoull(v, &end, 10);
        if (end != v && *end == 0) return uint64_t(mb) << 20;
    }
    const std::string info = readSmallFile("/proc/meminfo");
    uint64_t machine = UINT64_MAX;
    if (!info.empty() && info.find("MemAvailable:") != std::string::npos)
        machine = meminfoField(info, "MemAvailable") + meminfoField(info, "SwapFree");
    return std::min({machine, cgroupHeadroom(), addressSpaceHeadroom()});
}

std::string describeBytes(uint64_t bytes) {
    char text[48];
    if (bytes >= (uint64_t(1) << 30))
        std::snprintf(text, sizeof text, "%.1f GB", double(bytes) / double(uint64_t(1) << 30));
    else
        std::snprintf(text, sizeof text, "%llu MB", (unsigned long long)((bytes + (1 << 20) - 1) >> 20));
    return text;
}

}  // namespace inkray::util

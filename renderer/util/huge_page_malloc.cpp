#include "util/huge_page_malloc.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace inkray::util {

namespace {

constexpr const char* kTunable = "glibc.malloc.hugetlb=1";
// Set for the second start only (and cleared by it), so a glibc that drops
// GLIBC_TUNABLES (secure-execution mode) cannot make the process start forever.
constexpr const char* kRestarted = "INKRAY_MALLOC_RESTARTED";

bool kernelHasHugePages() {
    std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string mode;
    std::getline(in, mode);
    return !mode.empty() && mode.find("[never]") == std::string::npos;
}

}  // namespace

void restartWithHugePageMalloc(char** argv) {
    if (std::getenv(kRestarted)) {
        unsetenv(kRestarted);
        return;
    }
#if defined(__SANITIZE_ADDRESS__)
    return;  // (the sanitizer's allocator replaces glibc's: the tunable would do nothing)
#endif
    if (std::getenv("GLIBC_TUNABLES")) return;
    // A preloaded allocator or tool (valgrind, heaptrack, jemalloc, tbbmalloc_proxy):
    // the tunable would do nothing for it, and a tool that does not follow exec
    // would lose the process.
    if (const char* p = std::getenv("LD_PRELOAD"); p && *p) return;
    if (const char* e = std::getenv("INKRAY_MALLOC_HUGEPAGES"); e && std::strcmp(e, "0") == 0)
        return;
    if (!kernelHasHugePages()) return;
    setenv("GLIBC_TUNABLES", kTunable, 1);
    setenv(kRestarted, "1", 1);
    execv("/proc/self/exe", argv);
    unsetenv("GLIBC_TUNABLES");  // (exec failed: carry on as started)
    unsetenv(kRestarted);
}

bool mallocOnHugePages() {
    const char* t = std::getenv("GLIBC_TUNABLES");
    return t && std::strstr(t, kTunable) != nullptr;
}

}  // namespace inkray::util

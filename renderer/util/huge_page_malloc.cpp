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
    if (std::getenv("GLIBC_TUNABLES")) return;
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

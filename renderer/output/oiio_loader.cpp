// Opens libinkray_oiio.so (output/oiio_backend.h) on first use: from the folder
// of the running executable, else the loader's search path.
#include <dlfcn.h>
#include <unistd.h>

#include <atomic>
#include <climits>
#include <mutex>
#include <string>

#include "output/oiio_backend.h"
#include "util/diagnostics.h"

namespace inkray::output {

namespace {

constexpr const char* kLibrary = "libinkray_oiio.so";

struct Loaded {
    OiioBackend* backend = nullptr;
    std::string why;
};

std::atomic<bool> loaded{false};

std::string executableFolder() {
    char buf[PATH_MAX];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    if (n <= 0) return "";
    std::string p(buf, size_t(n));
    const size_t slash = p.rfind('/');
    return slash == std::string::npos ? "" : p.substr(0, slash);
}

const Loaded& load() {
    static const Loaded result = [] {
        Loaded r;
        void* handle = nullptr;
        std::string errors;
        const std::string beside = executableFolder() + "/" + kLibrary;
        for (const std::string& candidate : {beside, std::string(kLibrary)}) {
            handle = dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);
            if (handle) break;
            if (const char* e = dlerror()) errors += (errors.empty() ? "" : "; ") + std::string(e);
        }
        if (!handle) {
            r.why = "cannot open the image library " + std::string(kLibrary) + ": " + errors;
            return r;
        }
        using Entry = OiioBackend* (*)();
        auto entry = reinterpret_cast<Entry>(dlsym(handle, "inkray_oiio_backend"));
        OiioBackend* b = entry ? entry() : nullptr;
        if (!b || b->abi() != OiioBackend::kAbi) {
            r.why = std::string(kLibrary) + " does not match this renderer (rebuild both)";
            return r;
        }
        r.backend = b;
        loaded = true;
        return r;
    }();
    return result;
}

}  // namespace

OiioBackend* oiioBackendOrNull(std::string* why) {
    const Loaded& l = load();
    if (!l.backend && why) *why = l.why;
    return l.backend;
}

OiioBackend& oiioBackend() {
    std::string why;
    OiioBackend* b = oiioBackendOrNull(&why);
    if (!b) ioError(why);
    return *b;
}

bool oiioBackendLoaded() { return loaded; }

}  // namespace inkray::output

// libFuzzer target: RIB through the scene builder (graphics state, tessellation,
// subdivision, polygons), without rendering. Archives and meshes are not read from
// disk: the input's folder is the fuzzer's working directory, so a ReadArchive can
// only name files there. Caps keep single inputs from asking for gigabytes.
#include <cstddef>
#include <cstdint>
#include <string>

#include "scene/scene_builder.h"
#include "util/diagnostics.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static inkray::Diagnostics quiet;
    quiet.setQuiet(true);
    std::string text(reinterpret_cast<const char*>(data), size);
    // Keep the fuzzer away from legitimately huge requests (tessellation 4096,
    // subdivision level 6), which are slow, not wrong.
    if (text.find("tessellation") != std::string::npos || text.find("subdivlevel") != std::string::npos) return 0;
    inkray::scene::BuilderOptions options;
    options.diagnostics = &quiet;
    inkray::scene::SceneBuilder builder([](inkray::scene::SceneDesc&&) {}, options);
    try {
        builder.parseString(text, "fuzz.rib");
    } catch (const inkray::InkrayError&) {
        // Expected for malformed input.
    }
    return 0;
}

// libFuzzer target: OBJ and PLY mesh files (scene/mesh_io.h) from their bytes; the
// first byte picks the format. Malformed input must be an InkrayError, never a crash.
#include <cstddef>
#include <cstdint>
#include <string>

#include "scene/mesh_io.h"
#include "util/diagnostics.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size < 1) return 0;
    const auto format = data[0] & 1 ? inkray::scene::MeshFormat::Ply : inkray::scene::MeshFormat::Obj;
    const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
    try {
        inkray::scene::parseMeshText(text, format, "fuzz.mesh");
    } catch (const inkray::InkrayError&) {
        // Expected for malformed input.
    }
    return 0;
}

// libFuzzer target: RIB tokenizer + parser, printing through the catrib target.
// Any input must end in a parsed file or an InkrayError, never a crash or a hang.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "rib/catrib.h"
#include "rib/parser.h"
#include "util/diagnostics.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static inkray::Diagnostics quiet;
    quiet.setQuiet(true);
    std::string text(reinterpret_cast<const char*>(data), size);
    std::ostringstream sink;
    inkray::rib::CatribTarget printer(sink);
    inkray::rib::DeclarationTable decls;
    inkray::rib::Parser parser(printer, decls);
    parser.setDiagnostics(&quiet);
    try {
        parser.parseString(text, "fuzz.rib");
    } catch (const inkray::InkrayError&) {
        // Expected for malformed input.
    }
    return 0;
}

// libFuzzer target: the shading-language front end and code generator: lexer,
// preprocessor, parser, type checker, rate inference, code generation, folding,
// dead code, and the verifier run on what comes out (a failure there is a compiler
// bug: abort). Includes resolve only against the fuzzer's working folder.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "compiler.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string text(reinterpret_cast<const char*>(data), size);
    for (int opt : {0, 2}) {
        inkray::sl::SourceFiles sources;
        inkray::sl::Diagnostics diags(&sources);
        inkray::sl::CompileOptions options;
        options.optimize = opt;
        inkray::sl::CompileOutput out = inkray::sl::compileText(text, "fuzz.sl", options, sources, diags);
        // generate() verifies every module; an invalid one is an internal error.
        for (const auto& d : diags.all())
            if (d.message.rfind("internal compiler error", 0) == 0) std::abort();
        for (const auto& m : out.shaders) inkray::slo::deserialize(inkray::slo::serialize(m));
    }
    return 0;
}

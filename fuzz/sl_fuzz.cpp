// libFuzzer target: the shading-language lexer, preprocessor and parser (the type
// checker and code generator join it as they land). Includes resolve only against
// the fuzzer's working folder.
#include <cstddef>
#include <cstdint>
#include <string>

#include "parser.h"
#include "preprocessor.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string text(reinterpret_cast<const char*>(data), size);
    inkray::sl::SourceFiles sources;
    inkray::sl::Diagnostics diags(&sources);
    inkray::sl::Preprocessor pp(sources, diags, {});
    inkray::sl::parse(pp.runText(text, "fuzz.sl"), diags);
    return 0;
}

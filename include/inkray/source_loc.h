// A position in an input file: every RIB token and request, every shading-language
// token and AST node, and the bytecode's line table come from one, so diagnostics
// say `file:line:col` the same way from the tokenizer to the VM. Shared by the
// renderer and the shader compiler (the only header besides the bytecode format).
#pragma once
#include <memory>
#include <string>

namespace inkray {

struct SourceLoc {
    std::shared_ptr<const std::string> file;  // shared: millions of tokens, few files
    int line = 0;
    int column = 0;

    std::string fileName() const { return file ? *file : std::string("<input>"); }
    // "file:line:col", or just "file" for a whole file (line 0: no position).
    std::string str() const {
        if (line <= 0) return fileName();
        return fileName() + ":" + std::to_string(line) + ":" + std::to_string(column);
    }
    static SourceLoc inFile(const std::string& path) {
        SourceLoc l;
        l.file = std::make_shared<const std::string>(path);
        return l;
    }
    // The one diagnostic format: "file:line:col: <severity>: message".
    std::string diagnostic(const char* severity, const std::string& message) const {
        return str() + ": " + severity + ": " + message;
    }
};

}  // namespace inkray

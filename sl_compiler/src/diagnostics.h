// Compiler diagnostics: `file:line:col: error: message`, then the source line and a
// caret, as compilers print them. Errors are collected (panic-mode recovery lets one
// run report several); the compiler exits non-zero when there are any.
#pragma once
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "inkray/source_loc.h"

namespace inkray::sl {

// The renderer's location type (include/inkray/source_loc.h): one type from the
// shader's tokens to the renderer's diagnostics.
using Loc = inkray::SourceLoc;

// The text of every file read, kept so diagnostics can quote the line.
class SourceFiles {
public:
    std::shared_ptr<const std::string> add(const std::string& name, std::string text);
    // Line `line` (1-based) of `file`, without its newline; empty if unknown.
    std::string line(const Loc& loc) const;

private:
    struct File {
        std::shared_ptr<const std::string> name;
        std::string text;
    };
    std::vector<File> files_;
};

enum class Severity { Warning, Error };

struct Diagnostic {
    Severity severity;
    Loc loc;
    std::string message;
};

class Diagnostics {
public:
    explicit Diagnostics(const SourceFiles* sources = nullptr) : sources_(sources) {}
    void error(const Loc& loc, const std::string& message) { add(Severity::Error, loc, message); }
    void warning(const Loc& loc, const std::string& message) { add(Severity::Warning, loc, message); }
    int errorCount() const { return errors_; }
    const std::vector<Diagnostic>& all() const { return list_; }
    // Every diagnostic as "file:line:col: error: message\n  source\n  ^\n".
    void print(std::ostream& out) const;
    // Only the first lines ("file:line:col: error: message"), for tests.
    std::vector<std::string> headlines() const;

private:
    void add(Severity s, const Loc& loc, const std::string& m);
    const SourceFiles* sources_;
    std::vector<Diagnostic> list_;
    int errors_ = 0;
};

}  // namespace inkray::sl

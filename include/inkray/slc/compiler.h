// The shader compiler as the renderer sees it: source in, verified bytecode
// modules out, and the diagnostics. Nothing of the compiler's insides (tokens,
// syntax tree, preprocessor) is visible here; the renderer needs only this header
// and the bytecode format (bytecode.h), as a runtime needs only OSL's OSLCompiler.
#pragma once
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "bytecode.h"
#include "inkray/source_loc.h"

namespace inkray::slc {

struct Options {
    std::vector<std::string> includeDirs;                       // #include folders (-I)
    std::vector<std::string> includeRoots;  // when set, #include reads only inside these folders
    std::vector<std::pair<std::string, std::string>> defines;  // -D NAME=VALUE
    int optimize = 2;           // 0: no folding or dead-code removal; 2: both
    bool caretIsPower = false;  // stroke formulas: `^` is a power of high rank
};

struct Message {
    bool error = false;
    SourceLoc loc;
    std::string text;  // the message alone
};

struct Result {
    bool ok = false;
    std::vector<slo::Module> shaders;  // one per shader in the source
    std::vector<std::string> files;    // every file read, the main one first (watchers)
    std::vector<Message> messages;
    // Every message as "file:line:col: error: message", the source line and a
    // caret under the column, as compilers print them ("" when there are none).
    std::string report;
};

// A source preprocessed (includes and macros expanded), not yet compiled: its
// content key lets a caller find an earlier compile of the same text.
class Preprocessed {
public:
    ~Preprocessed();
    Preprocessed(Preprocessed&&) noexcept;
    Preprocessed& operator=(Preprocessed&&) noexcept;
    // The expanded text, the optimization level, the bytecode version and the files
    // read: equal keys compile to equal modules.
    const std::string& key() const;
    const std::vector<std::string>& files() const;
    // Preprocessor errors (then compile() reports them and fails).
    bool ok() const;

private:
    friend Preprocessed preprocessFile(const std::string&, const Options&);
    friend Result compile(const Preprocessed&);
    struct State;
    explicit Preprocessed(std::unique_ptr<State> s);
    std::unique_ptr<State> state_;
};

Preprocessed preprocessFile(const std::string& path, const Options& options);
Result compile(const Preprocessed& source);
Result compileFile(const std::string& path, const Options& options);
// `name` stands for the file in locations.
Result compileText(const std::string& text, const std::string& name, const Options& options);

// The source line of a diagnostic and a caret under `column` (1-based), as two
// lines without their newline. A line longer than a terminal shows a window
// around the column, with "..." where it is cut (a hostile one-line file would
// otherwise be echoed whole).
std::pair<std::string, std::string> quoteSourceLine(const std::string& line, int column);

}  // namespace inkray::slc

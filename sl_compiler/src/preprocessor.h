// The shading-language preprocessor: #include (quotes: the including file's folder
// first, then -I; angle brackets: -I only), object- and function-like #define with
// # and ##, #undef, #if/#ifdef/#ifndef/#elif/#else/#endif with defined() and
// integer expressions, #error, #warning; #pragma and #line are accepted and ignored.
// Tokens keep their own file:line:col; a macro's tokens take the location of its use.
#pragma once
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "diagnostics.h"
#include "lexer.h"

namespace inkray::sl {

struct PreprocessOptions {
    std::vector<std::string> includeDirs;                       // -I
    // When set, #include reads only files inside these folders (canonical paths
    // compared), so a shader cannot include, and show in an error, any file.
    std::vector<std::string> includeRoots;
    std::vector<std::pair<std::string, std::string>> defines;  // -D NAME=VALUE ("1" without a value)
};

// Whether a file name is a shader source's or header's (.sl, .h, .slh, .sli): only
// those are included, and only their lines are quoted in messages.
bool isShaderSourceName(const std::string& name);

class Preprocessor {
public:
    Preprocessor(SourceFiles& sources, Diagnostics& diags, PreprocessOptions options);

    // Preprocesses a file; errors go to the diagnostics (the result is still usable
    // for further error reporting).
    std::vector<Token> runFile(const std::string& path);
    std::vector<Token> runText(const std::string& text, const std::string& name);

    // Every file read, the main one first (for hot reload to watch).
    const std::vector<std::string>& filesRead() const { return files_; }

private:
    struct Macro {
        bool functionLike = false;
        std::vector<std::string> params;
        std::vector<Token> body;
        Loc loc;
    };
    struct Cond {
        bool active;    // this branch is being emitted
        bool taken;     // some branch of this #if was taken
        bool sawElse;
        bool parentActive;
        Loc loc;
    };
    void process(const std::vector<Token>& toks, const std::string& fileName, int depth, std::vector<Token>& out);
    void directive(const std::vector<Token>& line, const std::string& fileName, int depth, std::vector<Token>& out,
                   std::vector<Cond>& conds);
    void expand(const std::vector<Token>& in, size_t& i, std::set<std::string>& disabled, std::vector<Token>& out,
                const Loc* useLoc);
    void expandAll(const std::vector<Token>& in, std::set<std::string>& disabled, std::vector<Token>& out,
                   const Loc* useLoc);
    long long evalCondition(const std::vector<Token>& line, size_t start);
    // Reads a source file: regular files only, at most kMaxSourceBytes; false with
    // `why` ("" when there is no such file) otherwise.
    bool readFile(const std::string& path, std::string& text, std::string& why);
    bool insideRoots(const std::string& path) const;

    SourceFiles& sources_;
    Diagnostics& diags_;
    PreprocessOptions options_;
    std::map<std::string, Macro> macros_;
    std::vector<std::string> files_;
    std::vector<std::string> includeStack_;
    size_t expandedTokens_ = 0;     // tokens macro expansion has made in this run
    int expandDepth_ = 0;           // expand() calls under way
    Loc topUse_;                    // where the outermost of them is (errors point there)
    bool expansionOverflow_ = false;
};

}  // namespace inkray::sl

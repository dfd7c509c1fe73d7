// The shading-language compiler's entry points: source text in, verified bytecode
// modules (one per shader in the file) out. Front end (lexer, preprocessor, parser)
// then the code generator, which type-checks as it goes (RSL overload rules),
// infers uniform/varying rates, inlines functions, lowers break/continue/return to
// run flags, folds constants and removes dead code (-O2).
#pragma once
#include <string>
#include <vector>

#include "ast.h"
#include "bytecode.h"
#include "diagnostics.h"
#include "preprocessor.h"

namespace inkray::sl {

struct CompileOptions {
    PreprocessOptions preprocess;
    int optimize = 2;  // 0: no folding or dead-code removal; 2: both
    bool caretIsPower = false;  // stroke formulas: `^` is a power of high rank
};

struct CompileOutput {
    std::vector<slo::Module> shaders;
    std::vector<std::string> files;  // every file read (main first), for watchers
    bool ok = false;
};

// Code generation for a parsed program; errors go to `diags`.
std::vector<slo::Module> generate(const Program& program, Diagnostics& diags, int optimize);

CompileOutput compileFile(const std::string& path, const CompileOptions& options, SourceFiles& sources,
                          Diagnostics& diags);
// Parse and generate from already preprocessed tokens (callers that hash the
// preprocessed text to cache compiled shaders).
CompileOutput compileTokens(const std::vector<Token>& tokens, const std::vector<std::string>& files,
                            const CompileOptions& options, Diagnostics& diags);
CompileOutput compileText(const std::string& text, const std::string& name, const CompileOptions& options,
                          SourceFiles& sources, Diagnostics& diags);

}  // namespace inkray::sl

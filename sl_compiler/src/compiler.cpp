#include "compiler.h"

#include "parser.h"

namespace inkray::sl {

CompileOutput compileTokens(const std::vector<Token>& tokens, const std::vector<std::string>& files, const CompileOptions& options,
                            Diagnostics& diags) {
    CompileOutput out;
    out.files = files;
    if (diags.errorCount()) return out;
    Program program = parse(tokens, diags, options.caretIsPower);
    if (diags.errorCount()) return out;
    if (program.shaders.empty()) {
        Loc loc;
        if (!tokens.empty()) loc = tokens.front().loc;
        diags.error(loc, "no shader definition (surface, light, displacement, volume or imager) in the file");
        return out;
    }
    out.shaders = generate(program, diags, options.optimize);
    out.ok = diags.errorCount() == 0;
    return out;
}

CompileOutput compileFile(const std::string& path, const CompileOptions& options, SourceFiles& sources, Diagnostics& diags) {
    Preprocessor pp(sources, diags, options.preprocess);
    std::vector<Token> tokens = pp.runFile(path);
    return compileTokens(tokens, pp.filesRead(), options, diags);
}

CompileOutput compileText(const std::string& text, const std::string& name, const CompileOptions& options, SourceFiles& sources,
                          Diagnostics& diags) {
    Preprocessor pp(sources, diags, options.preprocess);
    std::vector<Token> tokens = pp.runText(text, name);
    return compileTokens(tokens, pp.filesRead(), options, diags);
}

}  // namespace inkray::sl

// include/inkray/slc/compiler.h over the compiler's front end and code generator.
#include "inkray/slc/compiler.h"

#include <sstream>

#include "compiler.h"

namespace inkray::slc {

namespace {

sl::CompileOptions internalOptions(const Options& o) {
    sl::CompileOptions c;
    c.preprocess.includeDirs = o.includeDirs;
    c.preprocess.includeRoots = o.includeRoots;
    c.preprocess.defines = o.defines;
    c.optimize = o.optimize;
    c.caretIsPower = o.caretIsPower;
    return c;
}

Result finish(sl::CompileOutput&& out, const sl::Diagnostics& diags, std::vector<std::string> files) {
    Result r;
    r.ok = out.ok && !diags.errorCount() && !out.shaders.empty();
    r.shaders = std::move(out.shaders);
    r.files = files.empty() ? std::move(out.files) : std::move(files);
    for (const sl::Diagnostic& d : diags.all())
        r.messages.push_back({d.severity == sl::Severity::Error, d.loc, d.message});
    std::ostringstream text;
    diags.print(text);
    r.report = text.str();
    if (!r.report.empty() && r.report.back() == '\n') r.report.pop_back();
    return r;
}

}  // namespace

struct Preprocessed::State {
    Options options;
    sl::SourceFiles sources;
    sl::Diagnostics diags{&sources};
    std::vector<sl::Token> tokens;
    std::vector<std::string> files;
    std::string key;
};

Preprocessed::Preprocessed(std::unique_ptr<State> s) : state_(std::move(s)) {}
Preprocessed::~Preprocessed() = default;
Preprocessed::Preprocessed(Preprocessed&&) noexcept = default;
Preprocessed& Preprocessed::operator=(Preprocessed&&) noexcept = default;
const std::string& Preprocessed::key() const { return state_->key; }
const std::vector<std::string>& Preprocessed::files() const { return state_->files; }
bool Preprocessed::ok() const { return !state_->diags.errorCount(); }

Preprocessed preprocessFile(const std::string& path, const Options& options) {
    auto s = std::make_unique<Preprocessed::State>();
    s->options = options;
    sl::Preprocessor pp(s->sources, s->diags, internalOptions(options).preprocess);
    try {
        s->tokens = pp.runFile(path);
    } catch (const std::bad_alloc&) {
        s->tokens.clear();
        s->diags.error(sl::Loc{}, "out of memory preprocessing '" + path + "'");
    }
    s->files = pp.filesRead();
    s->key = std::to_string(slo::kBytecodeVersion) + ":" + std::to_string(options.optimize) + "\n" +
             sl::spell(s->tokens);
    for (const std::string& f : s->files) s->key += "\n" + f;  // locations name them
    return Preprocessed(std::move(s));
}

Result compile(const Preprocessed& source) {
    Preprocessed::State& s = *source.state_;
    // A preprocessed source compiles once: its diagnostics are its own.
    sl::Diagnostics diags(&s.sources);
    for (const sl::Diagnostic& d : s.diags.all()) {
        if (d.severity == sl::Severity::Error) diags.error(d.loc, d.message);
        else diags.warning(d.loc, d.message);
    }
    sl::CompileOutput out;
    if (!diags.errorCount()) {
        try {
            out = sl::compileTokens(s.tokens, s.files, internalOptions(s.options), diags);
        } catch (const std::bad_alloc&) {
            out = sl::CompileOutput();
            diags.error(sl::Loc{}, "out of memory compiling '" + (s.files.empty() ? std::string("the shader") : s.files[0]) + "'");
        }
    }
    return finish(std::move(out), diags, s.files);
}

Result compileFile(const std::string& path, const Options& options) {
    return compile(preprocessFile(path, options));
}

std::pair<std::string, std::string> quoteSourceLine(const std::string& line, int column) {
    constexpr size_t kWidth = 160, kBefore = 70;
    size_t col = size_t(std::max(1, column)) - 1;
    std::string shown = line, prefix;
    if (line.size() > kWidth) {
        const size_t start = col > kBefore ? col - kBefore : 0;
        shown = line.substr(start, kWidth);
        if (start > 0) prefix = "...", col = col - start + 3;
        if (start + kWidth < line.size()) shown += "...";
        shown = prefix + shown;
    }
    std::string caret;
    for (size_t c = 0; c < col; ++c) caret += c < shown.size() && shown[c] == '\t' ? '\t' : ' ';
    return {shown, caret + "^"};
}

Result compileText(const std::string& text, const std::string& name, const Options& options) {
    sl::SourceFiles sources;
    sl::Diagnostics diags(&sources);
    sl::CompileOutput out;
    try {
        out = sl::compileText(text, name, internalOptions(options), sources, diags);
    } catch (const std::bad_alloc&) {
        out = sl::CompileOutput();
        diags.error(sl::Loc{}, "out of memory compiling '" + name + "'");
    }
    return finish(std::move(out), diags, {});
}

}  // namespace inkray::slc

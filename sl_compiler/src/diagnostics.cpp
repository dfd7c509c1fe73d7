#include "diagnostics.h"
#include "preprocessor.h"

#include "inkray/slc/compiler.h"

namespace inkray::sl {

std::shared_ptr<const std::string> SourceFiles::add(const std::string& name, std::string text) {
    auto n = std::make_shared<const std::string>(name);
    files_.push_back({n, std::move(text)});
    return n;
}

std::string SourceFiles::line(const Loc& loc) const {
    for (const File& f : files_) {
        if (f.name != loc.file) continue;
        size_t start = 0;
        for (int l = 1; l < loc.line; ++l) {
            start = f.text.find('\n', start);
            if (start == std::string::npos) return "";
            ++start;
        }
        size_t end = f.text.find('\n', start);
        return f.text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    }
    return "";
}

void Diagnostics::add(Severity s, const Loc& loc, const std::string& m) {
    list_.push_back({s, loc, m});
    if (s == Severity::Error) ++errors_;
}

std::vector<std::string> Diagnostics::headlines() const {
    std::vector<std::string> out;
    for (const Diagnostic& d : list_)
        out.push_back(d.loc.diagnostic(d.severity == Severity::Error ? "error" : "warning", d.message));
    return out;
}

void Diagnostics::print(std::ostream& out) const {
    std::vector<std::string> heads = headlines();
    for (size_t i = 0; i < list_.size(); ++i) {
        out << heads[i] << "\n";
        if (!sources_) continue;
        // A file that is not a shader source (one given to slc by mistake) is
        // named, never shown.
        const std::string file = list_[i].loc.fileName();
        if (!file.empty() && file[0] != '<' && !isShaderSourceName(file)) continue;
        std::string src = sources_->line(list_[i].loc);
        if (src.empty()) continue;
        const auto [shown, caret] = slc::quoteSourceLine(src, list_[i].loc.column);
        out << "  " << shown << "\n  " << caret << "\n";
    }
}

}  // namespace inkray::sl

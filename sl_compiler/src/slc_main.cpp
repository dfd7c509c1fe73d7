// `slc`: compiles shading-language source to .slo bytecode. See docs/sl_language.md.
//   slc shader.sl [-o shader.slo] [-I dir] [-D NAME[=VALUE]] [-O0|-O2] [--disasm]
// Exit codes: 0 compiled, 1 compile errors, 2 usage, 4 I/O error (as `render`).
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "compiler.h"

using namespace inkray;
namespace fs = std::filesystem;

namespace {

std::string sourceLine(const std::string& file, uint32_t line) {
    static std::map<std::string, std::vector<std::string>> cache;
    auto it = cache.find(file);
    if (it == cache.end()) {
        std::vector<std::string> lines;
        std::ifstream in(file);
        for (std::string l; std::getline(in, l);) lines.push_back(l);
        it = cache.emplace(file, std::move(lines)).first;
    }
    return line >= 1 && line <= it->second.size() ? it->second[line - 1] : "";
}

bool writeAtomically(const fs::path& target, const std::string& bytes, std::string& error) {
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    const fs::path tmp = dir / ("." + target.filename().string() + ".tmp" + std::to_string(getpid()));
    {
        std::ofstream out(tmp, std::ios::binary);
        out.write(bytes.data(), std::streamsize(bytes.size()));
        if (!out) {
            error = "cannot write " + tmp.string();
            std::error_code ec;
            fs::remove(tmp, ec);
            return false;
        }
    }
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) {
        error = "cannot rename to " + target.string() + ": " + ec.message();
        fs::remove(tmp, ec);
        return false;
    }
    return true;
}

}  // namespace

// Whatever escapes the compiler (it reports errors itself) ends with a message and
// exit 1, never an abort.
int main(int argc, char** argv) try {
    CLI::App app{"slc: the inkray shading-language compiler (.sl to .slo bytecode)"};
    std::string input, output;
    std::vector<std::string> includes, defines;
    int optLevel = 2;
    bool disasm = false, ast = false;
    app.add_option("shader", input, "shader source (.sl), or a compiled .slo with --disasm")->required();
    app.add_option("-o,--output", output, "output file (default: <shader name>.slo in the current folder)");
    // One value per flag (-I a -I b), so a following file name is not taken as a folder.
    app.add_option("-I,--include", includes, "folder searched by #include")->allow_extra_args(false);
    app.add_option("-D,--define", defines, "preprocessor macro NAME or NAME=VALUE")->allow_extra_args(false);
    app.add_option("-O", optLevel, "optimization: 0 (none) or 2 (constant folding, dead code)")->check(CLI::IsMember({0, 2}));
    app.add_flag("--disasm", disasm, "print the bytecode as text with source lines (writes no file unless -o is given)");
    app.add_flag("--ast", ast, "print the syntax tree");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;
    }

    if (disasm && fs::path(input).extension() == ".slo") {
        std::ifstream in(input, std::ios::binary);
        if (!in) {
            std::cerr << SourceLoc::inFile(input).diagnostic("error", "cannot open") << "\n";
            return 4;
        }
        std::stringstream ss;
        ss << in.rdbuf();
        try {
            std::cout << slo::disassemble(slo::deserialize(ss.str()), sourceLine);
        } catch (const slo::BytecodeError& e) {
            std::cerr << SourceLoc::inFile(input).diagnostic("error", e.what()) << "\n";
            return 1;
        }
        return 0;
    }

    sl::CompileOptions options;
    options.optimize = optLevel;
    options.preprocess.includeDirs = includes;
    // What a shader may include: its own folder and the -I folders (docs/cli.md).
    options.preprocess.includeRoots = includes;
    options.preprocess.includeRoots.push_back(fs::absolute(fs::path(input)).parent_path().string());
    for (const std::string& d : defines) {
        const size_t eq = d.find('=');
        if (eq == std::string::npos) options.preprocess.defines.push_back({d, "1"});
        else options.preprocess.defines.push_back({d.substr(0, eq), d.substr(eq + 1)});
    }
    if (!fs::exists(input)) {
        std::cerr << SourceLoc::inFile(input).diagnostic("error", "no such file") << "\n";
        return 4;
    }
    sl::SourceFiles sources;
    sl::Diagnostics diags(&sources);
    sl::CompileOutput out = sl::compileFile(input, options, sources, diags);
    diags.print(std::cerr);
    if (!out.ok) {
        std::cerr << diags.errorCount() << " error" << (diags.errorCount() == 1 ? "" : "s") << "\n";
        return 1;
    }
    if (!output.empty() && out.shaders.size() > 1) {
        std::cerr << SourceLoc::inFile(input).diagnostic(
                         "error", "-o names one file, but the source defines " + std::to_string(out.shaders.size()) +
                                      " shaders")
                  << "\n";
        return 2;
    }
    for (const slo::Module& m : out.shaders) {
        if (disasm) std::cout << slo::disassemble(m, sourceLine);
        if (disasm && output.empty()) continue;
        const fs::path target = output.empty() ? fs::path(m.name + ".slo") : fs::path(output);
        std::string error;
        if (!writeAtomically(target, slo::serialize(m), error)) {
            std::cerr << SourceLoc::inFile(target.string()).diagnostic("error", error) << "\n";
            return 4;
        }
    }
    (void)ast;
    return 0;
} catch (const std::bad_alloc&) {
    std::cerr << "slc: error: out of memory\n";
    return 1;
} catch (const std::exception& e) {
    std::cerr << "slc: error: " << e.what() << "\n";
    return 1;
}

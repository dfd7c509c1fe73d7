// Every benchmark's command line, through CLI11: --runs and the benchmark's own
// options. --help prints the usage (exit 0), a bad or unknown argument is an error
// with the usage hint (exit 2), and main's errors are reported by guardedMain
// (exit 1), never left to terminate().
#pragma once
#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

namespace inkray::bench {

class Cli {
public:
    Cli(const std::string& name, const std::string& description, int defaultRuns = 5)
        : app_(description, name), runs_(defaultRuns) {
        app_.add_option("--runs", runs_, "how many runs (medians are printed)")->check(CLI::PositiveNumber);
    }
    CLI::App& app() { return app_; }
    void parse(int argc, char** argv) {
        try {
            app_.parse(argc, argv);
        } catch (const CLI::ParseError& e) {
            std::exit(app_.exit(e) == 0 ? 0 : 2);
        }
    }
    int runs() const { return runs_; }

private:
    CLI::App app_;
    int runs_;
};

// A benchmark's errors (a missing scene, a bad formula): the message, exit 1.
inline int reportError(const char* name, const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name, e.what());
    return 1;
}

}  // namespace inkray::bench

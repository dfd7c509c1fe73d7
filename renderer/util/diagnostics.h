// Error reporting shared by every parser and the renderer.
//
// Fatal problems throw InkrayError carrying the documented process exit code; the
// command line prints them as `file:line:col: error: message`. Warnings go through
// Diagnostics::warning and never contain the word "error" in their prefix.
#pragma once
#include <atomic>
#include <cstdio>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>

#include "inkray/source_loc.h"

namespace inkray {

// Process exit codes, documented in docs/cli.md.
enum ExitCode : int {
    kExitOk = 0,
    kExitRenderedWithErrors = 1,
    kExitUsage = 2,
    kExitInvalidScene = 3,
    kExitIO = 4,
};

class InkrayError : public std::runtime_error {
public:
    InkrayError(ExitCode code, const SourceLoc& loc, const std::string& message)
        : std::runtime_error(message), code_(code), loc_(loc), hasLoc_(true) {}
    InkrayError(ExitCode code, const std::string& message)
        : std::runtime_error(message), code_(code) {}

    ExitCode code() const { return code_; }
    bool hasLoc() const { return hasLoc_; }
    const SourceLoc& loc() const { return loc_; }
    // The full one-line diagnostic: "file:line:col: error: message".
    std::string formatted() const;

private:
    ExitCode code_;
    SourceLoc loc_;
    bool hasLoc_ = false;
};

// Shorthands for the common cases.
[[noreturn]] void sceneError(const SourceLoc& loc, const std::string& message);
[[noreturn]] void ioError(const std::string& message);

// One message found by code that reports later (collect, then print): a mesh's
// builder, for one.
struct Diagnostic {
    SourceLoc loc;
    std::string message;
    bool error = false;
};

// Thread-safe message sink: counts errors and warnings, prints them (repeated
// identical lines once). Each render Session owns one (render/session.h), and a
// parser or builder made without one has its own, so two renders in one process
// never share counts, listeners or repeat suppression.
class Diagnostics {
public:
    Diagnostics() = default;
    Diagnostics(const Diagnostics&) = delete;
    Diagnostics& operator=(const Diagnostics&) = delete;

    void warning(const SourceLoc& loc, const std::string& message);
    void warning(const std::string& message);
    // A non-fatal error: the render goes on, exit code becomes 1.
    void error(const SourceLoc& loc, const std::string& message);
    void error(const std::string& message);
    // Lines already formatted by another tool (the shader compiler's diagnostics),
    // counted as an error or a warning.
    void formatted(const std::string& lines, bool isError);
    // A collected message; one without a file is printed without a location.
    void report(const Diagnostic& d) {
        if (!d.loc.file) d.error ? error(d.message) : warning(d.message);
        else d.error ? error(d.loc, d.message) : warning(d.loc, d.message);
    }

    int warningCount() const { return warnings_.load(); }
    int errorCount() const { return errors_.load(); }
    void setQuiet(bool q) { quiet_ = q; }
    void reset() { warnings_ = 0; errors_ = 0; }
    // Where messages go (stderr by default); tests redirect it.
    void setStream(FILE* f) { stream_ = f; }
    // Also hands every message to `l` (live sessions show them on the preview page);
    // empty: none. Not filtered by quiet or repeats.
    void setListener(std::function<void(const std::string& text, bool isError)> l) {
        std::lock_guard<std::mutex> lock(mutex_);
        listener_ = std::move(l);
    }
    // Forget the last line, so a repeat of it (in the next re-render) prints again.
    void forgetRepeats() {
        std::lock_guard<std::mutex> lock(mutex_);
        last_.clear();
    }

private:
    void emit(const std::string& line, bool isError = false);
    std::function<void(const std::string&, bool)> listener_;
    std::mutex mutex_;
    std::atomic<int> warnings_{0};
    std::atomic<int> errors_{0};
    bool quiet_ = false;
    FILE* stream_ = stderr;
    std::string last_;
};


}  // namespace inkray

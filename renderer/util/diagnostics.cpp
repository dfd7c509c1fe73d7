#include "util/diagnostics.h"

namespace inkray {

std::string InkrayError::formatted() const {
    if (hasLoc_) return loc_.diagnostic("error", what());
    return std::string("error: ") + what();
}

void sceneError(const SourceLoc& loc, const std::string& message) {
    throw InkrayError(kExitInvalidScene, loc, message);
}

void ioError(const std::string& message) { throw InkrayError(kExitIO, message); }

void Diagnostics::emit(const std::string& line, bool isError) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (listener_) listener_(line, isError);
    if (quiet_ || line == last_) return;
    last_ = line;
    std::fprintf(stream_, "%s\n", line.c_str());
    std::fflush(stream_);
}

void Diagnostics::warning(const SourceLoc& loc, const std::string& message) {
    ++warnings_;
    emit(loc.diagnostic("warning", message));
}

void Diagnostics::warning(const std::string& message) {
    ++warnings_;
    emit("warning: " + message);
}

void Diagnostics::formatted(const std::string& lines, bool isError) {
    if (isError) ++errors_;
    else ++warnings_;
    if (!isError && quiet_) return;
    emit(lines, isError);
}

void Diagnostics::error(const SourceLoc& loc, const std::string& message) {
    ++errors_;
    emit(loc.diagnostic("error", message), true);
}

void Diagnostics::error(const std::string& message) {
    ++errors_;
    emit("error: " + message, true);
}

}  // namespace inkray

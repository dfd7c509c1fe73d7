// Input files are read only when they are regular files: a device (/dev/zero), a
// FIFO or a folder named as a scene, archive, mesh, shader or texture would hang
// the reader or never end.
#pragma once
#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace inkray {

// "" when `path` is a regular file (after symlinks), else why it is not read:
// "no such file", "is not a regular file", or the OS error.
inline std::string whyNotARegularFile(const std::string& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return errno == ENOENT ? std::string("no such file") : std::strerror(errno);
    if (!S_ISREG(st.st_mode)) return "is not a regular file";
    return "";
}

}  // namespace inkray

// Output files appear whole or not at all. The bytes go to a temporary beside the
// target (".NAME.tmpPID.EXT", keeping the extension), written with every write
// checked, fsync'd and closed, then renamed into place. A failure (a full disk, a
// quota, an I/O error) removes the temporary and raises an I/O error (exit 4)
// naming the file and the OS's reason; an older good file of that name survives.
//
// SIGINT, SIGTERM and SIGHUP (Ctrl-C, Slurm's scancel and time limit) remove the
// temporaries being written and end the process with 128 + the signal; a later run
// removes the temporaries of processes that no longer exist.
#pragma once
#include <cstddef>
#include <string>

namespace inkray::util {

void writeFileAtomically(const std::string& target, const void* data, size_t size);
inline void writeFileAtomically(const std::string& target, const std::string& bytes) {
    writeFileAtomically(target, bytes.data(), bytes.size());
}

// The temporary name writeFileAtomically uses for `target` in this process.
std::string temporaryNameFor(const std::string& target);

// Removes the temporaries (".NAME.tmpPID.EXT") in `folder` whose process is gone;
// writeFileAtomically does it once per folder and process. Returns how many.
int removeStaleTemporaries(const std::string& folder);

// Installs the SIGINT/SIGTERM/SIGHUP handler described above (once; batch renders).
void installSignalCleanup();

}  // namespace inkray::util

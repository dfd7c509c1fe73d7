// How much memory a render may still take, so that a frame too large for the
// machine fails with an error before it allocates, instead of being killed by the
// kernel's out-of-memory killer part way through (Linux overcommits: a 14 GB
// buffer is granted and only fails when its pages are touched).
#pragma once
#include <cstdint>
#include <string>

namespace inkray::util {

// The bytes this process can still use: the smaller of the machine's MemAvailable
// plus free swap (/proc/meminfo), the headroom under every memory.max of the
// process's cgroup (v2) and its parents, and that under its address-space limit
// (ulimit -v). INKRAY_MEMORY_AVAILABLE_MB, when set to a
// number, is taken instead (a share of a farm node; tests). UINT64_MAX when unknown.
uint64_t availableMemoryBytes();

// "512 MB", "37.2 GB": a size for messages.
std::string describeBytes(uint64_t bytes);

}  // namespace inkray::util

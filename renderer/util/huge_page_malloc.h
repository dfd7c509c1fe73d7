// glibc's malloc on transparent huge pages for the render process (docs/cli.md
// "Memory and speed"). On a virtual machine the first touch of each fresh 4 KB
// page can cost microseconds; a render allocates and frees many mid-sized arrays
// (mesh, field, lines, gaps) that glibc hands back fresh. The setting is a glibc
// tunable, read only when a process starts, so the process starts itself again.
#pragma once

namespace inkray::util {

// Execs this program again, with the same arguments, with
// GLIBC_TUNABLES=glibc.malloc.hugetlb=1, once. Returns (doing nothing) when this is
// already that second start, when GLIBC_TUNABLES is set by the user (theirs is
// kept), when INKRAY_MALLOC_HUGEPAGES=0, when LD_PRELOAD is set (a preloaded
// allocator or tool), in AddressSanitizer builds, when the kernel has transparent
// huge pages off, or when the exec fails. Call it before anything has been read or
// started: it must be the first thing the process does that matters.
void restartWithHugePageMalloc(char** argv);

// Whether this process's malloc was asked for huge pages (for --stats).
bool mallocOnHugePages();

}  // namespace inkray::util

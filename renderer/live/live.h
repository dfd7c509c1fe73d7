// Live sessions (issue 6, docs/live.md): `render --watch scene.rib` renders, then
// watches the RIB, its archives, meshes, every shader it used and their #includes
// (inotify on their folders, so editors that save by rename are seen), and renders
// again after a change: a quarter-resolution pass first, then the full frame, each
// written atomically. A shader that stops compiling keeps its last good bytecode
// and its error is printed (file:line:col) and shown. `--serve PORT` adds a page on
// http://127.0.0.1:PORT/ with the latest image, progress and errors, updated by
// server-sent events. Ctrl-C (SIGINT/SIGTERM) stops it cleanly.
#pragma once
#include <string>

#include "render/job.h"
#include "render/session.h"

namespace inkray::live {

struct LiveOptions {
    render::JobOptions job;  // the first frame of the file is rendered with these
    int port = 0;            // --serve: 0 = no page
    int debounceMs = 150;    // quiet time after the last change before re-rendering
    int previewDivisor = 4;  // the fast pass renders at 1 / this resolution, 1 sample
    int maxRenders = 0;      // stop after this many full renders (tests); 0 = until a signal
};

// Runs until SIGINT/SIGTERM (or maxRenders); returns the exit code (0 after a
// clean stop; usage and I/O errors before the first render as usual).
int runLive(const std::string& scenePath, const LiveOptions& options, render::Session& session);

}  // namespace inkray::live

// A render job: parse a RIB file, render every frame it contains, write every
// output. Shared by the `render` command, the tests and the benchmarks.
#pragma once
#include <string>
#include <vector>

#include "render/renderer.h"

namespace inkray::render {

struct Session;

struct JobOptions {
    int threads = 0;
    int samples = 0;                 // --spp
    int xres = 0, yres = 0;          // --res
    bool cropSet = false;            // --crop
    float crop[4] = {0, 1, 0, 1};
    bool seedSet = false;
    uint64_t seed = 0;
    std::string output;              // -o
    std::string preview;             // --preview: 8-bit display-transformed copy of the main image
    std::string ocioConfig;          // --ocio
    bool progress = false;           // R90000 lines on stdout
    bool stampTime = false;          // --stamp-time: the render time in the images' metadata
    bool allowProcedurals = false;   // Procedural "RunProgram"
    std::vector<std::string> extraRoots;
    std::string svg, pdf;            // --svg, --pdf: the strokes as vectors
    std::string frames;              // --frames: which FrameBegin blocks to render ("" = all)
    bool skipExisting = false;       // --skip-existing / --recover
    bool failFast = false;           // --fail-fast: the first failed frame stops the batch
    bool bvhCache = false;           // --bvh-cache: keep BVHs of unchanged meshes across frames
};

struct FrameReport {
    int frame = 0;
    bool numbered = false;  // from a FrameBegin block
    enum class Status { Rendered, Skipped, Failed } status = Status::Rendered;
    std::string error;      // when failed
    RenderStats stats;
    double ms = 0;
    std::vector<std::string> files;
};

struct JobReport {
    std::vector<FrameReport> frames;
    double totalMs = 0;
    int failed = 0, skipped = 0;
};

// Frame names, frame selection and the per-frame output of batches:
// docs/animation.md. Frames that fail are reported and the batch goes on
// (JobReport::failed) unless options.failFast.

// The command line's overrides of a built frame: --res, --crop, --seed, and the
// frame number put into every Display name (####, @@@@, %04d). Shared by batches
// and live sessions.
void applyOverrides(const JobOptions& options, scene::SceneDesc& frame);

// The process-wide thread counts of the libraries under a render (Embree's device,
// OpenEXR's writer pool) from -t; before the first frame. Shared by batches and
// live sessions.
void applyThreadCount(int threads);

// Runs the job. Throws InkrayError (exit codes in util/diagnostics.h) on failure.
// Parsing, caches and messages go through `session` (one for the whole batch).
JobReport runJob(const std::string& scenePath, const JobOptions& options, Session& session);

// Stats as JSON (for --stats file.json).
std::string reportJson(const JobReport& report, const std::string& scene);

}  // namespace inkray::render

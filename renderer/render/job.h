// A render job: parse a RIB file, render every frame it contains, write every
// output. Shared by the `render` command, the tests and the benchmarks.
#pragma once
#include <string>
#include <vector>

#include "render/renderer.h"

namespace inkray::render {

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
    bool allowProcedurals = false;   // Procedural "RunProgram"
    std::vector<std::string> extraRoots;
    std::string svg, pdf;            // --svg, --pdf: the strokes as vectors
};

struct FrameReport {
    int frame = 0;
    RenderStats stats;
    std::vector<std::string> files;
};

struct JobReport {
    std::vector<FrameReport> frames;
    double totalMs = 0;
};

// Runs the job. Throws InkrayError (exit codes in util/diagnostics.h) on failure.
JobReport runJob(const std::string& scenePath, const JobOptions& options);

// Stats as JSON (for --stats file.json).
std::string reportJson(const JobReport& report, const std::string& scene);

}  // namespace inkray::render

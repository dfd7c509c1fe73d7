#include "render/job.h"

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <sstream>

#include "accel/embree_scene.h"
#include "output/color.h"
#include "output/image_io.h"
#include "output/stroke_draw.h"
#include "scene/scene_builder.h"
#include "util/diagnostics.h"
#include "version.h"

namespace inkray::render {

JobReport runJob(const std::string& scenePath, const JobOptions& o) {
    JobReport report;
    auto start = std::chrono::steady_clock::now();
    output::ColorManager color(o.ocioConfig);
    accel::setDeviceThreads(o.threads);
    scene::BuilderOptions bo;
    bo.allowRunProgram = o.allowProcedurals;
    bo.extraRoots = o.extraRoots;
    // Vector outputs go where they can be written, checked before any rendering.
    for (const std::string* v : {&o.svg, &o.pdf}) {
        if (v->empty()) continue;
        const std::filesystem::path p(*v);
        const std::filesystem::path dir = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
        std::error_code ec;
        if (!std::filesystem::is_directory(dir, ec))
            throw InkrayError(kExitIO, *v + ": cannot write: the folder '" + dir.string() + "' does not exist");
    }
    auto sink = [&](scene::SceneDesc&& frame) {
        if (o.xres > 0 && o.yres > 0) {
            frame.options.xres = o.xres;
            frame.options.yres = o.yres;
        }
        if (o.cropSet) std::copy(o.crop, o.crop + 4, frame.options.crop);
        if (o.seedSet) frame.options.seed = o.seed;
        RenderSettings rs;
        rs.threads = o.threads;
        rs.samplesOverride = o.samples;
        rs.mainOutput = o.output;
        if (o.progress)
            rs.progress = [](int p) {
                std::printf("R90000 %3d%%\n", p);
                std::fflush(stdout);
            };
        Renderer renderer(frame, rs);
        FrameReport fr;
        fr.frame = frame.options.frame;
        std::vector<output::Image> images = renderer.render(&fr.stats);
        const AovTable& aovs = renderer.aovs();
        char samples[32];
        std::snprintf(samples, sizeof samples, "%dx%d", fr.stats.xsamples, fr.stats.ysamples);
        for (size_t i = 0; i < images.size(); ++i) {
            output::Image& img = images[i];
            img.metadata["Software"] = std::string("inkray ") + kInkrayVersion;
            img.metadata["inkray:scene"] = frame.options.sceneFile;
            img.metadata["inkray:frame"] = std::to_string(frame.options.frame);
            img.metadata["inkray:renderTimeMs"] = std::to_string(fr.stats.buildMs + fr.stats.renderMs);
            img.metadata["inkray:samples"] = samples;
            img.metadata["inkray:seed"] = std::to_string(frame.options.seed);
            img.metadata["inkray:filter"] = frame.options.filter + " " + std::to_string(frame.options.filterWidth[0]) +
                                            " " + std::to_string(frame.options.filterWidth[1]);
            img.metadata["inkray:ocio"] = color.description();
            if (aovs.files[i].type != "null") {  // the "null" driver discards its image
                output::writeImage(aovs.files[i].path, img, color);
                fr.files.push_back(aovs.files[i].path);
            }
            if (aovs.files[i].isMain && !o.preview.empty()) {
                output::writeImage(o.preview, img, color);
                fr.files.push_back(o.preview);
            }
        }
        if (!o.svg.empty()) {
            output::writeStrokeVectors(renderer.strokes(), o.svg, output::VectorFormat::Svg);
            fr.files.push_back(o.svg);
        }
        if (!o.pdf.empty()) {
            output::writeStrokeVectors(renderer.strokes(), o.pdf, output::VectorFormat::Pdf);
            fr.files.push_back(o.pdf);
        }
        report.frames.push_back(std::move(fr));
    };
    scene::SceneBuilder builder(sink, bo);
    builder.parseFile(scenePath);
    report.totalMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return report;
}

std::string reportJson(const JobReport& r, const std::string& scene) {
    std::ostringstream j;
    j << "{\n  \"renderer\": \"inkray " << kInkrayVersion << "\",\n  \"scene\": \"" << scene << "\",\n";
    j << "  \"total_ms\": " << r.totalMs << ",\n  \"frames\": [";
    for (size_t i = 0; i < r.frames.size(); ++i) {
        const FrameReport& f = r.frames[i];
        j << (i ? "," : "") << "\n    {\"frame\": " << f.frame << ", \"build_ms\": " << f.stats.buildMs
          << ", \"render_ms\": " << f.stats.renderMs << ", \"threads\": " << f.stats.threads
          << ", \"triangles\": " << f.stats.triangles << ", \"primary_rays\": " << f.stats.primaryRays
          << ", \"shadow_rays\": " << f.stats.shadowRays << ", \"hits\": " << f.stats.hits;
        if (f.stats.strokes.lines)
            j << ", \"stroke_lines\": " << f.stats.strokes.lines << ", \"stroke_samples\": " << f.stats.strokes.samples
              << ", \"stroke_visible_samples\": " << f.stats.strokes.visibleSamples << ", \"stroke_pieces\": "
              << f.stats.strokes.pieces << ", \"stroke_dots\": " << f.stats.strokes.dots << ", \"stroke_field_ms\": "
              << f.stats.strokes.fieldMs << ", \"stroke_streamlines_ms\": " << f.stats.strokes.streamlinesMs
              << ", \"stroke_draw_ms\": " << f.stats.strokes.evalMs;
        j << ", \"files\": [";
        for (size_t k = 0; k < f.files.size(); ++k) j << (k ? ", " : "") << "\"" << f.files[k] << "\"";
        j << "]}";
    }
    j << "\n  ]\n}\n";
    return j.str();
}

}  // namespace inkray::render

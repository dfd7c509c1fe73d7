#include "render/job.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <cstdio>
#include <filesystem>
#include <set>
#include <sstream>

#include "accel/embree_scene.h"
#include "output/color.h"
#include "output/image_io.h"
#include "output/stroke_draw.h"
#include "render/frames.h"
#include "render/session.h"
#include "scene/scene_builder.h"
#include "util/diagnostics.h"
#include "util/huge_page_malloc.h"
#include "version.h"

namespace inkray::render {

namespace {

bool exists(const std::string& path) {
    std::error_code ec;
    return std::filesystem::exists(path, ec);
}

}  // namespace

void applyOverrides(const JobOptions& o, scene::SceneDesc& frame) {
    if (o.xres > 0 && o.yres > 0) {
        frame.options.xres = o.xres;
        frame.options.yres = o.yres;
    }
    if (o.cropSet) std::copy(o.crop, o.crop + 4, frame.options.crop);
    if (o.seedSet) frame.options.seed = o.seed;
    for (scene::Display& d : frame.options.displays)
        d.name = frameFileName(d.name, frame.options.frame);
}

void applyThreadCount(int threads) {
    // Embree sets TBB's process-wide worker limit to its thread count, clamped to the
    // cores: asked for more, it would cap every arena of ours below -t.
    accel::setDeviceThreads(threads > int(std::thread::hardware_concurrency()) ? 0 : threads);
    output::setWriterThreads(threads);
}

JobReport runJob(const std::string& scenePath, const JobOptions& o, Session& session) {
    JobReport report;
    auto start = std::chrono::steady_clock::now();
    output::ColorManager color(o.ocioConfig);
    applyThreadCount(o.threads);
    scene::BuilderOptions bo;
    bo.allowRunProgram = o.allowProcedurals;
    bo.extraRoots = o.extraRoots;
    bo.meshes = &session.meshes;
    bo.diagnostics = &session.diagnostics;
    // Vector outputs go where they can be written, checked before any rendering.
    for (const std::string* v : {&o.svg, &o.pdf}) {
        if (v->empty()) continue;
        const std::filesystem::path p(*v);
        const std::filesystem::path dir =
            p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
        std::error_code ec;
        if (!std::filesystem::is_directory(dir, ec))
            throw InkrayError(
                kExitIO, *v + ": cannot write: the folder '" + dir.string() + "' does not exist");
    }
    // Frames: which ones run, and a failed one is reported and skipped.
    rib::FrameControl frames;
    if (!o.frames.empty()) {
        const FrameSet selection = FrameSet::parse(o.frames);
        frames.wanted = [selection](int f) { return selection.contains(f); };
    }
    frames.failed = [&](int f, const InkrayError& e) {
        if (o.failFast) throw;  // rethrows the error being handled: the batch stops
        FrameReport fr;
        fr.frame = f, fr.numbered = true, fr.status = FrameReport::Status::Failed,
        fr.error = e.formatted();
        std::fprintf(stderr, "frame %d: failed: %s\n", f, fr.error.c_str());
        std::fflush(stderr);
        report.frames.push_back(std::move(fr));
        ++report.failed;
    };
    bo.frames = &frames;
    std::set<std::string> written;  // to warn when frames write over each other
    // The frames of a batch share BVHs of the meshes that do not change.
    if (o.bvhCache && !session.geometry) session.geometry = std::make_shared<accel::GeometryCache>();
    auto sink = [&](scene::SceneDesc&& frame) {
        const auto frameStart = std::chrono::steady_clock::now();
        const int f = frame.options.frame;
        applyOverrides(o, frame);
        const std::string preview = frameFileName(o.preview, f), svg = frameFileName(o.svg, f),
                          pdf = frameFileName(o.pdf, f);
        RenderSettings rs;
        rs.threads = o.threads;
        rs.samplesOverride = o.samples;
        rs.mainOutput = frameFileName(o.output, f);
        rs.session = &session;
        FrameReport fr;
        fr.frame = f;
        fr.numbered = frame.options.numbered;
        // Every file this frame writes; with --skip-existing a frame whose files
        // all exist is done (files appear whole: they are renamed into place).
        std::vector<std::string> outputs;
        {
            const AovTable table = buildAovTable(frame, rs.mainOutput);
            refuseOutputsOutsideRoots(frame, table, !rs.mainOutput.empty());
            for (const OutputFile& file : table.files)
                if (file.type != "null") outputs.push_back(file.path);
            for (const std::string* x : {&preview, &svg, &pdf})
                if (!x->empty()) outputs.push_back(*x);
        }
        if (o.skipExisting && !outputs.empty() &&
            std::all_of(outputs.begin(), outputs.end(),
                        [](const std::string& p) { return exists(p); })) {
            fr.status = FrameReport::Status::Skipped;
            fr.files = outputs;
            if (fr.numbered) std::printf("frame %d: skipped, its outputs exist\n", f);
            std::fflush(stdout);
            ++report.skipped;
            report.frames.push_back(std::move(fr));
            return;
        }
        // Every output must be writable before the frame renders, not found out after.
        for (const std::string& p : outputs) output::checkCanWrite(p);
        for (const std::string& p : outputs)
            if (!written.insert(p).second)
                session.diagnostics.warning(
                    "frame " + std::to_string(f) + " writes over '" + p +
                    "' from an earlier frame; put #### in the name for one file per frame");
        if (o.progress)
            rs.progress = [](int p) {
                std::printf("R90000 %3d%%\n", p);
                std::fflush(stdout);
            };
        Renderer renderer(frame, rs);
        std::vector<output::Image> images = renderer.render(&fr.stats);
        const AovTable& aovs = renderer.aovs();
        char samples[32];
        std::snprintf(samples, sizeof samples, "%dx%d", fr.stats.xsamples, fr.stats.ysamples);
        for (size_t i = 0; i < images.size(); ++i) {
            output::Image& img = images[i];
            img.metadata["Software"] = std::string("inkray ") + kInkrayVersion;
            img.metadata["inkray:scene"] = frame.options.sceneFile;
            img.metadata["inkray:frame"] = std::to_string(frame.options.frame);
            // Only when asked: a time in the file would make every re-render's
            // bytes differ though its pixels are the same bits.
            if (o.stampTime)
                img.metadata["inkray:renderTimeMs"] = std::to_string(fr.stats.buildMs + fr.stats.renderMs);
            img.metadata["inkray:samples"] = samples;
            img.metadata["inkray:seed"] = std::to_string(frame.options.seed);
            img.metadata["inkray:filter"] = frame.options.filter + " " +
                                            std::to_string(frame.options.filterWidth[0]) + " " +
                                            std::to_string(frame.options.filterWidth[1]);
            img.metadata["inkray:ocio"] = color.description();
            if (aovs.files[i].type != "null") {  // the "null" driver discards its image
                output::writeImage(aovs.files[i].path, img, color);
                fr.files.push_back(aovs.files[i].path);
            }
            if (aovs.files[i].isMain && !preview.empty()) {
                output::writeImage(preview, img, color);
                fr.files.push_back(preview);
            }
        }
        if (!svg.empty()) {
            output::writeStrokeVectors(renderer.strokes(), svg, output::VectorFormat::Svg);
            fr.files.push_back(svg);
        }
        if (!pdf.empty()) {
            output::writeStrokeVectors(renderer.strokes(), pdf, output::VectorFormat::Pdf);
            fr.files.push_back(pdf);
        }
        fr.ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - frameStart)
                .count();
        if (fr.numbered) {
            // One stats line per frame of a batch (docs/animation.md).
            std::string files;
            for (const std::string& p : fr.files) files += (files.empty() ? "" : " ") + p;
            std::printf(
                "frame %d: %.2f s (build %.0f ms, render %.0f ms), %zu triangles, %llu camera "
                "rays, %llu shadow rays -> %s\n",
                f, fr.ms / 1000, fr.stats.buildMs, fr.stats.renderMs, fr.stats.triangles,
                static_cast<unsigned long long>(fr.stats.primaryRays),
                static_cast<unsigned long long>(fr.stats.shadowRays), files.c_str());
            std::fflush(stdout);
        }
        report.frames.push_back(std::move(fr));
    };
    scene::SceneBuilder builder(sink, bo);
    builder.parseFile(scenePath);
    report.totalMs =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    int numbered = 0;
    for (const FrameReport& fr : report.frames) numbered += fr.numbered;
    if (numbered > 1 || report.failed || report.skipped) {
        std::string failedList;
        for (const FrameReport& fr : report.frames)
            if (fr.status == FrameReport::Status::Failed)
                failedList += (failedList.empty() ? "" : " ") + std::to_string(fr.frame);
        const size_t rendered =
            report.frames.size() - size_t(report.failed) - size_t(report.skipped);
        std::printf("batch: %zu frames: %zu rendered, %d skipped, %d failed%s; %.2f s\n",
                    report.frames.size(), rendered, report.skipped, report.failed,
                    failedList.empty() ? "" : (" (" + failedList + ")").c_str(),
                    report.totalMs / 1000);
        std::fflush(stdout);
    }
    return report;
}

std::string reportJson(const JobReport& r, const std::string& scene) {
    std::ostringstream j;
    j << "{\n  \"renderer\": \"inkray " << kInkrayVersion << "\",\n  \"scene\": \"" << scene
      << "\",\n";
    j << "  \"malloc_huge_pages\": " << (util::mallocOnHugePages() ? "true" : "false") << ",\n";
    j << "  \"total_ms\": " << r.totalMs << ",\n  \"frames\": [";
    for (size_t i = 0; i < r.frames.size(); ++i) {
        const FrameReport& f = r.frames[i];
        const char* status = f.status == FrameReport::Status::Rendered  ? "rendered"
                             : f.status == FrameReport::Status::Skipped ? "skipped"
                                                                        : "failed";
        j << (i ? "," : "") << "\n    {\"frame\": " << f.frame << ", \"status\": \"" << status
          << "\", \"build_ms\": " << f.stats.buildMs << ", \"render_ms\": " << f.stats.renderMs
          << ", \"threads\": " << f.stats.threads << ", \"triangles\": " << f.stats.triangles
          << ", \"primary_rays\": " << f.stats.primaryRays
          << ", \"shadow_rays\": " << f.stats.shadowRays << ", \"hits\": " << f.stats.hits
          << ", \"shaded_points\": " << f.stats.shadedPoints
          << ", \"samples_per_pixel\": " << f.stats.samplesPerPixel
          << ", \"pixel_samples_min\": " << f.stats.minPixelSamples
          << ", \"pixel_samples_max\": " << f.stats.maxPixelSamples;
        if (f.stats.strokes.lines)
            j << ", \"stroke_lines\": " << f.stats.strokes.lines
              << ", \"stroke_samples\": " << f.stats.strokes.samples
              << ", \"stroke_visible_samples\": " << f.stats.strokes.visibleSamples
              << ", \"stroke_pieces\": " << f.stats.strokes.pieces
              << ", \"stroke_dots\": " << f.stats.strokes.dots
              << ", \"stroke_field_ms\": " << f.stats.strokes.fieldMs
              << ", \"stroke_streamlines_ms\": " << f.stats.strokes.streamlinesMs
              << ", \"stroke_draw_ms\": " << f.stats.strokes.evalMs;
        j << ", \"files\": [";
        for (size_t k = 0; k < f.files.size(); ++k)
            j << (k ? ", " : "") << "\"" << f.files[k] << "\"";
        j << "]}";
    }
    j << "\n  ]\n}\n";
    return j.str();
}

}  // namespace inkray::render

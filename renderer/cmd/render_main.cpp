// `render`: the inkray command line. See docs/cli.md.
#include <filesystem>
#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <cstdio>
#include <fstream>
#include <iostream>

#include "util/atomic_write.h"
#include "output/image_diff.h"
#include "rib/catrib.h"
#include "rib/parser.h"
#include "live/live.h"
#include "render/farm.h"
#include "render/job.h"
#include "render/session.h"
#include "util/diagnostics.h"
#include "util/huge_page_malloc.h"
#include "version.h"

using namespace inkray;

namespace {

int catrib(const std::string& scene) {
    rib::CatribTarget printer(std::cout);
    rib::DeclarationTable decls;
    rib::Parser parser(printer, decls);
    parser.parseFile(scene);
    std::cout.flush();
    return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"inkray: a RenderMan-style renderer for pen-and-ink illustration"};
    app.set_version_flag("--version", std::string("inkray ") + kInkrayVersion);
    std::string scene;
    render::JobOptions job;
    std::string res;
    std::vector<float> crop;
    std::string statsFile;
    bool stats = false, doCatrib = false, quiet = false;
    app.add_option("scene", scene, "RIB file to render ('-' for standard input; may be gzip-compressed)");
    app.add_option("-o,--output", job.output, "output file, replacing the first Display's name");
    app.add_option("-t,--threads", job.threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
    app.add_option("--res", res, "resolution override, WxH");
    app.add_option("--crop", crop, "crop window override: xmin xmax ymin ymax (0..1)")->expected(4);
    app.add_option("--spp", job.samples, "samples per pixel, overriding PixelSamples")->check(CLI::Range(1, 4096));
    app.add_option("--seed", job.seed, "random seed, overriding Option \"inkray\" \"seed\"");
    app.add_option("--preview", job.preview, "also write an 8-bit display-transformed preview (PNG, JPEG, TIFF)");
    app.add_option("--ocio", job.ocioConfig, "OpenColorIO config (default: $OCIO, else built in)");
    app.add_option("--frames", job.frames, "render only these FrameBegin blocks: 1-10,20,30-40x2");
    app.add_flag("--skip-existing,--recover", job.skipExisting, "skip frames whose outputs all exist");
    app.add_flag("--fail-fast", job.failFast, "stop the batch at the first frame that fails");
    app.add_flag("--bvh-cache", job.bvhCache, "batches and --watch: keep the BVHs of large meshes that do not change");
    bool watch = false;
    int servePort = 0;
    app.add_flag("--watch", watch, "render, then render again whenever the scene, its shaders or meshes change (Ctrl-C stops)");
    app.add_option("--serve", servePort, "with --watch: a live preview page on http://127.0.0.1:PORT/")->check(CLI::Range(1, 65535));
    app.add_option("--svg", job.svg, "also write the object-space strokes as SVG");
    app.add_option("--pdf", job.pdf, "also write the object-space strokes as PDF");
    app.add_flag("--progress", job.progress, "print 'R90000 NN%' progress lines on standard output");
    app.add_flag("--stamp-time", job.stampTime, "write the render time into the images' metadata (inkray:renderTimeMs)");
    auto* statsOpt = app.add_option("--stats", statsFile, "print statistics; with a file name, write them as JSON")->expected(0, 1);
    app.add_flag("--catrib", doCatrib, "print the parsed RIB instead of rendering");
    app.add_flag("--allow-procedurals", job.allowProcedurals, "allow Procedural \"RunProgram\" to run programs");
    app.add_option("--allow-path", job.extraRoots,
                   "a folder the scene may also read and write (archives, meshes, shaders, textures, outputs); "
                   "repeatable")
        ->allow_extra_args(false);
    app.add_flag("-q,--quiet", quiet, "no warnings");

    // render diff A B: idiff semantics.
    auto* diff = app.add_subcommand("diff", "compare two images with idiff thresholds and exit codes");
    std::string diffA, diffB;
    output::DiffOptions diffOpts;
    diff->add_option("a", diffA, "first image")->required();
    diff->add_option("b", diffB, "second image")->required();
    diff->add_option("--fail", diffOpts.fail, "failure threshold per value (default 1e-6)");
    diff->add_option("--failpercent", diffOpts.failPercent, "allow this % of pixels over --fail");
    diff->add_option("--hardfail", diffOpts.hardFail, "fail if any value differs by more than this");
    diff->add_option("--warn", diffOpts.warn, "warning threshold per value (default 1e-6)");
    diff->add_option("--warnpercent", diffOpts.warnPercent, "allow this % of pixels over --warn");
    diff->add_option("-o", diffOpts.diffImage, "write the absolute difference image");

    // render submit --slurm: an array job on a Slurm farm (docs/farm.md).
    auto* submit = app.add_subcommand("submit", "render frames on a farm: --slurm writes and submits an sbatch array job");
    render::SubmitOptions sub;
    bool slurm = false;
    std::string subRes, subSeed;
    int subSpp = 0, subThreads = 0;
    submit->add_flag("--slurm", slurm, "submit to Slurm (sbatch)")->required();
    submit->add_option("scene", sub.scene, "RIB file")->required();
    submit->add_option("--frames", sub.frames, "frames to render: 1-100, 1-10,20,30-40x2")->required();
    submit->add_option("-o,--output", sub.output, "output names with a frame pattern: out.####.exr")->required();
    submit->add_option("--chunk", sub.chunk, "frames per task (default 1)")->check(CLI::Range(1, 100000));
    submit->add_option("--partition", sub.partition, "Slurm partition");
    submit->add_flag("--wait", sub.wait, "wait for the job; exit with the worst task's code");
    submit->add_flag("--dry-run", sub.dryRun, "print the script instead of submitting it");
    submit->add_option("--res", subRes, "passed to every task's render");
    submit->add_option("--spp", subSpp, "passed to every task's render");
    submit->add_option("-t,--threads", subThreads, "passed to every task's render");
    submit->add_option("--seed", subSeed, "passed to every task's render");
    std::vector<std::string> subAllow;
    submit->add_option("--allow-path", subAllow, "passed to every task's render (made absolute)")->allow_extra_args(false);
    submit->add_option("--workdir", sub.workDir, "where the script and the task logs go (default: here)");

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return kExitUsage;
    }
    if (*submit) {
        if (!subRes.empty()) sub.renderArgs.insert(sub.renderArgs.end(), {"--res", subRes});
        if (subSpp > 0) sub.renderArgs.insert(sub.renderArgs.end(), {"--spp", std::to_string(subSpp)});
        if (subThreads > 0) sub.renderArgs.insert(sub.renderArgs.end(), {"-t", std::to_string(subThreads)});
        if (!subSeed.empty()) sub.renderArgs.insert(sub.renderArgs.end(), {"--seed", subSeed});
        for (const std::string& a : subAllow)
            sub.renderArgs.insert(sub.renderArgs.end(), {"--allow-path", std::filesystem::absolute(a).string()});
        try {
            return render::submitSlurm(sub);
        } catch (const InkrayError& e) {
            std::cerr << e.formatted() << "\n";
            return e.code();
        }
    }
    if (*diff) {
        try {
            return output::diffImages(diffA, diffB, diffOpts, std::cout);
        } catch (const std::exception& e) {
            std::cerr << "error: " << e.what() << "\n";
            return output::kDiffFile;
        }
    }
    stats = statsOpt->count() > 0;
    // What the renders of this command share: caches and the message sink.
    render::Session session;
    session.diagnostics.setQuiet(quiet);
    if (scene.empty()) {
        std::cerr << "error: no scene file given (try --help)\n";
        return kExitUsage;
    }
    if (!res.empty()) {
        int w = 0, h = 0;
        char x = 0;
        if (std::sscanf(res.c_str(), "%d%c%d", &w, &x, &h) != 3 || (x != 'x' && x != 'X') || w < 1 || h < 1 ||
            w > 65536 || h > 65536) {
            std::cerr << "error: --res expects WxH, e.g. 1920x1080\n";
            return kExitUsage;
        }
        job.xres = w, job.yres = h;
    }
    if (!crop.empty()) {
        if (!(crop[0] >= 0 && crop[0] < crop[1] && crop[1] <= 1 && crop[2] >= 0 && crop[2] < crop[3] && crop[3] <= 1)) {
            std::cerr << "error: --crop expects xmin xmax ymin ymax with 0 <= min < max <= 1\n";
            return kExitUsage;
        }
        job.cropSet = true;
        std::copy(crop.begin(), crop.end(), job.crop);
    }
    job.seedSet = app.count("--seed") > 0;
    // A render starts again once with malloc on huge pages (util/huge_page_malloc.h),
    // before it reads anything; diff, submit, catrib and usage errors do not.
    if (!doCatrib) util::restartWithHugePageMalloc(argv);
    // More threads than cores: raise TBB's worker limit to match, so its arenas get
    // them (and TBB does not print a warning of its own that -q cannot silence).
    std::unique_ptr<tbb::global_control> workers;
    if (job.threads > 0)
        workers = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(job.threads));
    try {
        if (doCatrib) return catrib(scene);
        if (watch || servePort > 0) {
            live::LiveOptions lo;
            lo.job = job;
            lo.port = servePort;
            return live::runLive(scene, lo, session);
        }
        // Ctrl-C, scancel: remove the temporaries being written, exit 128 + signal.
        util::installSignalCleanup();
        render::JobReport report = render::runJob(scene, job, session);
        if (stats) {
            std::string json = render::reportJson(report, scene);
            if (statsFile.empty()) {
                std::cerr << json;
            } else {
                util::writeFileAtomically(statsFile, json);
            }
        }
        return session.diagnostics.errorCount() > 0 || report.failed > 0 ? kExitRenderedWithErrors : kExitOk;
    } catch (const InkrayError& e) {
        std::cerr << e.formatted() << "\n";
        return e.code();
    } catch (const std::bad_alloc&) {
        std::cerr << "error: out of memory\n";
        return kExitRenderedWithErrors;
    } catch (const std::exception& e) {
        std::cerr << "error: " << e.what() << "\n";
        return kExitRenderedWithErrors;
    }
}

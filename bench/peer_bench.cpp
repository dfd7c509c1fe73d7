// The peer comparison (issue 16, docs/testing.md "Peer"): bench/peer/peer_scene.rib,
// a sphere and a torus under a hard-threshold RSL hatching shader, 640x480,
// Gaussian 2x2, rendered as Aqsis was run beside it (8x8 samples), each error
// measured against the renderer's own 16x16 render of the same frame:
//   peer_scene_ms, peer_scene_err   8x8 with PixelVariance (adaptive sampling);
//   full_8x8_ms, full_8x8_err       8x8, every sample (the baseline of the same run);
//   peer_over_full                  the time ratio; samples_per_pixel.
// Aqsis is not a dependency: its figures, from a manual run, are in the docs.
// Medians of --runs runs (default 3), 2 threads.
#include <cmath>
#include <cstdio>
#include <string>

#include "render/renderer.h"
#include "output/image_diff.h"
#include "bench_cli.h"
#include "bench_session.h"
#include "trace_only.h"

using namespace inkray;

namespace {

struct Shot {
    output::Image image;
    double ms = 0, spp = 0;
};

Shot shoot(scene::SceneDesc s, int samples, float variance) {
    s.options.xsamples = s.options.ysamples = float(samples);
    s.options.pixelVariance = variance;
    render::RenderSettings rs;
    rs.session = &bench::session();
    rs.threads = 2;
    render::Renderer r(s, rs);
    render::RenderStats st;
    Shot out;
    out.image = r.render(&st).at(0);
    out.ms = st.renderMs, out.spp = st.samplesPerPixel;
    return out;
}

}  // namespace

int main(int argc, char** argv) try {
    std::string sceneFile = INKRAY_BENCH_DIR "/peer/peer_scene.rib";
    float variance = 0.0005f;
    bench::Cli cli("peer_bench", "The peer scene: adaptive sampling against every sample, errors against 16x16", 3);
    cli.app().add_option("scene", sceneFile, "the RIB scene (default bench/peer/peer_scene.rib)");
    cli.app().add_option("--variance", variance, "PixelVariance of the adaptive render")->check(CLI::PositiveNumber);
    cli.parse(argc, argv);
    const scene::SceneDesc scene = bench::loadScene(sceneFile);
    const Shot reference = shoot(scene, 16, 0);
    std::vector<double> tAdaptive, tFull;
    double eAdaptive = 0, eFull = 0, spp = 0;
    for (int r = 0; r < cli.runs(); ++r) {
        const Shot a = shoot(scene, 8, variance), f = shoot(scene, 8, 0);
        tAdaptive.push_back(a.ms), tFull.push_back(f.ms);
        eAdaptive = output::meanAbsRgbDifference(a.image, reference.image), eFull = output::meanAbsRgbDifference(f.image, reference.image);
        spp = a.spp;
    }
    const double ta = bench::median(tAdaptive), tf = bench::median(tFull);
    std::printf("scene=%s resolution=%dx%d variance=%g runs=%d\n", sceneFile.c_str(), scene.options.xres,
                scene.options.yres, double(variance), cli.runs());
    std::printf("peer_scene_ms=%.1f\npeer_scene_err=%.6f\nsamples_per_pixel=%.1f\nfull_8x8_ms=%.1f\nfull_8x8_err=%.6f\n"
                "peer_over_full=%.3f\nreference_16x16_ms=%.1f\n",
                ta, eAdaptive, spp, tf, eFull, ta / tf, reference.ms);
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("peer_bench", e);
}

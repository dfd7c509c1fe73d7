// The peer comparison (issue 16, docs/testing.md "Peer"): bench/peer/peer_scene.rib,
// a sphere and a torus under a hard-threshold RSL hatching shader, 640x480,
// Gaussian 2x2, rendered as Aqsis was run beside it (8x8 samples), each error
// measured against the renderer's own 16x16 render of the same frame:
//   peer_scene_ms, peer_scene_err   8x8 with PixelVariance (adaptive sampling);
//   full_8x8_ms, full_8x8_err       8x8, every sample (the baseline of the same run);
//   peer_over_full                  the time ratio; samples_per_pixel, shaded_per_pixel;
//   every_sample_*                  adaptive with every sample shaded (Hider "samplesshade"),
//                                   against a 16x16 render shaded so too.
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
    double ms = 0, spp = 0, shaded = 0;  // shaded: points shaded per pixel
};

Shot shoot(scene::SceneDesc s, int samples, float variance, bool everySampleShaded) {
    s.options.xsamples = s.options.ysamples = float(samples);
    s.options.pixelVariance = variance;
    s.options.everySampleShaded = everySampleShaded;
    render::RenderSettings rs;
    rs.session = &bench::session();
    rs.threads = 2;
    render::Renderer r(s, rs);
    render::RenderStats st;
    Shot out;
    out.image = r.render(&st).at(0);
    out.ms = st.renderMs, out.spp = st.samplesPerPixel;
    out.shaded = double(st.shadedPoints) / double(s.options.xres * s.options.yres);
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
    // As the scene says (ShadingRate 0.25: samples share shading in 2x2 cells a
    // pixel), and with every sample shaded (Hider "samplesshade" 1), each against
    // its own 16x16 render.
    const Shot reference = shoot(scene, 16, 0, false), referenceEvery = shoot(scene, 16, 0, true);
    std::vector<double> tAdaptive, tFull, tEvery;
    double eAdaptive = 0, eFull = 0, eEvery = 0, spp = 0, shaded = 0, sppEvery = 0;
    for (int r = 0; r < cli.runs(); ++r) {
        const Shot a = shoot(scene, 8, variance, false), f = shoot(scene, 8, 0, false), e = shoot(scene, 8, variance, true);
        tAdaptive.push_back(a.ms), tFull.push_back(f.ms), tEvery.push_back(e.ms);
        eAdaptive = output::meanAbsRgbDifference(a.image, reference.image);
        eFull = output::meanAbsRgbDifference(f.image, reference.image);
        eEvery = output::meanAbsRgbDifference(e.image, referenceEvery.image);
        spp = a.spp, shaded = a.shaded, sppEvery = e.spp;
    }
    const double ta = bench::median(tAdaptive), tf = bench::median(tFull), te = bench::median(tEvery);
    std::printf("scene=%s resolution=%dx%d variance=%g runs=%d\n", sceneFile.c_str(), scene.options.xres,
                scene.options.yres, double(variance), cli.runs());
    std::printf("peer_scene_ms=%.1f\npeer_scene_err=%.6f\nsamples_per_pixel=%.1f\nshaded_per_pixel=%.2f\n"
                "full_8x8_ms=%.1f\nfull_8x8_err=%.6f\npeer_over_full=%.3f\n"
                "every_sample_ms=%.1f\nevery_sample_err=%.6f\nevery_sample_spp=%.1f\npeer_over_every_sample=%.3f\n"
                "reference_16x16_ms=%.1f\nreference_16x16_every_sample_ms=%.1f\n",
                ta, eAdaptive, spp, shaded, tf, eFull, ta / tf, te, eEvery, sppEvery, ta / te, reference.ms,
                referenceEvery.ms);
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("peer_bench", e);
}

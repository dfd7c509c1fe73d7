// Picture fidelity of pen-and-ink hatching (issue 11, docs/penink.md "Measured"):
// renders scenes/fidelity/*.rib and prints, as key=value lines,
//   ground_grey_max      the worst row band's fraction of grey (0.2..0.8) pixels on a
//                        hatched plane running to the horizon (a wash, not lines)
//   ground_run_max_px    the widest ink run on that plane, across its narrow side
//   horizon_moire_ratio  the blurred residual of the 1-spp render against an 8x8-spp
//                        one, over the same for a second 8x8-spp render with another
//                        seed (the sampling noise floor), in the band under the horizon
//                        (_no_footprint: without footprint samples, one per pixel)
//   pole_bin_err_max     on a sphere, the worst 10-degree bin of the angle to any
//                        family's plane normal: |mean ink - mean target tone|
//   sphere_solid_max_px  the widest solid-ink region where the target is below 0.7
//   ramp_err_penink      on a 10-step tone ramp, the worst patch's |mean ink - target|
//   dark_coverage_max    the darkest patch's mean ink (paper must show)
//   light_ink_p95        the 95th percentile ink of the light patches' inked pixels
//                        (sphere_light_ink_p95: the same where the sphere's target is
//                        below 0.3): lines in the lights are dark, not grey
//   ramp_err_strokes     the same ramp drawn by streamline layers (their default width)
//   ramp_err_sections    the same ramp drawn by section layers (half-toning the frame)
//   short_pieces_frac    on the streamline-hatched bunny, solid pieces under 4 px
//   silhouette_ink_ratio the bunny's stroke ink within 2 px of its silhouette over
//                        the body's (beads along the silhouette)
//   penink_dolly_pop_ratio  a 9-frame 2% dolly towards a penink sphere: the worst
//                        frame-to-frame change (carried through P) over the median
//   dolly_pop_ratio      the same for a streamline layer on the bunny
//   crease_coverage      the fraction of a cube's crease pixels that are outlined
//                        (stroke_crease_coverage: by a contour stroke layer)
// Add --legacy to measure penink's fixed shader-space lines (autolod 0), the
// behaviour before the level of detail; --images DIR writes the renders as PNGs.
#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <cmath>
#include <cstring>
#include <string>

#include "bench_cli.h"
#include "fidelity.h"

using namespace inkray;

namespace {

void writeInk(const std::string& path, const output::Image& img, const std::string& channel) {
    const std::vector<float> v = fidelity::plane(img, channel);
    std::vector<unsigned char> px(v.size());
    for (size_t i = 0; i < v.size(); ++i) px[i] = (unsigned char)(255 * (1 - std::clamp(v[i], 0.f, 1.f)) + 0.5f);
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(img.width, img.height, 1, OIIO::TypeDesc::UINT8);
    if (out && out->open(path, spec)) out->write_image(OIIO::TypeDesc::UINT8, px.data()), out->close();
}

}  // namespace

int main(int argc, char** argv) try {
    bool legacy = false;
    std::string images, strokeWidth;
    bench::Cli cli("fidelity_bench", "What an illustrator would not print, measured (docs/penink.md)");
    cli.app().add_flag("--legacy", legacy, "the fixed lines and directions of before (no level of detail)");
    cli.app().add_option("--images", images, "write the measured pictures to this folder");
    cli.app().add_option("--stroke-width", strokeWidth, "another width formula for the stroke layers");
    cli.parse(argc, argv);
    // Legacy: seed 002's fixed lines and directions, no crease term.
    const std::string prefix = legacy ? "Option \"penink\" \"float autolod\" [0] \"float creaseangle\" [0]\n"
                                      : "";
    const float cap = legacy ? 1.f : 0.9f;

    const std::string groundName = "ground";
    const output::Image ground = fidelity::renderScene(groundName, prefix);
    const fidelity::Ground g = fidelity::measureGround(ground);
    std::printf("ground_grey_max=%.3f\nground_run_max_px=%d (at %d,%d; horizon row %d)\n", g.greyMax, g.runMaxPx, g.runX,
                g.runY, g.horizon);

    // Moire in the band under the horizon; with --no-footprint, the pixels there keep
    // their one sample (Hider "hidden" "int footprintsamples" [0]).
    const fidelity::Horizon h = fidelity::measureHorizon(groundName, prefix, g.horizon, ground.height,
                                                         "Hider \"hidden\" \"int footprintsamples\" [0]\n");
    std::printf("horizon_residual_1spp=%.5f\nhorizon_residual_8x8=%.5f\nhorizon_moire_ratio=%.2f\n", h.residual1,
                h.residual8x8, h.ratio());
    std::printf("horizon_moire_ratio_no_footprint=%.2f\n", h.ratioOther());

    const output::Image sphere = fidelity::renderScene("sphere", prefix);
    const fidelity::Sphere s = fidelity::measureSphere(sphere, cap);
    std::printf("pole_bin_err_max=%.3f\nsphere_solid_max_px=%d\nsphere_light_ink_p95=%.3f\n", s.poleBinErrMax,
                s.solidMaxPx, s.lightInkP95);

    const output::Image ramp = fidelity::renderScene("ramp", prefix);
    const fidelity::Ramp r = fidelity::measureRamp(ramp, cap);
    std::printf("ramp_err_penink=%.3f\ndark_coverage_max=%.3f\nlight_ink_p95=%.3f\n", r.errMax, r.darkCoverageMax,
                r.lightInkP95);
    std::printf("ramp_penink=");
    for (size_t k = 0; k < r.mean.size(); ++k) std::printf("%s%.3f/%.3f", k ? " " : "", r.mean[k], r.target[k]);
    std::printf("\n");

    // The ramp drawn by streamline layers with their default width formula (or
    // --stroke-width FORMULA).
    const output::Image rs = fidelity::renderScene(
        "ramp_strokes", strokeWidth.empty() ? "" : "Attribute \"strokes\" \"string width\" [\"" + strokeWidth + "\"]\n");
    const fidelity::Ramp rsm = fidelity::measureRamp(rs, 0.9f, "strokes.A");
    std::printf("ramp_err_strokes=%.3f\nramp_strokes=", rsm.errMax);
    for (size_t k = 0; k < rsm.mean.size(); ++k) std::printf("%s%.3f/%.3f", k ? " " : "", rsm.mean[k], rsm.target[k]);
    std::printf("\nstrokes_light_ink_p95=%.3f\n", rsm.lightInkP95);
    // The ramp drawn by section layers, half-toning the shaded frame (their defaults).
    const fidelity::Ramp rsec = fidelity::measureRamp(fidelity::renderScene("ramp_sections", ""), 0.9f, "strokes.A");
    std::printf("ramp_err_sections=%.3f\nramp_sections=", rsec.errMax);
    for (size_t k = 0; k < rsec.mean.size(); ++k) std::printf("%s%.3f/%.3f", k ? " " : "", rsec.mean[k], rsec.target[k]);
    std::printf("\n");

    // The bunny hatched by a streamline layer: short pieces and beads along the silhouette.
    strokes::StrokeSet bunnyStrokes;
    const output::Image bunny = fidelity::renderScene("bunny", "", 0, &bunnyStrokes);
    const fidelity::Silhouette sil = fidelity::measureSilhouette(bunny, bunnyStrokes);
    std::printf("short_pieces_frac=%.3f\nsilhouette_ink_ratio=%.3f\n", sil.shortPiecesFrac, sil.inkRatio);

    // Dollies: plane hatching (its level of detail) and one streamline layer.
    std::vector<double> pp, sp;
    const double penPop = fidelity::dollyPopRatio(legacy ? "Surface \"penink\" \"float autolod\" [0]" : "Surface \"penink\"",
                                        "Sphere 1 -1 1 360", &pp);
    // The bunny, a mesh file: a quadric is tessellated anew for every distance, and
    // its lines with it.
    const double strokePop = fidelity::dollyPopRatio("Surface \"penink\" \"float planes\" [0]\n"
                                           "Attribute \"strokes\" \"float pixelspacing\" [5]",
                                           "Translate 0.2 -0.95 0 Scale 10 10 10 "
                                           "Geometry \"mesh\" \"string filename\" [\"stanford-bunny.obj\"]",
                                           &sp);
    std::printf("penink_dolly_pop_ratio=%.2f\ndolly_penink=", penPop);
    for (size_t k = 0; k < pp.size(); ++k) std::printf("%s%.4f", k ? " " : "", pp[k]);
    std::printf("\ndolly_pop_ratio=%.2f\ndolly_strokes=", strokePop);
    for (size_t k = 0; k < sp.size(); ++k) std::printf("%s%.4f", k ? " " : "", sp[k]);
    std::printf("\n");

    const output::Image cube = fidelity::renderScene("cube", prefix);
    std::printf("crease_coverage=%.3f\n", fidelity::measureCreases(cube));
    // The same cube drawn by an object-space contour stroke layer.
    const output::Image cubeStrokes = fidelity::renderScene("cube_strokes");
    std::printf("stroke_crease_coverage=%.3f\n", fidelity::measureCreases(cubeStrokes, "strokes.A"));

    if (!images.empty()) {
        const output::Image &b1 = h.band1, &ref = h.band8x8;
        writeInk(images + "/ground.png", ground, "ink");
        writeInk(images + "/horizon_1spp.png", b1, "ink");
        writeInk(images + "/horizon_8x8.png", ref, "ink");
        {  // the blurred residual, x20, as grey around mid-grey
            output::Image d = b1;
            const int ic = d.channelIndex("ink");
            const std::vector<float> ia = fidelity::plane(b1, "ink"), ib = fidelity::plane(ref, "ink"),
                                     m(ia.size(), 1.f);
            std::vector<float> diff(ia.size());
            for (size_t i = 0; i < ia.size(); ++i) diff[i] = ia[i] - ib[i];
            const std::vector<float> bd = fidelity::maskedBlur(diff, m, d.width, d.height, 3);
            for (int y = 0; y < d.height; ++y)
                for (int x = 0; x < d.width; ++x) d.at(x, y)[ic] = 0.5f + 20 * bd[size_t(y) * size_t(d.width) + size_t(x)];
            writeInk(images + "/horizon_residual.png", d, "ink");
        }
        writeInk(images + "/sphere.png", sphere, "ink");
        writeInk(images + "/ramp.png", ramp, "ink");
        writeInk(images + "/cube.png", cube, "outline");
    }
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("fidelity_bench", e);
}

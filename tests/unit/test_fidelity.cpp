// Picture fidelity of the hatching shaders (bench/fidelity.h, scenes/fidelity/):
// each figure of bench/fidelity_bench held at its goal, and the original method
// (autolod 0, no crease term) shown to fail it, so each test can fail.
#include <gtest/gtest.h>

#include "fidelity.h"

using namespace inkray;

namespace {
const char* kLegacy = "Option \"penink\" \"float autolod\" [0] \"float creaseangle\" [0]\n";
}

TEST(Fidelity, RunWidthIsTheNarrowSideOfARegion) {
    // A 3-pixel vertical strip crossing a 3-pixel horizontal one: 3 wide along the
    // strips, at most 3 x sqrt 2 (5 in whole pixels) where they cross.
    const int W = 40, H = 40;
    std::vector<char> on(size_t(W * H), 0);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) on[size_t(y * W + x)] = (x >= 10 && x < 13) || (y >= 20 && y < 23);
    int widest = 0;
    for (int w : fidelity::runWidths(on, W, H)) widest = std::max(widest, w);
    EXPECT_EQ(widest, 5);
    // A 15 x 15 blob is 15 wide.
    for (int y = 0; y < 15; ++y)
        for (int x = 20; x < 35; ++x) on[size_t(y * W + x)] = 1;
    widest = 0;
    for (int w : fidelity::runWidths(on, W, H)) widest = std::max(widest, w);
    EXPECT_EQ(widest, 15);
}

// Far away: fewer lines, not a wash; near: lines a pen wide, not bars.
TEST(Fidelity, GroundPlaneKeepsLinesToTheHorizon) {
    const fidelity::Ground g = fidelity::measureGround(fidelity::renderScene("ground"));
    EXPECT_LT(g.greyMax, 0.5);
    EXPECT_LE(g.runMaxPx, 9);  // 3 x the widest line (maxwidth 3 px)
    const fidelity::Ground old = fidelity::measureGround(fidelity::renderScene("ground", kLegacy));
    EXPECT_GT(old.greyMax, 0.9);
    EXPECT_GT(old.runMaxPx, 9);
}

// No moire under the horizon: where one pixel spans depths that differ by more
// than 2%, footprint samples average it (a pixel-centre sample filtered from its
// derivatives cannot be the pixel's average there: 7.7 times the noise floor).
TEST(Fidelity, NoMoireUnderTheHorizon) {
    const output::Image ground = fidelity::renderScene("ground");
    const int horizon = fidelity::measureGround(ground).horizon;
    const fidelity::Horizon h =
        fidelity::measureHorizon("ground", "", horizon, ground.height, "Hider \"hidden\" \"int footprintsamples\" [0]\n");
    EXPECT_LE(h.ratio(), 2.0);
    EXPECT_GT(h.ratioOther(), 4.0);
}

// No pole blobs: the tone holds in every bin of angle to each family's planes.
TEST(Fidelity, SphereHasNoPoleBlobs) {
    const fidelity::Sphere s = fidelity::measureSphere(fidelity::renderScene("sphere"));
    EXPECT_LT(s.poleBinErrMax, 0.06);
    EXPECT_LE(s.solidMaxPx, 10);
    EXPECT_GT(s.lightInkP95, 0.8);  // lines in the lights are dark
    const fidelity::Sphere old = fidelity::measureSphere(fidelity::renderScene("sphere", kLegacy), 1);
    EXPECT_GT(old.solidMaxPx, 10);
}

// Tone that prints: the ramp follows the target, paper shows in the darkest step.
TEST(Fidelity, ToneRampPrints) {
    const fidelity::Ramp r = fidelity::measureRamp(fidelity::renderScene("ramp"));
    EXPECT_LT(r.errMax, 0.05);
    EXPECT_LE(r.darkCoverageMax, 0.905);
    EXPECT_GT(r.lightInkP95, 0.8);
    const fidelity::Ramp old = fidelity::measureRamp(fidelity::renderScene("ramp", kLegacy), 1);
    EXPECT_GT(old.errMax, 0.05);
    EXPECT_GT(old.darkCoverageMax, 0.95);
}

// Section layers half-tone the shaded frame: the ramp's patches get their tone
// with the default halos (a first version, whose halos ignored a fading level's
// neighbours, lost a tenth of the dark tones: ramp error 0.094), and the darkest
// keeps paper showing.
TEST(Fidelity, SectionRampPrints) {
    const fidelity::Ramp r = fidelity::measureRamp(fidelity::renderScene("ramp_sections"), 0.9f, "strokes.A");
    EXPECT_LT(r.errMax, 0.05);
    EXPECT_LE(r.darkCoverageMax, 0.905);
}

// Creases are outlined: the normal term of the outline pass.
TEST(Fidelity, CubeCreasesAreOutlined) {
    EXPECT_GE(fidelity::measureCreases(fidelity::renderScene("cube")), 0.95);
    EXPECT_LT(fidelity::measureCreases(fidelity::renderScene("cube", kLegacy)), 0.5);
}

// Feature lines as strokes: a contour layer draws the cube's visible creases.
TEST(Fidelity, ContourStrokesDrawTheCreases) {
    EXPECT_GE(fidelity::measureCreases(fidelity::renderScene("cube_strokes"), "strokes.A"), 0.95);
    // Without creases only the silhouette is left: most of the visible crease length is missing.
    EXPECT_LT(fidelity::measureCreases(
                  fidelity::renderScene("cube_strokes", "Attribute \"strokes\" \"int creases\" [0]\n"), "strokes.A"),
              0.6);
}

// Cleaner silhouettes for streamline layers: no crumbs of pieces, no beads or
// piled-up lines along the silhouette (a constant width, so only geometry counts).
TEST(Fidelity, StreamlineSilhouettesAreClean) {
    setenv("INKRAY_CACHE", "off", 1);
    strokes::StrokeSet set;
    const output::Image img = fidelity::renderScene("bunny", "", 0, &set);
    const fidelity::Silhouette s = fidelity::measureSilhouette(img, set);
    EXPECT_GT(s.pieces, 500u);
    EXPECT_LE(s.shortPiecesFrac, 0.05);
    EXPECT_LE(s.inkRatio, 1.3);
    // Keeping every piece and no thinning at the silhouette fails both.
    strokes::StrokeSet raw;
    const output::Image rawImg = fidelity::renderScene(
        "bunny", "Attribute \"strokes\" \"float minpiece\" [0] \"float silhouettefade\" [0]\n", 0, &raw);
    const fidelity::Silhouette r = fidelity::measureSilhouette(rawImg, raw);
    EXPECT_GT(r.shortPiecesFrac, 0.05);
    EXPECT_GT(r.inkRatio, 1.3);
    unsetenv("INKRAY_CACHE");
}

// Plane hatching's level of detail grows lines in as the camera comes closer: a
// 2% dolly step changes the picture evenly, frame after frame (no pop).
TEST(Fidelity, PlaneHatchingDoesNotPopInADolly) {
    std::vector<double> pairs;
    const double ratio = fidelity::dollyPopRatio("Surface \"penink\"", "Sphere 1 -1 1 360", &pairs);
    EXPECT_EQ(pairs.size(), 8u);
    EXPECT_LE(ratio, 2.0);
}

// Streamlines on the bunny keep their lines through the same dolly: the layer's
// hierarchy fades its finest level in by width instead of laying the lines out
// anew at each spacing step (22.9 before it).
TEST(Fidelity, StreamlinesDoNotPopInADolly) {
    std::vector<double> pairs;
    const double ratio = fidelity::dollyPopRatio(
        "Surface \"penink\" \"float planes\" [0]\nAttribute \"strokes\" \"float pixelspacing\" [5]",
        "Translate 0.2 -0.95 0 Scale 10 10 10 Geometry \"mesh\" \"string filename\" [\"stanford-bunny.obj\"]",
        &pairs);
    EXPECT_EQ(pairs.size(), 8u);
    EXPECT_LE(ratio, 2.0);
}

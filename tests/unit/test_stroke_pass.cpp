// The stroke pass end to end (issue 5): RIB attributes, formulas compiled at run
// time, hidden-line removal, negative widths, stippling, tone, the line cache, and
// SVG output. Scenes are small RIB texts rendered in process.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "output/stroke_draw.h"
#include "render/passes/stroke_pass.h"
#include "strokes/line_cache.h"
#include "temp_dir.h"
#include "test_util.h"

using namespace inkray;
using inkray::testing::buildScene;
using inkray::testing::errorOf;

namespace {

struct Rendered {
    std::vector<output::Image> images;
    strokes::StrokeSet strokes;
    render::RenderStats stats;
};

Rendered renderStrokes(const std::string& rib, int threads = 2, render::Session* session = nullptr) {
    scene::SceneDesc s = buildScene(rib);
    render::RenderSettings rs;
    rs.threads = threads;
    rs.session = session;
    render::Renderer r(s, rs);
    Rendered out;
    out.images = r.render(&out.stats);
    out.strokes = r.strokes();
    return out;
}

// Every test gets its own line cache folder (each render has a session, so memory starts empty).
class StrokePass : public ::testing::Test {
  protected:
    void SetUp() override {
        cache_ = inkray::testing::tempDir(
            "stroke_cache_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
        setenv("INKRAY_CACHE", cache_.c_str(), 1);
    }
    void TearDown() override { unsetenv("INKRAY_CACHE"); }
    std::string cache_;
};

// A frontal square seen by an orthographic camera (100 pixels per unit), lit
// from the camera: every line is visible, light = 1, rim = 0, no foreshortening.
std::string square(const std::string& strokeAttrs, const std::string& extra = "") {
    return R"(
Format 200 200 1
PixelSamples 1 1
PixelFilter "box" 1 1
Projection "orthographic"
ScreenWindow -1 1 -1 1
Option "strokes" "string composite" ["replace"]
)" + extra +
           R"(
Translate 0 0 5
WorldBegin
  LightSource "distantlight" 1 "from" [0 0 -1] "to" [0 0 0] "intensity" [1]
  AttributeBegin
    Attribute "strokes" "float spacing" [0.1] "float taper" [0] "float tiplength" [0] )" +
           strokeAttrs + R"(
    Polygon "P" [-0.9 -0.9 0  0.9 -0.9 0  0.9 0.9 0  -0.9 0.9 0]
  AttributeEnd
WorldEnd
)";
}

double pieceLength(const strokes::StrokePiece& p) {
    double len = 0;
    for (size_t k = 1; k < p.points.size(); ++k)
        len += double((p.points[k] - p.points[k - 1]).length());
    return len;
}

double totalLength(const strokes::StrokeSet& s) {
    double len = 0;
    for (const auto& p : s.pieces) len += pieceLength(p);
    return len;
}

double inkSum(const strokes::StrokeSet& s) {
    const auto px = output::rasterizeStrokes(s, 0, 0, s.width, s.height);
    double sum = 0;
    for (size_t i = 3; i < px.size(); i += 4) sum += double(px[i]);
    return sum;
}

}  // namespace

TEST_F(StrokePass, LinesCoverASquareAtTheirSpacing) {
    Rendered r = renderStrokes(square(R"("string width" ["1"])"));
    ASSERT_GT(r.strokes.pieces.size(), 10u);
    EXPECT_EQ(r.strokes.stats.samples, r.strokes.stats.visibleSamples);  // nothing hides them
    for (const auto& p : r.strokes.pieces)
        for (float w : p.widths) EXPECT_NEAR(w, 1.f, 1e-5f);
    // About (side / spacing) lines of the side's length: 1.8 / 0.1 lines x 180 pixels.
    EXPECT_NEAR(totalLength(r.strokes), 18 * 180, 18 * 180 * 0.2);
    // The frame shows them: the strokes layer is in the EXR and the beauty has ink.
    const output::Image& img = r.images[0];
    ASSERT_GE(img.channelIndex("strokes.A"), 0);
    double ink = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
            ink += 1 - double(inkray::testing::channel(img, x, y, "R"));
    EXPECT_GT(ink, 0.5 * 18 * 180);
}

TEST_F(StrokePass, FormulaChangesWidthsWithoutARebuild) {
    Rendered one = renderStrokes(square(R"("string width" ["1"])"));
    Rendered more = renderStrokes(square(R"("string width" ["2.5 * light + rim"])"));
    ASSERT_EQ(one.strokes.pieces.size(), more.strokes.pieces.size());
    ASSERT_FALSE(one.strokes.pieces.empty());
    for (size_t i = 0; i < one.strokes.pieces.size(); ++i) {
        const auto& a = one.strokes.pieces[i];
        const auto& b = more.strokes.pieces[i];
        ASSERT_EQ(a.widths.size(), b.widths.size());
        for (size_t k = 0; k < a.widths.size(); ++k)
            EXPECT_NEAR(b.widths[k], 2.5f * a.widths[k], 1e-3f);
    }
    // The issue's examples compile and run: width = light, width = light + rim,
    // density = (5*rim)^50 (here rim = 0: no ink where the density is 0).
    Rendered light = renderStrokes(square(R"("string width" ["light"])"));
    EXPECT_NEAR(light.strokes.pieces[0].widths[0], 1.f, 1e-3f);
    Rendered dens =
        renderStrokes(square(R"("string width" ["light + rim"] "string density" ["(5*rim)^50"])"));
    EXPECT_TRUE(dens.strokes.pieces.empty());
    // ^ is a power in formulas, right-associative and above *: 2*2^3^0 = 4.
    Rendered pw = renderStrokes(square(R"("string width" ["2*2^3^0"])"));
    EXPECT_NEAR(pw.strokes.pieces[0].widths[0], 4.f, 1e-4f);
}

TEST_F(StrokePass, StrokeShadersGiveWidths) {
    // shaders/inkstroke.sl: lit (light = 1), so thin = 0.4 mid-line, thinning to 0 at the ends.
    Rendered r = renderStrokes(square(R"("string shader" ["inkstroke"])"));
    ASSERT_FALSE(r.strokes.pieces.empty());
    for (const auto& p : r.strokes.pieces) {
        EXPECT_NEAR(p.widths[p.widths.size() / 2], 0.4f, 1e-3f);
        EXPECT_LT(p.widths.front(), 0.05f);
    }
}

TEST_F(StrokePass, NegativeWidthsShortenLines) {
    Rendered full = renderStrokes(square(R"("string width" ["1"])"));
    // Negative over the first half of every line: each visible piece starts where
    // along = 0.5, with a zero width there (the tip ends inside a segment).
    Rendered half = renderStrokes(square(R"("string width" ["4 * along - 2"])"));
    ASSERT_EQ(full.strokes.pieces.size(), half.strokes.pieces.size());
    for (size_t i = 0; i < half.strokes.pieces.size(); ++i) {
        const auto& p = half.strokes.pieces[i];
        EXPECT_EQ(p.widths.front(), 0.f);
        EXPECT_NEAR(pieceLength(p), 0.5 * pieceLength(full.strokes.pieces[i]),
                    0.02 * pieceLength(full.strokes.pieces[i]));
    }
    // All negative: nothing is drawn.
    Rendered none = renderStrokes(square(R"("string width" ["-1"])"));
    EXPECT_TRUE(none.strokes.pieces.empty());
}

TEST_F(StrokePass, StippledDensityMatchesTheRequest) {
    const double solid =
        inkSum(renderStrokes(square(R"("string width" ["2"] "float dotspacing" [1])")).strokes);
    ASSERT_GT(solid, 1000);
    for (double d : {0.15, 0.3, 0.6}) {
        std::ostringstream attrs;
        attrs << R"("string width" ["2"] "float dotspacing" [1] "string density" [")" << d
              << R"("])";
        Rendered r = renderStrokes(square(attrs.str()));
        EXPECT_GT(r.strokes.stats.dots, 100u);
        const double ratio = inkSum(r.strokes) / solid;
        std::printf("density %.2f: ink ratio %.3f\n", d, ratio);
        EXPECT_NEAR(ratio, d, 0.1 * d);
    }
    // Dots closer than the minimum dot distance: drawn solid.
    Rendered r = renderStrokes(
        square(R"("string width" ["2"] "float dotspacing" [20] "string density" ["0.3"])"));
    EXPECT_EQ(r.strokes.stats.dots, 0u);
    EXPECT_NEAR(inkSum(r.strokes), solid, solid * 0.01);
}

TEST_F(StrokePass, HiddenObjectDrawsNothingAndWritesNoPaths) {
    const std::string dir = inkray::testing::tempDir("hidden_svg");
    auto scene = [](bool wall) {
        return std::string(R"(
Format 160 120 1
PixelSamples 1 1
Projection "perspective" "fov" [40]
Translate 0 0 6
WorldBegin
  LightSource "distantlight" 1 "from" [0 0 -1] "to" [0 0 0]
  AttributeBegin
    Attribute "strokes" "float pixelspacing" [4]
    Sphere 1 -1 1 360
  AttributeEnd
)") +
               (wall ? R"(  Polygon "P" [-4 -4 -2  4 -4 -2  4 4 -2  -4 4 -2]
)"
                     : "") +
               "WorldEnd\n";
    };
    auto paths = [](const strokes::StrokeSet& s, const std::string& file) {
        output::writeStrokeVectors(s, file, output::VectorFormat::Svg);
        std::ifstream in(file);
        std::stringstream ss;
        ss << in.rdbuf();
        const std::string text = ss.str();
        size_t n = 0;
        for (size_t at = text.find("<path"); at != std::string::npos;
             at = text.find("<path", at + 1))
            ++n;
        return n;
    };
    Rendered open = renderStrokes(scene(false));
    Rendered hidden = renderStrokes(scene(true));
    EXPECT_GT(open.strokes.pieces.size(), 8u);
    EXPECT_GT(open.strokes.stats.visibleSamples, 1000u);
    EXPECT_EQ(hidden.strokes.stats.samples, open.strokes.stats.samples);  // the same lines...
    EXPECT_EQ(hidden.strokes.stats.visibleSamples, 0u);                   // ...all hidden
    EXPECT_TRUE(hidden.strokes.pieces.empty());
    const size_t background =
        paths(strokes::StrokeSet{160, 120, {1, 1, 1}, {}, {}, {}}, dir + "/empty.svg");
    EXPECT_EQ(paths(hidden.strokes, dir + "/hidden.svg"), background);
    EXPECT_EQ(paths(open.strokes, dir + "/open.svg"), background + open.strokes.pieces.size());
    // Back faces are culled and the far side is hidden: at most the front half's lines show.
    EXPECT_LT(open.strokes.stats.visibleSamples, open.strokes.stats.samples * 6 / 10);
}

TEST_F(StrokePass, ToneOnALitSphereFollowsTheDiffuseShade) {
    // The default width and density formulas (docs/strokes.md), through the
    // hierarchy's fade-in: blurred, the ink should be 1 - N.L, compared with the
    // default surface's Lambert shade of the same frame (0.057 when written).
    const std::string strokeLine = R"(Attribute "strokes" "float pixelspacing" [5])";
    const std::string rib = R"(
Format 320 320 1
PixelSamples 1 1
PixelFilter "box" 1 1
Projection "perspective" "fov" [30]
Option "strokes" "string composite" ["over"]
Translate 0 0 4.2
WorldBegin
  LightSource "distantlight" 1 "from" [-1 1 -1] "to" [0 0 0] "intensity" [1]
  AttributeBegin
    STROKES
    Sphere 1 -1 1 360
  AttributeEnd
WorldEnd
)";
    std::string withStrokes = rib, plain = rib;
    withStrokes.replace(rib.find("STROKES"), 7, strokeLine);
    plain.replace(rib.find("STROKES"), 7, "");
    Rendered r = renderStrokes(withStrokes);
    const output::Image& img = r.images[0];
    const int W = img.width, H = img.height;
    const int ia = img.channelIndex("strokes.A");
    ASSERT_GE(ia, 0);
    std::vector<float> ink(size_t(W * H)), alpha(size_t(W * H));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            ink[size_t(y * W + x)] = img.at(x, y)[ia], alpha[size_t(y * W + x)] = img.at(x, y)[3];
    // The shade without strokes: the same frame with the strokes off.
    auto shade = inkray::testing::renderRib(plain);
    const float sigma = 4;
    const int rad = int(3 * sigma);
    std::vector<float> blur(ink.size(), 0.f), tmp(ink.size(), 0.f);
    std::vector<float> k(size_t(2 * rad + 1));
    float ks = 0;
    for (int i = -rad; i <= rad; ++i)
        ks += k[size_t(i + rad)] = std::exp(-0.5f * float(i * i) / (sigma * sigma));
    for (float& v : k) v /= ks;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -rad; i <= rad; ++i)
                s += k[size_t(i + rad)] * ink[size_t(y * W + std::clamp(x + i, 0, W - 1))];
            tmp[size_t(y * W + x)] = s;
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -rad; i <= rad; ++i)
                s += k[size_t(i + rad)] * tmp[size_t(std::clamp(y + i, 0, H - 1) * W + x)];
            blur[size_t(y * W + x)] = s;
        }
    // Pixels well inside the disc (the blur does not reach the background there).
    const float cx = W * 0.5f, cy = H * 0.5f,
                radius = 0.5f * W / (std::tan(15 * 3.14159265f / 180) * 4.2f) * 1.0f;
    double err = 0;
    int n = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float d = std::hypot(x + 0.5f - cx, y + 0.5f - cy);
            if (d > radius * 0.8f - 2 * sigma) continue;
            const float diffuse = std::clamp(shade[0].at(x, y)[0], 0.f, 1.f);
            err += std::fabs(double(blur[size_t(y * W + x)]) - double(1 - diffuse));
            ++n;
        }
    ASSERT_GT(n, 1000);
    const double mae = err / n;
    std::printf("tone_mae=%.4f over %d pixels\n", mae, n);
    EXPECT_LT(mae, 0.07);
}

// Renders share lines, compiled formulas and messages only through a Session
// (issue 12): one session's second render reuses its lines from memory; a render
// in another session (or none) traces them again and counts its own messages.
// Planes interpolated between control planes (the paper's interactive mode):
// two control planes across the square with 3 between give 5 lines, the middle one
// halfway, turned halfway between the two normals.
TEST_F(StrokePass, SplinePlanesInterpolateBetweenControlPlanes) {
    Rendered r = renderStrokes(square(R"("string lines" ["sections"] "string planes" ["spline"] "string width" ["1"]
        "point controlpoints" [-0.5 0 0  0.5 0 0] "vector controlnormals" [1 0 0  1 0.2 0] "float between" [3])"));
    EXPECT_EQ(r.strokes.stats.lines, 5u);
    std::vector<float> xs;
    for (const auto& p : r.strokes.pieces) {
        double sx = 0;
        for (const V2f& q : p.points) sx += q.x;
        xs.push_back(float(sx / double(p.points.size())));
    }
    std::sort(xs.begin(), xs.end());
    ASSERT_GE(xs.size(), 5u);
    EXPECT_NEAR(xs[0], 50, 1.5);   // x = -0.5 at 100 pixels per unit
    EXPECT_NEAR(xs.back(), 150, 6);
}

// The shipped line styles (shaders/pen.sl, engraving.sl, unsteady.sl): the
// unsteady hand moves the lines sideways by at most its amplitude, the same way
// in every render; the engraving is solid and tapers at both ends.
TEST_F(StrokePass, LineStyleShaders) {
    // A mid tone (a matte square at half the light) to draw.
    const std::string base = R"(Surface "matte" "float Kd" [0.5] Attribute "strokes" "string lines" ["sections"] "vector normal" [1 0.3 0] "string shader" [")";
    Rendered pen = renderStrokes(square(base + R"(pen"])"));
    Rendered wobbly = renderStrokes(square(base + R"(unsteady"])"));
    Rendered again = renderStrokes(square(base + R"(unsteady"])"), 1);
    ASSERT_FALSE(pen.strokes.pieces.empty());
    ASSERT_EQ(wobbly.strokes.pieces.size(), again.strokes.pieces.size());
    for (size_t i = 0; i < wobbly.strokes.pieces.size(); ++i)
        EXPECT_EQ(wobbly.strokes.pieces[i].points, again.strokes.pieces[i].points);
    // Moved, but by at most the amplitude (0.8 px) from the pen's line.
    double moved = 0;
    size_t compared = 0;
    for (size_t i = 0; i < std::min(pen.strokes.pieces.size(), wobbly.strokes.pieces.size()); ++i) {
        const auto& a = pen.strokes.pieces[i].points;
        const auto& b = wobbly.strokes.pieces[i].points;
        if (a.size() != b.size()) continue;
        for (size_t k = 0; k < a.size(); ++k) {
            const double d = (a[k] - b[k]).length();
            EXPECT_LE(d, 0.8 + 1e-3);
            moved = std::max(moved, d);
            ++compared;
        }
    }
    EXPECT_GT(compared, 100u);
    EXPECT_GT(moved, 0.2);
    Rendered engraved = renderStrokes(square(base + R"(engraving"])"));
    ASSERT_FALSE(engraved.strokes.pieces.empty());
    EXPECT_EQ(engraved.strokes.stats.dots, 0u);
}

TEST_F(StrokePass, RendersShareStateOnlyThroughTheirSession) {
    const std::string rib = square(R"("string width" ["1"])", R"(Option "strokes" "string cache" ["off"])");
    render::Session a, b;
    EXPECT_EQ(renderStrokes(rib, 2, &a).strokes.stats.tracedLayers, 1u);
    const Rendered again = renderStrokes(rib, 2, &a);
    EXPECT_EQ(again.strokes.stats.tracedLayers, 0u) << "the session keeps the lines";
    EXPECT_EQ(renderStrokes(rib, 2, &b).strokes.stats.tracedLayers, 1u) << "another session does not see them";
    EXPECT_EQ(renderStrokes(rib).strokes.stats.tracedLayers, 1u) << "nor does a render without one";
    EXPECT_GT(a.lines.points(), 0u);
    // A formula that does not compile is reported by every render that uses it (the
    // compiled result is kept), to the render's session alone.
    const std::string bad = square(R"("string width" ["light +"])", R"(Option "strokes" "string cache" ["off"])");
    render::Session c;
    c.diagnostics.setQuiet(true);
    renderStrokes(bad, 2, &c);
    renderStrokes(bad, 2, &c);
    EXPECT_EQ(c.diagnostics.errorCount(), 2);
    EXPECT_EQ(a.diagnostics.errorCount(), 0);
    EXPECT_EQ(c.formulas.byKey.size(), 1u);
}

TEST_F(StrokePass, LinesAreCachedOnDiskAndCorruptFilesAreIgnored) {
    const std::string rib = square(R"("string width" ["1"])");
    Rendered first = renderStrokes(rib);
    EXPECT_EQ(first.strokes.stats.tracedLayers, 1u);
    size_t files = 0;
    std::string file;
    for (auto& e : std::filesystem::recursive_directory_iterator(cache_))
        if (e.path().extension() == ".lines") ++files, file = e.path().string();
    ASSERT_EQ(files, 1u);
    Rendered second = renderStrokes(rib);
    EXPECT_EQ(second.strokes.stats.cachedLayers, 1u);
    ASSERT_EQ(first.strokes.pieces.size(), second.strokes.pieces.size());
    for (size_t i = 0; i < first.strokes.pieces.size(); ++i)
        EXPECT_EQ(first.strokes.pieces[i].points, second.strokes.pieces[i].points);
    // A truncated file is not trusted: the lines are traced again and rewritten.
    std::filesystem::resize_file(file, std::filesystem::file_size(file) / 2);
    Rendered third = renderStrokes(rib);
    EXPECT_EQ(third.strokes.stats.tracedLayers, 1u);
    EXPECT_EQ(third.strokes.pieces.size(), first.strokes.pieces.size());
    // Same picture whatever the thread count.
    Rendered one = renderStrokes(rib, 1);
    ASSERT_EQ(one.strokes.pieces.size(), first.strokes.pieces.size());
    for (size_t i = 0; i < one.strokes.pieces.size(); ++i)
        EXPECT_EQ(one.strokes.pieces[i].widths, first.strokes.pieces[i].widths);
}

TEST_F(StrokePass, ThreeLayersCrossAtTheirAngles) {
    Rendered r = renderStrokes(
        square(R"("float rotation" [0 60 120] "color color" [0 0 0  0.6 0 0  0 0 0.6] "string width" ["1"])"));
    ASSERT_EQ(r.strokes.layers.size(), 3u);
    // Each layer's mean direction, 60 degrees apart (modulo 180).
    double angle[3] = {0, 0, 0};
    for (int l = 0; l < 3; ++l) {
        double cx = 0, cy = 0;
        for (const auto& p : r.strokes.pieces) {
            if (p.layer != uint32_t(l)) continue;
            const V2f d = p.points.back() - p.points.front();
            const double a = std::atan2(double(d.y), double(d.x));
            cx += std::cos(2 * a), cy += std::sin(2 * a);
        }
        angle[l] = 0.5 * std::atan2(cy, cx) * 180 / M_PI;
    }
    for (int l = 1; l < 3; ++l) {
        double diff = std::fmod(std::fabs(angle[l] - angle[0]), 180.0);
        diff = std::min(diff, 180 - diff);
        EXPECT_NEAR(diff, 60, 3) << "layer " << l;
    }
    EXPECT_EQ(r.strokes.layers[1].color, V3f(0.6f, 0, 0));
}

// Prioritized drawing with halos (docs/sections.md): a later line with a halo
// clears paper across an earlier one, in the raster and as a paper-coloured path
// drawn before it in the SVG.
TEST(StrokeDrawing, HalosClearPaperAroundLaterLines) {
    strokes::StrokeSet s;
    s.width = 40, s.height = 40;
    s.background = V3f(1, 1, 1);
    s.layers.push_back({V3f(0, 0, 0), 0, 0});
    strokes::StrokePiece first, later;
    first.points = {V2f(20, 2), V2f(20, 38)}, first.widths = {4, 4};
    later.points = {V2f(2, 20), V2f(38, 20)}, later.widths = {2, 2};
    later.priority = 1, later.halo = 3;
    s.pieces = {later, first};  // priority, not order, decides
    const auto px = output::rasterizeStrokes(s, 0, 0, 40, 40);
    auto alpha = [&](int x, int y) { return px[(size_t(y) * 40 + size_t(x)) * 4 + 3]; };
    EXPECT_GT(alpha(20, 20), 0.9f);   // the later line, over the crossing
    EXPECT_LT(alpha(20, 17), 0.05f);  // its halo cleared the earlier line there
    EXPECT_GT(alpha(20, 10), 0.9f);   // the earlier line away from it
    const std::string file = ::testing::TempDir() + "/halo.svg";
    output::writeStrokeVectors(s, file, output::VectorFormat::Svg);
    std::ifstream in(file);
    const std::string svg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t black1 = svg.find("fill:rgb(0%,0%,0%)"), white = svg.find("fill:rgb(100%,100%,100%)", black1 + 1);
    ASSERT_NE(black1, std::string::npos);
    ASSERT_NE(white, std::string::npos) << "the halo is a path";
    EXPECT_NE(svg.find("fill:rgb(0%,0%,0%)", white), std::string::npos) << "the later line after its halo";
    std::remove(file.c_str());
}

// The raster is drawn in bands of rows: a piece across a band's edge gets, pixel
// for pixel, the coverage of the same piece moved to lie inside one band.
TEST(StrokeDrawing, BandEdgesDoNotShowInTheRaster) {
    auto draw = [](float dy) {
        strokes::StrokeSet s;
        s.width = 60, s.height = 200;
        s.layers.push_back({V3f(0, 0, 0), 0, 0});
        strokes::StrokePiece p;
        p.points = {V2f(10.3f, 50.6f + dy), V2f(30.8f, 57.1f + dy), V2f(50.2f, 79.4f + dy)};
        p.widths = {3.1f, 5.7f, 2.2f};
        strokes::StrokePiece dot;
        dot.dot = true, dot.points = {V2f(22.4f, 63.7f + dy)}, dot.widths = {6.3f};
        s.pieces = {p, dot};
        return output::rasterizeStrokes(s, 0, 0, 60, 200);
    };
    const auto across = draw(0), inside = draw(18);  // rows 47..83 cross row 64; 65..101 do not
    size_t inked = 0;
    for (int y = 0; y + 18 < 200; ++y)
        for (int x = 0; x < 60; ++x)
            for (int c = 0; c < 4; ++c) {
                const float a = across[(size_t(y) * 60 + size_t(x)) * 4 + size_t(c)];
                ASSERT_EQ(a, inside[(size_t(y + 18) * 60 + size_t(x)) * 4 + size_t(c)]) << x << "," << y;
                inked += c == 3 && a > 0;
            }
    EXPECT_GT(inked, 100u);
}

// The same strokes give the same SVG and PDF bytes in any process: as frame 5 of a
// batch or alone (Cairo numbers its surfaces process-wide), and on any day.
TEST(StrokeDrawing, VectorFilesDoNotDependOnTheProcess) {
    strokes::StrokeSet s;
    s.width = 50, s.height = 40;
    s.layers.push_back({V3f(0, 0, 0), 0, 0});
    strokes::StrokePiece p;
    p.points = {V2f(5, 5), V2f(40, 30)}, p.widths = {2, 3};
    s.pieces = {p};
    auto write = [&](output::VectorFormat f, const std::string& name) {
        const std::string file = ::testing::TempDir() + "/" + name;
        output::writeStrokeVectors(s, file, f);
        std::ifstream in(file, std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        std::remove(file.c_str());
        return bytes;
    };
    const std::string svg1 = write(output::VectorFormat::Svg, "same1.svg"), pdf1 = write(output::VectorFormat::Pdf, "same1.pdf");
    // Other Cairo surfaces made in between (the stroke raster makes one per band).
    for (int k = 0; k < 5; ++k) output::rasterizeStrokes(s, 0, 0, 50, 40);
    const std::string svg2 = write(output::VectorFormat::Svg, "same2.svg"), pdf2 = write(output::VectorFormat::Pdf, "same2.pdf");
    EXPECT_EQ(svg1, svg2);
    EXPECT_NE(svg1.find("<g id=\"surface1\">"), std::string::npos);
    EXPECT_EQ(pdf1, pdf2);
    EXPECT_EQ(pdf1.find("/CreationDate"), std::string::npos);
}

TEST(StrokeDrawing, SvgIdsAreNumberedPerFile) {
    // (One number per Cairo surface, whatever the prefix.)
    EXPECT_EQ(output::stableSvgIds("<g id=\"surface12\"><use xlink:href=\"#surface12\"/><image id=\"image30\"/>"
                                   "<use xlink:href=\"#image30\"/><g id=\"surface40\"><mask id=\"mask3\"/>"
                                   "<text>surface9</text><path d=\"M 1 2\" style=\"fill:url(#surface40);\"/>"),
              "<g id=\"surface1\"><use xlink:href=\"#surface1\"/><image id=\"image2\"/>"
              "<use xlink:href=\"#image2\"/><g id=\"surface3\"><mask id=\"mask3\"/>"
              "<text>surface9</text><path d=\"M 1 2\" style=\"fill:url(#surface3);\"/>");
}

TEST(StrokeAttributes, BadValuesGiveClearErrors) {
    auto err = [](const std::string& attrs) {
        return errorOf([&] {
            buildScene("WorldBegin\nAttribute \"strokes\" " + attrs +
                       "\nSphere 1 -1 1 360\nWorldEnd\n");
        });
    };
    EXPECT_EQ(err(R"("float wobble" [1])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"wobble\": unknown (known: layers "
              "lines silhouettes creases borders creaseangle field rotation spacing "
              "pixelspacing step minlength color width density shader dotspacing taper tiplength "
              "minpiece silhouettefade smoothing homogeneity "
              "anisotropy tipapproach twosided planes normal normalspace axis axissmoothing keepnear minbranch tone "
              "halo controlpoints controlnormals between roi roicurve roiscale horizonwidth horizonspacing "
              "silhouette jitter g sphh sphsteps fluidthresholds widthbefore widthafter spacingbefore spacingafter silhouettebefore "
              "silhouetteafter)");
    // Perspective contouring (docs/contouring.md).
    EXPECT_EQ(err(R"("string lines" ["contouring"] "point axis" [0 0 0 0 0 1])"),
              "test.rib:2:1: error: Attribute \"strokes\": lines \"contouring\" need an axis curve of at least 3 "
              "points (\"point axis\" [...]), got 2");
    EXPECT_EQ(err(R"("string lines" ["contouring"] "point axis" [0 0 0 0 0 1 0 0 2] "float roi" [0.8 1.2])"),
              "test.rib:2:84: error: Attribute \"strokes\" \"roi\": [0.8, 1.2] is not a range inside the axis "
              "(0 <= start < end <= 1)");
    EXPECT_EQ(err(R"("string lines" ["contouring"] "point axis" [0 0 0 0 0 1 0 0 2] "float roi" [0.5 0.7 0.6 0.9])"),
              "test.rib:2:84: error: Attribute \"strokes\" \"roi\": [0.6, 0.9] overlaps the one before (give them "
              "in order, apart)");
    EXPECT_EQ(err(R"("string lines" ["contouring"] "point axis" [0 0 0 0 0 1 0 0 2] "float widthafter" [0 1 0.5 2 0.4 1])"),
              "test.rib:2:84: error: Attribute \"strokes\" \"widthafter\": the function curve is not monotone in "
              "its parameter (each x must be larger than the one before)");
    EXPECT_EQ(err(R"("string lines" ["contouring"] "point axis" [0 0 0 0 0 1 0 0 2] "point roicurve" [0 0 0 1 0 0])"),
              "test.rib:2:84: error: Attribute \"strokes\" \"roicurve\": a closed curve needs at least 3 points, got 2");
    // The longest parameter sets the layer count; a shorter one (not 1) is an error.
    EXPECT_EQ(err(R"("float rotation" [0 45] "float spacing" [1 2 3])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"rotation\": 2 values for 3 layers "
              "(give 1 or 3)");
    EXPECT_EQ(err(R"("string field" ["water"])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"field\": unknown field 'water' "
              "(known: curvature fluid)");
    // Fluid fields (docs/fluid.md).
    EXPECT_EQ(err(R"("string field" ["fluid"] "vector g" [0 0 0])"),
              "test.rib:2:46: error: Attribute \"strokes\" \"g\": the zero vector has no direction");
    EXPECT_EQ(err(R"("string field" ["fluid"] "float fluidthresholds" [0.1 0.5])"),
              "test.rib:2:46: error: Attribute \"strokes\" \"fluidthresholds\": theta1 (highlights) must not be below "
              "theta2 (shadows)");
    EXPECT_EQ(err(R"("string field" ["fluid"] "float sphh" [0])"),
              "test.rib:2:46: error: Attribute \"strokes\" \"sphh\": the smoothing length must be > 0");
    EXPECT_EQ(err(R"("string lines" ["outlines"])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"lines\": unknown kind 'outlines' "
              "(known: streamlines contours sections contouring curves)");
    EXPECT_EQ(err(R"("string lines" ["contours"] "float creaseangle" [200])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"creaseangle\": 200 is out of range [0, 180]");
    EXPECT_EQ(err(R"("float taper" [2])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"taper\": 2 is out of range [0, 1]");
    EXPECT_EQ(err(R"("int layers" [40])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"layers\": must be a whole number from "
              "0 to 16");
    EXPECT_EQ(err(R"("float width" [1])"),
              "test.rib:2:21: error: Attribute \"strokes\" \"width\": expected a string");
    // Section layers (docs/sections.md).
    EXPECT_EQ(err(R"("string lines" ["sections"] "vector normal" [0 0 0])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"normal\": the zero vector has no direction");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string planes" ["bones"])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"planes\": unknown placement 'bones' "
              "(known: parallel axis spline skeleton)");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string planes" ["skeleton"] "float minbranch" [2])"),
              "test.rib:2:78: error: Attribute \"strokes\" \"minbranch\": 2 is out of range [0, 1]");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string planes" ["axis"] "point axis" [0 0 0])"),
              "test.rib:2:74: error: Attribute \"strokes\" \"axis\": an axis curve needs at least 2 points, got 1");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string planes" ["axis"])"),
              "test.rib:2:1: error: Attribute \"strokes\": planes \"axis\" need an axis curve (\"point axis\" [...])");
    EXPECT_EQ(err(R"("string lines" ["sections"] "point axis" [0 0 0 0 0 0])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"axis\": the curve has no length");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string planes" ["spline"] "point controlpoints" [0 0 0 1 0 0] "vector controlnormals" [1 0 0])"),
              "test.rib:2:1: error: Attribute \"strokes\": planes \"spline\" need 2 or more control planes: as many "
              "\"point controlpoints\" as \"vector controlnormals\" (got 2 and 1)");
    EXPECT_EQ(err(R"("string lines" ["sections"] "vector controlnormals" [0 0 0])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"controlnormals\": a zero or non-finite normal");
    EXPECT_EQ(err(R"("string lines" ["sections"] "string normalspace" ["camera"])"),
              "test.rib:2:49: error: Attribute \"strokes\" \"normalspace\": unknown space 'camera' "
              "(known: object world shader)");
    // Layers 0 turns the pass off again.
    scene::SceneDesc s = buildScene(
        "WorldBegin\nAttribute \"strokes\" \"float rotation\" [0 90]\nAttribute \"strokes\" \"int "
        "layers\" [0]\nSphere 1 -1 1 360\nWorldEnd\n");
    EXPECT_TRUE(s.attributes[s.meshes[0].attributes].strokes.empty());
    EXPECT_FALSE(render::sceneHasStrokes(s));
}

TEST_F(StrokePass, AwkwardMeshesDrawWithoutCrashing) {
    // A fan of three faces on one edge (non-manifold), a hole, and a degenerate face.
    const std::string rib = R"(
Format 100 100 1
Projection "perspective" "fov" [40]
Translate 0 0 5
WorldBegin
  Attribute "strokes" "float spacing" [0.05]
  PointsPolygons [3 3 3 3 3] [0 1 2  0 2 3  0 1 4  0 1 5  6 6 7]
    "P" [-1 -1 0  1 -1 0  1 1 0  -1 1 0  0 -1 1  0 -1 -1  2 2 0  3 3 0]
WorldEnd
)";
    Rendered r = renderStrokes(rib);
    for (const auto& p : r.strokes.pieces)
        for (size_t k = 0; k < p.points.size(); ++k) {
            EXPECT_TRUE(std::isfinite(p.points[k].x) && std::isfinite(p.points[k].y));
            EXPECT_TRUE(std::isfinite(p.widths[k]) && p.widths[k] >= 0);
        }
}

// Perspective contouring drawn (docs/contouring.md): a tube seen from the side
// with a ROI in its middle. The line at the horizon is drawn at the rule's width
// (horizonwidth, 3 px) to 1%, lines are wider and further apart at the horizon
// than towards the ends, and the SVG holds every piece as a filled outline (the
// vector file keeps the variable width).
TEST_F(StrokePass, ContouringDrawsTheRulesWidthsAndSpacings) {
    const Rendered r = renderStrokes(R"(
Format 480 200 1
PixelSamples 1 1
Projection "orthographic"
ScreenWindow -2.4 2.4 -1 1
Translate 0 0 6
WorldBegin
  LightSource "distantlight" 1 "from" [0 0 -1] "to" [0 0 0]
  AttributeBegin
    Rotate 90 0 1 0
    Attribute "strokes" "string lines" ["contouring"] "float pixelspacing" [5] "float jitter" [0]
      "float silhouette" [0] "point axis" [0 0 -2  0 0 0  0 0 2] "float roi" [0.35 0.65] "float silhouettefade" [0]
    Cylinder 0.6 -2 2 360
  AttributeEnd
WorldEnd
)");
    const auto& pieces = r.strokes.pieces;
    ASSERT_GT(pieces.size(), 40u);
    struct Line {
        float x, width;
    };
    std::vector<Line> lines;
    for (const auto& p : pieces) {
        float x = 0, w = 0;
        for (size_t k = 0; k < p.points.size(); ++k) x += p.points[k].x, w = std::max(w, p.widths[k]);
        lines.push_back({x / float(p.points.size()), w});
    }
    std::sort(lines.begin(), lines.end(), [](const Line& a, const Line& b) { return a.x < b.x; });
    // The horizon line: at the middle of the frame, the widest.
    const auto widest = std::max_element(lines.begin(), lines.end(), [](const Line& a, const Line& b) { return a.width < b.width; });
    EXPECT_NEAR(widest->x, 240, 3);
    EXPECT_NEAR(widest->width, 3.f, 0.03f);
    // Wider and further apart at the horizon than at the ends.
    auto gapNear = [&](float x) {
        size_t i = 0;
        while (i + 1 < lines.size() && lines[i + 1].x < x) ++i;
        return lines[std::min(i + 1, lines.size() - 1)].x - lines[i].x;
    };
    EXPECT_GT(gapNear(250), 1.5f * gapNear(40));
    EXPECT_GT(widest->width, 1.5f * lines.front().width);
    // The SVG: one filled path per piece, over the background.
    const std::string file = ::testing::TempDir() + "/contouring.svg";
    output::writeStrokeVectors(r.strokes, file, output::VectorFormat::Svg);
    std::ifstream in(file);
    const std::string svg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    size_t paths = 0;
    for (size_t at = svg.find("<path"); at != std::string::npos; at = svg.find("<path", at + 1)) ++paths;
    EXPECT_GE(paths, pieces.size());
    std::remove(file.c_str());
}

// Fluid layers' tone levels (docs/fluid.md; Paiva et al.): with gravity straight
// down, fluid_d is the normal's y on a sphere seen from the front: no lines above
// theta1 (0.4), the flow's lines from there down, the cross field's (rotation 90)
// only below theta2 (0.05).
TEST_F(StrokePass, FluidToneLevelsFollowTheTable) {
    const Rendered r = renderStrokes(R"(
Format 200 200 1
PixelSamples 1 1
Projection "orthographic"
ScreenWindow -1.1 1.1 -1.1 1.1
Translate 0 0 6
WorldBegin
  LightSource "distantlight" 1 "from" [0 0 -1] "to" [0 0 0]
  Attribute "strokes" "float layers" [2] "string field" ["fluid"] "vector g" [0 -9.81 0]
    "float rotation" [0 90] "float pixelspacing" [5]
  Sphere 1 -1 1 360
WorldEnd
)");
    size_t count[2] = {0, 0}, below[2] = {0, 0};
    for (const auto& p : r.strokes.pieces) {
        const uint32_t layer = r.strokes.layers[p.layer].layer;
        for (size_t k = 0; k < p.points.size(); ++k) {
            if (p.widths[k] <= 0) continue;
            const float y = 1.1f - p.points[k].y / 200 * 2.2f;  // world y (raster y grows down)
            ++count[layer];
            const float limit = layer == 0 ? 0.4f : 0.05f;
            below[layer] += y <= limit + 0.03f;
        }
    }
    EXPECT_GT(count[0], 500u);
    EXPECT_GT(count[1], 200u);
    EXPECT_EQ(below[0], count[0]) << "the flow's lines stop at theta1";
    EXPECT_EQ(below[1], count[1]) << "the cross field's lines stop at theta2";
}

// Curves drawn as ink (explicit lines from a DCC): each curve is one stroke along its
// centre line, as wide in pixels as its own width, hidden where something is in
// front of it, and not drawn as a ribbon in the frame.
TEST_F(StrokePass, CurvesDrawnAsInkKeepTheirWidthAndAreHidden) {
    auto scene = [](const std::string& front) {
        return R"(
Format 200 200 1
PixelSamples 1 1
PixelFilter "box" 1 1
Projection "orthographic"
ScreenWindow -1 1 -1 1
Translate 0 0 5
WorldBegin
)" + front + R"(
  AttributeBegin
    Attribute "strokes" "string lines" ["curves"]
    Curves "linear" [2 2 2] "nonperiodic" "P" [-0.8 -0.5 0  0.8 -0.5 0  -0.8 0 0  0.8 0 0  -0.8 0.5 0  0.8 0.5 0]
      "width" [0.02 0.02  0.03 0.03  0.04 0.04]
  AttributeEnd
WorldEnd
)";
    };
    Rendered r = renderStrokes(scene(""));
    ASSERT_EQ(r.strokes.pieces.size(), 3u);
    EXPECT_EQ(r.strokes.stats.samples, r.strokes.stats.visibleSamples);
    // 100 pixels per unit: 2, 3 and 4 pixels wide; 160 pixels long.
    std::vector<float> widths;
    for (const auto& p : r.strokes.pieces) {
        EXPECT_NEAR(pieceLength(p), 160, 1);
        for (float w : p.widths) EXPECT_NEAR(w, p.widths.front(), 1e-4f);
        widths.push_back(p.widths.front());
    }
    std::sort(widths.begin(), widths.end());
    EXPECT_NEAR(widths[0], 2.f, 1e-3f);
    EXPECT_NEAR(widths[1], 3.f, 1e-3f);
    EXPECT_NEAR(widths[2], 4.f, 1e-3f);
    // The ribbons are not in the frame: its alpha is the ink's alone.
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 200; ++x)
            ASSERT_NEAR(inkray::testing::channel(r.images[0], x, y, "A"),
                        inkray::testing::channel(r.images[0], x, y, "strokes.A"), 1e-5f);
    // A card in front of the right half hides the right half of every line.
    Rendered hidden = renderStrokes(scene("Polygon \"P\" [0 -1 -1  1 -1 -1  1 1 -1  0 1 -1]\n"));
    ASSERT_EQ(hidden.strokes.pieces.size(), 3u);
    for (const auto& p : hidden.strokes.pieces) EXPECT_NEAR(pieceLength(p), 80, 6);  // (the visibility's 6-pixel tolerance)
    // Only Curves have curves: the layer is an error, left out.
    ::testing::internal::CaptureStderr();
    Rendered sphere = renderStrokes("WorldBegin\nAttribute \"strokes\" \"string lines\" [\"curves\"]\nSphere 1 -1 1 360\nWorldEnd\n");
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_TRUE(sphere.strokes.pieces.empty());
    EXPECT_NE(err.find("test.rib:2:1: error: Attribute \"strokes\" \"lines\" [\"curves\"] draws the curves of Curves "
                       "primitives; this is Sphere (test.rib:3:1)"),
              std::string::npos)
        << err;
}

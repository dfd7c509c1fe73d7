// The pen-and-ink shader (shaders/penink.sl): tone fidelity on a lit sphere, one
// filtered sample per pixel against 64, and its parameter edge cases.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cmath>

#include "temp_dir.h"
#include "test_util.h"
#include "tone.h"

using namespace inkray;

namespace {

// A square facing the camera, lit head-on with intensity `light`, hatched by penink
// with `params`; the mean ink coverage over its middle.
float meanInk(const std::string& params, float light) {
    const std::string rib =
        "Format 64 64 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"orthographic\"\n"
        "Display \"p.exr\" \"openexr\" \"rgba\"\nDisplayChannel \"float ink\"\nDisplay \"+p.exr\" \"openexr\" \"ink\"\n"
        "Translate 0 0 5\nWorldBegin\n"
        "LightSource \"distantlight\" 1 \"from\" [0 0 -1] \"to\" [0 0 0] \"intensity\" [" + std::to_string(light) + "]\n"
        "Surface \"penink\" " + params + "\nPolygon \"P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]\nWorldEnd\n";
    auto img = inkray::testing::renderRib(rib);
    double sum = 0;
    int n = 0;
    for (int y = 16; y < 48; ++y)
        for (int x = 16; x < 48; ++x) sum += inkray::testing::channel(img[0], x, y, "ink"), ++n;
    return float(sum / n);
}

}  // namespace

// Blurred ink coverage against 1 - N.L over a lit sphere (issue: <= 0.08, goal 0.05).
TEST(Penink, ToneFollowsTheLight) {
    const int res = 200;
    const float radiusPx = float(res) / 2 / std::tan(15 * float(M_PI) / 180) / 5;
    const output::Image img = tone::render(tone::sphereScene("Surface \"penink\"", res, 1));
    const tone::Result t = tone::measure(img, radiusPx / 18);
    EXPECT_GT(t.pixels, 15000);
    EXPECT_LE(t.mae, 0.05);
}

// One filtered sample per pixel against 64: at most 2% of pixels differ by more than 0.1.
TEST(Penink, UvHatchToneFollowsTheLight) {
    const int res = 200;
    const float radiusPx = float(res) / 2 / std::tan(15 * float(M_PI) / 180) / 5;
    const output::Image img = tone::render(tone::sphereScene("Rotate 90 1 0 0 Surface \"uvhatch\"", res, 1));
    EXPECT_LE(tone::measure(img, radiusPx * float(M_PI) / 20).mae, 0.05);
}

TEST(Penink, OneFilteredSampleMatchesSupersampling) {
    const std::string rib =
        "Format 160 120 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"perspective\" \"fov\" [40]\n"
        "Display \"aa.exr\" \"openexr\" \"rgba\"\nTranslate 0 -0.5 6\nRotate -15 1 0 0\nWorldBegin\n"
        "LightSource \"distantlight\" 1 \"from\" [-1 1.5 -1] \"to\" [0 0 0]\n"
        "AttributeBegin Surface \"penink\" Sphere 1 -1 1 360 AttributeEnd\n"
        "AttributeBegin Surface \"penink\" \"float detail\" [6]\n"
        "Polygon \"P\" [-30 -1 -4  30 -1 -4  30 -1 60  -30 -1 60] AttributeEnd\nWorldEnd\n";
    auto one = inkray::testing::renderRib(rib);
    std::string super = rib;
    super.replace(super.find("PixelSamples 1 1"), 16, "PixelSamples 8 8");
    auto many = inkray::testing::renderRib(super);
    int over = 0, total = 0;
    for (int y = 0; y < 120; ++y)
        for (int x = 0; x < 160; ++x, ++total)
            over += std::fabs(inkray::testing::channel(one[0], x, y, "R") - inkray::testing::channel(many[0], x, y, "R")) > 0.1f;
    EXPECT_LE(double(over) / total, 0.02) << over << " of " << total << " pixels differ by more than 0.1";
}

TEST(Penink, ParameterEdgeCases) {
    // No planes, or no ink width: paper only.
    EXPECT_EQ(meanInk("\"float planes\" [0]", 0), 0.f);
    EXPECT_EQ(meanInk("\"float widthofink1\" [0] \"float widthofink2\" [0] \"float widthofink3\" [0]", 0), 0.f);
    // autolod 0 (the original method): one plane at full width in the dark is solid ink.
    EXPECT_GT(meanInk("\"float autolod\" [0] \"float planes\" [1] \"float widthofink1\" [1]", 0), 0.99f);
    // With the level of detail, paper shows even in the dark: coverage stops at maxcoverage.
    EXPECT_NEAR(meanInk("\"float planes\" [1] \"float widthofink1\" [1]", 0), 0.9f, 0.02f);
    EXPECT_NEAR(meanInk("\"float planes\" [1] \"float maxcoverage\" [0.6]", 0), 0.6f, 0.02f);
    // Clip values outside [0, 1]: above, lines even in full light; below, none even in the dark.
    for (const char* mode : {"\"float autolod\" [0] ", ""}) {
        EXPECT_GT(meanInk(std::string(mode) + "\"float planes\" [1] \"float clipvalue1\" [3] \"float taperinitialise1\" [0.1]", 1),
                  mode[0] ? 0.5f : 0.3f) << mode;
        EXPECT_EQ(meanInk(std::string(mode) + "\"float planes\" [1] \"float clipvalue1\" [-1] \"float taperinitialise1\" [0.1]", 0),
                  0.f) << mode;
    }
    // A zero plane normal: that family draws nothing, and the shader says so once.
    ::testing::internal::CaptureStdout();
    const float zero = meanInk("\"float planes\" [1] \"vector direction1\" [0 0 0] \"float widthofink1\" [1]", 0);
    const std::string said = ::testing::internal::GetCapturedStdout();
    EXPECT_EQ(zero, 0.f);
    EXPECT_EQ(said, "penink: direction1 is a zero vector, so that family of planes draws no lines\n");
    // More light, less ink.
    EXPECT_GT(meanInk("", 0.2f), meanInk("", 0.6f));
    EXPECT_GT(meanInk("", 0.6f), meanInk("", 0.95f));
}

// Shader printf output is the render's, not the process's: a second render says
// again what the first said (each distinct line once per render, at most 256), so
// a long --watch session does not go silent.
TEST(Penink, ShaderPrintfIsPerRender) {
    const std::string params = "\"float planes\" [1] \"vector direction1\" [0 0 0] \"float widthofink1\" [1]";
    ::testing::internal::CaptureStdout();
    meanInk(params, 0);
    meanInk(params, 0);
    const std::string said = ::testing::internal::GetCapturedStdout();
    const std::string line = "penink: direction1 is a zero vector, so that family of planes draws no lines\n";
    EXPECT_EQ(said, line + line);
}

// The renderer's pen-and-ink pass: an outline ring at the silhouette of a sphere,
// none inside it; paper where nothing is; the layers in the main file.
TEST(Penink, OutlinesAndPaperLayers) {
    const std::string rib =
        "Option \"penink\" \"int composite\" [1] \"float outlinewidth\" [2] \"float outlinesoftness\" [0]"
        " \"color papercolor\" [0.9 0.85 0.8]\n"
        "Format 96 96 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"perspective\" \"fov\" [30]\n"
        "Display \"o.exr\" \"openexr\" \"rgba\"\nTranslate 0 0 5\nWorldBegin\n"
        "LightSource \"distantlight\" 1 \"from\" [0 0 -1] \"to\" [0 0 0] \"intensity\" [2]\n"
        "Surface \"penink\" \"float planes\" [0]\nSphere 1 -1 1 360\nWorldEnd\n";
    auto img = inkray::testing::renderRib(rib);
    ASSERT_EQ(img.size(), 1u);
    const output::Image& o = img[0];
    for (const char* c : {"hatch", "outline", "paper.R", "paper.G", "paper.B", "edge.R", "edge.G", "edge.B"})
        EXPECT_GE(o.channelIndex(c), 0) << c;
    // The sphere's radius on screen: 48 / tan(15 deg) / 5 = 35.8 pixels.
    auto outline = [&](int x, int y) { return inkray::testing::channel(o, x, y, "outline"); };
    EXPECT_EQ(outline(48, 48), 0.f);          // the middle of the sphere
    EXPECT_EQ(outline(5, 5), 0.f);            // far from it
    EXPECT_EQ(outline(48 + 36, 48), 1.f);     // on the silhouette
    EXPECT_EQ(outline(48, 48 - 36), 1.f);
    // Outlines are pen colour (black); paper shows where nothing is, and the frame is opaque.
    EXPECT_EQ(inkray::testing::channel(o, 48 + 36, 48, "R"), 0.f);
    EXPECT_NEAR(inkray::testing::channel(o, 5, 5, "R"), 0.9f, 1e-3f);
    EXPECT_NEAR(inkray::testing::channel(o, 5, 5, "B"), 0.8f, 1e-3f);
    EXPECT_EQ(inkray::testing::channel(o, 5, 5, "A"), 1.f);
}

namespace {

// A 20x20 grid bent by a travelling wave (frame f), with Pref the flat grid; the ink
// coverage binned by the surface coordinates (s, t) into a 32x32 map.
std::vector<float> inkInSurfaceCoordinates(int frame, bool withPref) {
    const int N = 20;
    std::string P, Pref, st, idx, nv;
    for (int j = 0; j <= N; ++j)
        for (int i = 0; i <= N; ++i) {
            const float s = float(i) / N, t = float(j) / N;
            const float x = -1 + 2 * s, y = -1 + 2 * t;
            // The deformation: a wave along x and a stretch; depth changes too.
            const float xd = x * (1 + 0.15f * float(frame)), z = 0.3f * std::sin(3 * x + float(frame));
            P += std::to_string(xd) + " " + std::to_string(y) + " " + std::to_string(z) + " ";
            Pref += std::to_string(x) + " " + std::to_string(y) + " 0 ";
            st += std::to_string(s) + " " + std::to_string(t) + " ";
        }
    for (int j = 0; j < N; ++j)
        for (int i = 0; i < N; ++i) {
            const int a = j * (N + 1) + i;
            nv += "4 ";
            idx += std::to_string(a) + " " + std::to_string(a + 1) + " " + std::to_string(a + N + 2) + " " + std::to_string(a + N + 1) + " ";
        }
    const std::string rib =
        "Format 400 400 1\nPixelSamples 3 3\nProjection \"orthographic\"\nScreenWindow -1.6 1.6 -1.6 1.6\n"
        "Display \"d.exr\" \"openexr\" \"rgba\"\nDisplayChannel \"float ink\"\nDisplay \"+d.exr\" \"openexr\" \"ink\"\n"
        "Display \"+d.exr\" \"openexr\" \"st\"\nTranslate 0 0 5\nWorldBegin\n"
        "LightSource \"distantlight\" 1 \"from\" [0 0 -1] \"to\" [0 0 0]\n"
        // Constant line widths (the clip value far above any light): only positions matter.
        // autolod 0: this measures how the lines follow Pref; the screen-space level of
        // detail would also (rightly) re-space them as the grid stretches by 30%.
        "Surface \"penink\" \"float autolod\" [0] \"float planes\" [2] \"float clipvalue1\" [5] \"float clipvalue2\" [5] \"float detail\" [6]"
        " \"float widthofink1\" [0.4] \"float widthofink2\" [0.4] \"float noiseamp\" [0.02]\n"
        "PointsPolygons [" + nv + "] [" + idx + "] \"P\" [" + P + "] \"facevarying float[2] st\" [] " +
        (withPref ? "\"vertex point Pref\" [" + Pref + "] " : "") + "\"vertex float[2] st\" [" + st + "]\nWorldEnd\n";
    std::string fixed = rib;
    fixed.erase(fixed.find("\"facevarying float[2] st\" [] "), std::string("\"facevarying float[2] st\" [] ").size());
    auto img = inkray::testing::renderRib(fixed);
    const int M = 32;
    std::vector<float> sum(M * M, 0.f), cnt(M * M, 0.f);
    const output::Image& o = img.at(0);
    for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
            if (inkray::testing::channel(o, x, y, "A") < 1) continue;
            const float s = inkray::testing::channel(o, x, y, "st.R"), t = inkray::testing::channel(o, x, y, "st.G");
            const int bi = std::clamp(int(s * M), 0, M - 1), bj = std::clamp(int(t * M), 0, M - 1);
            sum[size_t(bj * M + bi)] += inkray::testing::channel(o, x, y, "ink"), cnt[size_t(bj * M + bi)] += 1;
        }
    for (size_t k = 0; k < sum.size(); ++k) sum[k] = cnt[k] > 0 ? sum[k] / cnt[k] : -1;
    return sum;
}

float drift(const std::vector<float>& a, const std::vector<float>& b) {
    double d = 0;
    int n = 0;
    for (size_t k = 0; k < a.size(); ++k)
        if (a[k] >= 0 && b[k] >= 0) d += std::fabs(a[k] - b[k]), ++n;
    return n ? float(d / n) : 1.f;
}

}  // namespace

// Hatching through Pref follows a deforming mesh: the ink stays where it was in
// surface coordinates; hatching through P slides over the surface.
TEST(Penink, HatchingFollowsADeformingMesh) {
    const auto a = inkInSurfaceCoordinates(0, true), b = inkInSurfaceCoordinates(2, true);
    const auto pa = inkInSurfaceCoordinates(0, false), pb = inkInSurfaceCoordinates(2, false);
    const float withPref = drift(a, b), withoutPref = drift(pa, pb);
    EXPECT_LT(withPref, 0.04f);  // sampling differences only: the lines stay put
    EXPECT_GT(withoutPref, 5 * withPref) << "without Pref " << withoutPref << ", with Pref " << withPref;
    RecordProperty("drift_with_pref", std::to_string(withPref));
    RecordProperty("drift_without_pref", std::to_string(withoutPref));
    std::printf("drift_with_pref=%.4f drift_without_pref=%.4f\n", withPref, withoutPref);
}

// Paper from an image: the paper layer is the image times the paper colour.
TEST(Penink, PaperFromAnImage) {
    const std::string dir = inkray::testing::tempDir("penink_paper");
    const std::string file = dir + "/paper.png";
    {
        std::vector<unsigned char> px(8 * 8 * 3, 128);  // mid grey
        auto out = OIIO::ImageOutput::create(file);
        OIIO::ImageSpec spec(8, 8, 3, OIIO::TypeDesc::UINT8);
        ASSERT_TRUE(out && out->open(file, spec));
        out->write_image(OIIO::TypeDesc::UINT8, px.data());
        out->close();
    }
    const std::string rib = "Option \"penink\" \"int composite\" [1] \"string papertexture\" [\"" + file + "\"] \"color papercolor\" [1 1 0.5]\n"
                            "Format 32 32 1\nPixelSamples 1 1\nDisplay \"p.exr\" \"openexr\" \"rgba\"\nWorldBegin\nWorldEnd\n";
    auto img = inkray::testing::renderRib(rib);
    const float grey = 128.f / 255.f;
    EXPECT_NEAR(inkray::testing::channel(img[0], 10, 10, "paper.R"), grey, 2e-3f);
    EXPECT_NEAR(inkray::testing::channel(img[0], 10, 10, "paper.B"), grey * 0.5f, 2e-3f);
    EXPECT_NEAR(inkray::testing::channel(img[0], 10, 10, "G"), grey, 2e-3f);  // the empty frame is paper
}

// Rigid motion: with the shader bound inside the object's transformation, the
// hatching moves with the object (shader space); bound outside, it stays behind.
TEST(Penink, HatchingMovesWithTheObject) {
    auto ink = [&](float dx, bool inside) {
        const std::string move = "Translate " + std::to_string(dx) + " 0 0\n";
        const std::string surface = "Surface \"penink\" \"float detail\" [8]\n";
        const std::string rib =
            "Format 200 200 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"orthographic\"\n"
            "ScreenWindow -2 2 -2 2\nDisplay \"m.exr\" \"openexr\" \"rgba\"\nDisplayChannel \"float ink\"\n"
            "Display \"+m.exr\" \"openexr\" \"ink\"\nTranslate 0 0 5\nWorldBegin\n"
            "LightSource \"distantlight\" 1 \"from\" [0 0 -1] \"to\" [0 0 0] \"intensity\" [0.6]\n"
            "AttributeBegin\n" + (inside ? move + surface : surface + move) +
            "Polygon \"P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0]\nAttributeEnd\nWorldEnd\n";
        return inkray::testing::renderRib(rib).at(0);
    };
    // 0.52 units is 26 pixels (not a whole number of line spacings).
    auto difference = [&](bool inside) {
        const output::Image a = ink(0, inside), b = ink(0.52f, inside);
        double d = 0;
        int n = 0;
        for (int y = 60; y < 140; ++y)
            for (int x = 60; x < 140; ++x, ++n)
                d += std::fabs(inkray::testing::channel(a, x, y, "ink") - inkray::testing::channel(b, x + 26, y, "ink"));
        return d / n;
    };
    const double moving = difference(true), fixed = difference(false);
    EXPECT_LT(moving, 0.01);
    EXPECT_GT(fixed, 0.1);
}

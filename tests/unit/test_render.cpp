// The renderer against answers known in advance: silhouettes, depths, Lambert
// tones, filter normalization; plus determinism, crop, AOVs and instancing.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>

#include <sys/stat.h>

#include "render/camera.h"
#include "render/filter.h"
#include "output/image_diff.h"
#include "util/memory.h"
#include "util/random.h"
#include "temp_dir.h"
#include "test_util.h"

using namespace inkray;
using inkray::testing::channel;
using inkray::testing::renderRib;

namespace {

double sumChannel(const output::Image& img, const std::string& name) {
    int c = img.channelIndex(name);
    double s = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) s += img.at(x, y)[c];
    return s;
}

const char* kHeader = "Format 200 200 1\nPixelSamples 4 4\nPixelFilter \"box\" 1 1\n";

}  // namespace

TEST(Random, UniformAndPureFunctionOfTheKey) {
    const uint64_t f = SampleKey::frameHash(7, 3);
    EXPECT_EQ(f, SampleKey::frameHash(7, 3));
    EXPECT_NE(f, SampleKey::frameHash(7, 4));
    EXPECT_NE(f, SampleKey::frameHash(8, 3));
    // 64 bins over 256x256 pixels x 4 samples, both halves: a chi-square test.
    for (int half = 0; half < 2; ++half) {
        std::vector<int> bins(64, 0);
        double sum = 0;
        int n = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x)
                for (uint32_t s = 0; s < 4; ++s, ++n) {
                    uint32_t h = SampleKey::sampleHash(SampleKey::pixelKey(f, x, y), s);
                    float u = half ? uniformLow(h) : uniformHigh(h);
                    ASSERT_GE(u, 0.f);
                    ASSERT_LT(u, 1.f);
                    bins[size_t(u * 64)]++;
                    sum += u;
                }
        EXPECT_NEAR(sum / n, 0.5, 0.005);
        double expected = double(n) / 64, chi2 = 0;
        for (int b : bins) chi2 += (b - expected) * (b - expected) / expected;
        EXPECT_LT(chi2, 120);  // 63 degrees of freedom: p < 1e-5 beyond ~120
    }
    // Neighbouring pixels and samples decorrelate.
    EXPECT_NE(SampleKey::sampleHash(SampleKey::pixelKey(f, 1, 0), 0), SampleKey::sampleHash(SampleKey::pixelKey(f, 0, 1), 0));
}

TEST(Random, SamplesStayInsideTheirPixel) {
    // The largest jitter in the last stratum used to round up into the next pixel
    // (x + 0.999995 in float is x + 1 from x = 256 on), which wrote out of bounds.
    const float uMax = uniformHigh(0xffffffffu);
    for (int strata : {1, 2, 3, 7, 64})
        for (int x = 0; x < 65536; x += 1 + x / 64) {
            float p = render::stratumPosition(x, float(strata - 1), 1.f / float(strata), uMax);
            ASSERT_LT(p, float(x + 1)) << x << " " << strata;
            ASSERT_GE(p, float(x));
            ASSERT_EQ(int(p), x);
        }
}

TEST(Filters, WeightsAndSupport) {
    for (const char* name : {"box", "triangle", "gaussian", "catmull-rom", "mitchell", "sinc"}) {
        render::PixelFilter f(name, 4, 4);
        EXPECT_GT(f.eval(0, 0), 0.f) << name;
        EXPECT_EQ(f.eval(2.01f, 0), 0.f) << name;
        EXPECT_FLOAT_EQ(f.eval(0.7f, 0.3f), f.eval(-0.7f, -0.3f)) << name;
    }
    render::PixelFilter g("gaussian", 2, 2);
    EXPECT_FLOAT_EQ(g.eval(0.5f, 0), std::exp(-2.f * 0.25f));  // RiGaussianFilter at x = 1/2 width
    render::PixelFilter m("mitchell", 4, 4);
    EXPECT_NEAR(m.eval(1, 0) / m.eval(0, 0), (1.f / 18) / (16.f / 18), 1e-5f);
}

// The splat's tables give the filter's own weights (every filter but the radial
// catmull-rom is a product of an x and a y factor).
TEST(Filters, TablesMatchTheFilter) {
    for (const char* name : {"box", "triangle", "gaussian", "mitchell", "sinc"}) {
        render::PixelFilter f(name, 3, 2.5f);
        ASSERT_TRUE(f.separable()) << name;
        for (float x = -1.6f; x <= 1.6f; x += 0.037f)
            for (float y = -1.4f; y <= 1.4f; y += 0.041f)
                ASSERT_NEAR(f.weightX(x) * f.weightY(y), f.eval(x, y), 2e-5f) << name << " " << x << "," << y;
    }
    EXPECT_FALSE(render::PixelFilter("catmull-rom", 4, 4).separable());
}

// The running-integral tables (shading cells splatted by area): analytic for box
// and triangle, and the midpoint rule of the weights for the others.
TEST(Filters, AreasAreIntegralsOfTheWeights) {
    const render::PixelFilter box("box", 1, 1), tri("triangle", 2, 2);
    EXPECT_NEAR(box.areaX(-0.5f, 0.5f), 1, 1e-5);
    EXPECT_NEAR(box.areaX(-3, 0.25f), 0.75, 1e-4);
    EXPECT_NEAR(tri.areaX(-1, 1), 1, 1e-5);
    EXPECT_NEAR(tri.areaY(0, 1), 0.5, 1e-5);
    EXPECT_NEAR(tri.areaX(0.5f, 2), 0.125, 1e-5);
    for (const char* name : {"gaussian", "mitchell", "sinc"}) {
        const render::PixelFilter f(name, 3, 2.5f);
        for (float a = -1.7f; a < 1.6f; a += 0.29f) {
            const float b = a + 0.37f;
            double sum = 0;
            for (int k = 0; k < 1000; ++k) sum += f.weightX(a + (b - a) * (float(k) + 0.5f) / 1000) * (b - a) / 1000;
            EXPECT_NEAR(f.areaX(a, b), sum, 1e-4) << name << " " << a;
            EXPECT_NEAR(f.areaY(a, b), -f.areaY(b, a), 1e-7);
        }
    }
}

// A constant colour stays constant through every filter: the weights are normalized.
TEST(Filters, ConstantImageStaysConstant) {
    for (const char* name : {"box", "triangle", "gaussian", "catmull-rom", "mitchell", "sinc"}) {
        std::string rib = std::string("Format 48 32 1\nPixelSamples 2 2\nPixelFilter \"") + name +
                          "\" 3 3\nProjection \"orthographic\"\nWorldBegin\n"
                          "LightSource \"ambientlight\" 1 \"intensity\" [1]\nColor [0.3 0.6 0.9]\n"
                          "Polygon \"P\" [-5 -5 1  5 -5 1  5 5 1  -5 5 1]\nWorldEnd\n";
        auto img = renderRib(rib);
        for (int y = 0; y < img[0].height; ++y)
            for (int x = 0; x < img[0].width; ++x) {
                ASSERT_NEAR(channel(img[0], x, y, "R"), 0.3f, 5e-5f) << name << " " << x << "," << y;
                ASSERT_NEAR(channel(img[0], x, y, "B"), 0.9f, 5e-5f) << name;
                ASSERT_NEAR(channel(img[0], x, y, "A"), 1.f, 1e-5f) << name;
            }
    }
}

TEST(Render, OrthographicSphereSilhouette) {
    // Screen window 4 units over 200 pixels: radius 1 is 50 pixels, area pi 50^2.
    auto img = renderRib(std::string(kHeader) +
                         "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nTranslate 0 0 5\n"
                         "WorldBegin\nSphere 1 -1 1 360\nWorldEnd\n");
    double area = sumChannel(img[0], "A");
    EXPECT_NEAR(area, M_PI * 2500, 0.005 * M_PI * 2500);
}

TEST(Render, PerspectiveSphereSilhouette) {
    // Silhouette radius tan(asin(r/d)) / tan(fov/2) in half-widths.
    const double r = 1, d = 5, fov = 40;
    double radius = std::tan(std::asin(r / d)) / std::tan(fov * M_PI / 360) * 100;
    auto img = renderRib(std::string(kHeader) + "Projection \"perspective\" \"fov\" [40]\nTranslate 0 0 5\n"
                                                "WorldBegin\nSphere 1 -1 1 360\nWorldEnd\n");
    EXPECT_NEAR(sumChannel(img[0], "A"), M_PI * radius * radius, 0.005 * M_PI * radius * radius) << radius;
}

TEST(Render, DepthOfAPlane) {
    auto img = renderRib(std::string(kHeader) + "Display \"x.exr\" \"exr\" \"rgbaz\"\n"
                                                "Projection \"perspective\" \"fov\" [60]\nWorldBegin\n"
                                                "Polygon \"P\" [-10 -10 3  10 -10 3  10 10 3  -10 10 3]\n"
                                                "Rotate 90 1 0 0\nWorldEnd\n");
    for (int y = 0; y < 200; y += 17)
        for (int x = 0; x < 200; x += 13) ASSERT_NEAR(channel(img[0], x, y, "Z"), 3.f, 1e-5f);
}

// Footprint samples (one sample per pixel): on a ground plane running to the
// horizon, only the pixels whose depth differs from a neighbour's by more than 2%
// take 6 x 6 more; every other pixel keeps its one sample bit for bit, and the
// result is the same for 1 and 2 threads. The refined rows come nearer a 16 x 16
// render than the single samples were.
TEST(Render, FootprintSamplesWhereDepthIsFarFromLinear) {
    const std::string dir = inkray::testing::tempDir("footprint");
    std::ofstream(dir + "/stripes.sl") << "surface stripes() {\n"
                                          "  float x = xcomp(transform(\"world\", P)) * 4;\n"
                                          "  float w = filterwidth(x);\n"
                                          "  Ci = filterstep(0.5, mod(x, 1), mod(x, 1) + w); }\n";
    auto frame = [&](const std::string& hider, int threads, render::RenderStats* st = nullptr) {
        return renderRib("Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 96 64 1\n" + hider +
                             "PixelFilter \"box\" 1 1\nProjection \"perspective\" \"fov\" [60]\nRotate 3 1 0 0\n"
                             "WorldBegin\nSurface \"stripes\"\nRotate -60 0 1 0\n"
                             "Polygon \"P\" [-500 -1 -500  500 -1 -500  500 -1 500  -500 -1 500]\nWorldEnd\n",
                         threads, st)[0];
    };
    render::RenderStats stats;
    const output::Image refined = frame("PixelSamples 1 1\n", 2, &stats), single = frame(
        "PixelSamples 1 1\nHider \"hidden\" \"int footprintsamples\" [0]\n", 2),
                        fine = frame("PixelSamples 16 16\n", 2), oneThread = frame("PixelSamples 1 1\n", 1);
    EXPECT_GT(stats.footprintPixels, 100u);
    EXPECT_LT(stats.footprintPixels, 96u * 64u / 2);
    EXPECT_EQ(stats.maxPixelSamples, 37);
    int same = 0;
    double errRefined = 0, errSingle = 0;
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 96; ++x) {
            const float r = channel(refined, x, y, "R"), s1 = channel(single, x, y, "R"), f = channel(fine, x, y, "R");
            ASSERT_EQ(r, channel(oneThread, x, y, "R")) << x << "," << y;
            if (r == s1) {
                ++same;
                continue;
            }
            errRefined += std::fabs(r - f), errSingle += std::fabs(s1 - f);
        }
    EXPECT_GE(uint64_t(96 * 64 - same), stats.footprintPixels / 2);  // (a refined pixel may keep its value)
    EXPECT_LE(uint64_t(96 * 64 - same), stats.footprintPixels);
    EXPECT_LT(errRefined, 0.5 * errSingle);

    EXPECT_EQ(inkray::testing::errorOf([&] { frame("Hider \"hidden\" \"int footprintsamples\" [17]\n", 1); }),
              "test.rib:3:1: error: Hider: \"footprintsamples\" must be a whole number from 0 to 16");
    EXPECT_EQ(inkray::testing::errorOf([&] { frame("Hider \"hidden\" \"float footprintdepth\" [0]\n", 1); }),
              "test.rib:3:1: error: Hider: \"footprintdepth\" must be a positive number");
}

// Derivatives on a ground plane running to the horizon, where depth is far from
// linear in the raster row: filterwidth(depth) is the central difference of the
// rows on either side, and just under the horizon (where the row above sees the
// sky) the one-sided difference towards the camera.
TEST(Render, DerivativesAreCentralDifferences) {
    const std::string dir = inkray::testing::tempDir("central_differences");
    std::ofstream(dir + "/depthwidth.sl")
        << "surface depthwidth(output varying float fw = 0) {\n"
           "    fw = filterwidth(zcomp(transform(\"camera\", P)));\n    Ci = 1;\n}\n";
    // 64 x 64, fov 90: the ray through row centre r (pixels below the middle) has
    // y = -r / 32, so it meets the plane y = -1 at depth 32 / r. (The pixel-centre
    // samples alone: footprint samples would average the derivatives over the pixel.)
    auto img = renderRib("Option \"searchpath\" \"shader\" [\"" + dir +
                         ":&\"]\nFormat 64 64 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\n"
                         "Hider \"hidden\" \"int footprintsamples\" [0]\n"
                         "DisplayChannel \"float fw\"\nDisplay \"x.exr\" \"exr\" \"rgba\"\n"
                         "Display \"+x.exr\" \"exr\" \"fw\"\nProjection \"perspective\" \"fov\" [90]\n"
                         "WorldBegin\nSurface \"depthwidth\"\n"
                         "Polygon \"P\" [-1000 -1 0.1  1000 -1 0.1  1000 -1 1000  -1000 -1 1000]\nWorldEnd\n");
    auto depth = [](double r) { return 32 / r; };
    for (int row : {34, 36, 40, 50}) {
        const double r = row + 0.5 - 32;
        const double central = (depth(r - 1) - depth(r + 1)) / 2;
        EXPECT_NEAR(channel(img[0], 20, row, "fw"), central, 2e-3 * central) << "row " << row;
    }
    EXPECT_NEAR(channel(img[0], 20, 32, "fw"), depth(0.5) - depth(1.5), 2e-3 * depth(0.5));
}

TEST(Render, BackgroundDepthIsInfinite) {
    auto img = renderRib("Format 8 8 1\nDisplay \"x.exr\" \"exr\" \"z\"\nWorldBegin\nWorldEnd\n");
    EXPECT_TRUE(std::isinf(channel(img[0], 3, 3, "Z")));
}

TEST(Render, LambertTone) {
    // A distant light 60 degrees off the normal: Cs * intensity * cos(60).
    auto img = renderRib(std::string(kHeader) +
                         "Projection \"orthographic\"\nWorldBegin\n"
                         "LightSource \"distantlight\" 1 \"intensity\" [0.8] \"from\" [0 0.8660254 0] \"to\" [0 0 0.5]\n"
                         "Color [1 0.5 0.25]\nPolygon \"P\" [-5 -5 2  5 -5 2  5 5 2  -5 5 2]\nWorldEnd\n");
    // The polygon's normal faces the camera (-z); the light comes from (0, .866, -.5): cos = 0.5.
    EXPECT_NEAR(channel(img[0], 100, 100, "R"), 0.8f * 0.5f, 1e-4f);
    EXPECT_NEAR(channel(img[0], 100, 100, "G"), 0.8f * 0.25f, 1e-4f);
}

// A light declared before WorldBegin is fixed to the camera (prman and Aqsis take
// these; public scenes use them as headlights): here it shines along the view
// whatever way the camera turns, so the sphere's middle faces it squarely; it lasts
// for the frame it was declared in.
TEST(Render, LightsBeforeTheWorldAreInCameraSpace) {
    const std::string frame =
        "Format 41 41 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"orthographic\"\n"
        "LightSource \"distantlight\" 1 \"from\" [0 0 0] \"to\" [0 0 1] \"intensity\" [0.8]\n"
        "Translate 0 0 5\nRotate 40 0 1 0\nRotate -25 1 0 0\nWorldBegin\nSurface \"matte\"\nSphere 0.9 -0.9 0.9 360\nWorldEnd\n";
    auto img = renderRib("FrameBegin 1\n" + frame + "FrameEnd\n");
    EXPECT_NEAR(channel(img[0], 20, 20, "R"), 0.8f, 0.01f);
    // The next frame has no light of its own: black.
    auto frames = inkray::testing::buildScenes("FrameBegin 1\n" + frame + "FrameEnd\nFrameBegin 2\nWorldBegin\nWorldEnd\nFrameEnd\n");
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(frames[0].lights.size(), 1u);
    EXPECT_EQ(frames[1].lights.size(), 0u);
}

// Inputs that are not regular files or claim absurd sizes are refused at once
// (issue 18 item 9): a FIFO as an archive or a mesh, /dev/zero and a 68-byte PNG
// that claims 65535 x 65535 pixels as textures.
TEST(HostileInput, DevicesFifosAndHugeImageHeaders) {
    const std::string dir = inkray::testing::tempDir("hostile_files");
    ASSERT_EQ(mkfifo((dir + "/pipe.rib").c_str(), 0600), 0);
    ASSERT_EQ(mkfifo((dir + "/pipe.obj").c_str(), 0600), 0);
    auto parseFile = [&](const std::string& text) {
        std::ofstream(dir + "/scene.rib") << text;
        return inkray::testing::errorOf([&] {
            scene::SceneBuilder b([](scene::SceneDesc&&) {});
            b.parseFile(dir + "/scene.rib");
        });
    };
    EXPECT_EQ(parseFile("WorldBegin\nReadArchive \"pipe.rib\"\nWorldEnd\n"),
              "error: cannot read '" + dir + "/pipe.rib': it is not a regular file");
    EXPECT_NE(parseFile("WorldBegin\nGeometry \"mesh\" \"string filename\" [\"pipe.obj\"]\nWorldEnd\n").find("it is not a regular file"),
              std::string::npos);
    // The huge PNG: a valid header and a few bytes of data.
    const unsigned char png[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R', 0, 0, 0xff,
                                 0xff, 0, 0, 0xff, 0xff, 8, 0, 0, 0, 0, 0x5c, 0x6d, 0x4c, 0x8a};
    std::ofstream(dir + "/huge.png", std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof png);
    ASSERT_EQ(mkfifo((dir + "/pipe.png").c_str(), 0600), 0);
    for (const std::string& tex : {std::string("/dev/zero"), dir + "/pipe.png", dir + "/huge.png"}) {
        ::testing::internal::CaptureStderr();
        auto img = renderRib("Format 16 12 1\nWorldBegin\nSurface \"paintedplastic\" \"string texturename\" [\"" + tex +
                             "\"]\nSphere 1 -1 1 360\nWorldEnd\n");
        const std::string err = ::testing::internal::GetCapturedStderr();
        EXPECT_EQ(img.size(), 1u);
        // /dev/zero is outside what a scene may read: never opened.
        EXPECT_NE(err.find(tex == "/dev/zero" ? "texture '/dev/zero' is outside the folders this scene may read"
                                              : "cannot read texture \"" + tex + "\""),
                  std::string::npos)
            << err;
    }
}

TEST(Render, RayTracedShadow) {
    std::string rib = std::string(kHeader) +
                      "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nWorldBegin\n"
                      "LightSource \"distantlight\" 1 \"from\" [0 0 0] \"to\" [0 0 1] \"string shadowname\" [\"raytrace\"]\n"
                      "AttributeBegin\nTranslate 0 0 2\nSphere 0.5 -0.5 0.5 360\nAttributeEnd\n"
                      "Polygon \"P\" [-5 -5 4  5 -5 4  5 5 4  -5 5 4]\nWorldEnd\n";
    auto img = renderRib(rib);
    // Light along +z from the camera: the sphere is lit, the plane behind it shadowed
    // in a disc of radius 0.5 (25 pixels) - the ring around it is lit.
    EXPECT_GT(channel(img[0], 100, 100, "R"), 0.9f);  // sphere centre faces the light
    EXPECT_GT(channel(img[0], 100, 60, "R"), 0.99f);  // plane, outside the shadow
    std::string noShadow = rib;
    noShadow.replace(noShadow.find(" \"string shadowname\" [\"raytrace\"]"), 34, "");
    auto lit = renderRib(noShadow);
    EXPECT_NEAR(sumChannel(lit[0], "R") - sumChannel(img[0], "R"), 0, 1);  // the sphere hides its own shadow
    // Move the light sideways: the shadow leaves the sphere's silhouette.
    std::string side = rib;
    side.replace(side.find("\"from\" [0 0 0] \"to\" [0 0 1]"), 28, "\"from\" [0 0 0] \"to\" [0.5 0 1]");
    auto img2 = renderRib(side);
    // The shadow's centre moves to x = 2 * 0.5 = 1 on the plane z = 4 (pixel 150).
    EXPECT_LT(channel(img2[0], 150, 100, "R"), 0.01f);
    EXPECT_GT(channel(img2[0], 60, 100, "R"), 0.8f);
}

// Shadow rays pass partly transparent surfaces: Opacity 0.5 lets half the light
// through, two such cards a quarter, a shader that computes Oi what 1 - Oi says; an
// opaque card (a shader whose Oi is its Os) still blocks it all.
TEST(Render, ShadowsThroughPartlyTransparentSurfaces) {
    const std::string dir = inkray::testing::tempDir("transparent_shadows");
    std::ofstream(dir + "/veil.sl") << "surface veil() { Oi = 0.25; Ci = Oi * Cs; }\n";
    std::ofstream(dir + "/solid.sl") << "surface solid() { Oi = Os; Ci = Oi * Cs; }\n";
    auto shadowUnder = [&](const std::string& cards) {
        const std::string rib =
            "Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 64 64 1\nPixelSamples 1 1\n"
            "Display \"x.exr\" \"exr\" \"rgba\"\nProjection \"orthographic\"\nScreenWindow -2 2 -2 2\n"
            "Rotate -90 1 0 0\nTranslate 0 -10 0\nWorldBegin\n"
            "LightSource \"distantlight\" 1 \"from\" [0 10 0] \"to\" [0 0 0] \"string shadowname\" [\"raytrace\"]\n" +
            cards + "Surface \"matte\"\nPolygon \"P\" [-4 0 -4  4 0 -4  4 0 4  -4 0 4]\nWorldEnd\n";
        auto img = renderRib(rib);
        return std::make_pair(channel(img[0], 32, 32, "R"), channel(img[0], 2, 2, "R"));
    };
    auto card = [](float y, const std::string& attrs) {
        return "AttributeBegin\nAttribute \"visibility\" \"int camera\" [0]\n" + attrs + "\nTranslate 0 " +
               std::to_string(y) + " 0\nPolygon \"P\" [-1 0 -1  1 0 -1  1 0 1  -1 0 1]\nAttributeEnd\n";
    };
    auto [half, open] = shadowUnder(card(1, "Opacity [0.5 0.5 0.5]"));
    EXPECT_NEAR(half, 0.5f, 1e-5f);
    EXPECT_NEAR(open, 1.0f, 1e-5f);  // outside the card's shadow
    EXPECT_NEAR(shadowUnder(card(1, "Opacity [0.5 0.5 0.5]") + card(2, "Opacity [0.5 0.5 0.5]")).first, 0.25f, 1e-5f);
    EXPECT_NEAR(shadowUnder(card(1, "Surface \"veil\"")).first, 0.75f, 1e-5f);
    EXPECT_NEAR(shadowUnder(card(1, "Surface \"solid\"")).first, 0.0f, 1e-6f);
    EXPECT_NEAR(shadowUnder(card(1, "Surface \"solid\"") + card(2, "Opacity [0.5 0.5 0.5]")).first, 0.0f, 1e-6f);
}

// Pixie's visibility(p1, p2) in a light shader (its raypoint.sl) is the light that
// passes between the points, as transmission(): half under a card of Opacity 0.5.
TEST(Render, PixieVisibilityIsTransmission) {
    const std::string dir = inkray::testing::tempDir("pixie_visibility");
    std::ofstream(dir + "/raypoint.sl") << "light raypoint(point from = point \"shader\" (0, 10, 0)) {\n"
                                           "  illuminate (from) { Cl = visibility(Ps, from); } }\n";
    const std::string rib =
        "Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 64 64 1\nPixelSamples 1 1\n"
        "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nRotate -90 1 0 0\nTranslate 0 -10 0\nWorldBegin\n"
        "LightSource \"raypoint\" 1\nAttributeBegin\nAttribute \"visibility\" \"int camera\" [0]\n"
        "Opacity [0.5 0.5 0.5]\nTranslate 0 1 0\nPolygon \"P\" [-1 0 -1  1 0 -1  1 0 1  -1 0 1]\nAttributeEnd\n"
        "Surface \"matte\"\nPolygon \"P\" [-4 0 -4  4 0 -4  4 0 4  -4 0 4]\nWorldEnd\n";
    auto img = renderRib(rib);
    const float under = channel(img[0], 32, 32, "R"), open = channel(img[0], 2, 2, "R");
    EXPECT_GT(open, 0.f);
    EXPECT_NEAR(under / open, 0.5f, 0.02f);
}

// environment("raytrace", R) traces the ray, as trace(P, R) does (Pixie's mirror.sl,
// PRMan's convention); a float result is the first channel, as for any lookup.
TEST(Render, EnvironmentRaytraceTraces) {
    const std::string dir = inkray::testing::tempDir("environment_raytrace");
    std::ofstream(dir + "/viaTrace.sl") << "surface viaTrace() { Ci = trace(P, reflect(I, normalize(N))); }\n";
    std::ofstream(dir + "/viaEnv.sl") << "surface viaEnv(string map = \"raytrace\") {\n"
                                         "  Ci = environment(map, reflect(I, normalize(N))); }\n";
    std::ofstream(dir + "/viaTraceRed.sl") << "surface viaTraceRed() {\n"
                                              "  color c = trace(P, reflect(I, normalize(N))); Ci = comp(c, 0); }\n";
    std::ofstream(dir + "/viaEnvFloat.sl") << "surface viaEnvFloat() {\n"
                                              "  float f = environment(\"raytrace\", reflect(I, normalize(N))); Ci = f; }\n";
    auto frame = [&](const std::string& shader) {
        return renderRib("Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 48 48 1\nPixelSamples 1 1\n"
                         "Projection \"perspective\" \"fov\" [40]\nTranslate 0 0 4\nWorldBegin\n"
                         "LightSource \"ambientlight\" 1 \"intensity\" [1]\n"
                         "AttributeBegin\nSurface \"" + shader + "\"\nSphere 1 -1 1 360\nAttributeEnd\n"
                         "Color [0.2 0.6 0.9]\nSurface \"constant\"\nPolygon \"P\" [-9 -9 -3  9 -9 -3  9 9 -3  -9 9 -3]\n"
                         "Translate 0 0 3\nPolygon \"P\" [-9 -9 0  -9 9 0  9 9 0  9 -9 0]\nWorldEnd\n")[0];
    };
    const output::Image t = frame("viaTrace"), e = frame("viaEnv"), f = frame("viaEnvFloat"), r = frame("viaTraceRed");
    double seen = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 48; ++x) {
            ASSERT_EQ(channel(t, x, y, "G"), channel(e, x, y, "G")) << x << "," << y;
            ASSERT_EQ(channel(f, x, y, "G"), channel(r, x, y, "G")) << x << "," << y;
            seen += channel(t, x, y, "B");
        }
    EXPECT_GT(seen, 100);  // the sphere reflects the coloured walls
}

// gather loops (PRMan, Pixie): one ray per sample, the body where it hit, else the
// else branch. Counted hits give occlusion() within sampling noise; every sample
// goes one way or the other; ray:length and primitive:N are the hit's; surface:Ci
// is the hit's shaded colour (colour bleeding from a red floor).
TEST(Render, GatherLoops) {
    const std::string dir = inkray::testing::tempDir("gather");
    std::ofstream(dir + "/gathered.sl") << R"(surface gathered(float samples = 256; float mode = 0) {
    normal Nf = faceforward(normalize(N), I);
    float hits = 0, misses = 0;
    gather("illuminance", P, Nf, PI / 2, samples) {
        hits += 1;
    } else {
        misses += 1;
    }
    if (mode == 0) Ci = 1 - hits / samples;
    else if (mode == 1) Ci = 1 - occlusion(P, Nf, samples, "adaptive", 0);
    else Ci = (hits + misses) / samples;
}
)";
    std::ofstream(dir + "/bleed.sl") << R"(surface bleed() {
    normal Nf = faceforward(normalize(N), I);
    color c = 0, hitc = 0;
    gather("illuminance", P, Nf, PI / 2, 32, "surface:Ci", hitc) c += hitc;
    Ci = c / 32;
}
)";
    std::ofstream(dir + "/reach.sl") << R"(surface reach() {
    normal Nf = faceforward(normalize(N), I);
    float len = -1;
    normal hn = 0;
    gather("illuminance", P, Nf, 0, 1, "ray:length", len, "primitive:N", hn) Ci = color(len, ycomp(hn), 0);
    else Ci = color(-1, 0, 0);
}
)";
    auto frame = [&](float mode) {
        return renderRib("Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 64 48 1\nPixelSamples 1 1\n"
                         "Projection \"perspective\" \"fov\" [40]\nTranslate 0 0 5\nRotate -20 1 0 0\nWorldBegin\n"
                         "AttributeBegin\nColor [1 0.2 0.1]\nSurface \"" + std::string(mode == 3 ? "constant" : "gathered") +
                         "\" \"float mode\" [" + std::to_string(mode) + "]\n"
                         "Polygon \"P\" [-5 -1 -5  5 -1 -5  5 -1 5  -5 -1 5]\nAttributeEnd\n"
                         "Surface \"" + std::string(mode == 3 ? "bleed" : "gathered") + "\" \"float mode\" [" +
                         std::to_string(mode) + "]\nSphere 1 -1 1 360\nWorldEnd\n")[0];
    };
    const output::Image counted = frame(0), traced = frame(1), both = frame(2), bled = frame(3);
    double diff = 0, occluded = 0;
    int covered = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) {
            if (channel(both, x, y, "A") < 1) continue;
            ++covered;
            ASSERT_EQ(channel(both, x, y, "R"), 1.f) << x << "," << y;
            diff += std::fabs(channel(counted, x, y, "R") - channel(traced, x, y, "R"));
            occluded += 1 - channel(traced, x, y, "R");
        }
    ASSERT_GT(covered, 1000);
    EXPECT_GT(occluded / covered, 0.05);          // the floor under the ball is dark
    EXPECT_LT(diff / covered, 0.01);               // the same estimate, other samples
    // The ball's underside sees the red floor: red, not green.
    EXPECT_GT(channel(bled, 32, 30, "R"), 0.1f);
    EXPECT_GT(channel(bled, 32, 30, "R"), 4 * channel(bled, 32, 30, "G"));

    // Straight up from the top of a ball of radius 1 to a ceiling at y = 3, seen
    // through its back (Sides 1): length 2, the ceiling's normal facing down.
    auto up = renderRib("Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 64 64 1\nPixelSamples 1 1\n"
                        "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nRotate -90 1 0 0\nTranslate 0 -10 0\nWorldBegin\n"
                        "AttributeBegin\nSides 1\nPolygon \"P\" [-5 3 -5  5 3 -5  5 3 5  -5 3 5]\nAttributeEnd\n"
                        "Surface \"reach\"\nSphere 1 -1 1 360\nWorldEnd\n");
    EXPECT_NEAR(channel(up[0], 32, 32, "R"), 2.f, 0.01f);
    EXPECT_NEAR(std::fabs(channel(up[0], 32, 32, "G")), 1.f, 1e-4f);
}

// RSL forms public shader libraries use: Ns in a light shader (the lit point's
// normal), a float promoted where specular() takes a direction, and a texture
// channel chosen by subscripting a string parameter.
TEST(Render, AqsisShaderForms) {
    const std::string dir = inkray::testing::tempDir("aqsis_forms");
    std::ofstream(dir + "/nslight.sl")
        << "light nslight() { illuminate(point \"world\" (0, 0, -100)) { Cl = color(abs(zcomp(normalize(Ns))), xcomp(Ns), 0); } }\n";
    std::ofstream(dir + "/gatherlight.sl") << "surface gatherlight(string map = \"\";) {\n"
                                         "    Ci = 0;\n    illuminance(P) { Ci += Cl; }\n"
                                         "    Ci += 0 * specular(N, v, 0.1);\n"
                                         "    if (map != \"\") Ci += float texture(map[1], s, t);\n}\n";
    auto img = renderRib("Option \"searchpath\" \"shader\" [\"" + dir +
                         ":&\"]\nFormat 16 16 1\nPixelSamples 1 1\nProjection \"orthographic\"\nWorldBegin\n"
                         "LightSource \"nslight\" 1\nSurface \"gatherlight\"\n"
                         "Polygon \"P\" [-5 -5 2  5 -5 2  5 5 2  -5 5 2]\nWorldEnd\n");
    // The polygon is square to the view: N = (0, 0, +-1).
    EXPECT_NEAR(channel(img[0], 8, 8, "R"), 1.f, 1e-5f);
    EXPECT_NEAR(channel(img[0], 8, 8, "G"), 0.f, 1e-5f);
}

TEST(Render, VisibilityAttributes) {
    std::string head = std::string(kHeader) +
                       "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nWorldBegin\n"
                       "LightSource \"distantlight\" 1 \"from\" [0 0 0] \"to\" [0 0 1] \"string shadowname\" [\"raytrace\"]\n";
    std::string plane = "Polygon \"P\" [-5 -5 4  5 -5 4  5 5 4  -5 5 4]\nWorldEnd\n";
    std::string ball = "AttributeBegin\nTranslate 0 0 2\n%s\nSphere 0.5 -0.5 0.5 360\nAttributeEnd\n";
    auto with = [&](const std::string& attr) {
        std::string b = ball;
        b.replace(b.find("%s"), 2, attr);
        return renderRib(head + b + plane);
    };
    // Invisible to the camera, the sphere still shadows the plane.
    auto hidden = with("Attribute \"visibility\" \"int camera\" [0]");
    EXPECT_LT(channel(hidden[0], 100, 100, "R"), 0.01f);
    EXPECT_GT(channel(hidden[0], 100, 40, "R"), 0.99f);
    // Casting no shadow, it is seen and the plane behind it is lit: the sum grows
    // by nothing from the sphere (it faces the light), so compare the plane only.
    auto noShadow = with("Attribute \"visibility\" \"int transmission\" [0]");
    auto normal = with("");
    EXPECT_GT(channel(noShadow[0], 100, 100, "R"), 0.99f);  // sphere centre, lit
    EXPECT_EQ(sumChannel(noShadow[0], "A"), sumChannel(normal[0], "A"));
    auto alsoHidden = with("Attribute \"visibility\" \"int camera\" [0] \"int transmission\" [0]");
    EXPECT_GT(channel(alsoHidden[0], 100, 100, "R"), 0.99f);  // plane, unshadowed
}

// occlusion() and indirectdiffuse() against form factors known in closed form: a
// unit sphere whose centre is D from a point of a plane, seen at angle theta from
// the plane's normal, covers cos(theta) / D^2 of the cosine-weighted hemisphere
// (while it stays wholly above the horizon); a disc of radius r at height h on the
// normal's axis covers r^2 / (h^2 + r^2).
namespace {

std::string hemisphereScene(const std::string& dir, const std::string& surface, const std::string& occluder,
                            const std::string& extra = "") {
    std::ofstream(dir + "/ao.sl") << "surface ao(float samples = 256; string sides = \"both\"; float maxdist = 1e30;) {\n"
                                     "    normal Nf = faceforward(normalize(N), I);\n"
                                     "    Ci = 1 - occlusion(P, Nf, samples, \"hitsides\", sides, \"maxdist\", maxdist);\n}\n";
    std::ofstream(dir + "/bounce.sl") << "surface bounce(float samples = 256;) {\n"
                                         "    Ci = indirectdiffuse(P, faceforward(normalize(N), I), samples);\n}\n";
    std::ofstream(dir + "/glow.sl") << "surface glow() { Ci = Cs; }\n";
    // Orthographic, looking straight down at the plane y = 0: pixel (px, py) of 200
    // sees (-4 + 8 (px + 0.5) / 200, 0, 4 - 8 (py + 0.5) / 200).
    return "Option \"searchpath\" \"shader\" [\"" + dir + ":&\"]\nFormat 200 200 1\nPixelSamples 1 1\n" + extra +
           "Display \"x.exr\" \"exr\" \"rgba\"\nProjection \"orthographic\"\nScreenWindow -4 4 -4 4\n"
           "Rotate -90 1 0 0\nTranslate 0 -10 0\nWorldBegin\nAttributeBegin\n" + surface +
           "\nPolygon \"P\" [-100 0 -100  100 0 -100  100 0 100  -100 0 100]\nAttributeEnd\n"
           "AttributeBegin\nTranslate 0 2 0\n" + occluder + "\nAttributeEnd\nWorldEnd\n";
}

double worldX(int px) { return -4 + 8 * (px + 0.5) / 200; }
double worldZ(int py) { return 4 - 8 * (py + 0.5) / 200; }

}  // namespace

TEST(Render, AmbientOcclusionOfASphereAboveAPlane) {
    const std::string dir = inkray::testing::tempDir("occlusion_sphere");
    // Hidden from the camera, the sphere still occludes (occlusion rays are shadow rays).
    auto img = renderRib(hemisphereScene(dir, "Surface \"ao\"",
                                         "Attribute \"visibility\" \"int camera\" [0]\nSphere 1 -1 1 360"));
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int py = 0; py < 200; ++py)
        for (int px = 0; px < 200; ++px) {
            const double x = worldX(px), z = worldZ(py), D = std::sqrt(x * x + z * z + 4), c = 2 / D;
            if (std::acos(c) + std::asin(1 / D) > M_PI / 2) continue;  // partly below the horizon
            const double e = channel(img[0], px, py, "R") - (1 - c / (D * D));
            sum += e, sum2 += e * e, ++n;
        }
    ASSERT_GT(n, 30000);
    // Unbiased (the tessellated sphere is a little smaller than the true one) and
    // stratified: the error of 256 rays is well under a binomial's 0.02.
    EXPECT_NEAR(sum / n, 0, 0.002);
    EXPECT_LT(std::sqrt(sum2 / n), 0.006);
    // Straight under the centre: 1 / 2^2 of the hemisphere.
    double centre = 0;
    for (int py = 98; py < 102; ++py)
        for (int px = 98; px < 102; ++px) centre += channel(img[0], px, py, "R") / 16;
    EXPECT_NEAR(centre, 0.75, 0.005);
    // The same bits for one thread and two.
    auto one = renderRib(hemisphereScene(dir, "Surface \"ao\" \"float samples\" [64]", "Sphere 1 -1 1 360"), 1);
    auto two = renderRib(hemisphereScene(dir, "Surface \"ao\" \"float samples\" [64]", "Sphere 1 -1 1 360"), 2);
    EXPECT_TRUE(std::equal(one[0].pixels.begin(), one[0].pixels.end(), two[0].pixels.begin()));
}

TEST(Render, OcclusionHitSidesAndMaxDist) {
    const std::string dir = inkray::testing::tempDir("occlusion_sides");
    // A disc of radius 1 at height 2 whose front faces up: the plane sees its back.
    const std::string disc = "Attribute \"visibility\" \"int camera\" [0]\nRotate -90 1 0 0\nDisk 0 1 360";
    auto at = [&](const std::string& params) {
        auto img = renderRib(hemisphereScene(dir, "Surface \"ao\" " + params, disc));
        double v = 0;
        for (int py = 98; py < 102; ++py)
            for (int px = 98; px < 102; ++px) v += channel(img[0], px, py, "R") / 16;
        return 1 - v;
    };
    EXPECT_NEAR(at(""), 0.2, 0.006);
    EXPECT_NEAR(at("\"string sides\" [\"back\"]"), 0.2, 0.006);
    EXPECT_EQ(at("\"string sides\" [\"front\"]"), 0);
    EXPECT_EQ(at("\"float maxdist\" [1.9]"), 0);
    EXPECT_NEAR(at("\"float maxdist\" [2.5]"), 0.2, 0.006);
}

TEST(Render, IndirectDiffuseFromAGlowingSphere) {
    const std::string dir = inkray::testing::tempDir("indirect_sphere");
    // A constant-coloured sphere above the plane; escaping rays see black, not the
    // background colour.
    auto img = renderRib(hemisphereScene(dir, "Surface \"bounce\"",
                                         "Color [1 0.5 0.25]\nSurface \"glow\"\nSphere 1 -1 1 360",
                                         "Option \"inkray\" \"color background\" [0.3 0.3 0.3]\n"));
    // Off to the side (x = 2.5, z = 0; the camera looks past the sphere there).
    const int px = 137;  // x = 1.5
    const double D = std::sqrt(1.5 * 1.5 + 4), F = (2 / D) / (D * D);
    double r = 0, g = 0, b = 0;
    for (int py = 96; py < 104; ++py) {
        r += channel(img[0], px, py, "R") / 8, g += channel(img[0], px, py, "G") / 8, b += channel(img[0], px, py, "B") / 8;
    }
    EXPECT_NEAR(r, F, 0.006);
    EXPECT_NEAR(g, F / 2, 0.004);
    EXPECT_NEAR(b, F / 4, 0.003);
    EXPECT_NEAR(channel(img[0], 2, 2, "R"), 0.01, 0.01);  // far out: little of the sphere, no background
}

// Option "limits" "float frameseconds": a frame that runs past it stops (shader
// runs at the deadline, no tile starts after it) and fails instead of being written.
TEST(Render, FrameTimeLimit) {
    const std::string dir = inkray::testing::tempDir("frame_time_limit");
    std::ofstream(dir + "/forever.sl") << "surface forever() { float i = 0; while (i >= 0) i += 1; Ci = i; }\n";
    const std::string rib = "Option \"searchpath\" \"shader\" [\"" + dir +
                            ":&\"]\nOption \"limits\" \"float frameseconds\" [0.2]\nFormat 64 48 1\n"
                            "Projection \"perspective\" \"fov\" [40]\nTranslate 0 0 4\nWorldBegin\nSurface \"forever\"\n"
                            "Sphere 1 -1 1 360\nWorldEnd\n";
    render::Session session;
    session.diagnostics.setQuiet(true);
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(inkray::testing::errorOf([&] { renderRib(rib, 2, nullptr, &session); }),
              "error: the frame passed its time limit of 0.2 s (Option \"limits\" \"float frameseconds\"); it is not "
              "written");
    // (Not a timing test: the limit only has to be what stopped it, well before the
    // 20M-step budget of every run would.)
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30.0);
}

// A frame whose buffers need more memory than is left fails before it allocates
// (INKRAY_MEMORY_AVAILABLE_MB stands for the machine here), with what it needs:
// 256x256 pixels, rgba, a 2x2 Gaussian's tile sums and the file's image.
TEST(Render, FrameLargerThanTheMemoryLeft) {
    const std::string rib = "Format 256 256 1\nWorldBegin\nTranslate 0 0 4\nSphere 1 -1 1 360\nWorldEnd\n";
    ::setenv("INKRAY_MEMORY_AVAILABLE_MB", "2", 1);
    EXPECT_EQ(util::availableMemoryBytes(), uint64_t(2) << 20);
    EXPECT_EQ(inkray::testing::errorOf([&] { renderRib(rib, 1); }),
              "error: the frame's buffers need about 4 MB, more than the 2 MB of memory available (lower its "
              "resolution or the channels it writes); it is not rendered");
    ::setenv("INKRAY_MEMORY_AVAILABLE_MB", "8", 1);
    EXPECT_EQ(renderRib(rib, 1).size(), 1u);
    ::unsetenv("INKRAY_MEMORY_AVAILABLE_MB");
    EXPECT_GT(util::availableMemoryBytes(), uint64_t(64) << 20);  // this machine, as /proc and its limits say
    EXPECT_EQ(util::describeBytes(uint64_t(37) << 29), "18.5 GB");
    EXPECT_EQ(util::describeBytes(1), "1 MB");
}

TEST(Render, DeterministicAcrossThreadCounts) {
    std::string rib =
        "Format 96 64 1\nPixelSamples 3 3\nPixelFilter \"gaussian\" 2.5 2.5\nProjection \"perspective\" \"fov\" [40]\n"
        "Display \"x.exr\" \"exr\" \"rgbaz\"\nDisplay \"+x.exr\" \"exr\" \"N\"\nDisplay \"+x.exr\" \"exr\" \"id\"\n"
        "Translate 0 0 6\nWorldBegin\nLightSource \"distantlight\" 1 \"from\" [1 1 -1] \"to\" [0 0 0] \"string shadowname\" [\"raytrace\"]\n"
        "Sphere 1 -1 1 360\nTranslate 1 0.5 -0.5\nTorus 0.6 0.2 0 360 360\nPolygon \"P\" [-5 -1 -5 5 -1 -5 5 -1 5 -5 -1 5]\nWorldEnd\n";
    auto a = renderRib(rib, 1), b = renderRib(rib, 2), c = renderRib(rib, 2);
    ASSERT_EQ(a[0].pixels.size(), b[0].pixels.size());
    EXPECT_TRUE(std::equal(a[0].pixels.begin(), a[0].pixels.end(), b[0].pixels.begin()));
    EXPECT_TRUE(std::equal(b[0].pixels.begin(), b[0].pixels.end(), c[0].pixels.begin()));
    // A different seed gives different samples.
    auto d = renderRib("Option \"inkray\" \"int seed\" [9]\n" + rib, 2);
    EXPECT_FALSE(std::equal(a[0].pixels.begin(), a[0].pixels.end(), d[0].pixels.begin()));
}

TEST(Render, CropMatchesTheFullFrame) {
    std::string body = "PixelSamples 2 2\nPixelFilter \"gaussian\" 2 2\nProjection \"perspective\" \"fov\" [40]\n"
                       "Translate 0 0 4\nWorldBegin\nSphere 1 -1 1 360\nWorldEnd\n";
    auto full = renderRib("Format 64 48 1\n" + body);
    auto crop = renderRib("Format 64 48 1\nCropWindow 0.25 0.75 0.5 1\n" + body);
    const auto& c = crop[0];
    EXPECT_EQ(c.x, 16);
    EXPECT_EQ(c.y, 24);
    EXPECT_EQ(c.width, 32);
    EXPECT_EQ(c.height, 24);
    EXPECT_EQ(c.fullWidth, 64);
    for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x)
            for (int k = 0; k < c.channels(); ++k) ASSERT_EQ(c.at(x, y)[k], full[0].at(x + 16, y + 24)[k]);
}

TEST(Render, GeometryAovs) {
    auto img = renderRib(std::string(kHeader) +
                         "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nTranslate 0 0 5\n"
                         "Display \"x.exr\" \"exr\" \"rgba\"\nDisplay \"+x.exr\" \"exr\" \"N\"\nDisplay \"+x.exr\" \"exr\" \"P\"\n"
                         "Display \"+x.exr\" \"exr\" \"id\"\nDisplay \"+x.exr\" \"exr\" \"st\"\n"
                         "Display \"+x.exr\" \"exr\" \"Ng\"\n"
                         "WorldBegin\nAttribute \"identifier\" \"name\" [\"ball\"]\nSphere 1 -1 1 360\n"
                         "Attribute \"identifier\" \"name\" [\"quad\"]\n"
                         "Patch \"bilinear\" \"P\" [1.2 -1 0  2 -1 0  1.2 1 0  2 1 0]\nWorldEnd\n");
    const auto& m = img[0];
    // Sphere centre faces the camera: N = (0, 0, -1) in world (camera at z = -5).
    EXPECT_NEAR(channel(m, 100, 100, "N.B"), -1.f, 1e-3f);
    EXPECT_NEAR(channel(m, 100, 100, "P.B"), -1.f, 2e-3f);
    float idBall = channel(m, 100, 100, "id"), idQuad = channel(m, 190, 100, "id");
    EXPECT_GT(idBall, 0.f);
    EXPECT_GT(idQuad, 0.f);
    EXPECT_NE(idBall, idQuad);
    EXPECT_EQ(channel(m, 5, 5, "id"), 0.f);
    EXPECT_NEAR(channel(m, 100, 100, "Ng.B"), -1.f, 1e-2f);
    // st on the patch: s runs with x from 1.2 to 2 (pixels 160 to 200).
    EXPECT_NEAR(channel(m, 180, 100, "st.R"), (180.5f / 50 - 2 - 1.2f) / 0.8f, 0.03f);
}

TEST(Render, InstancesMatchDirectGeometry) {
    // The same fixed tessellation for both (masters cannot size themselves on screen).
    std::string head = std::string(kHeader) + "Option \"inkray\" \"int tessellation\" [64]\n"
                       "Projection \"perspective\" \"fov\" [50]\nTranslate 0 0 6\nWorldBegin\n";
    auto direct = renderRib(head + "Translate -1 0 0\nRotate 30 0 1 0\nTorus 0.6 0.25 0 360 360\nWorldEnd\n");
    auto inst = renderRib(head + "ObjectBegin 1\nTorus 0.6 0.25 0 360 360\nObjectEnd\n"
                                 "Translate -1 0 0\nRotate 30 0 1 0\nObjectInstance 1\nWorldEnd\n");
    EXPECT_NEAR(sumChannel(direct[0], "A"), sumChannel(inst[0], "A"), 1.0);
    EXPECT_NEAR(sumChannel(direct[0], "R"), sumChannel(inst[0], "R"), 0.5);
}

TEST(Render, OneSidedSurfacesCull) {
    std::string head = std::string(kHeader) + "Projection \"orthographic\"\nWorldBegin\n";
    auto facing = renderRib(head + "Sides 1\nPolygon \"P\" [-1 -1 1  -1 1 1  1 1 1  1 -1 1]\nWorldEnd\n");
    auto away = renderRib(head + "Sides 1\nPolygon \"P\" [-1 -1 1  1 -1 1  1 1 1  -1 1 1]\nWorldEnd\n");
    auto twoSided = renderRib(head + "Polygon \"P\" [-1 -1 1  1 -1 1  1 1 1  -1 1 1]\nWorldEnd\n");
    EXPECT_GT(sumChannel(facing[0], "A"), 1000);
    EXPECT_EQ(sumChannel(away[0], "A"), 0);
    EXPECT_GT(sumChannel(twoSided[0], "A"), 1000);
}

TEST(Render, ExposureAndBackground) {
    std::string body = "Format 8 8 1\nProjection \"orthographic\"\nWorldBegin\nLightSource \"ambientlight\" 1\n"
                       "Color [0.25 0.25 0.25]\nPolygon \"P\" [-5 -5 1  5 -5 1  5 5 1  -5 5 1]\nWorldEnd\n";
    auto plain = renderRib(body);
    auto bright = renderRib("Exposure 2 1\n" + body);
    EXPECT_NEAR(channel(bright[0], 4, 4, "R"), 2 * channel(plain[0], 4, 4, "R"), 1e-6f);
    auto bg = renderRib("Format 8 8 1\nOption \"inkray\" \"color background\" [1 1 1]\nWorldBegin\nWorldEnd\n");
    EXPECT_EQ(channel(bg[0], 2, 2, "R"), 1.f);
    EXPECT_EQ(channel(bg[0], 2, 2, "A"), 0.f);
}

TEST(Render, QuadricsTessellateForTheirSizeOnScreen) {
    auto frames = inkray::testing::buildScenes(
        "Format 400 400 1\nProjection \"perspective\" \"fov\" [40]\nWorldBegin\n"
        "AttributeBegin\nTranslate 0 0 5\nSphere 1 -1 1 360\nAttributeEnd\n"         // ~110 pixels radius
        "AttributeBegin\nTranslate 0 0 500\nSphere 1 -1 1 360\nAttributeEnd\n"       // ~1 pixel
        "AttributeBegin\nTranslate 0 0 -50\nSphere 1 -1 1 360\nAttributeEnd\n"       // behind the camera
        "AttributeBegin\nTranslate 0 0 5\nShadingRate 4\nSphere 1 -1 1 360\nAttributeEnd\nWorldEnd\n");
    ASSERT_EQ(frames.size(), 1u);
    const auto& m = frames[0].meshes;
    ASSERT_EQ(m.size(), 4u);
    EXPECT_GT(m[0].triangleCount(), 3 * m[3].triangleCount());  // ShadingRate 4: half the segments each way
    EXPECT_GT(m[0].triangleCount(), 50 * m[1].triangleCount());
    EXPECT_LE(m[1].triangleCount(), 12u * 6u * 2u);
    EXPECT_EQ(m[2].triangleCount(), 8u * 4u * 2u);  // the minimum
}

TEST(Render, SubdivisionAndMeshesRender) {
    auto img = renderRib(std::string(kHeader) +
                         "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nTranslate 0 0 5\nWorldBegin\n"
                         "SubdivisionMesh \"catmull-clark\" [4 4 4 4 4 4] [0 1 3 2 2 3 5 4 4 5 7 6 6 7 1 0 1 7 5 3 6 0 2 4]"
                         " \"P\" [-1 -1 1 1 -1 1 -1 1 1 1 1 1 -1 1 -1 1 1 -1 -1 -1 -1 1 -1 -1]\nWorldEnd\n");
    double area = sumChannel(img[0], "A");
    EXPECT_GT(area, M_PI * 0.5 * 0.5 * 2500);  // bigger than a radius-0.5 disc
    EXPECT_LT(area, 4 * 2500);                 // smaller than the cage's 2x2 square
}

TEST(Camera, ScreenWindowAndRays) {
    scene::Options o;
    o.xres = 400, o.yres = 200;
    scene::Camera c;
    c.projection = scene::ProjectionType::Perspective;
    c.fov = 90;
    render::CameraModel cam(o, c);
    EXPECT_FLOAT_EQ(cam.screen[0], -2.f);  // aspect 2: [-2, 2] x [-1, 1]
    V3f org, dir;
    cam.ray(200, 100, org, dir);
    EXPECT_NEAR(dir.x, 0, 1e-6f);
    EXPECT_NEAR(dir.z, 1, 1e-6f);
    cam.ray(400, 0, org, dir);  // top right corner: (2 tan45, 1 tan45, 1)
    EXPECT_NEAR(dir.x, 2, 1e-5f);
    EXPECT_NEAR(dir.y, 1, 1e-5f);
}

namespace {

// A sphere and a torus under the legacy hard-threshold hatching shader
// (bench/peer/hardhatch.sl): only the pixel samples antialias its lines.
std::string hatchedFrame(const std::string& options) {
    return "Option \"searchpath\" \"shader\" [\"" INKRAY_SOURCE_DIR "/bench/peer:&\"]\nFormat 128 96 1\n"
           "PixelFilter \"gaussian\" 2 2\nProjection \"perspective\" \"fov\" [30]\n" +
           options +
           "Translate 0 0 6\nWorldBegin\nLightSource \"distantlight\" 1 \"from\" [-2 3 -4] \"to\" [0 0 0]\n"
           "LightSource \"ambientlight\" 2 \"intensity\" [0.1]\nSurface \"hardhatch\"\n"
           "AttributeBegin\nTranslate -0.9 0 0\nSphere 0.8 -0.8 0.8 360\nAttributeEnd\n"
           "AttributeBegin\nTranslate 1 0 0\nRotate 60 1 0 0\nTorus 0.6 0.25 0 360 360\nAttributeEnd\nWorldEnd\n";
}

}  // namespace

// PixelVariance: pixels stop where their value has settled, so the frame costs
// far fewer samples at about the error of taking them all.
TEST(AdaptiveSampling, FewerSamplesAtTheErrorOfAllOfThem) {
    const auto reference = renderRib(hatchedFrame("PixelSamples 16 16\n"));
    render::RenderStats all, adaptive;
    const auto full = renderRib(hatchedFrame("PixelSamples 8 8\n"), 2, &all);
    const auto fewer = renderRib(hatchedFrame("PixelSamples 8 8\nPixelVariance 0.0005\n"), 2, &adaptive);
    EXPECT_DOUBLE_EQ(all.samplesPerPixel, 64);
    EXPECT_LT(adaptive.samplesPerPixel, 0.5 * 64);
    EXPECT_EQ(adaptive.minPixelSamples, 8);  // the default minsamples: sqrt(64)
    EXPECT_EQ(adaptive.maxPixelSamples, 64);
    const double eAll = output::meanAbsRgbDifference(full[0], reference[0]), eAdaptive = output::meanAbsRgbDifference(fewer[0], reference[0]);
    EXPECT_GT(eAll, 0);
    EXPECT_LT(eAdaptive, 1.25 * eAll) << eAdaptive << " against " << eAll;
    // Without PixelVariance nothing changes.
    render::RenderStats none;
    renderRib(hatchedFrame("PixelSamples 8 8\nPixelVariance 0\n"), 2, &none);
    EXPECT_DOUBLE_EQ(none.samplesPerPixel, 64);
}

TEST(AdaptiveSampling, SameBitsForAnyThreadCount) {
    const std::string rib = hatchedFrame("PixelSamples 6 6\nPixelVariance 0.001\n");
    const auto a = renderRib(rib, 1), b = renderRib(rib, 2);
    EXPECT_TRUE(std::equal(a[0].pixels.begin(), a[0].pixels.end(), b[0].pixels.begin()));
}

// A flat frame settles at once: minsamples everywhere (Hider "hidden" "int
// minsamples" sets it), and the picture is the one every sample gives.
TEST(AdaptiveSampling, FlatFramesTakeTheMinimum) {
    const std::string body = "Format 64 48 1\nPixelFilter \"gaussian\" 2 2\nProjection \"perspective\" \"fov\" [30]\n"
                             "Translate 0 0 2\nWorldBegin\nSurface \"constant\"\nColor [0.3 0.5 0.7]\n"
                             "Polygon \"P\" [-5 -5 0 5 -5 0 5 5 0 -5 5 0]\nWorldEnd\n";
    render::RenderStats st;
    const auto fewer = renderRib("PixelSamples 8 8\nPixelVariance 0.0001\nHider \"hidden\" \"int minsamples\" [5]\n" + body,
                                 2, &st);
    EXPECT_EQ(st.minPixelSamples, 5);
    EXPECT_EQ(st.maxPixelSamples, 5);
    const auto full = renderRib("PixelSamples 8 8\n" + body);
    for (size_t i = 0; i < full[0].pixels.size(); ++i) ASSERT_NEAR(fewer[0].pixels[i], full[0].pixels[i], 1e-6) << i;
}

// ShadingRate given: the samples of a pixel share shading in cells of about
// ShadingRate pixels (REYES's micropolygons), each shaded at its centre.
TEST(SharedShading, CellsShadeOncePerSurfaceAndSamplesKeepTheirGeometry) {
    const std::string aov = "Display \"x.exr\" \"exr\" \"rgba\"\nDisplay \"+z.exr\" \"exr\" \"z\"\n";
    render::RenderStats shared, every;
    const auto a = renderRib(hatchedFrame("PixelSamples 4 4\nShadingRate 0.25\n" + aov), 2, &shared);
    const auto b = renderRib(hatchedFrame("PixelSamples 4 4\nShadingRate 0.25\nHider \"hidden\" \"int samplesshade\" [1]\n" + aov),
                             2, &every);
    EXPECT_EQ(every.shadedPoints, every.hits);
    EXPECT_EQ(shared.hits, every.hits);
    // 2 x 2 cells a pixel against 16 samples: about a quarter of the points, plus
    // the samples shaded on their own along silhouettes.
    EXPECT_LT(double(shared.shadedPoints), 0.3 * double(every.shadedPoints)) << shared.shadedPoints;
    // The centre rays of the cells count as primary rays.
    EXPECT_GT(shared.primaryRays, every.primaryRays);
    EXPECT_DOUBLE_EQ(shared.samplesPerPixel, 16);
    // The picture is the same but for where a hard line crosses a cell.
    EXPECT_LT(output::meanAbsRgbDifference(a[0], b[0]), 0.03);
    // Depth is each sample's own: the same bits as with every sample shaded.
    ASSERT_EQ(a.size(), 2u);
    EXPECT_TRUE(a[1].pixels == b[1].pixels);
    // A constant-coloured surface: shading once a cell changes nothing.
    const std::string flat = "Format 48 32 1\nPixelSamples 4 4\nPixelFilter \"gaussian\" 2 2\nProjection \"perspective\" \"fov\" [30]\n"
                             "Translate 0 0 4\nWorldBegin\nSurface \"constant\"\nColor [0.3 0.5 0.7]\nShadingRate 1\n"
                             "Sphere 1 -1 1 360\nWorldEnd\n";
    render::RenderStats fs;
    const auto c = renderRib(flat, 2, &fs), d = renderRib("Hider \"hidden\" \"int samplesshade\" [1]\n" + flat);
    EXPECT_LT(double(fs.shadedPoints), 0.1 * double(fs.hits));
    for (size_t i = 0; i < c[0].pixels.size(); ++i) ASSERT_NEAR(c[0].pixels[i], d[0].pixels[i], 1e-6) << i;
    // A cell a sample (2 x 2 samples, 2 x 2 cells) shares nothing: every sample is shaded.
    render::RenderStats few;
    renderRib(hatchedFrame("PixelSamples 2 2\nShadingRate 0.25\n"), 2, &few);
    EXPECT_EQ(few.shadedPoints, few.hits);
}

TEST(SharedShading, SameBitsForAnyThreadCountAndAdaptiveMatchesTheReference) {
    const std::string rib = hatchedFrame("PixelSamples 8 8\nPixelVariance 0.0005\nShadingRate 0.25\n");
    render::RenderStats st;
    const auto a = renderRib(rib, 1, &st), b = renderRib(rib, 2);
    EXPECT_TRUE(a[0].pixels == b[0].pixels);
    const std::string full = hatchedFrame("PixelSamples 8 8\nShadingRate 0.25\n");
    const auto c = renderRib(full, 1), d = renderRib(full, 2);
    EXPECT_TRUE(c[0].pixels == d[0].pixels);
    // Pixels wholly on one surface's cells are splatted cell by cell, by area under
    // the filter: at a fraction of the samples, the error against a 16x16 render
    // (cells shared alike) is below that of every 8x8 sample.
    const auto reference = renderRib(hatchedFrame("PixelSamples 16 16\nShadingRate 0.25\n"));
    const double eAdaptive = output::meanAbsRgbDifference(a[0], reference[0]);
    const double eFull = output::meanAbsRgbDifference(c[0], reference[0]);
    EXPECT_LT(st.samplesPerPixel, 20);
    EXPECT_LT(eAdaptive, eFull) << eAdaptive << " against " << eFull;
    EXPECT_LT(eAdaptive, 0.0005);
}

TEST(SharedShading, BadHiderValue) {
    using inkray::testing::buildScene;
    using inkray::testing::errorOf;
    EXPECT_EQ(errorOf([] { buildScene("Hider \"hidden\" \"int samplesshade\" [2]\nWorldBegin\nWorldEnd\n"); }),
              "test.rib:1:1: error: Hider: \"samplesshade\" must be 0 or 1");
}

TEST(AdaptiveSampling, BadValuesAreErrors) {
    using inkray::testing::buildScene;
    using inkray::testing::errorOf;
    EXPECT_EQ(errorOf([] { buildScene("PixelVariance -1\nWorldBegin\nWorldEnd\n"); }),
              "test.rib:1:1: error: PixelVariance: the variance must be a number >= 0 (0: no adaptive sampling)");
    EXPECT_EQ(errorOf([] { buildScene("Hider \"hidden\" \"int minsamples\" [0]\nWorldBegin\nWorldEnd\n"); }),
              "test.rib:1:1: error: Hider: \"minsamples\" must be a whole number from 1 to 4096");
}

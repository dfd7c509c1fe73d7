// Image files, colour management and the image-diff command's semantics.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <sstream>

#include "output/color.h"
#include "output/image_diff.h"
#include "output/image_io.h"
#include "temp_dir.h"
#include "test_util.h"

#include <unistd.h>

using namespace inkray;
using namespace inkray::output;
namespace fs = std::filesystem;

namespace {

Image solid(int w, int h, float v) {
    Image img;
    img.fullWidth = img.width = w, img.fullHeight = img.height = h;
    img.channelNames = {"R", "G", "B", "A", "Z"};
    img.formats = {ChannelFormat::Half, ChannelFormat::Half, ChannelFormat::Half, ChannelFormat::Half, ChannelFormat::Float};
    img.pixels.assign(size_t(w) * size_t(h) * 5, v);
    return img;
}

std::string tmp(const std::string& name) { return (fs::path(::testing::TempDir()) / name).string(); }

}  // namespace

TEST(Color, BuiltinConfigIsSrgb) {
    ColorManager cm;
    EXPECT_EQ(cm.description(), "built-in");
    EXPECT_EQ(cm.defaultDisplay(), "sRGB");
    EXPECT_EQ(cm.defaultView(), "Standard");
    float px[6] = {0.18f, 1.f, 0.f, 0.0031308f, 0.5f, 0.04f};
    cm.toDisplay(px, 2, 3);
    EXPECT_NEAR(px[0], 0.4613f, 1e-3f);  // sRGB of 18% grey
    EXPECT_NEAR(px[1], 1.f, 1e-5f);
    EXPECT_NEAR(px[2], 0.f, 1e-6f);
    EXPECT_NEAR(px[3], 0.04045f, 1e-4f);  // the linear segment's end
}

TEST(Color, ExplicitConfigAndErrors) {
    std::string path = tmp("inkray_test.ocio");
    { std::ofstream(path) << builtinOcioConfig(); }
    ColorManager cm(path);
    EXPECT_EQ(cm.description(), path);
    EXPECT_EQ(inkray::testing::errorOf([] { ColorManager bad("/nonexistent/config.ocio"); }).rfind("error: OpenColorIO config: ", 0), 0u);
}

TEST(ImageIo, ExrChannelsFormatsMetadataAndWindow) {
    Image img = solid(16, 8, 0.5f);
    img.fullWidth = 32, img.fullHeight = 16, img.x = 4, img.y = 2;
    img.metadata["inkray:seed"] = "7";
    std::string path = tmp("io_exr_test.exr");
    writeImage(path, img, ColorManager());
    auto in = OIIO::ImageInput::open(path);
    ASSERT_TRUE(in);
    const OIIO::ImageSpec& s = in->spec();
    EXPECT_EQ(s.nchannels, 5);
    EXPECT_EQ(s.channelnames[4], "Z");
    EXPECT_EQ(s.channelformat(0), OIIO::TypeDesc::HALF);
    EXPECT_EQ(s.channelformat(4), OIIO::TypeDesc::FLOAT);
    EXPECT_EQ(s.x, 4);
    EXPECT_EQ(s.full_width, 32);
    EXPECT_EQ(s.get_string_attribute("inkray:seed"), "7");
    // No temporary is left behind.
    for (auto& e : fs::directory_iterator(fs::path(path).parent_path()))
        EXPECT_EQ(e.path().filename().string().find(".io_exr_test.tmp"), std::string::npos);
}

// EXR blocks are compressed on several threads: the file is the same bytes for
// one thread and for four (a frame of several blocks of lines, varied values).
TEST(ImageIo, ExrBytesDoNotDependOnWriterThreads) {
    Image img = solid(300, 200, 0.f);
    for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float((i * 2654435761u) % 1000) / 997.f;
    std::string bytes[2];
    int k = 0;
    for (int threads : {1, 4}) {
        setWriterThreads(threads);
        const std::string path = tmp("io_exr_threads_" + std::to_string(threads) + ".exr");
        writeImage(path, img, ColorManager());
        std::ifstream in(path, std::ios::binary);
        bytes[k++].assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    setWriterThreads(0);
    ASSERT_GT(bytes[0].size(), 1000u);
    EXPECT_EQ(bytes[0], bytes[1]);
}

TEST(ImageIo, PngIsDisplayTransformed) {
    Image img = solid(4, 4, 0.18f);
    for (size_t p = 0; p < 16; ++p) img.pixels[p * 5 + 3] = 1;  // opaque
    std::string path = tmp("io_png_test.png");
    writeImage(path, img, ColorManager());
    Image back = readImage(path);
    EXPECT_EQ(back.channels(), 4);
    EXPECT_NEAR(back.pixels[0], 118.f / 255, 1.5f / 255);  // 0.4613 * 255 = 117.6
}

TEST(ImageIo, MissingDirectoryIsAnIoError) {
    EXPECT_EQ(inkray::testing::errorOf([] { writeImage("/nonexistent-dir/x.exr", solid(2, 2, 0), ColorManager()); }),
              "error: cannot write '/nonexistent-dir/x.exr': directory '/nonexistent-dir' does not exist");
}

TEST(Diff, IdiffSemantics) {
    ColorManager cm;
    Image a = solid(10, 10, 0.5f), b = solid(10, 10, 0.5f);
    std::string pa = tmp("diff_a.exr"), pb = tmp("diff_b.exr"), pc = tmp("diff_c.exr"), pd = tmp("diff_d.exr");
    writeImage(pa, a, cm);
    writeImage(pb, b, cm);
    std::ostringstream r;
    DiffOptions o;
    EXPECT_EQ(diffImages(pa, pb, o, r), kDiffPass) << r.str();
    // One pixel off by 0.25: fails at the defaults, passes with --failpercent 2, warns.
    for (int c = 0; c < 3; ++c) b.pixels[size_t(c)] = 0.75f;
    writeImage(pc, b, cm);
    EXPECT_EQ(diffImages(pa, pc, o, r), kDiffFail) << r.str();
    o.failPercent = 2;
    EXPECT_EQ(diffImages(pa, pc, o, r), kDiffWarn);
    o.warnPercent = 2;
    EXPECT_EQ(diffImages(pa, pc, o, r), kDiffPass);
    o.hardFail = 0.1f;
    EXPECT_EQ(diffImages(pa, pc, o, r), kDiffFail) << r.str();
    o = DiffOptions();
    o.fail = 0.3f, o.warn = 0.3f;
    EXPECT_EQ(diffImages(pa, pc, o, r), kDiffPass);
    writeImage(pd, solid(5, 10, 0.5f), cm);
    EXPECT_EQ(diffImages(pa, pd, o, r), kDiffSize);
    EXPECT_EQ(diffImages(pa, tmp("missing.exr"), o, r), kDiffFile);
    // Matching infinities (background depth) compare equal.
    Image inf = solid(4, 4, INFINITY), inf2 = solid(4, 4, INFINITY);
    writeImage(pa, inf, cm);
    writeImage(pb, inf2, cm);
    EXPECT_EQ(diffImages(pa, pb, DiffOptions(), r), kDiffPass);
}

// Every output is checked before a frame renders (issue 18 item 8): a missing
// folder, a folder named as the file, a folder that takes no new files.
TEST(Output, CheckCanWriteBeforeRendering) {
    const std::string dir = inkray::testing::tempDir("can_write");
    EXPECT_EQ(inkray::testing::errorOf([&] { output::checkCanWrite(dir + "/none/x.exr"); }),
              "error: cannot write '" + dir + "/none/x.exr': directory '" + dir + "/none' does not exist");
    std::filesystem::create_directories(dir + "/folder.exr");
    EXPECT_EQ(inkray::testing::errorOf([&] { output::checkCanWrite(dir + "/folder.exr"); }),
              "error: cannot write '" + dir + "/folder.exr': it is a folder");
    EXPECT_EQ(inkray::testing::errorOf([&] { output::checkCanWrite(dir + "/ok.exr"); }), "<no error>");
    EXPECT_TRUE(std::filesystem::is_empty(dir + "/folder.exr"));  // (no probe left behind)
    if (geteuid() != 0) {  // root writes into read-only folders
        std::filesystem::create_directories(dir + "/ro");
        std::filesystem::permissions(dir + "/ro", std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
        EXPECT_EQ(inkray::testing::errorOf([&] { output::checkCanWrite(dir + "/ro/x.exr"); }),
                  "error: cannot write '" + dir + "/ro/x.exr': folder '" + dir + "/ro': Permission denied");
    }
}

// Batches and live sessions (--watch) both give -t to OpenEXR's writer pool.
#include <OpenEXR/ImfThreading.h>

#include <thread>

#include "render/job.h"

TEST(ImageIo, ThreadCountReachesTheExrWriterPool) {
    render::applyThreadCount(3);
    EXPECT_EQ(Imf::globalThreadCount(), 3);
    render::applyThreadCount(0);  // all cores
    EXPECT_EQ(Imf::globalThreadCount(), int(std::max(1u, std::thread::hardware_concurrency())));
}

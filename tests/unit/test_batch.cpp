// Animation batches (issue 6): frame selection, frame-numbered names, and the
// builder's per-frame failure handling.
#include <gtest/gtest.h>

#include <functional>

#include "render/frames.h"
#include "test_util.h"

using namespace inkray;
using inkray::testing::errorOf;

TEST(Frames, SelectionSpec) {
    const render::FrameSet s = render::FrameSet::parse("1-10,20,30-40x2");
    for (int f : {1, 5, 10, 20, 30, 32, 40}) EXPECT_TRUE(s.contains(f)) << f;
    for (int f : {0, 11, 19, 21, 31, 39, 41}) EXPECT_FALSE(s.contains(f)) << f;
    EXPECT_TRUE(render::FrameSet::parse("-3--1").contains(-2));
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("5-2"); }),
              "error: --frames '5-2': range '5-2' ends before it starts");
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("1,,2"); }),
              "error: --frames '1,,2': empty item");
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("1-9x0"); }),
              "error: --frames '1-9x0': step in '1-9x0' must be at least 1");
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("a"); }),
              "error: --frames 'a': expected a frame number in 'a'");
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("3y"); }),
              "error: --frames '3y': unexpected 'y' in '3y'");
    EXPECT_EQ(errorOf([] { render::FrameSet::parse("99999999999"); }),
              "error: --frames '99999999999': frame number out of range in '99999999999'");
}

TEST(Frames, FileNames) {
    EXPECT_EQ(render::frameFileName("out.####.exr", 7), "out.0007.exr");
    EXPECT_EQ(render::frameFileName("out.#.exr", 12), "out.12.exr");
    EXPECT_EQ(render::frameFileName("out.@@@.exr", 7), "out.007.exr");
    EXPECT_EQ(render::frameFileName("out.%04d.exr", 7), "out.0007.exr");
    EXPECT_EQ(render::frameFileName("out.%d.exr", 7), "out.7.exr");
    EXPECT_EQ(render::frameFileName("out.%s.exr", 7), "out.%s.exr");
    EXPECT_EQ(render::frameFileName("out.####.exr", -3), "out.-003.exr");
    EXPECT_EQ(render::frameFileName("plain.exr", 7), "plain.exr");
    EXPECT_TRUE(render::hasFramePattern("a.####.exr"));
    EXPECT_FALSE(render::hasFramePattern("a.exr"));
}

namespace {

const char* kBatch = R"(
Format 8 8 1
FrameBegin 1
WorldBegin
  Attribute "identifier" "name" ["a"]
  Sphere 1 -1 1 360
WorldEnd
FrameEnd
FrameBegin 2
Declare "late" "float"
WorldBegin
  AttributeBegin
  Color [1 0 0]
  Geometry "mesh" "string filename" ["missing.obj"]
  Sphere 1 -1 1 360
WorldEnd
FrameEnd
FrameBegin 3
Format 16 16 1
WorldBegin
  Surface "matte" "late" [1]
  Sphere 1 -1 1 360
WorldEnd
FrameEnd
)";

}  // namespace

TEST(Frames, BuilderSkipsUnwantedFramesAndGoesOnAfterAFailure) {
    rib::FrameControl fc;
    std::vector<int> failed;
    fc.failed = [&](int f, const InkrayError&) { failed.push_back(f); };
    scene::BuilderOptions bo;
    bo.frames = &fc;
    std::vector<scene::SceneDesc> frames;
    scene::SceneBuilder b([&](scene::SceneDesc&& s) { frames.push_back(std::move(s)); }, bo);
    b.parseString(kBatch, "batch.rib");
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(failed, std::vector<int>{2});
    EXPECT_EQ(frames[0].options.frame, 1);
    EXPECT_EQ(frames[1].options.frame, 3);
    // Frame 3 starts clean: its own resolution, one mesh, white (frame 2's Color and
    // open AttributeBegin are gone), and frame 2's Declare still holds.
    EXPECT_EQ(frames[1].options.xres, 16);
    ASSERT_EQ(frames[1].meshes.size(), 1u);
    EXPECT_EQ(frames[1].attributes[frames[1].meshes[0].attributes].color, V3f(1, 1, 1));
    ASSERT_EQ(frames[1].attributes[frames[1].meshes[0].attributes].surface.params.params.size(),
              1u);

    // Selection: frame 3 only; frames 1 and 2 are read past without building.
    rib::FrameControl only3;
    only3.wanted = [](int f) { return f == 3; };
    scene::BuilderOptions bo3;
    bo3.frames = &only3;
    frames.clear();
    scene::SceneBuilder b3([&](scene::SceneDesc&& s) { frames.push_back(std::move(s)); }, bo3);
    b3.parseString(kBatch, "batch.rib");
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].options.frame, 3);
    EXPECT_EQ(frames[0].attributes[frames[0].meshes[0].attributes].surface.params.params.size(),
              1u);

    // Without the control a failure ends the parse with its error.
    EXPECT_EQ(errorOf([] { inkray::testing::buildScenes(kBatch, "batch.rib"); }),
              "batch.rib:14:3: error: Geometry \"mesh\": cannot find 'missing.obj'");
}

#include "flicker.h"

// The demo animation's hatching moves with the surfaces: frame t carried onto
// t + 1 leaves far less ink unexplained than screen-space hatching of the same
// animation (bench/flicker_bench measures all 24 frames).
TEST(Flicker, ObjectSpaceHatchingFollowsTheSurface) {
    setenv("INKRAY_CACHE", "off", 1);
    const std::string path = std::string(INKRAY_SOURCE_DIR) + "/scenes/animation/turntable.rib";
    const std::string ours = flicker::readText(path);
    ASSERT_FALSE(ours.empty());
    const std::set<int> frames = {5, 6, 7};
    const auto A = flicker::renderFrames(ours, path, frames, 640, 400, 2, 1);
    const auto B =
        flicker::renderFrames(flicker::screenSpaceVersion(ours), path, frames, 640, 400, 2, 1);
    ASSERT_EQ(A.size(), 3u);
    ASSERT_EQ(B.size(), 3u);
    const std::set<std::string> moving = {"bunny", "torus", "flag"};
    for (int f : {5, 6}) {
        const flicker::Result o = flicker::measure(A.at(f), A.at(f + 1), moving);
        const flicker::Result b = flicker::measure(B.at(f), B.at(f + 1), moving);
        std::printf("frames %d-%d: flicker=%.4f flicker_baseline=%.4f ratio=%.3f (%zu pixels)\n", f,
                    f + 1, o.flicker, b.flicker, o.flicker / b.flicker, o.pixels);
        EXPECT_GT(o.pixels, 20000u);
        EXPECT_GT(b.flicker, 0.05);
        EXPECT_LT(o.flicker, 0.1 * b.flicker);
        for (const auto& [name, v] : o.perObject) EXPECT_LT(v, 0.3 * b.perObject.at(name)) << name;
    }
    unsetenv("INKRAY_CACHE");
}

#include "render/farm.h"

TEST(Farm, FrameChunksAndTheSlurmScript) {
    EXPECT_EQ(render::frameChunks({1, 2, 3, 4, 5, 6, 7}, 3),
              (std::vector<std::string>{"1-3", "4-6", "7"}));
    EXPECT_EQ(render::frameChunks({1, 3, 5, 6}, 4), (std::vector<std::string>{"1,3,5-6"}));
    EXPECT_EQ(render::FrameSet::parse("1-9x4,2,3,1").list(), (std::vector<int>{1, 2, 3, 5, 9}));
    render::SubmitOptions o;
    o.scene = "/scenes/shot 1.rib";
    o.frames = "1-5";
    o.output = "out/f.####.exr";
    o.chunk = 2;
    o.partition = "gpu";
    o.renderBinary = "/opt/inkray/render";
    o.workDir = "/work/farm";
    o.renderArgs = {"--res", "320x200"};
    EXPECT_EQ(render::slurmScript(o),
              "#!/bin/bash\n"
              "# inkray: /scenes/shot 1.rib, frames 1-5, 3 task(s) of up to 2 frame(s). Written by "
              "`render submit "
              "--slurm`; rerun one task with sbatch --array=N this-file.\n"
              "#SBATCH --job-name=inkray-shot_1\n"
              "#SBATCH --array=0-2\n"
              "#SBATCH --chdir=/work/farm\n"
              "#SBATCH --output=inkray-shot_1-%A_%a.log\n"
              "#SBATCH --partition=gpu\n"
              "set -u\n"
              "chunks=( 1-2 3-4 5 )\n"
              "exec '/opt/inkray/render' '/scenes/shot 1.rib' --frames "
              "\"${chunks[$SLURM_ARRAY_TASK_ID]}\" -o "
              "'out/f.####.exr' --skip-existing --progress '--res' '320x200'\n");
    o.output = "out.exr";
    EXPECT_EQ(errorOf([&] { render::slurmScript(o); }),
              "error: submit: -o needs a frame pattern such as out.####.exr (one file per frame)");
    o.output = "f.####.exr", o.frames = "";
    EXPECT_EQ(errorOf([&] { render::slurmScript(o); }),
              "error: submit: --frames is required (the frames to render)");
}

// Hostile values in every field that reaches the job script (issue 18 item 4): a
// line break would make the rest of the line a command when the job runs.
TEST(Farm, SlurmScriptRefusesInjection) {
    auto base = [] {
        render::SubmitOptions o;
        o.scene = "/scenes/a.rib", o.frames = "1-3", o.output = "f.####.exr", o.workDir = "/work/farm";
        o.renderBinary = "/opt/render";
        return o;
    };
    const std::string evil = std::string("x\nrm -rf ~\n#");
    struct Case {
        std::string field;
        std::function<void(render::SubmitOptions&, const std::string&)> set;
    } cases[] = {
        {"the scene path", [](auto& o, const std::string& v) { o.scene = "/scenes/" + v + ".rib"; }},
        {"--frames", [](auto& o, const std::string& v) { o.frames = "1-3" + v; }},
        {"-o", [](auto& o, const std::string& v) { o.output = v + "f.####.exr"; }},
        {"--partition", [](auto& o, const std::string& v) { o.partition = v; }},
        {"the working folder", [](auto& o, const std::string& v) { o.workDir = "/work/" + v; }},
        {"the render binary", [](auto& o, const std::string& v) { o.renderBinary = v; }},
        {"a render option", [](auto& o, const std::string& v) { o.renderArgs = {"--res", v}; }},
    };
    for (const Case& c : cases)
        for (const std::string& v : {evil, std::string("a\rb"), std::string("a\0b", 3)}) {
            render::SubmitOptions o = base();
            c.set(o, v);
            EXPECT_EQ(errorOf([&] { render::slurmScript(o); }), "error: submit: " + c.field + " contains a line break or NUL; refused")
                << c.field;
        }
    // #SBATCH lines are split on spaces and not unquoted: only plain characters there.
    render::SubmitOptions o = base();
    o.partition = "gpu --wrap=evil";
    EXPECT_EQ(errorOf([&] { render::slurmScript(o); }),
              "error: submit: --partition 'gpu --wrap=evil' has a character an #SBATCH line cannot carry (' '); use letters, "
              "digits and _.,-");
    o = base();
    o.workDir = "/work/my farm";
    EXPECT_EQ(errorOf([&] { render::slurmScript(o); }),
              "error: submit: the working folder '/work/my farm' has a character an #SBATCH line cannot carry (' '); use "
              "letters, digits and /_.,-+@%~");
    // Quotes and $ in the scene, output and options are quoted for bash, not refused.
    o = base();
    o.scene = "/scenes/it's $(x).rib", o.partition = "gpu,short";
    o.renderArgs = {"--seed", "`7`"};
    const std::string script = render::slurmScript(o);
    EXPECT_NE(script.find("exec '/opt/render' '/scenes/it'\\''s $(x).rib' --frames"), std::string::npos) << script;
    EXPECT_NE(script.find(" '--seed' '`7`'\n"), std::string::npos) << script;
    EXPECT_NE(script.find("#SBATCH --partition=gpu,short\n"), std::string::npos);
}

#include "accel/embree_scene.h"

// Frames of a batch keep the BVHs of meshes that did not change; the pictures are
// the same bits as with one flat BVH per frame.
TEST(Frames, UnchangedMeshesKeepTheirBvh) {
    std::string rib = "Format 48 32 1\nPixelSamples 1 1\nProjection \"perspective\" \"fov\" [40]\n";
    for (int f = 1; f <= 3; ++f)
        rib += "FrameBegin " + std::to_string(f) +
               "\nTranslate 0 0 5\nWorldBegin\n"
               "  LightSource \"distantlight\" 1 \"from\" [-1 1 -1] \"to\" [0 0 0] \"string "
               "shadowname\" [\"raytrace\"]\n"
               "  Option \"inkray\" \"int tessellation\" [160]\n"
               "  Sides 1\n  Torus 1 0.3 0 360 360\n  Sides 2\n"
               "  AttributeBegin Translate " +
               std::to_string(0.3 * f - 0.6) +
               " 0 -1 Sphere 0.3 -0.3 0.3 360 AttributeEnd\n"
               "WorldEnd\nFrameEnd\n";
    const auto frames = inkray::testing::buildScenes(rib, "batch.rib");
    ASSERT_EQ(frames.size(), 3u);
    render::Session session;  // the batch's: its BVH cache lives across the frames
    session.geometry = std::make_shared<accel::GeometryCache>();
    for (const scene::SceneDesc& s : frames) {
        render::RenderSettings cached, flat;
        cached.threads = flat.threads = 2;
        cached.session = &session;
        const auto a = render::Renderer(s, cached).render();
        const auto b = render::Renderer(s, flat).render();
        ASSERT_EQ(a.size(), b.size());
        size_t differ = 0;
        float worst = 0;
        for (size_t i = 0; i < a[0].pixels.size(); ++i)
            if (a[0].pixels[i] != b[0].pixels[i])
                ++differ, worst = std::max(worst, std::fabs(a[0].pixels[i] - b[0].pixels[i]));
        // Instanced traversal may round the last bit of a few values differently.
        EXPECT_LE(worst, 1e-6f) << "frame " << s.options.frame << ": " << differ
                                << " values differ";
    }
    // Frame 2 builds the torus's own BVH (seen in frame 1), frame 3 reuses it; the
    // moving sphere stays in each frame's BVH (a few pixels across, its forced
    // tessellation is lowered to what the screen shows, under the size the cache
    // takes).
    EXPECT_EQ(session.geometry->hits(), 1u);
    EXPECT_EQ(session.geometry->misses(), 2u);
}

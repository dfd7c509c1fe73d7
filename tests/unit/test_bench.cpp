// The benchmarks' own frames (bench/): what they measure cold must be cold.
#include <gtest/gtest.h>

#include "stroke_scene.h"

using namespace inkray;

// field_bench's cold figures were 0 whenever the user's disk line cache held the
// lines (issue 16): its frames turn the disk cache off.
TEST(Bench, StrokeFramesDoNotReadTheDiskCache) {
    scene::Mesh m;
    m.P = {V3f(0, 0, 0), V3f(1, 0, 0), V3f(0, 1, 0)};
    m.indices = {0, 1, 2};
    const scene::SceneDesc sc = bench::strokeScene(m, scene::StrokeLayer{}, 0);
    EXPECT_EQ(sc.options.strokes.cacheDir, "off");
}

// Helpers shared by the unit tests: build scenes from RIB text and render them in
// process.
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "output/image.h"
#include "render/renderer.h"
#include "render/session.h"
#include "scene/scene_builder.h"
#include "util/diagnostics.h"

namespace inkray::testing {

// Scenes built in tests may read their temporary folders, the project's scenes and
// the shared models (as with --allow-path).
inline scene::BuilderOptions testBuilderOptions() {
    scene::BuilderOptions o;
    std::error_code ec;
    o.extraRoots.push_back(std::filesystem::temp_directory_path(ec).string());
    for (const char* d : {INKRAY_SOURCE_DIR "/scenes", INKRAY_SOURCE_DIR "/bench", INKRAY_SHARED_DIR "/models"})
        o.extraRoots.push_back(d);
    return o;
}

inline std::vector<scene::SceneDesc> buildScenes(const std::string& rib, const std::string& name = "test.rib") {
    std::vector<scene::SceneDesc> frames;
    scene::SceneBuilder b([&](scene::SceneDesc&& f) { frames.push_back(std::move(f)); }, testBuilderOptions());
    b.parseString(rib, name);
    return frames;
}

inline scene::SceneDesc buildScene(const std::string& rib) {
    auto frames = buildScenes(rib);
    EXPECT_EQ(frames.size(), 1u);
    return frames.empty() ? scene::SceneDesc() : frames[0];
}

inline std::vector<output::Image> renderRib(const std::string& rib, int threads = 2,
                                            render::RenderStats* stats = nullptr, render::Session* session = nullptr) {
    scene::SceneDesc s = buildScene(rib);
    render::RenderSettings rs;
    rs.threads = threads;
    rs.session = session;
    render::Renderer r(s, rs);
    return r.render(stats);
}

// The message of the InkrayError `f` throws, formatted as the CLI prints it.
template <class F>
std::string errorOf(F&& f) {
    try {
        f();
    } catch (const InkrayError& e) {
        return e.formatted();
    }
    return "<no error>";
}

inline float channel(const output::Image& img, int x, int y, const std::string& name) {
    int c = img.channelIndex(name);
    EXPECT_GE(c, 0) << name;
    return c < 0 ? 0.f : img.at(x, y)[c];
}

}  // namespace inkray::testing

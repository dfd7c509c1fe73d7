// Spine benchmark: full render time against Embree trace-only time of the same
// frame (primary rays + shadow rays through the same scene, 16-wide packets, same
// tiles and threads), and 1- vs 2-thread scaling. Prints key=value figures, medians
// of --runs runs (default 5).
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "bench_cli.h"
#include "accel/embree_scene.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "scene/scene_builder.h"
#include "bench_session.h"
#include "trace_only.h"

using namespace inkray;
using bench::median;
using bench::traceOnly;

int main(int argc, char** argv) try {
    std::string sceneFile = INKRAY_BENCH_DIR "/torus_bench.rib";
    bench::Cli cli("render_bench", "The renderer against Embree's trace-only time of the same frame");
    cli.app().add_option("scene", sceneFile, "the RIB scene (default bench/torus_bench.rib)");
    cli.parse(argc, argv);
    const int runs = cli.runs();
    const scene::SceneDesc scene = bench::loadScene(sceneFile);
    accel::EmbreeScene es(scene);
    bench::printSceneLine(sceneFile, es, scene, runs);
    std::vector<double> trace2, render2, trace1, render1;
    uint64_t hits = 0, renderShadowRays = 0;
    for (int r = 0; r < runs; ++r) {
        for (int threads : {2, 1}) {
            double tr = traceOnly(scene, es, threads, &hits);
            render::RenderSettings rs;
            rs.session = &bench::session();
            rs.threads = threads;
            render::Renderer renderer(scene, rs);
            render::RenderStats st;
            renderer.render(&st);
            (threads == 2 ? trace2 : trace1).push_back(tr);
            (threads == 2 ? render2 : render1).push_back(st.renderMs);
            renderShadowRays = st.shadowRays;
        }
    }
    double t2 = median(trace2), r2 = median(render2), t1 = median(trace1), r1 = median(render1);
    std::printf("shadow_rays_trace_only=%llu shadow_rays_render=%llu\n", (unsigned long long)hits,
                (unsigned long long)renderShadowRays);
    std::printf("trace_only_ms=%.1f\nrender_ms=%.1f\nrender_over_trace=%.3f\n", t2, r2, r2 / t2);
    std::printf("trace_only_1t_ms=%.1f\nrender_1t_ms=%.1f\nrender_over_trace_1t=%.3f\nscaling_2t=%.3f\n", t1, r1,
                r1 / t1, r1 / r2);
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("render_bench", e);
}

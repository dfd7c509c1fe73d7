// Ambient-occlusion benchmark: shaders/ambientocclusion.sl (occlusion(), 64 rays a
// point) on the bunny and a ground plane, rendered, against Embree alone tracing the
// same frame's camera rays and as many occlusion rays again, cosine-distributed
// about the hits' normals, in the same run. The ratio is what the shading language,
// the sampling and the batching cost on top of the rays themselves.
// Prints key=value figures, medians of --runs runs (default 5).
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "bench_cli.h"
#include "bench_session.h"
#include "render/renderer.h"
#include "shading/vm/noise.h"
#include "trace_only.h"

using namespace inkray;

namespace {

// Camera rays by 4x4 packets, then `perHit` occlusion rays from every hit (plus
// one more for the first `extra` hits, so the count matches the render's).
double embreeOnly(const scene::SceneDesc& s, const accel::EmbreeScene& es, uint64_t rays, uint64_t* hitsOut) {
    render::CameraModel cam(s.options, s.camera);
    const int W = s.options.xres, H = s.options.yres;
    // First pass (untimed): the hits, to share the rays among them.
    std::vector<V3f> P, N;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            V3f o, d;
            cam.ray(float(x) + 0.5f, float(y) + 0.5f, o, d);
            RTCHit h;
            float t = 0;
            es.intersect(1, &o.x, &o.y, &o.z, &d.x, &d.y, &d.z, cam.nearClip(), cam.farClip(), &h, &t);
            if (h.geomID == RTC_INVALID_GEOMETRY_ID) continue;
            V3f n = es.frontNormal(h).normalized();
            if (n.dot(d) > 0) n = -n;
            P.push_back(o + d * t + n * 1e-4f), N.push_back(n);
        }
    *hitsOut = P.size();
    const uint64_t perHit = P.empty() ? 0 : rays / P.size(), extra = P.empty() ? 0 : rays % P.size();
    auto t0 = std::chrono::steady_clock::now();
    uint64_t shadowRays = 0;
    bench::traceOnly(s, es, 2, &shadowRays);  // no light: the camera rays
    tbb::task_arena arena(2);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, P.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<float> buf;
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const uint64_t k = perHit + (i < extra ? 1 : 0);
                const V3f n = N[i];
                const V3f a = std::fabs(n.x) > 0.5f ? V3f(0, 1, 0) : V3f(1, 0, 0);
                const V3f t = n.cross(a).normalized(), b = n.cross(t);
                for (uint64_t j = 0; j < k; ++j) {
                    const float u1 = vm::noise::cell(vm::noise::hash(uint32_t(i), uint32_t(j), 1));
                    const float u2 = vm::noise::cell(vm::noise::hash(uint32_t(i), uint32_t(j), 2));
                    const float st = std::sqrt(u1), ct = std::sqrt(1 - u1), phi = 6.2831853f * u2;
                    const V3f d = t * (st * std::cos(phi)) + b * (st * std::sin(phi)) + n * ct;
                    buf.insert(buf.end(), {P[i].x, P[i].y, P[i].z, d.x, d.y, d.z});
                }
            }
            const size_t m = buf.size() / 6;
            std::vector<float> soa(m * 8), vis(m);
            for (size_t q = 0; q < m; ++q)
                for (size_t c = 0; c < 6; ++c) soa[c * m + q] = buf[q * 6 + c];
            std::fill(soa.begin() + long(6 * m), soa.begin() + long(7 * m), 0.f);
            std::fill(soa.begin() + long(7 * m), soa.end(), INFINITY);
            es.occluded(m, soa.data(), soa.data() + m, soa.data() + 2 * m, soa.data() + 3 * m, soa.data() + 4 * m,
                        soa.data() + 5 * m, soa.data() + 6 * m, soa.data() + 7 * m, vis.data());
        });
    });
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) try {
    std::string sceneFile = INKRAY_BENCH_DIR "/occlusion_bunny.rib";
    bench::Cli cli("occlusion_bench", "occlusion() rendered, against Embree tracing the same rays");
    cli.app().add_option("scene", sceneFile, "the RIB scene (default bench/occlusion_bunny.rib)");
    cli.parse(argc, argv);
    const int runs = cli.runs();
    const scene::SceneDesc scene = bench::loadScene(sceneFile);
    accel::EmbreeScene es(scene);
    bench::printSceneLine(sceneFile, es, scene, runs);
    std::vector<double> renderMs, embreeMs;
    uint64_t rays = 0, hits = 0;
    for (int r = 0; r < runs; ++r) {
        render::RenderSettings rs;
        rs.session = &bench::session();
        rs.threads = 2;
        render::Renderer renderer(scene, rs);
        render::RenderStats st;
        renderer.render(&st);
        renderMs.push_back(st.renderMs);
        rays = st.shadowRays;
        embreeMs.push_back(embreeOnly(scene, es, rays, &hits));
    }
    const double rm = bench::median(renderMs), em = bench::median(embreeMs);
    std::printf("hits=%llu\nocclusion_rays=%llu\nrays_per_hit=%.1f\n", (unsigned long long)hits, (unsigned long long)rays,
                hits ? double(rays) / double(hits) : 0.0);
    std::printf("embree_only_ms=%.1f\nrender_ms=%.1f\nrender_over_embree=%.3f\nmrays_per_s=%.2f\n", em, rm, rm / em,
                double(rays) / (rm * 1e3));
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("occlusion_bench", e);
}

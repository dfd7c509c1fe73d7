// Shared by the benchmarks: the median of runs, and the Embree trace-only time of a
// frame, the baseline every ratio is measured against.
#pragma once
#include "bench_roots.h"
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "accel/embree_scene.h"
#include "render/camera.h"
#include "scene/scene_builder.h"
#include "scene/scene_desc.h"

namespace inkray::bench {

// The first frame of a RIB file, as the benchmarks render it.
inline scene::SceneDesc loadScene(const std::string& file) {
    scene::SceneDesc scene;
    scene::SceneBuilder builder([&](scene::SceneDesc&& f) { scene = std::move(f); }, builderOptions());
    builder.parseFile(file);
    return scene;
}

// The first line every ray-tracing benchmark prints: what it measured.
inline void printSceneLine(const std::string& file, const accel::EmbreeScene& es, const scene::SceneDesc& s, int runs) {
    std::printf("scene=%s triangles=%zu resolution=%dx%d spp=1 runs=%d\n", file.c_str(), es.triangleCount(), s.options.xres,
                s.options.yres, runs);
}

inline double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Primary rays per 16x16 tile in 4x4 packets, then shadow rays for the hits toward
// the first light (if there is one): the work a renderer cannot avoid.
inline double traceOnly(const scene::SceneDesc& s, const accel::EmbreeScene& es, int threads, uint64_t* hitsOut) {
    render::CameraModel cam(s.options, s.camera);
    const int W = s.options.xres, H = s.options.yres, T = 16;
    const int tx = (W + T - 1) / T, ty = (H + T - 1) / T;
    // Without a light: the camera rays alone.
    const bool lit = !s.lights.empty();
    V3f lightDir = lit ? (s.lights[0].from - s.lights[0].to).normalized() : V3f(0, 0, 1);
    std::atomic<uint64_t> hits{0};
    auto t0 = std::chrono::steady_clock::now();
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
            for (int ti = r.begin(); ti != r.end(); ++ti) {
                int x0 = (ti % tx) * T, y0 = (ti / tx) * T;
                // Kept per thread across tiles, as the renderer keeps its tile
                // scratch: the baseline does not pay for allocations.
                thread_local std::vector<float> ox, oy, oz, dx, dy, dz, tn, tf, vis;
                for (auto* v : {&ox, &oy, &oz, &dx, &dy, &dz, &tn, &tf}) v->clear();
                RTCIntersectContext ctx;
                rtcInitIntersectContext(&ctx);
                ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
                alignas(64) RTCRayHit16 rh;
                alignas(64) int valid[16];
                for (int by = y0; by < std::min(y0 + T, H); by += 4)
                    for (int bx = x0; bx < std::min(x0 + T, W); bx += 4) {
                        int k = 0;
                        for (int y = by; y < by + 4; ++y)
                            for (int x = bx; x < bx + 4; ++x, ++k) {
                                valid[k] = x < W && y < H ? -1 : 0;
                                V3f o, d;
                                cam.ray(float(x) + 0.5f, float(y) + 0.5f, o, d);
                                rh.ray.org_x[k] = o.x, rh.ray.org_y[k] = o.y, rh.ray.org_z[k] = o.z;
                                rh.ray.dir_x[k] = d.x, rh.ray.dir_y[k] = d.y, rh.ray.dir_z[k] = d.z;
                                rh.ray.tnear[k] = cam.nearClip(), rh.ray.tfar[k] = cam.farClip();
                                rh.ray.time[k] = 0, rh.ray.mask[k] = ~0u, rh.ray.id[k] = unsigned(k), rh.ray.flags[k] = 0;
                                rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                                rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
                            }
                        rtcIntersect16(valid, es.handle(), &ctx, &rh);
                        for (k = 0; k < 16; ++k) {
                            if (!lit || valid[k] != -1 || rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
                            float t = rh.ray.tfar[k];
                            float ngx = rh.hit.Ng_x[k], ngy = rh.hit.Ng_y[k], ngz = rh.hit.Ng_z[k];
                            // Like the renderer, only surfaces facing the light (on the
                            // viewer's side) send a shadow ray.
                            float towardEye = -(ngx * rh.ray.dir_x[k] + ngy * rh.ray.dir_y[k] + ngz * rh.ray.dir_z[k]);
                            float towardLight = ngx * lightDir.x + ngy * lightDir.y + ngz * lightDir.z;
                            if ((towardEye > 0) != (towardLight > 0)) continue;
                            float l = std::sqrt(ngx * ngx + ngy * ngy + ngz * ngz);
                            float side = towardLight > 0 ? 1e-4f : -1e-4f;
                            ox.push_back(rh.ray.org_x[k] + t * rh.ray.dir_x[k] + side * ngx / l);
                            oy.push_back(rh.ray.org_y[k] + t * rh.ray.dir_y[k] + side * ngy / l);
                            oz.push_back(rh.ray.org_z[k] + t * rh.ray.dir_z[k] + side * ngz / l);
                            dx.push_back(lightDir.x), dy.push_back(lightDir.y), dz.push_back(lightDir.z);
                            tn.push_back(0), tf.push_back(INFINITY);
                        }
                    }
                vis.resize(ox.size());
                es.occluded(ox.size(), ox.data(), oy.data(), oz.data(), dx.data(), dy.data(), dz.data(), tn.data(),
                            tf.data(), vis.data());
                hits += ox.size();
            }
        }, tbb::simple_partitioner());
    });
    *hitsOut = hits;
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}


}  // namespace inkray::bench

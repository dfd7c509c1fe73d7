// Object-space strokes benchmark (issue 5): on the Stanford bunny
// (../shared/models) and a 100k-triangle torus, with spacing = the bounding box's
// diagonal / 150, 2 threads:
//   field_ms, streamlines_ms  the curvature field and the evenly spaced lines (cold);
//   lines, samples;
//   redraw_ms   a new 1920x1080 camera with the lines cached: visibility rays,
//               symbols, the width formula in the VM, pieces, and the Cairo raster;
//   svg_ms      the same strokes written as SVG;
//   trace_ms    for scale: Embree alone tracing one primary ray per pixel of that frame;
//   hierarchy_ms  a level-of-detail hierarchy of 7 levels (the finest at diagonal /
//               256, streamlines + gaps), against single_256_ms, one set at that
//               spacing, in the same run (hierarchy_ratio).
//   scaling_2t  one layer's cold field and lines on 1 thread over 2 threads
//               (field_scaling_2t: the field alone; layer_1t_ms, layer_2t_ms);
//               hierarchy_scaling_2t the same for the 7-level hierarchy (field,
//               lines and gaps: hierarchy_1t_ms, hierarchy_2t_ms).
//   sph_ms      the fluid field (issue 15, docs/fluid.md) on the bunny: the SPH run
//               (particles at the vertices and Gauss points) and the field at the
//               vertices, 2 threads, against bunny_field_ms (the curvature field) of
//               the same run: sph_over_curvature; sph_1m_ms the same on a torus of
//               a million particles; sph_redraw_ms a new 1920x1080 camera on a
//               cached fluid layer of the bunny. --fluid measures only these.
//   bunny_obj_ms  the bunny's OBJ file parsed into a mesh (scene::loadMeshFile),
//               against copying the file's bytes from the page cache
//               (bunny_obj_read_ms): bunny_obj_over_read.
// Medians of --runs runs (default 5).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include <embree3/rtcore.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "bench_cli.h"
#include "accel/embree_scene.h"
#include "output/stroke_draw.h"
#include "render/camera.h"
#include "render/passes/stroke_pass.h"
#include "scene/mesh_io.h"
#include "strokes/line_cache.h"
#include "strokes/field.h"
#include "strokes/fluid.h"
#include "strokes/streamlines.h"
#include "render/session.h"
#include "stroke_scene.h"
#include "trace_only.h"

using namespace inkray;

namespace {

scene::Mesh torus(int nu, int nv) {
    scene::Mesh m;
    const float R = 1.2f, a = 0.45f, pi = float(M_PI);
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const float u = 2 * pi * float(i) / float(nu), v = 2 * pi * float(j) / float(nv);
            m.P.push_back(V3f((R + a * std::cos(v)) * std::cos(u), (R + a * std::cos(v)) * std::sin(u), a * std::sin(v)));
        }
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const uint32_t A = uint32_t(j * nu + i), B = uint32_t(j * nu + (i + 1) % nu);
            const uint32_t C = uint32_t(((j + 1) % nv) * nu + (i + 1) % nu), D = uint32_t(((j + 1) % nv) * nu + i);
            m.indices.insert(m.indices.end(), {A, B, C, A, C, D});
        }
    return m;
}

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// One streamline layer at the given object spacing (bench/stroke_scene.h).
scene::SceneDesc strokeScene(const scene::Mesh& mesh, float spacing, float angle) {
    scene::StrokeLayer layer;
    layer.spacing = spacing;
    layer.width = "0.5 + 2 * (1 - light)";
    return bench::strokeScene(mesh, layer, angle);
}

// Embree alone: one primary ray per pixel of the frame, for scale.
double traceOnly(const scene::SceneDesc& sc, const accel::EmbreeScene& es) {
    const render::CameraModel cam(sc.options, sc.camera);
    const auto t0 = Clock::now();
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    size_t hits = 0;
    for (int y = 0; y < sc.options.yres; ++y)
        for (int x = 0; x < sc.options.xres; ++x) {
            V3f o, d;
            cam.ray(float(x) + 0.5f, float(y) + 0.5f, o, d);
            RTCRayHit rh{};
            rh.ray.org_x = o.x, rh.ray.org_y = o.y, rh.ray.org_z = o.z;
            rh.ray.dir_x = d.x, rh.ray.dir_y = d.y, rh.ray.dir_z = d.z;
            rh.ray.tnear = 0, rh.ray.tfar = INFINITY, rh.ray.mask = 0xffffffffu;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(es.handle(), &ctx, &rh);
            hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
    (void)hits;
    return msSince(t0);
}

// A new camera on lines the session already holds: the pass (visibility rays,
// symbols, the width formula in the VM, pieces) and the Cairo raster, timed.
double redrawMs(const scene::SceneDesc& sc, const accel::EmbreeScene& es, render::Session& session,
                strokes::StrokeSet* out = nullptr) {
    const render::CameraModel cam(sc.options, sc.camera);
    auto shared = std::make_shared<shading::SlScene>(sc, cam.worldToCamera(), session.shaders, session.diagnostics);
    const auto t0 = Clock::now();
    strokes::StrokeSet warm = render::strokePass(sc, es, cam, shared, 2, session);
    output::FloatBuffer raster = output::rasterizeStrokes(warm, 0, 0, 1920, 1080);
    const double ms = msSince(t0);
    if (out) *out = std::move(warm);
    return ms;
}

void measure(const char* name, const scene::Mesh& m, int runs) {
    std::vector<double> tf, ts, tr, tv, tt;
    size_t lines = 0, samples = 0, visible = 0, pieces = 0;
    V3f lo(1e30f), hi(-1e30f);
    for (const V3f& p : m.P)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    const float spacing = (hi - lo).length() / 150;
    const std::string svg = "/tmp/inkray_field_bench_" + std::string(name) + ".svg";
    tbb::task_arena arena(2);
    for (int r = 0; r < runs; ++r) {
        // Cold: the field and the lines, through the pass (no disk cache), in a
        // session of their own.
        render::Session session;
        const scene::SceneDesc first = strokeScene(m, spacing, 0);
        accel::EmbreeScene es(first);
        const render::CameraModel cam0(first.options, first.camera);
        strokes::StrokeSet cold = render::strokePass(first, es, cam0, nullptr, 2, session);
        tf.push_back(cold.stats.fieldMs), ts.push_back(cold.stats.streamlinesMs);
        lines = cold.stats.lines, samples = cold.stats.samples;
        // Warm: a new camera, the same object (its BVH and its lines kept).
        const scene::SceneDesc second = strokeScene(m, spacing, 40);
        strokes::StrokeSet warm;
        tr.push_back(redrawMs(second, es, session, &warm));
        visible = warm.stats.visibleSamples, pieces = warm.pieces.size();
        const auto t1 = Clock::now();
        output::writeStrokeVectors(warm, svg, output::VectorFormat::Svg);
        tv.push_back(msSince(t1));
        tt.push_back(traceOnly(second, es));
    }
    std::remove(svg.c_str());
    // The level-of-detail hierarchy (pixelspacing layers): levels 0..6, the finest
    // at diagonal / 256, against one set traced at that spacing, in the same run.
    const float diag = (hi - lo).length();
    // A spacing (for one set) or a hierarchy's coarsest spacing and unit, and the
    // field's options to go with a unit.
    auto lineOptions = [&](float spacing, float unit) {
        strokes::StreamlineOptions so;
        so.spacing = diag / spacing;
        if (unit > 0) so.unitCap = diag / unit;
        return so;
    };
    auto fieldOptions = [&](float unit) {
        strokes::FieldOptions fo;
        fo.smoothRadius = 2 * diag / unit, fo.flatCurvature = 1 / (40 * diag / unit);
        return fo;
    };
    // One layer's cold field and lines on 1 and on 2 threads (the same lines), and
    // the same for the hierarchy above (a pixelspacing layer, as scenes/strokes/bunny.rib
    // draws: seven levels, each checking the mesh's faces and the coarser lines);
    // the 2-thread hierarchy's lines also give hierarchy_ms against single_256_ms.
    std::vector<double> th, t1;
    size_t hierarchyLines = 0, singleLines = 0;
    std::vector<double> one, two, fieldOne, fieldTwo, levelsOne, levelsTwo;
    for (int r = 0; r < runs; ++r)
        for (int threads : {1, 2}) {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
            strokes::LineMemory memory;
            const auto set = memory.lines(m.P, m.indices, m.N, fieldOptions(150), lineOptions(150, 0), 1, "");
            (threads == 1 ? one : two).push_back(set->fieldMs + set->streamlinesMs);
            (threads == 1 ? fieldOne : fieldTwo).push_back(set->fieldMs);
            strokes::LineMemory levels;
            const auto h = levels.lines(m.P, m.indices, m.N, fieldOptions(128), lineOptions(4, 128), 7, "");
            (threads == 1 ? levelsOne : levelsTwo).push_back(h->fieldMs + h->streamlinesMs);
            if (threads == 1) continue;
            th.push_back(h->streamlinesMs), hierarchyLines = h->lines.size();
            levels.clear();
            const auto s1 = levels.lines(m.P, m.indices, m.N, fieldOptions(128), lineOptions(256, 0), 1, "");
            t1.push_back(s1->streamlinesMs), singleLines = s1->lines.size();
        }
    std::printf("%s_layer_1t_ms=%.1f\n%s_layer_2t_ms=%.1f\n%s_scaling_2t=%.2f\n%s_field_scaling_2t=%.2f\n", name,
                bench::median(one), name, bench::median(two), name, bench::median(one) / std::max(bench::median(two), 1e-9),
                name, bench::median(fieldOne) / std::max(bench::median(fieldTwo), 1e-9));
    std::printf("%s_hierarchy_1t_ms=%.1f\n%s_hierarchy_2t_ms=%.1f\n%s_hierarchy_scaling_2t=%.2f\n", name,
                bench::median(levelsOne), name, bench::median(levelsTwo), name,
                bench::median(levelsOne) / std::max(bench::median(levelsTwo), 1e-9));
    std::printf("%s_hierarchy_ms=%.1f\n%s_hierarchy_lines=%zu\n%s_single_256_ms=%.1f\n%s_single_256_lines=%zu\n"
                "%s_hierarchy_ratio=%.2f\n",
                name, bench::median(th), name, hierarchyLines, name, bench::median(t1), name, singleLines, name,
                bench::median(th) / std::max(bench::median(t1), 1e-9));
    std::printf("%s_triangles=%zu\n%s_field_ms=%.1f\n%s_streamlines_ms=%.1f\n%s_lines=%zu\n%s_samples=%zu\n", name,
                m.triangleCount(), name, bench::median(tf), name, bench::median(ts), name, lines, name, samples);
    std::printf("%s_visible_samples=%zu\n%s_pieces=%zu\n%s_redraw_ms=%.1f\n%s_svg_ms=%.1f\n%s_trace_ms=%.1f\n", name,
                visible, name, pieces, name, bench::median(tr), name, bench::median(tv), name, bench::median(tt));
    std::fflush(stdout);
}

}  // namespace

// The fluid run's figures: sph_ms on the bunny and sph_1m_ms on a torus of about a
// million particles (vertices only: its triangles are smaller than a particle's share).
void measureFluid(const scene::Mesh& bunny, int runs) {
    std::vector<double> ts, tc, tm;
    size_t particles = 0, bigParticles = 0;
    strokes::FluidOptions o;
    o.gravity = V3f(0.3f, -9.81f, 0.2f);
    for (int r = 0; r < runs; ++r) {
        auto t0 = std::chrono::steady_clock::now();
        const strokes::DirectionField f = strokes::fluidField(bunny.P, bunny.indices, o);
        ts.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        t0 = std::chrono::steady_clock::now();
        const strokes::DirectionField c = strokes::curvatureField(bunny.P, bunny.indices, bunny.N);
        tc.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    particles = strokes::runFluid(bunny.P, bunny.indices, o).position.size();
    // A new camera on a cached fluid layer: only the redraw (the field is kept with the lines).
    std::vector<double> tr;
    {
        V3f lo(1e30f), hi(-1e30f);
        for (const V3f& p : bunny.P)
            for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
        scene::StrokeLayer layer;
        layer.field = "fluid", layer.gravity = o.gravity, layer.spacing = (hi - lo).length() / 150;
        layer.width = scene::StrokeLayer::fluidWidth(layer.fluidHighlight);
        tbb::task_arena arena(2);
        render::Session session;
        const scene::SceneDesc first = bench::strokeScene(bunny, layer, 0);
        accel::EmbreeScene es(first);
        const render::CameraModel cam0(first.options, first.camera);
        render::strokePass(first, es, cam0, nullptr, 2, session);
        for (int r = 0; r < runs; ++r)
            tr.push_back(redrawMs(bench::strokeScene(bunny, layer, float(20 + 10 * r)), es, session));
    }
    const scene::Mesh big = torus(1000, 1000);
    for (int r = 0; r < std::min(runs, 3); ++r) {
        auto t0 = std::chrono::steady_clock::now();
        const strokes::DirectionField f = strokes::fluidField(big.P, big.indices, o);
        tm.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    bigParticles = strokes::runFluid(big.P, big.indices, o).position.size();
    std::printf("sph_particles=%zu\nsph_ms=%.1f\nsph_over_curvature=%.2f\nsph_redraw_ms=%.1f\nsph_1m_particles=%zu\n"
                "sph_1m_ms=%.1f\n",
                particles, bench::median(ts), bench::median(ts) / std::max(bench::median(tc), 1e-9), bench::median(tr),
                bigParticles, bench::median(tm));
}

int main(int argc, char** argv) try {
    bool fluidOnly = false;
    bench::Cli cli("field_bench", "Object-space strokes: fields, streamlines, redraw, SVG, the fluid run");
    cli.app().add_flag("--fluid", fluidOnly, "only the fluid figures (sph_*)");
    cli.parse(argc, argv);
    const int runs = cli.runs();
    const std::string bunnyFile = INKRAY_SHARED_DIR "/models/stanford-bunny.obj";
    const scene::Mesh bunny = scene::loadMeshFile(bunnyFile);
    if (!fluidOnly) {
        // The mesh file itself: its parse into a mesh against reading its bytes (into
        // a buffer already touched: the copy from the page cache alone).
        std::vector<double> tl, tr;
        std::string bytes(size_t(std::filesystem::file_size(bunnyFile)), '\0');
        for (int r = 0; r < runs; ++r) {
            const auto t0 = Clock::now();
            std::ifstream in(bunnyFile, std::ios::binary);
            in.read(bytes.data(), std::streamsize(bytes.size()));
            tr.push_back(msSince(t0));
            const auto t1 = Clock::now();
            const scene::Mesh m = scene::loadMeshFile(bunnyFile);
            tl.push_back(msSince(t1));
            if (!in || m.indices.size() != bunny.indices.size()) throw std::runtime_error("bunny mesh");
        }
        std::printf("bunny_obj_ms=%.1f\nbunny_obj_read_ms=%.2f\nbunny_obj_over_read=%.1f\n", bench::median(tl),
                    bench::median(tr), bench::median(tl) / std::max(bench::median(tr), 1e-9));
        measure("bunny", bunny, runs);
        measure("torus", torus(320, 160), runs);
    }
    measureFluid(bunny, runs);
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("field_bench", e);
}

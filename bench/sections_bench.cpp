// Plane-section benchmark (issue 13, docs/sections.md), medians of --runs runs
// (default 5):
//   sections_ms        200 parallel planes through refined_elephant (89k faces,
//                      ../shared/models/cgal), chained into polylines, 2 threads,
//                      including the mesh's edge table (CGAL 5.5's Polygon_mesh_slicer
//                      takes 330 ms for this on one core here; the goal is 30 ms);
//   mesh_ms            of which the welded edge table (once per mesh);
//   sections_1t_ms     the same on one thread, and scaling_2t = 1t / 2t;
//   naive_ms           the baseline in the same run: every plane against every
//                      triangle (crossing segments only, no chaining), 2 threads;
//   sections_over_naive
//   redraw_ms          a section layer on the Stanford bunny (spacing = diagonal /
//                      150) drawn for a 1920x1080 camera by the stroke pass: sections,
//                      visibility rays, symbols, the width formula, pieces;
//   trace_ms           for scale: Embree alone, one primary ray per pixel of that frame;
//   skeleton_ms        the automatic skeleton of the Stanford bunny (69k faces): weld,
//                      decimation, contraction, collapse, branches (CGAL 5.5's
//                      mean-curvature-flow skeleton takes 16.3 s on a 75k-face bunny;
//                      the goal is 1.6 s), with contract_ms, collapse_ms and
//                      branch_ms its parts, and skeleton_over_redraw its ratio to
//                      redraw_ms measured in the same run;
//   contouring_ms      perspective contouring on the bunny (issue 14): the axis
//                      smoothed, one ROI's rules placing about 100 contour lines,
//                      their exact sections (no silhouette), 2 threads; the goal
//                      is 100 ms.
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "bench_cli.h"
#include "accel/embree_scene.h"
#include "render/camera.h"
#include "render/passes/stroke_pass.h"
#include "render/session.h"
#include "scene/mesh_io.h"
#include "strokes/sections.h"
#include "strokes/skeleton.h"
#include "render/passes/contouring.h"
#include "stroke_scene.h"
#include "trace_only.h"

using namespace inkray;
using Clock = std::chrono::steady_clock;

namespace {

double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

std::vector<strokes::Plane> planesAlong(const scene::Mesh& m, const V3f& n, int count) {
    float a = 1e30f, b = -1e30f;
    for (const V3f& p : m.P) a = std::min(a, n.dot(p)), b = std::max(b, n.dot(p));
    std::vector<strokes::Plane> out;
    for (int i = 0; i < count; ++i) {
        const float d = a + (b - a) * (float(i) + 0.5f) / float(count);
        out.push_back({n, d, n * d});
    }
    return out;
}

// Every plane against every triangle: the segments of the crossed ones.
size_t naiveSections(const scene::Mesh& m, const std::vector<strokes::Plane>& planes) {
    std::vector<size_t> segments(planes.size(), 0);
    tbb::parallel_for(size_t(0), planes.size(), [&](size_t i) {
        const strokes::Plane& pl = planes[i];
        size_t n = 0;
        for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
            const float s0 = pl.normal.dot(m.P[m.indices[t]]) - pl.offset;
            const float s1 = pl.normal.dot(m.P[m.indices[t + 1]]) - pl.offset;
            const float s2 = pl.normal.dot(m.P[m.indices[t + 2]]) - pl.offset;
            const bool a = s0 < 0, b = s1 < 0, c = s2 < 0;
            n += !(a == b && b == c);
        }
        segments[i] = n;
    });
    size_t total = 0;
    for (size_t s : segments) total += s;
    return total;
}

scene::SceneDesc sectionScene(const scene::Mesh& mesh, float spacing) {
    scene::StrokeLayer layer;
    layer.lines = scene::StrokeLines::Sections;
    layer.planeNormal = V3f(1, 0.2f, 0).normalized();
    layer.spacing = spacing;
    layer.width = "0.5 + 2 * (1 - light)";
    return bench::strokeScene(mesh, layer, 0);
}

}  // namespace

int main(int argc, char** argv) try {
    bench::Cli cli("sections_bench", "Plane sections, skeletons and contouring");
    cli.parse(argc, argv);
    const int runs = cli.runs();
    const std::string models = std::string(INKRAY_SHARED_DIR) + "/models/";
    const std::string elephantPath = models + "cgal/refined_elephant.obj", bunnyPath = models + "stanford-bunny.obj";
    if (!std::filesystem::exists(elephantPath) || !std::filesystem::exists(bunnyPath)) {
        std::fprintf(stderr, "sections_bench: needs %s and %s\n", elephantPath.c_str(), bunnyPath.c_str());
        return 1;
    }
    const scene::Mesh elephant = scene::loadMeshFile(elephantPath);
    const auto planes = planesAlong(elephant, V3f(0, 1, 0), 200);
    std::vector<double> t2, t1, tm, tn, tr, tt;
    size_t chains = 0, points = 0, segments = 0;
    for (int r = 0; r < runs; ++r) {
        for (int threads : {2, 1}) {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
            const auto t0 = Clock::now();
            const strokes::SectionMesh sm(elephant.P, elephant.indices);
            if (threads == 2) tm.push_back(msSince(t0));
            const auto cut = strokes::meshSections(sm, planes);
            (threads == 2 ? t2 : t1).push_back(msSince(t0));
            chains = points = 0;
            for (const auto& c : cut)
                for (const auto& l : c) ++chains, points += l.points.size();
        }
        {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
            const auto t0 = Clock::now();
            segments = naiveSections(elephant, planes);
            tn.push_back(msSince(t0));
        }
    }
    const scene::Mesh bunny = scene::loadMeshFile(bunnyPath);
    V3f lo(1e30f), hi(-1e30f);
    for (const V3f& p : bunny.P)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    const scene::SceneDesc sc = sectionScene(bunny, (hi - lo).length() / 150);
    const accel::EmbreeScene es(sc);
    const render::CameraModel cam(sc.options, sc.camera);
    size_t pieces = 0;
    for (int r = 0; r < runs; ++r) {
        render::Session session;
        const auto t0 = Clock::now();
        const strokes::StrokeSet set = render::strokePass(sc, es, cam, nullptr, 2, session);
        tr.push_back(msSince(t0));
        pieces = set.pieces.size();
        uint64_t hits = 0;
        tt.push_back(bench::traceOnly(sc, es, 2, &hits));
    }
    std::vector<double> ts, tc, tcol, tb;
    size_t branches = 0;
    for (int r = 0; r < runs; ++r) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        const auto t0 = Clock::now();
        const strokes::Skeleton sk = strokes::meshSkeleton(bunny.P, bunny.indices);
        ts.push_back(msSince(t0));
        tc.push_back(sk.contractMs), tcol.push_back(sk.collapseMs), tb.push_back(sk.branchMs);
        branches = sk.branches.size();
    }
    std::vector<double> tcon;
    size_t contourLines = 0;
    {
        scene::StrokeLayer L;
        L.lines = scene::StrokeLines::Contouring;
        L.axis = {{0.07f, 0.07f, 0}, {0.05f, 0.075f, 0}, {0.03f, 0.08f, 0}, {0.01f, 0.085f, 0}, {-0.01f, 0.09f, 0},
                  {-0.03f, 0.1f, 0}, {-0.045f, 0.11f, 0}, {-0.06f, 0.125f, 0}, {-0.075f, 0.14f, 0}, {-0.09f, 0.15f, 0}};
        L.axisSmoothing = 3;
        L.keepNear = 3;
        L.contouring.rois = {{0.35f, 0.65f}};
        L.contouring.silhouette = 0;
        const double length = strokes::polylineLength(render::contouringAxis(bunny, L));
        for (int r = 0; r < runs; ++r) {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
            std::string problem;
            const auto t0 = Clock::now();
            const auto set = render::contouringLines(bunny, bunny.P, bunny.N, L, cam, length / 110, length / 2000, problem);
            tcon.push_back(msSince(t0));
            contourLines = set ? set->lines.size() : 0;
        }
    }
    const double s2 = bench::median(t2), s1 = bench::median(t1), naive = bench::median(tn);
    std::printf("planes=200 faces=%zu chains=%zu points=%zu naive_segments=%zu runs=%d\n", elephant.indices.size() / 3,
                chains, points, segments, runs);
    std::printf("mesh_ms=%.1f\n", bench::median(tm));
    std::printf("sections_ms=%.1f\nsections_1t_ms=%.1f\nscaling_2t=%.2f\nnaive_ms=%.1f\nsections_over_naive=%.2f\n", s2,
                s1, s1 / std::max(s2, 1e-9), naive, s2 / std::max(naive, 1e-9));
    std::printf("bunny_pieces=%zu\nredraw_ms=%.1f\ntrace_ms=%.1f\n", pieces, bench::median(tr), bench::median(tt));
    std::printf("skeleton_branches=%zu\nskeleton_ms=%.1f\ncontract_ms=%.1f\ncollapse_ms=%.1f\nbranch_ms=%.1f\n"
                "skeleton_over_redraw=%.2f\n",
                branches, bench::median(ts), bench::median(tc), bench::median(tcol), bench::median(tb),
                bench::median(ts) / std::max(bench::median(tr), 1e-9));
    std::printf("contouring_lines=%zu\ncontouring_ms=%.1f\n", contourLines, bench::median(tcon));
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("sections_bench", e);
}

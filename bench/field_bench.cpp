// Object-space strokes benchmark (issue 5, growing with it): the curvature
// direction field and evenly spaced streamlines (spacing: the bounding box's
// diagonal / 150) on the Stanford bunny (../shared/models) and a 100k-triangle
// torus. Prints field_ms, streamlines_ms, lines and samples per mesh, medians of
// --runs runs (default 5).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "scene/mesh_io.h"
#include "strokes/field.h"
#include "strokes/streamlines.h"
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

void measure(const char* name, const scene::Mesh& m, int runs) {
    std::vector<double> tf, ts;
    size_t lines = 0, samples = 0;
    V3f lo(1e30f), hi(-1e30f);
    for (const V3f& p : m.P)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    strokes::StreamlineOptions o;
    o.spacing = (hi - lo).length() / 150;
    for (int r = 0; r < runs; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        auto f = strokes::curvatureField(m.P, m.indices, m.N);
        const auto t1 = std::chrono::steady_clock::now();
        auto ls = strokes::traceStreamlines(m.P, m.indices, f, o);
        const auto t2 = std::chrono::steady_clock::now();
        tf.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        ts.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
        lines = ls.size(), samples = 0;
        for (auto& l : ls) samples += l.points.size();
    }
    std::printf("%s_triangles=%zu\n%s_field_ms=%.1f\n%s_streamlines_ms=%.1f\n%s_lines=%zu\n%s_samples=%zu\n", name, m.triangleCount(),
                name, bench::median(tf), name, bench::median(ts), name, lines, name, samples);
}

}  // namespace

int main(int argc, char** argv) {
    std::string unused;
    const int runs = bench::parseRuns(argc, argv, unused);
    const scene::Mesh bunny = scene::loadMeshFile(INKRAY_SHARED_DIR "/models/stanford-bunny.obj");
    const scene::Mesh ring = torus(320, 160);
    measure("bunny", bunny, runs);
    measure("torus", ring, runs);
    return 0;
}

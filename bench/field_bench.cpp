// Object-space strokes benchmark (issue 5, growing with it): the curvature
// direction field on the Stanford bunny (../shared/models) and a 100k-triangle
// torus. Prints field_ms per mesh, medians of --runs runs (default 5).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include "scene/mesh_io.h"
#include "strokes/field.h"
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

double timeField(const scene::Mesh& m, int runs) {
    std::vector<double> t;
    for (int r = 0; r < runs; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        auto f = strokes::curvatureField(m.P, m.indices, m.N);
        t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        if (f.direction.size() != m.P.size()) std::printf("error: field size\n");
    }
    return bench::median(t);
}

}  // namespace

int main(int argc, char** argv) {
    std::string unused;
    const int runs = bench::parseRuns(argc, argv, unused);
    const scene::Mesh bunny = scene::loadMeshFile(INKRAY_SHARED_DIR "/models/stanford-bunny.obj");
    const scene::Mesh ring = torus(320, 160);
    std::printf("bunny_triangles=%zu\nbunny_field_ms=%.1f\n", bunny.triangleCount(), timeField(bunny, runs));
    std::printf("torus_triangles=%zu\ntorus_field_ms=%.1f\n", ring.triangleCount(), timeField(ring, runs));
    return 0;
}

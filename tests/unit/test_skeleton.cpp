// Automatic skeletons (strokes/skeleton.h, issue 13): the axis of a torus and of
// a tube within 5% of their radius, any mesh from ../shared/models/cgal within a
// time limit, triangle soups and open meshes like the closed objects they
// describe, the same bits for 1 and 2 threads.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <chrono>
#include <cmath>

#include "scene/mesh_io.h"
#include "render/passes/section_layer.h"
#include "strokes/sections.h"
#include "strokes/skeleton.h"
#include "test_meshes.h"

using namespace inkray;
using namespace inkray::strokes;
using inkray::testing::Grid;
using inkray::testing::torus;
using inkray::testing::wrapped;

namespace {

constexpr float kPiF = float(M_PI);

// A tube of radius r along z from -h to h, open at both ends (the skeleton closes
// the holes) or capped by fans to the ends' centres.
Grid tube(int nu, int nv, float r, float h, bool capped) {
    Grid m = wrapped(nu, nv, false, [&](float s, float t) {
        return V3f(r * std::cos(2 * kPiF * s), r * std::sin(2 * kPiF * s), -h + 2 * h * t);
    });
    if (capped) {
        const uint32_t bottom = uint32_t(m.P.size()), top = bottom + 1, last = uint32_t(nv * nu);
        m.P.push_back(V3f(0, 0, -h)), m.P.push_back(V3f(0, 0, h));
        for (int i = 0; i < nu; ++i) {
            const uint32_t a = uint32_t(i), b = uint32_t((i + 1) % nu);
            m.indices.insert(m.indices.end(), {b, a, bottom, last + a, last + b, top});
        }
    }
    return m;
}

// Every triangle with its own three vertices.
Grid soup(const Grid& g) {
    Grid s;
    for (uint32_t i : g.indices) s.indices.push_back(uint32_t(s.P.size())), s.P.push_back(g.P[i]);
    return s;
}

float maxDistance(const Skeleton& s, const std::function<float(const V3f&)>& distanceToAxis) {
    float worst = 0;
    for (const SkeletonBranch& b : s.branches)
        for (const V3f& p : b.points) worst = std::max(worst, distanceToAxis(p));
    return worst;
}

std::string shared(const std::string& name) { return std::string(INKRAY_SHARED_DIR) + "/models/" + name; }

}  // namespace

TEST(Skeleton, TorusAxisWithinFivePercentOfTheRadius) {
    const float R = 1, a = 0.3f;
    const Grid g = torus(96, 32, R, a);
    const Skeleton s = meshSkeleton(g.P, g.indices);
    ASSERT_TRUE(s.complete);
    ASSERT_EQ(s.branches.size(), 1u);
    EXPECT_TRUE(s.branches[0].closed);
    auto toCircle = [&](const V3f& p) { return std::hypot(std::hypot(p.x, p.y) - R, p.z); };
    EXPECT_LT(maxDistance(s, toCircle), 0.05f * a);
    // ... and it goes all the way round.
    for (int k = 0; k < 64; ++k) {
        const float u = 2 * kPiF * float(k) / 64;
        EXPECT_LT(distanceToPolyline(V3f(R * std::cos(u), R * std::sin(u), 0), s.branches[0].points, true), 0.05f * a)
            << "at " << k;
    }
}

TEST(Skeleton, TubeAxisWithinFivePercentOfTheRadiusEndToEnd) {
    const float r = 0.25f, h = 1;
    for (bool capped : {true, false}) {
        const Grid g = tube(32, 40, r, h, capped);
        const Skeleton s = meshSkeleton(g.P, g.indices);
        ASSERT_TRUE(s.complete);
        ASSERT_EQ(s.branches.size(), 1u) << "capped " << capped;
        EXPECT_FALSE(s.branches[0].closed);
        EXPECT_LT(maxDistance(s, [](const V3f& p) { return std::hypot(p.x, p.y); }), 0.05f * r) << capped;
        // Its ends reach the ends of the tube (extended to the surface).
        float lo = INFINITY, hi = -INFINITY;
        for (const V3f& p : s.branches[0].points) lo = std::min(lo, p.z), hi = std::max(hi, p.z);
        EXPECT_LT(lo, -h + 0.02f) << capped;
        EXPECT_GT(hi, h - 0.02f) << capped;
    }
}

TEST(Skeleton, TriangleSoupGivesTheWeldedMeshesSkeleton) {
    const Grid g = torus(48, 16, 1, 0.3f);
    const Skeleton a = meshSkeleton(g.P, g.indices), b = meshSkeleton(soup(g).P, soup(g).indices);
    ASSERT_EQ(a.branches.size(), b.branches.size());
    for (size_t i = 0; i < a.branches.size(); ++i) EXPECT_EQ(a.branches[i].points, b.branches[i].points);
}

TEST(Skeleton, SameBitsForOneAndTwoThreads) {
    const scene::Mesh m = scene::loadMeshFile(shared("cgal/femur.obj"));
    Skeleton one, two;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = meshSkeleton(m.P, m.indices);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = meshSkeleton(m.P, m.indices);
    }
    ASSERT_EQ(one.branches.size(), two.branches.size());
    for (size_t i = 0; i < one.branches.size(); ++i) EXPECT_EQ(one.branches[i].points, two.branches[i].points);
}

TEST(Skeleton, EmptyAndDegenerateMeshesHaveNoBranches) {
    EXPECT_TRUE(meshSkeleton({}, {}).branches.empty());
    const std::vector<V3f> P{{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
    EXPECT_TRUE(meshSkeleton(P, {0, 1, 2, 0, 0, 1, 0, 1, 7}).branches.size() <= 1);
}

// The shapes skeletons are usually tried on, each within a time limit; the knot
// is one loop, the femur one bone with its ends.
TEST(Skeleton, SharedShapesFinishAndLookRight) {
    struct Case {
        const char* file;
        size_t minBranches, maxBranches;
        bool loop;
    };
    for (const Case& c : {Case{"cgal/knot1.obj", 1, 1, true}, Case{"cgal/femur.obj", 1, 6, false},
                          Case{"cgal/hand.obj", 1, 8, false}, Case{"cgal/bones.obj", 3, 60, false},
                          Case{"cgal/armadillo.obj", 6, 20, false}}) {
        const scene::Mesh m = scene::loadMeshFile(shared(c.file));
        SkeletonOptions o;
        o.timeLimitMs = 120000;
        const auto t0 = std::chrono::steady_clock::now();
        const Skeleton s = meshSkeleton(m.P, m.indices, o);
        const double s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        EXPECT_TRUE(s.complete) << c.file;
        EXPECT_LT(s_, 120) << c.file;
        EXPECT_GE(s.branches.size(), c.minBranches) << c.file;
        EXPECT_LE(s.branches.size(), c.maxBranches) << c.file;
        size_t loops = 0;
        for (const SkeletonBranch& b : s.branches) loops += b.closed;
        EXPECT_EQ(loops > 0, c.loop) << c.file;
    }
}

// The section layer with planes "skeleton": loops around the tube of a torus,
// every point on the surface, each plane's chain the one around its branch.
TEST(SkeletonPlanes, TorusSectionsAreTheTubesCircles) {
    const float R = 1, a = 0.3f;
    const Grid g = torus(96, 32, R, a);
    scene::Mesh m;
    m.P = g.P, m.indices = g.indices;
    scene::StrokeLayer L;
    L.lines = scene::StrokeLines::Sections;
    L.planes = scene::SectionPlanes::Skeleton;
    const Skeleton s = meshSkeleton(g.P, g.indices, render::skeletonOptions(L));
    std::string problem;
    const auto set = render::sectionLines(m, m.P, L, 0.1f, 1, INFINITY, problem, &s);
    ASSERT_TRUE(set) << problem;
    // 2 pi (R + small) / 0.1: about 63 planes, one closed loop each.
    EXPECT_GE(set->lines.size(), 60u);
    EXPECT_LE(set->lines.size(), 66u);
    for (const Streamline& l : set->lines) {
        EXPECT_TRUE(isClosed(l));
        for (const V3f& p : l.points) EXPECT_NEAR(std::hypot(std::hypot(p.x, p.y) - R, p.z), a, 0.01f);
    }
}

TEST(SkeletonPlanes, NoSkeletonIsAProblemNotACrash) {
    const Grid g = torus(16, 8, 1, 0.3f);
    scene::Mesh m;
    m.P = g.P, m.indices = g.indices;
    scene::StrokeLayer L;
    L.lines = scene::StrokeLines::Sections;
    L.planes = scene::SectionPlanes::Skeleton;
    std::string problem;
    Skeleton none;
    EXPECT_FALSE(render::sectionLines(m, m.P, L, 0.1f, 1, INFINITY, problem, &none));
    EXPECT_EQ(problem, "Attribute \"strokes\": planes \"skeleton\": this mesh has no skeleton (it collapses to a point)");
    none.complete = false;
    EXPECT_FALSE(render::sectionLines(m, m.P, L, 0.1f, 1, INFINITY, problem, &none));
    EXPECT_EQ(problem, "Attribute \"strokes\": planes \"skeleton\": the skeleton was not found within the time limit");
    // A time limit too short for the mesh stops the collapse.
    SkeletonOptions o;
    o.timeLimitMs = 1e-9;
    const scene::Mesh bunny = scene::loadMeshFile(shared("stanford-bunny.obj"));
    EXPECT_FALSE(meshSkeleton(bunny.P, bunny.indices, o).complete);
}

TEST(SkeletonPlanes, SessionKeepsSkeletons) {
    const Grid g = torus(32, 12, 1, 0.3f);
    SkeletonMemory memory(2);
    const auto a = memory.skeleton(g.P, g.indices, {});
    EXPECT_EQ(memory.skeleton(g.P, g.indices, {}), a);  // the same object, not recomputed
    SkeletonOptions other;
    other.minBranch = 0.2f;
    EXPECT_NE(memory.skeleton(g.P, g.indices, other), a);
    const Grid h = torus(32, 12, 1, 0.25f);
    memory.skeleton(h.P, h.indices, {});
    EXPECT_EQ(memory.size(), 2u);  // the least recently used went
}

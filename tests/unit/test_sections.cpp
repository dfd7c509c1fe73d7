// Plane sections (strokes/sections.h, issue 13): analytic shapes with known
// sections, watertight and open meshes from ../shared/models, triangle soups,
// determinism, reverse subdivision, and the section layer's bad input.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>

#include "scene/mesh_io.h"
#include "strokes/sections.h"
#include "test_meshes.h"
#include "test_util.h"

using namespace inkray;
using namespace inkray::strokes;
using inkray::testing::Grid;
using inkray::testing::cylinder;
using inkray::testing::torus;
using inkray::testing::wrapped;

namespace {

std::vector<Plane> parallel(const V3f& n, float from, float to, float step) {
    std::vector<Plane> out;
    for (float d = from; d <= to + 1e-6f; d += step) out.push_back({n, d, n * d});
    return out;
}

size_t openChains(const std::vector<std::vector<Streamline>>& cut) {
    size_t n = 0;
    for (const auto& plane : cut)
        for (const Streamline& l : plane) n += !isClosed(l);
    return n;
}

bool sameSections(const std::vector<std::vector<Streamline>>& a, const std::vector<std::vector<Streamline>>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
        if (a[i].size() != b[i].size()) return false;
        for (size_t k = 0; k < a[i].size(); ++k)
            if (a[i][k].points != b[i][k].points || a[i][k].triangles != b[i][k].triangles) return false;
    }
    return true;
}

std::string shared(const std::string& name) { return std::string(INKRAY_SHARED_DIR) + "/models/" + name; }

}  // namespace

// A cylinder cut across its axis: one circle per plane, of the cylinder's
// radius at every vertex (the crossings lie on the vertical edges).
TEST(Sections, CylinderAcrossItsAxisGivesCircles) {
    const float r = 0.75f;
    Grid m = cylinder(64, 10, r, 2);
    SectionMesh mesh(m.P, m.indices);
    // Planes between the rows of vertices (a row exactly on a plane counts as above it).
    auto planes = parallel(V3f(0, 0, 1), 0.05f, 1.95f, 0.1f);
    auto cut = meshSections(mesh, planes);
    ASSERT_EQ(cut.size(), planes.size());
    for (size_t i = 0; i < cut.size(); ++i) {
        ASSERT_EQ(cut[i].size(), 1u) << "plane " << i;
        const Streamline& l = cut[i][0];
        EXPECT_TRUE(isClosed(l));
        // 64 vertical edges and 64 quad diagonals crossed, and the first point again:
        // on the vertical edges the points are on the cylinder, on a diagonal inside
        // by at most the chord's sagitta.
        EXPECT_EQ(l.points.size(), 129u);
        int onSurface = 0;
        for (size_t k = 0; k + 1 < l.points.size(); ++k) {
            const V3f& p = l.points[k];
            const float rho = std::hypot(p.x, p.y);
            onSurface += std::fabs(rho - r) < 1e-5f;
            EXPECT_LE(rho, r + 1e-5f);
            EXPECT_GE(rho, r * std::cos(float(M_PI) / 64) - 1e-5f);
            EXPECT_NEAR(p.z, planes[i].offset, 1e-5f);
        }
        EXPECT_EQ(onSurface, 64);
        EXPECT_EQ(l.triangles.size(), l.points.size());
    }
}

// Planes through rows of vertices: each vertex on the plane is met once, and the
// chain stays closed (no zero-length steps, no duplicates).
TEST(Sections, PlanesThroughVerticesAndFacesInThePlane) {
    Grid m = cylinder(32, 4, 1, 1);
    SectionMesh mesh(m.P, m.indices);
    auto cut = meshSections(mesh, {{V3f(0, 0, 1), 0.5f, V3f(0, 0, 0.5f)}});
    ASSERT_EQ(cut[0].size(), 1u);
    const Streamline& l = cut[0][0];
    EXPECT_TRUE(isClosed(l));
    EXPECT_EQ(l.points.size(), 33u);  // the 32 vertices of the row (diagonals meet them there)
    for (size_t k = 1; k < l.points.size(); ++k) EXPECT_GT((l.points[k] - l.points[k - 1]).length(), 0.1f);
    // A plane that holds a whole face of a cube: the cube's top face (z = 1) lies in
    // the plane, its corners count as above it, so the section is the rim where the
    // side faces meet it, once; at the bottom face (z = -1) every vertex is on or
    // above the plane and nothing is cut.
    std::vector<V3f> P = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}};
    std::vector<uint32_t> idx;
    const uint32_t quads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    for (const auto& q : quads) idx.insert(idx.end(), {q[0], q[1], q[2], q[0], q[2], q[3]});
    SectionMesh cube(P, idx);
    auto top = meshSections(cube, {{V3f(0, 0, 1), 1.f, V3f(0, 0, 1)}, {V3f(0, 0, 1), -1.f, V3f(0, 0, -1)}});
    ASSERT_EQ(top[0].size(), 1u);
    EXPECT_TRUE(isClosed(top[0][0]));
    EXPECT_EQ(top[0][0].points.size(), 5u);  // the four corners, and the first again
    EXPECT_TRUE(top[1].empty());
    auto mid = meshSections(cube, {{V3f(0, 0, 1), 0.f, V3f(0, 0, 0)}});
    ASSERT_EQ(mid[0].size(), 1u);
    EXPECT_TRUE(isClosed(mid[0][0]));
}

// A sphere's sections are circles of radius sqrt(R^2 - d^2) (within the chord
// error of the tessellation), and their spacing is the planes'.
TEST(Sections, SphereSectionsHaveTheRightRadii) {
    const float R = 1.5f, pi = float(M_PI);
    const int rings = 120, segs = 160;
    const Grid m = inkray::testing::uvSphere(segs, rings, R);
    SectionMesh mesh(m.P, m.indices);
    const V3f n = V3f(1, 2, 2).normalized();
    auto planes = parallel(n, -1.3f, 1.3f, 0.2f);
    auto cut = meshSections(mesh, planes);
    const float chord = R * (1 - std::cos(pi / float(rings)));  // how far a facet falls inside
    for (size_t i = 0; i < cut.size(); ++i) {
        ASSERT_EQ(cut[i].size(), 1u);
        EXPECT_TRUE(isClosed(cut[i][0]));
        const float d = planes[i].offset, expect = std::sqrt(R * R - d * d);
        for (const V3f& p : cut[i][0].points) {
            EXPECT_NEAR(n.dot(p), d, 1e-5f);
            const float rho = (p - n * d).length();
            EXPECT_LE(rho, expect + 1e-4f);
            EXPECT_GE(rho, expect - 4 * chord * R / std::max(expect, 0.2f));
        }
    }
    EXPECT_EQ(openChains(cut), 0u);
}

// Watertight meshes give closed loops only; open meshes give chains that end at
// their borders; the same sections with 1 and 2 threads.
TEST(Sections, ClosedLoopsOnWatertightMeshesChainsEndAtBorders) {
    Grid t = torus(96, 40, 1.2f, 0.45f);
    SectionMesh tm(t.P, t.indices);
    for (const V3f& n : {V3f(1, 0, 0), V3f(0, 0, 1), V3f(0.3f, 0.5f, 0.8f).normalized()}) {
        auto cut = meshSections(tm, parallel(n, -1.6f, 1.6f, 0.137f));
        EXPECT_EQ(openChains(cut), 0u) << n;
        size_t chains = 0;
        for (const auto& c : cut) chains += c.size();
        EXPECT_GT(chains, 10u);
    }
    for (const char* name : {"stanford-bunny.obj", "cgal/knot1.obj", "cgal/femur.obj", "spot.obj"}) {
        const std::string path = shared(name);
        if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
        const scene::Mesh mesh = scene::loadMeshFile(path);
        SectionMesh sm(mesh.P, mesh.indices);
        V3f lo(1e30f), hi(-1e30f);
        for (const V3f& p : mesh.P) lo = V3f(std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)),
                                    hi = V3f(std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z));
        const V3f n = V3f(0.2f, 1, 0.1f).normalized();
        float a = 1e30f, b = -1e30f;
        for (const V3f& p : mesh.P) a = std::min(a, n.dot(p)), b = std::max(b, n.dot(p));
        auto planes = parallel(n, a + (b - a) * 0.013f, b, (b - a) / 50);
        auto cut = meshSections(sm, planes);
        // Open chains only where the mesh has borders: count the border edges.
        std::vector<int32_t> nb = triangleNeighbors(mesh.indices);
        const bool watertight = std::all_of(nb.begin(), nb.end(), [](int32_t x) { return x >= 0; });
        if (watertight) {
            EXPECT_EQ(openChains(cut), 0u) << name;
        }
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        EXPECT_TRUE(sameSections(cut, meshSections(sm, planes))) << name << ": 1 vs 2 threads";
    }
    for (const char* name : {"cgal/elephant-with-holes.obj", "cgal/mech-holes-shark.obj"}) {
        const std::string path = shared(name);
        if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
        const scene::Mesh mesh = scene::loadMeshFile(path);
        SectionMesh sm(mesh.P, mesh.indices);
        // Where a chain ends: on a border edge (one face) of the welded mesh.
        std::vector<V3f> borderMid;
        {
            std::map<std::pair<uint32_t, uint32_t>, int> uses;
            for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3)
                for (int c = 0; c < 3; ++c) {
                    uint32_t a = mesh.indices[t + c], b = mesh.indices[t + (c + 1) % 3];
                    ++uses[{std::min(a, b), std::max(a, b)}];
                }
            for (const auto& [e, k] : uses)
                if (k != 2) borderMid.push_back((mesh.P[e.first] + mesh.P[e.second]) * 0.5f);
        }
        ASSERT_FALSE(borderMid.empty()) << name;
        float a = 1e30f, b = -1e30f;
        const V3f n(0, 1, 0);
        for (const V3f& p : mesh.P) a = std::min(a, n.dot(p)), b = std::max(b, n.dot(p));
        auto cut = meshSections(sm, parallel(n, a + (b - a) * 0.011f, b, (b - a) / 40));
        size_t open = 0;
        float edgeLen = 0;
        for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3)
            edgeLen = std::max(edgeLen, (mesh.P[mesh.indices[t]] - mesh.P[mesh.indices[t + 1]]).length());
        for (const auto& plane : cut)
            for (const Streamline& l : plane) {
                if (isClosed(l)) continue;
                ++open;
                for (const V3f& end : {l.points.front(), l.points.back()}) {
                    float best = 1e30f;
                    for (const V3f& m : borderMid) best = std::min(best, (m - end).length());
                    EXPECT_LE(best, edgeLen) << name << ": a chain ends away from any border";
                }
            }
        EXPECT_GT(open, 0u) << name << " has holes";
    }
}

// Soups: the same triangles with every vertex duplicated and half the faces
// flipped cut into the same closed loops as the welded mesh.
TEST(Sections, TriangleSoupsChainLikeTheirMesh) {
    Grid t = torus(48, 24, 1.2f, 0.45f);
    Grid soup;
    for (size_t f = 0; f < t.indices.size(); f += 3) {
        const uint32_t base = uint32_t(soup.P.size());
        for (int c = 0; c < 3; ++c) soup.P.push_back(t.P[t.indices[f + c]]);
        if ((f / 3) % 2) soup.indices.insert(soup.indices.end(), {base, base + 2, base + 1});
        else soup.indices.insert(soup.indices.end(), {base, base + 1, base + 2});
    }
    auto planes = parallel(V3f(1, 0, 0), -1.5f, 1.5f, 0.25f);
    SectionMesh a(t.P, t.indices), b(soup.P, soup.indices);
    auto ca = meshSections(a, planes), cb = meshSections(b, planes);
    EXPECT_EQ(openChains(cb), 0u);
    for (size_t i = 0; i < planes.size(); ++i) {
        ASSERT_EQ(ca[i].size(), cb[i].size()) << i;
        float la = 0, lb = 0;
        for (const auto& l : ca[i]) la += polylineLength(l.points);
        for (const auto& l : cb[i]) lb += polylineLength(l.points);
        EXPECT_NEAR(la, lb, 1e-4f * la);
    }
}

// Planes along an axis keep the part around the axis: a torus cut across its
// core circle gives one loop per plane (not the far side of the ring too).
TEST(Sections, AxisPlanesCutAroundTheAxis) {
    const float R = 1.2f, a = 0.4f, pi = float(M_PI);
    Grid t = torus(120, 40, R, a);
    SectionMesh mesh(t.P, t.indices);
    std::vector<V3f> axis;
    for (int i = 0; i <= 40; ++i) {
        const float u = pi * float(i) / 40;  // half the core circle
        axis.push_back(V3f(R * std::cos(u), R * std::sin(u), 0));
    }
    std::vector<float> at;
    const float len = polylineLength(axis);
    for (float s = 0.1f; s < len; s += 0.3f) at.push_back(s);
    std::vector<Plane> planes;
    for (const AxisFrame& f : axisFrames(axis, at)) planes.push_back({f.tangent, f.tangent.dot(f.point), f.point});
    SectionOptions o;
    o.keepNear = 2;
    auto cut = meshSections(mesh, planes, o);
    for (size_t i = 0; i < cut.size(); ++i) {
        ASSERT_EQ(cut[i].size(), 1u) << i;
        EXPECT_TRUE(isClosed(cut[i][0]));
        for (const V3f& p : cut[i][0].points) EXPECT_LT((p - planes[i].origin).length(), a * 1.05f);
    }
}

// Chaikin's reverse subdivision undoes Chaikin subdivision exactly.
TEST(Sections, ChaikinReverseIsExactOnSubdividedPoints) {
    std::vector<V3f> coarse = {{0, 0, 0}, {1, 2, 0}, {3, 2, 1}, {4, 0, 1}, {6, 1, 0}, {7, 3, 2}};
    std::vector<V3f> fine = {coarse.front()};
    for (size_t i = 0; i + 1 < coarse.size(); ++i) {
        fine.push_back(coarse[i] * 0.75f + coarse[i + 1] * 0.25f);
        fine.push_back(coarse[i] * 0.25f + coarse[i + 1] * 0.75f);
    }
    fine.push_back(coarse.back());
    const std::vector<V3f> back = chaikinReverse(fine, 1);
    ASSERT_EQ(back.size(), coarse.size());
    for (size_t i = 0; i < coarse.size(); ++i) EXPECT_LT((back[i] - coarse[i]).length(), 1e-5f) << i;
}

// 200 planes through the 89k-face elephant in well under a second (the
// benchmark, bench/sections_bench, measures it properly).
TEST(Sections, ManyPlanesOnALargeMeshAreFast) {
    const std::string path = shared("cgal/refined_elephant.obj");
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
    const scene::Mesh mesh = scene::loadMeshFile(path);
    const auto t0 = std::chrono::steady_clock::now();
    SectionMesh sm(mesh.P, mesh.indices);
    float a = 1e30f, b = -1e30f;
    for (const V3f& p : mesh.P) a = std::min(a, p.y), b = std::max(b, p.y);
    auto cut = meshSections(sm, parallel(V3f(0, 1, 0), a, b, (b - a) / 199.5f));
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(cut.size(), 200u);
    EXPECT_LT(ms, 3000);
}

// A plane alone on its normal takes the one-pass path (with the triangles'
// bounding spheres), planes sharing one the bucketed path: the same chains.
TEST(Sections, LonePlanesCutLikeGroupedOnes) {
    const scene::Mesh m = scene::loadMeshFile(shared("cgal/knot1.obj"));
    const SectionMesh mesh(m.P, m.indices);
    for (int i = 0; i < 20; ++i) {
        const float a = 0.3f * float(i), b = 0.17f * float(i);
        const V3f n = V3f(std::cos(a) * std::cos(b), std::sin(a) * std::cos(b), std::sin(b)).normalized();
        const Plane p{n, 0.013f * float(i - 10), n * (0.013f * float(i - 10))};
        const Plane q{n, p.offset + 0.05f, n * (p.offset + 0.05f)};
        const auto alone = meshSections(mesh, {p});
        const auto grouped = meshSections(mesh, {p, q});
        ASSERT_EQ(alone[0].size(), grouped[0].size()) << i;
        for (size_t c = 0; c < alone[0].size(); ++c) EXPECT_EQ(alone[0][c].points, grouped[0][c].points) << i;
    }
}

// Scene builder (graphics state, transforms, lights, archives, procedurals) and
// tessellation (quadrics with partial sweeps, polygons with holes, patches,
// subdivision, mesh files).
#include <gtest/gtest.h>

#include "temp_dir.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "scene/mesh_io.h"
#include "scene/nurbs.h"
#include "scene/tessellate.h"
#include "util/confinement.h"
#include "test_util.h"

using namespace inkray;
using namespace inkray::scene;
using inkray::testing::buildScene;
using inkray::testing::errorOf;
namespace fs = std::filesystem;
using inkray::testing::tempDir;

namespace {

std::string world(const std::string& body) { return "WorldBegin\n" + body + "\nWorldEnd\n"; }

double meshArea(const Mesh& m) {
    double a = 0;
    for (size_t t = 0; t < m.indices.size(); t += 3) {
        V3f p0 = m.P[m.indices[t]], p1 = m.P[m.indices[t + 1]], p2 = m.P[m.indices[t + 2]];
        a += 0.5 * double((p1 - p0).cross(p2 - p0).length());
    }
    return a;
}


void writeFile(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace

TEST(Quadrics, SphereVerticesLieOnTheSphere) {
    SceneDesc s = buildScene(world("Sphere 2 -2 2 360"));
    ASSERT_EQ(s.meshes.size(), 1u);
    for (const V3f& p : s.meshes[0].P) EXPECT_NEAR(p.length(), 2.f, 1e-5f);
    for (size_t i = 0; i < s.meshes[0].P.size(); ++i)  // normals point outward
        EXPECT_GT(s.meshes[0].N[i].dot(s.meshes[0].P[i]), 0.99f * 2.f);
    // Area approaches 4 pi r^2 from below.
    double a = meshArea(s.meshes[0]);
    EXPECT_NEAR(a, 4 * M_PI * 4, 0.01 * 4 * M_PI * 4);
}

// Issue 18: "int tessellation" [4096] made 2.7 GB from one Sphere. A forced count
// is kept to what the screen shows (two segments per pixel of the circumference),
// no quadric passes 4M triangles, and a frame's geometry has a budget.
TEST(Quadrics, TessellationBudgets) {
    const std::string view = "Format 320 240 1\nProjection \"perspective\" \"fov\" [40]\nOption \"inkray\" \"int tessellation\" [4096]\n";
    // Far away: a few pixels across.
    SceneDesc far = buildScene(view + "Translate 0 0 400\n" + world("Sphere 1 -1 1 360"));
    ASSERT_EQ(far.meshes.size(), 1u);
    EXPECT_LT(far.meshes[0].triangleCount(), 2000u);
    // Filling the frame: the forced count, but under the per-primitive cap.
    SceneDesc near = buildScene(view + "Translate 0 0 1.2\n" + world("Sphere 1 -1 1 360"));
    ASSERT_EQ(near.meshes.size(), 1u);
    EXPECT_LE(near.meshes[0].triangleCount(), size_t(kMaxQuadricTriangles));
    EXPECT_GT(near.meshes[0].triangleCount(), size_t(kMaxQuadricTriangles) / 2);
    // The budget: a sphere of 1.44M triangles against a cap of 1 million.
    EXPECT_EQ(errorOf([&] {
                  buildScene("Option \"limits\" \"int megatriangles\" [1]\nOption \"inkray\" \"int tessellation\" [1200]\n" +
                             world("Sphere 1 -1 1 360"));
              }),
              "test.rib:4:1: error: the frame's geometry passes 1 million triangles (Option \"limits\" \"int "
              "megatriangles\" raises it)");
    EXPECT_EQ(errorOf([&] { buildScene("Option \"limits\" \"int megatriangles\" [0]\n"); }),
              "test.rib:1:17: error: Option \"limits\" \"megatriangles\": 0 is out of range [1, 100000]");
}

TEST(Quadrics, PartialSweeps) {
    SceneDesc s = buildScene(world("Sphere 1 -0.5 0.5 180\nCylinder 1 0 2 90\nTorus 2 0.5 0 180 360\nParaboloid 1 0 2 360\nDisk 1 2 360\nCone 2 1 360\nHyperboloid 1 0 0  1 1 1 360"));
    ASSERT_EQ(s.meshes.size(), 7u);
    for (const V3f& p : s.meshes[0].P) {
        EXPECT_GE(p.z, -0.5f - 1e-5f);
        EXPECT_LE(p.z, 0.5f + 1e-5f);
        EXPECT_GE(p.y, -1e-5f);  // theta in [0, 180]
    }
    for (const V3f& p : s.meshes[1].P) {
        EXPECT_GE(p.x, -1e-5f);
        EXPECT_GE(p.y, -1e-5f);
    }
    for (const V3f& p : s.meshes[2].P) EXPECT_GE(p.z, -1e-5f);  // phi in [0, 180]: upper half
    // Disk of radius 2: area 4 pi; paraboloid points satisfy z = zmax (r / rmax)^2.
    EXPECT_NEAR(meshArea(s.meshes[4]), 4 * M_PI, 0.01 * 4 * M_PI);
    for (const V3f& p : s.meshes[3].P) EXPECT_NEAR(p.z, 2 * (p.x * p.x + p.y * p.y), 1e-4f);
    // Cylinder 90 degrees, radius 1, height 2: area pi.
    EXPECT_NEAR(meshArea(s.meshes[1]), M_PI, 0.01 * M_PI);
}

TEST(Quadrics, UvAndPrimvarsInterpolate) {
    SceneDesc s = buildScene(world("Sphere 1 -1 1 360 \"varying float foo\" [0 1 0 1]"));
    const Mesh& m = s.meshes[0];
    const Primvar* foo = m.findPrimvar("foo");
    ASSERT_TRUE(foo);
    for (size_t i = 0; i < m.P.size(); ++i) EXPECT_NEAR(foo->data[i], m.uv[i].x, 1e-5f);  // foo = u
}

TEST(Polygons, TriangulationKeepsArea) {
    // A concave L shape: area 3.
    auto tris = triangulatePolygon({{V3f(0, 0, 0), V3f(2, 0, 0), V3f(2, 1, 0), V3f(1, 1, 0), V3f(1, 2, 0), V3f(0, 2, 0)}});
    EXPECT_EQ(tris.size(), 12u);
    // A square with a square hole: 16 - 4 = 12.
    SceneDesc s = buildScene(world(
        "GeneralPolygon [4 4] \"P\" [0 0 0 4 0 0 4 4 0 0 4 0  1 1 0 1 3 0 3 3 0 3 1 0]"));
    ASSERT_EQ(s.meshes.size(), 1u);
    EXPECT_NEAR(meshArea(s.meshes[0]), 12.0, 1e-4);
    // Every triangle keeps the outline's orientation (+z normal for this winding).
    const Mesh& m = s.meshes[0];
    for (size_t t = 0; t < m.indices.size(); t += 3) {
        V3f n = (m.P[m.indices[t + 1]] - m.P[m.indices[t]]).cross(m.P[m.indices[t + 2]] - m.P[m.indices[t]]);
        EXPECT_GE(n.z, -1e-6f);
    }
}

// Issue 18: triangulation was quadratic or worse (a 100k-vertex Polygon took 19 s,
// 3025 holes 67 s). Large outlines and many holes keep their area exactly, with
// every triangle the outline's way round.
TEST(Polygons, LargeOutlinesAndManyHoles) {
    auto area2d = [](const std::vector<V3f>& P, const std::vector<uint32_t>& tris, bool& allCcw) {
        double a = 0;
        allCcw = true;
        for (size_t t = 0; t < tris.size(); t += 3) {
            const V3f &p0 = P[tris[t]], &p1 = P[tris[t + 1]], &p2 = P[tris[t + 2]];
            const double z = 0.5 * (double(p1.x - p0.x) * (p2.y - p0.y) - double(p1.y - p0.y) * (p2.x - p0.x));
            allCcw = allCcw && z >= -1e-12;
            a += z;
        }
        return a;
    };
    // A star of 100k vertices (radii 1 and 0.9 alternating): concave at every other vertex.
    std::vector<V3f> star;
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
        const double t = 2 * M_PI * i / n, r = i % 2 ? 0.9 : 1.0;
        star.push_back(V3f(float(r * std::cos(t)), float(r * std::sin(t)), 0));
    }
    double shoelace = 0;
    for (int i = 0; i < n; ++i)
        shoelace += 0.5 * (double(star[size_t(i)].x) * star[size_t((i + 1) % n)].y -
                           double(star[size_t((i + 1) % n)].x) * star[size_t(i)].y);
    auto tris = triangulatePolygon({star});
    bool ccw = false;
    EXPECT_EQ(tris.size(), size_t(3 * (n - 2)));
    EXPECT_NEAR(area2d(star, tris, ccw), shoelace, 1e-6 * shoelace);
    EXPECT_TRUE(ccw);
    // A square with 55 x 55 square holes.
    std::vector<std::vector<V3f>> loops = {{V3f(-1, -1, 0), V3f(1, -1, 0), V3f(1, 1, 0), V3f(-1, 1, 0)}};
    const int k = 55;
    const float side = 0.8f / k;
    for (int gy = 0; gy < k; ++gy)
        for (int gx = 0; gx < k; ++gx) {
            const float x0 = -1 + 2 * (gx + 0.3f) / k, y0 = -1 + 2 * (gy + 0.3f) / k;
            loops.push_back({V3f(x0, y0, 0), V3f(x0, y0 + side, 0), V3f(x0 + side, y0 + side, 0), V3f(x0 + side, y0, 0)});
        }
    std::vector<V3f> all;
    for (const auto& l : loops) all.insert(all.end(), l.begin(), l.end());
    tris = triangulatePolygon(loops);
    EXPECT_NEAR(area2d(all, tris, ccw), 4.0 - double(k) * k * side * side, 1e-4);
    EXPECT_TRUE(ccw);
    // Random star-shaped outlines (simple by construction) of 5 to 300 vertices.
    uint32_t seed = 12345;
    auto rnd = [&] { return float((seed = seed * 1664525u + 1013904223u) >> 8) / 16777216.f; };
    for (int trial = 0; trial < 200; ++trial) {
        const int m = 5 + int(rnd() * 296);
        std::vector<V3f> poly;
        for (int i = 0; i < m; ++i) {
            const double t = 2 * M_PI * (i + 0.8 * rnd()) / m, r = 0.2 + rnd();
            poly.push_back(V3f(float(r * std::cos(t)), float(r * std::sin(t)), 0));
        }
        double want = 0;
        for (int i = 0; i < m; ++i)
            want += 0.5 * (double(poly[size_t(i)].x) * poly[size_t((i + 1) % m)].y -
                           double(poly[size_t((i + 1) % m)].x) * poly[size_t(i)].y);
        tris = triangulatePolygon({poly});
        EXPECT_EQ(tris.size(), size_t(3 * (m - 2))) << "trial " << trial;
        EXPECT_NEAR(area2d(poly, tris, ccw), want, 1e-5) << "trial " << trial;
        EXPECT_TRUE(ccw) << "trial " << trial;
    }
}

// Curves are ribbons of their width facing the camera (or across their normals),
// Points discs facing it; counts are checked as RISpec gives them.
TEST(CurvesAndPoints, RibbonsAndDiscs) {
    const std::string view = "Projection \"perspective\" \"fov\" [40]\nTranslate 0 0 5\n";
    SceneDesc s = buildScene(view + world("Curves \"linear\" [3] \"nonperiodic\" \"P\" [-1 0 0  0 1 0  1 0 0] "
                                          "\"width\" [0.1 0.2 0.3] \"Cs\" [1 0 0  0 1 0  0 0 1]"));
    ASSERT_EQ(s.meshes.size(), 1u);
    const Mesh& m = s.meshes[0];
    EXPECT_EQ(m.triangleCount(), 4u);  // two segments, two triangles each
    ASSERT_EQ(m.P.size(), 6u);
    // Each pair of vertices is the width apart, across the curve and square to the view.
    const float widths[3] = {0.1f, 0.2f, 0.3f};
    for (int k = 0; k < 3; ++k) {
        const V3f a = m.P[size_t(2 * k)], b = m.P[size_t(2 * k + 1)];
        EXPECT_NEAR((b - a).length(), widths[k], 1e-5f);
        const V3f toEye = (V3f(0, 0, -5) - (a + b) * 0.5f).normalized();  // the camera is at z = -5
        EXPECT_NEAR((b - a).normalized().dot(toEye), 0.f, 1e-5f);
        EXPECT_GT(m.N[size_t(2 * k)].dot(toEye), 0.98f);
    }
    const Primvar* cs = m.findPrimvar("Cs");
    ASSERT_NE(cs, nullptr);
    EXPECT_EQ(cs->data.size(), 6u * 3u);
    EXPECT_FLOAT_EQ(cs->data[3 * 2 + 1], 1.f);  // the middle vertex pair is green
    // Cubic B-spline, step 1: 6 vertices make 3 segments and 4 varying values.
    s = buildScene(view + world("Basis \"bspline\" 1 \"bspline\" 1\nCurves \"cubic\" [6] \"nonperiodic\" \"P\" "
                                "[0 0 0  1 1 0  2 0 0  3 1 0  4 0 0  5 1 0] \"width\" [0.1 0.1 0.1 0.1]"));
    ASSERT_EQ(s.meshes.size(), 1u);
    EXPECT_EQ(s.meshes[0].triangleCount(), 3u * 8u * 2u);
    // Points: discs of the width facing the camera.
    s = buildScene(view + world("Points \"P\" [0 0 0  1 1 1] \"width\" [0.2 0.4]"));
    ASSERT_EQ(s.meshes.size(), 1u);
    float rmax = 0;
    for (const V3f& p : s.meshes[0].P)
        if ((p - V3f(1, 1, 1)).length() < 0.5f) rmax = std::max(rmax, (p - V3f(1, 1, 1)).length());
    EXPECT_NEAR(rmax, 0.2f, 1e-5f);
    // Bad counts and kinds name the request.
    EXPECT_EQ(errorOf([&] { buildScene(world("Curves \"linear\" [3] \"nonperiodic\" \"P\" [0 0 0 1 0 0 2 0 0] \"width\" [1 2]")); }),
              "test.rib:2:59: error: Curves: \"width\" (varying) needs 3 values of 1 floats, got 2");
    EXPECT_EQ(errorOf([&] { buildScene(world("Curves \"cubic\" [3] \"nonperiodic\" \"P\" [0 0 0 1 0 0 2 0 0]")); }),
              "test.rib:2:1: error: Curves: curve 0 has 3 vertices; a cubic curve needs at least 4");
    EXPECT_EQ(errorOf([&] { buildScene(world("Curves \"spiral\" [2] \"nonperiodic\" \"P\" [0 0 0 1 0 0]")); }),
              "test.rib:2:1: error: Curves: unknown type 'spiral' (linear or cubic)");
    EXPECT_EQ(errorOf([&] { buildScene(world("Curves \"linear\" [4] \"nonperiodic\" \"P\" [0 0 0 1 0 0]")); }),
              "test.rib:2:1: error: Curves: \"P\" has 2 points; the curves' vertex counts add up to 4");
}

TEST(Polygons, PrimvarClasses) {
    SceneDesc s = buildScene(world(
        "PointsPolygons [3 4] [0 1 2  0 2 3 4] \"P\" [0 0 0 1 0 0 1 1 0 0 1 0 -1 0.5 0]"
        " \"uniform float f\" [1 2] \"varying float v\" [0 1 2 3 4] \"facevarying float fv\" [0 1 2 3 4 5 6]"
        " \"constant color c\" [1 0 0]"));
    const Mesh& m = s.meshes[0];
    EXPECT_EQ(m.triangleCount(), 3u);
    EXPECT_EQ(m.findPrimvar("f")->storage, PrimvarStorage::Triangle);
    EXPECT_EQ(m.findPrimvar("f")->data, (std::vector<float>{1, 2, 2}));
    EXPECT_EQ(m.findPrimvar("v")->storage, PrimvarStorage::Vertex);
    EXPECT_EQ(m.findPrimvar("fv")->data.size(), 9u);
    EXPECT_EQ(m.findPrimvar("c")->storage, PrimvarStorage::Constant);
}

TEST(Polygons, BadInput) {
    EXPECT_EQ(errorOf([] { buildScene(world("PointsPolygons [3] [0 1 5] \"P\" [0 0 0 1 0 0 1 1 0]")); }),
              "test.rib:2:1: error: PointsPolygons: vertex index 5 is out of range (\"P\" has 3 points)");
    EXPECT_EQ(errorOf([] { buildScene(world("PointsPolygons [2] [0 1] \"P\" [0 0 0 1 0 0 1 1 0]")); }),
              "test.rib:2:1: error: PointsPolygons: polygon 0 has 2 vertices; at least 3 are needed");
    EXPECT_EQ(errorOf([] { buildScene(world("PointsPolygons [4] [0 1 2] \"P\" [0 0 0 1 0 0 1 1 0]")); }),
              "test.rib:2:1: error: PointsPolygons: the vertex counts add up to 4 indices, but 3 are given");
    EXPECT_EQ(errorOf([] { buildScene(world("PointsPolygons [3] [0 1 2] \"P\" [0 0 0 1 0 0 1 1 0] \"varying float v\" [1 2]")); }),
              "test.rib:2:52: error: PointsPolygons: \"v\" (varying) needs 3 values of 1 floats, got 2");
}

TEST(Patches, BilinearAndBezier) {
    SceneDesc s = buildScene(world(
        "Patch \"bilinear\" \"P\" [0 0 0 1 0 0 0 1 0 1 1 0]\n"
        "Basis \"bezier\" 3 \"bezier\" 3\n"
        "Patch \"bicubic\" \"P\" [0 0 0 1 0 0 2 0 0 3 0 0  0 1 0 1 1 1 2 1 1 3 1 0  0 2 0 1 2 1 2 2 1 3 2 0  0 3 0 1 3 0 2 3 0 3 3 0]"));
    ASSERT_EQ(s.meshes.size(), 2u);
    EXPECT_NEAR(meshArea(s.meshes[0]), 1.0, 1e-5);
    // Bezier patch interpolates its corners and stays in the control hull.
    float maxz = 0;
    for (const V3f& p : s.meshes[1].P) maxz = std::max(maxz, p.z);
    EXPECT_GT(maxz, 0.4f);
    EXPECT_LT(maxz, 0.6f);  // (3/4)^2 * 1 at the centre = 0.5625
}

TEST(Subdivision, CubeRefinesInsideItsCage) {
    const char* cube =
        "SubdivisionMesh \"catmull-clark\" [4 4 4 4 4 4] [0 1 3 2 2 3 5 4 4 5 7 6 6 7 1 0 1 7 5 3 6 0 2 4]"
        " \"P\" [-1 -1 1 1 -1 1 -1 1 1 1 1 1 -1 1 -1 1 1 -1 -1 -1 -1 1 -1 -1]";
    SceneDesc s = buildScene(world(cube));
    ASSERT_EQ(s.meshes.size(), 1u);
    const Mesh& m = s.meshes[0];
    EXPECT_EQ(m.triangleCount(), 6u * 64u * 2u);  // level 3: 64 quads per face
    for (const V3f& p : m.P) {
        EXPECT_LT(p.length(), std::sqrt(3.f));
        EXPECT_GT(p.length(), 0.5f);
        EXPECT_LE(std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)}), 1.f);
    }
    // A hole removes a face's share of the refined mesh.
    std::string holed = std::string(cube);
    holed.insert(holed.find(" \"P\""), " [\"hole\"] [1 0] [2] []");
    SceneDesc h = buildScene(world(holed));
    EXPECT_EQ(h.meshes[0].triangleCount(), 5u * 64u * 2u);
    // An infinitely sharp corner stays at its cage vertex; a sharp crease pulls the
    // surface towards its edge.
    auto nearest = [](const Mesh& m, const V3f& q) {
        float best = 10;
        for (const V3f& p : m.P) best = std::min(best, (p - q).length());
        return best;
    };
    std::string cornered = std::string(cube);
    cornered.insert(cornered.find(" \"P\""), " [\"corner\"] [1 1] [0] [10]");
    EXPECT_LT(nearest(buildScene(world(cornered)).meshes[0], V3f(-1, -1, 1)), 1e-4f);
    EXPECT_GT(nearest(m, V3f(-1, -1, 1)), 0.2f);
    std::string creased = std::string(cube);
    creased.insert(creased.find(" \"P\""), " [\"crease\"] [2 1] [0 1] [10]");
    EXPECT_LT(nearest(buildScene(world(creased)).meshes[0], V3f(0, -1, 1)), nearest(m, V3f(0, -1, 1)) - 0.05f);
}

TEST(Subdivision, FacevaryingPrimvars) {
    // A flat 2x2 grid of quads with st = (x, y) per corner: refined st stays (x, y).
    SceneDesc s = buildScene(world(
        "SubdivisionMesh \"catmull-clark\" [4 4 4 4] [0 1 4 3 1 2 5 4 3 4 7 6 4 5 8 7] [\"interpolateboundary\" \"facevaryinginterpolateboundary\"] [1 0 1 0] [1 3] []"
        " \"P\" [0 0 0 1 0 0 2 0 0 0 1 0 1 1 0 2 1 0 0 2 0 1 2 0 2 2 0]"
        " \"facevarying float[2] st\" [0 0 1 0 1 1 0 1  1 0 2 0 2 1 1 1  0 1 1 1 1 2 0 2  1 1 2 1 2 2 1 2]"));
    const Mesh& m = s.meshes[0];
    const Primvar* st = m.findPrimvar("st");
    ASSERT_TRUE(st);
    EXPECT_EQ(st->storage, PrimvarStorage::Corner);
    ASSERT_EQ(st->data.size(), m.triangleCount() * 6);
    for (size_t t = 0; t < m.triangleCount(); ++t)
        for (int c = 0; c < 3; ++c) {
            const V3f& p = m.P[m.indices[3 * t + size_t(c)]];
            EXPECT_NEAR(st->data[(3 * t + size_t(c)) * 2], p.x, 0.02f);
            EXPECT_NEAR(st->data[(3 * t + size_t(c)) * 2 + 1], p.y, 0.02f);
        }
}

TEST(Transforms, RotateTranslateScale) {
    SceneDesc s = buildScene(world("Translate 1 0 0\nRotate 90 0 0 1\nScale 2 2 2\nPolygon \"P\" [1 0 0 0 1 0 0 0 1]"));
    const Mesh& m = s.meshes[0];
    // (1,0,0) -> scale (2,0,0) -> rotate 90 about z (0,2,0) -> translate (1,2,0)
    EXPECT_NEAR((m.P[0] - V3f(1, 2, 0)).length(), 0, 1e-5);
    EXPECT_NEAR((m.P[1] - V3f(-1, 0, 0)).length(), 0, 1e-5);
}

TEST(Transforms, SkewMovesAlongTheFirstVector) {
    SceneDesc s = buildScene(world("Skew 45 0 1 0 1 0 0\nPolygon \"P\" [0 1 0 1 0 0 0 0 1]"));
    // Points along the first vector stay; (1,0,0), 90 degrees from it, ends 45
    // degrees from it: (1,1,0).
    EXPECT_NEAR((s.meshes[0].P[0] - V3f(0, 1, 0)).length(), 0.f, 1e-5f);
    EXPECT_NEAR((s.meshes[0].P[1] - V3f(1, 1, 0)).length(), 0.f, 1e-5f);
}

TEST(Transforms, OrientationFlipsNormals) {
    SceneDesc a = buildScene(world("Polygon \"P\" [0 0 0 0 1 0 1 0 0]"));
    SceneDesc b = buildScene(world("ReverseOrientation\nPolygon \"P\" [0 0 0 0 1 0 1 0 0]"));
    SceneDesc c = buildScene(world("Scale 1 1 -1\nPolygon \"P\" [0 0 0 0 1 0 1 0 0]"));
    EXPECT_FALSE(a.meshes[0].flipNormals);
    EXPECT_TRUE(b.meshes[0].flipNormals);
    EXPECT_TRUE(c.meshes[0].flipNormals);  // the mirror flips the winding back to "outside"
    SceneDesc sph = buildScene(world("Orientation \"inside\"\nSphere 1 -1 1 360"));
    EXPECT_LT(sph.meshes[0].N[0].dot(sph.meshes[0].P[0]), 0.f);
}

TEST(Transforms, CoordinateSystemsAndShaderSpace) {
    SceneDesc s = buildScene(world(
        "Translate 0 0 3\nCoordinateSystem \"here\"\nIdentity\nSurface \"x\"\nCoordSysTransform \"here\"\n"
        "Polygon \"P\" [0 0 0 1 0 0 0 1 0]"));
    EXPECT_NEAR(s.meshes[0].P[0].z, 3.f, 1e-6f);
    EXPECT_NEAR(float(s.coordinateSystems.at("here")[3][2]), 3.f, 1e-6f);
    EXPECT_EQ(s.attributes[s.meshes[0].attributes].surface.name, "x");
}

TEST(Lights, HandlesAndIlluminate) {
    SceneDesc s = buildScene(world(
        "LightSource \"distantlight\" 1 \"intensity\" [2]\n"
        "LightSource \"pointlight\" \"key\" \"from\" [0 5 0] \"lightcolor\" [1 0 0]\n"
        "AttributeBegin\nIlluminate 1 0\nSphere 1 -1 1 360\nAttributeEnd\n"
        "AttributeBegin\nIlluminate \"key\" 0\nSphere 1 -1 1 360\nAttributeEnd\n"
        "Sphere 1 -1 1 360"));
    ASSERT_EQ(s.lights.size(), 2u);
    EXPECT_EQ(s.lights[0].color, V3f(2, 2, 2));
    EXPECT_EQ(s.lights[1].type, LightType::Point);
    EXPECT_EQ(s.lights[1].from, V3f(0, 5, 0));
    EXPECT_EQ(s.attributes[s.meshes[0].attributes].lights, (std::vector<uint32_t>{1}));
    EXPECT_EQ(s.attributes[s.meshes[1].attributes].lights, (std::vector<uint32_t>{0}));
    EXPECT_EQ(s.attributes[s.meshes[2].attributes].lights, (std::vector<uint32_t>{0, 1}));
}

TEST(Builder, IdentifiersMotionAndInstances) {
    SceneDesc s = buildScene(world(
        "Attribute \"identifier\" \"name\" [\"a\"]\nSphere 1 -1 1 360\nSphere 2 -2 2 360\n"
        "Attribute \"identifier\" \"name\" [\"b\"]\nMotionBegin [0 1]\nTranslate 1 0 0\nTranslate 5 0 0\nMotionEnd\n"
        "Sphere 1 -1 1 360\nObjectBegin \"thing\"\nDisk 0 1 360\nObjectEnd\nObjectInstance \"thing\""));
    EXPECT_EQ(s.meshes[0].objectId, s.meshes[1].objectId);
    EXPECT_NE(s.meshes[0].objectId, s.meshes[2].objectId);
    // The first motion sample is used.
    Box3f box;
    for (const V3f& p : s.meshes[2].P) box.extendBy(p);
    EXPECT_NEAR(box.center().x, 1.f, 1e-3f);
    ASSERT_EQ(s.masters.size(), 1u);
    ASSERT_EQ(s.instances.size(), 1u);
    EXPECT_EQ(s.meshes[3].master, 0);
}

TEST(Builder, AttributesStoredOncePerState) {
    SceneDesc s = buildScene(world(
        "Sphere 1 -1 1 360\nSphere 2 -2 2 360\nAttributeBegin\nSphere 1 -1 1 360\nColor [1 0 0]\nSphere 1 -1 1 360\n"
        "AttributeEnd\nSphere 3 -3 3 360"));
    ASSERT_EQ(s.meshes.size(), 5u);
    EXPECT_EQ(s.meshes[0].attributes, s.meshes[1].attributes);
    EXPECT_EQ(s.meshes[1].attributes, s.meshes[2].attributes);  // AttributeBegin alone changes nothing
    EXPECT_NE(s.meshes[2].attributes, s.meshes[3].attributes);
    EXPECT_EQ(s.attributes[s.meshes[3].attributes].color, V3f(1, 0, 0));
    EXPECT_EQ(s.attributes[s.meshes[4].attributes].color, V3f(1, 1, 1));
    EXPECT_EQ(s.attributes.size(), 3u);
}

TEST(Builder, FramesRestoreOptions) {
    auto frames = inkray::testing::buildScenes(
        "Format 100 50 1\nFrameBegin 1\nFormat 20 10 1\nWorldBegin\nWorldEnd\nFrameEnd\n"
        "FrameBegin 2\nWorldBegin\nWorldEnd\nFrameEnd\n");
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(frames[0].options.xres, 20);
    EXPECT_EQ(frames[0].options.frame, 1);
    EXPECT_EQ(frames[1].options.xres, 100);
    EXPECT_EQ(frames[1].options.frame, 2);
}

TEST(Archives, SearchPathCyclesAndRoots) {
    std::string dir = tempDir("archives");
    fs::create_directories(dir + "/lib");
    writeFile(dir + "/lib/part.rib", "Sphere 1 -1 1 360\n");
    writeFile(dir + "/main.rib", "Option \"searchpath\" \"string archive\" [\"lib\"]\nWorldBegin\nReadArchive \"part.rib\"\n"
                                 "Procedural \"DelayedReadArchive\" [\"part.rib\"] [-1 1 -1 1 -1 1]\nWorldEnd\n");
    writeFile(dir + "/self.rib", "WorldBegin\nReadArchive \"self.rib\"\nWorldEnd\n");
    writeFile(dir + "/escape.rib", "WorldBegin\nReadArchive \"../outside.rib\"\nWorldEnd\n");
    writeFile(fs::path(dir).parent_path().string() + "/outside.rib", "\n");
    writeFile(dir + "/run.rib", "WorldBegin\nProcedural \"RunProgram\" [\"echo\" \"\"] [-1 1 -1 1 -1 1]\nWorldEnd\n");
    std::vector<SceneDesc> frames;
    SceneBuilder b([&](SceneDesc&& f) { frames.push_back(std::move(f)); });
    b.parseFile(dir + "/main.rib");
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].meshes.size(), 2u);
    auto err = [&](const std::string& file, BuilderOptions o = {}) {
        return errorOf([&] {
            SceneBuilder sb([](SceneDesc&&) {}, o);
            sb.parseFile(dir + "/" + file);
        });
    };
    EXPECT_EQ(err("self.rib"), dir + "/self.rib:2:1: error: ReadArchive: 'self.rib' includes itself (self.rib -> self.rib)");
    EXPECT_NE(err("escape.rib").find("error: ReadArchive: '../outside.rib' is outside the folders this scene may read"),
              std::string::npos);
    EXPECT_EQ(err("run.rib"), dir + "/run.rib:2:1: error: Procedural \"RunProgram\" is refused; run with "
                                    "--allow-procedurals to allow programs");
}

TEST(Archives, RunProgramWhenAllowed) {
    std::string dir = tempDir("runprogram");
    writeFile(dir + "/gen.sh", "#!/bin/sh\nread line\nprintf 'Sphere 1 -1 1 360\\n\\377'\n");
    fs::permissions(dir + "/gen.sh", fs::perms::owner_all);
    writeFile(dir + "/run.rib", "WorldBegin\nProcedural \"RunProgram\" [\"" + dir + "/gen.sh\" \"\"] [-1 1 -1 1 -1 1]\nWorldEnd\n");
    BuilderOptions o;
    o.allowRunProgram = true;
    std::vector<SceneDesc> frames;
    SceneBuilder b([&](SceneDesc&& f) { frames.push_back(std::move(f)); }, o);
    b.parseFile(dir + "/run.rib");
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].meshes.size(), 1u);
}

// OBJ numbers read as `in >> x` would: signs, exponents, values too small for a
// float (0 or denormal), CRLF line ends, tabs, comments, vt without v, negative
// (relative) indices; and the exact messages for what cannot be read.
TEST(MeshFiles, ObjNumbersAndLines) {
    const std::string text = "# a comment\r\nv +1.5 -2e-3\t1e-50\r\nv 0 1 0\n v .25 1E+1 -0 extra\nvt 0.5\n"
                             "vn 0 0 1\n\nf -3/1/1 2/1/1 3/1/1\n";
    Mesh m = parseMeshText(text, MeshFormat::Obj, "t.obj");
    ASSERT_EQ(m.P.size(), 3u);
    EXPECT_EQ(m.P[0], V3f(1.5f, -2e-3f, 0.f));
    EXPECT_EQ(m.P[1], V3f(0, 1, 0));
    EXPECT_EQ(m.P[2], V3f(0.25f, 10.f, -0.f));
    EXPECT_EQ(m.N.size(), 3u);
    const Primvar* st = m.findPrimvar("st");
    ASSERT_TRUE(st);
    EXPECT_EQ(st->data[1], 1.f);  // t = 1 - 0
    const std::pair<const char*, const char*> bad[] = {
        {"v 0 0 0\nv 1 inf 0\n", "e.obj:2:1: error: malformed 'v' line"},
        {"v 0 0 0\nvn nan 0 0\n", "e.obj:2:1: error: malformed 'vn' line"},
        {"v 1e40 0 0\n", "e.obj:1:1: error: malformed 'v' line"},
        {"v 1,0 2 3\n", "e.obj:1:1: error: malformed 'v' line"},
        {"v 0x 1 0\n", "e.obj:1:1: error: malformed 'v' line"},
        {"v 0 +-1 0\n", "e.obj:1:1: error: malformed 'v' line"},
        {"v 0 1 2e\n", "e.obj:1:1: error: malformed 'v' line"},
        {"vt\n", "e.obj:1:1: error: malformed 'vt' line"},
        {"v 0 0 0\nv 1 0 0\nf 1 2\n", "e.obj:3:1: error: face with 2 vertices"},
        {"v 0 0 0\nf 1 x 1\n", "e.obj:2:1: error: malformed face vertex 'x'"},
        {"v 0 0 0\nf 1 1 1/4\n", "e.obj:2:1: error: face refers to texture vertex 4, but only 0 are defined"},
        {"# only\nv 0 0 0\n", "e.obj:2:1: error: mesh has no faces"},
        {"v 0 0 0", "e.obj:1:1: error: mesh has no faces"},
    };
    for (const auto& [text, message] : bad)
        EXPECT_EQ(errorOf([&] { parseMeshText(text, MeshFormat::Obj, "e.obj"); }), message) << text;
}

TEST(MeshFiles, ObjAndPly) {
    std::string dir = tempDir("meshes");
    writeFile(dir + "/quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
                                 "f 1/1/1 2/2/1 3/3/1 4/4/1\n");
    Mesh m = loadMeshFile(dir + "/quad.obj");
    EXPECT_EQ(m.triangleCount(), 2u);
    EXPECT_EQ(m.N.size(), 4u);
    ASSERT_TRUE(m.findPrimvar("st"));
    writeFile(dir + "/tri.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(loadMeshFile(dir + "/tri.ply").triangleCount(), 1u);
    {  // binary little endian
        std::ofstream out(dir + "/bin.ply", std::ios::binary);
        out << "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
               "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
        out.write(reinterpret_cast<char*>(v), sizeof v);
        unsigned char n = 3;
        int idx[3] = {0, 1, 2};
        out.write(reinterpret_cast<char*>(&n), 1);
        out.write(reinterpret_cast<char*>(idx), sizeof idx);
    }
    Mesh b = loadMeshFile(dir + "/bin.ply");
    EXPECT_EQ(b.triangleCount(), 1u);
    EXPECT_EQ(b.P[1], V3f(1, 0, 0));
    writeFile(dir + "/bad.obj", "v 0 0 0\nf 1 2 3\n");
    EXPECT_EQ(errorOf([&] { loadMeshFile(dir + "/bad.obj"); }),
              dir + "/bad.obj:2:1: error: face refers to vertex 2, but only 1 are defined");
    EXPECT_EQ(errorOf([&] { loadMeshFile(dir + "/none.obj"); }),
              "error: cannot open mesh '" + dir + "/none.obj': No such file or directory");
    // Counts the data cannot hold (mesh_fuzz): an element of no properties claiming
    // 66666666 items costs nothing; one with properties that claims more items than
    // the file has bytes is refused, in ASCII as in binary.
    const std::string head = "ply\nformat ascii 1.0\n";
    const std::string tri = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                            "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                            "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    EXPECT_EQ(parseMeshText(head + "element nothing 66666666\n" + tri, MeshFormat::Ply, "x.ply").triangleCount(), 1u);
    EXPECT_EQ(errorOf([&] {
                  parseMeshText(head + "element vertex 66666666\nproperty float x\nend_header\n1\n", MeshFormat::Ply,
                                "x.ply");
              }),
              "x.ply: error: PLY data: element count larger than the file");
    // A list length or an index that is NaN or beyond an int (UBSan, mesh_fuzz).
    const std::string verts = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                              "element face 1\nproperty list float float vertex_indices\nend_header\n"
                              "0 0 0\n1 0 0\n0 1 0\n";
    EXPECT_EQ(errorOf([&] { parseMeshText(head + verts + "nan 0 1 2\n", MeshFormat::Ply, "x.ply"); }),
              "x.ply: error: PLY data: bad list length");
    EXPECT_EQ(errorOf([&] { parseMeshText(head + verts + "3 0 1 1e300\n", MeshFormat::Ply, "x.ply"); }),
              "x.ply: error: PLY data: face vertex index -1 out of range");
}

TEST(MeshFiles, SharedModels) {
    std::string models = INKRAY_SHARED_DIR "/models";
    if (!fs::exists(models + "/spot.obj")) GTEST_SKIP() << "no shared models";
    Mesh spot = loadMeshFile(models + "/spot.obj");
    EXPECT_EQ(spot.triangleCount(), 5856u);
    EXPECT_TRUE(spot.findPrimvar("st"));
    Mesh suzanne = loadMeshFile(models + "/suzanne.obj");
    EXPECT_EQ(suzanne.triangleCount(), 968u);  // 500 faces, quads and triangles
    EXPECT_FALSE(suzanne.N.empty());
    Mesh beetle = loadMeshFile(models + "/beetle.obj");
    EXPECT_GE(beetle.triangleCount(), 2053u);
}

// FrameBegin saves the graphics state: one frame's camera transformation does not
// carry into the next.
TEST(SceneBuilder, FramesDoNotInheritTransformations) {
    auto frames = inkray::testing::buildScenes(
        "FrameBegin 1\nTranslate 0 0 5\nWorldBegin\nSphere 1 -1 1 360\nWorldEnd\nFrameEnd\n"
        "FrameBegin 2\nTranslate 0 0 5\nWorldBegin\nSphere 1 -1 1 360\nWorldEnd\nFrameEnd\n");
    ASSERT_EQ(frames.size(), 2u);
    EXPECT_EQ(frames[0].camera.worldToCamera, frames[1].camera.worldToCamera);
    EXPECT_EQ(frames[1].options.frame, 2);
}

// Numeric options read through the parameter getters: an int or a float value
// works, and a value with no number (a string) leaves the default.
TEST(Options, NumbersThroughTheGetters) {
    SceneDesc d = buildScene(world("Sphere 1 -1 1 360"));
    SceneDesc s = buildScene("Option \"trace\" \"float maxdepth\" [5]\nHider \"hidden\" \"float jitter\" [0]\n" +
                             world("Sphere 1 -1 1 360"));
    EXPECT_EQ(s.options.traceMaxDepth, 5);
    EXPECT_EQ(s.options.jitter, 0);
    SceneDesc e = buildScene("Option \"trace\" \"string maxdepth\" [\"deep\"]\nHider \"hidden\" \"string jitter\" [\"on\"]\n" +
                             world("Sphere 1 -1 1 360"));
    EXPECT_EQ(e.options.traceMaxDepth, 2);
    EXPECT_EQ(e.options.jitter, d.options.jitter);
    EXPECT_EQ(d.options.jitter, -1);
}

// A negative resolution or pixel aspect ratio asks for the default (public scenes
// write Format 380 380 -1); zero is still an error.
TEST(SceneBuilder, NegativeFormatValuesMeanTheDefault) {
    const SceneDesc a = buildScene("Format 380 380 -1\nWorldBegin\nWorldEnd\n");
    EXPECT_EQ(a.options.xres, 380);
    EXPECT_EQ(a.options.yres, 380);
    EXPECT_EQ(a.options.pixelAspect, 1.f);
    const SceneDesc b = buildScene("Format -1 -1 1\nWorldBegin\nWorldEnd\n");
    EXPECT_EQ(b.options.xres, 640);
    EXPECT_EQ(b.options.yres, 480);
    EXPECT_EQ(errorOf([] { buildScene("Format 64 48 0\nWorldBegin\nWorldEnd\n"); }),
              "test.rib:1:1: error: Format: pixel aspect ratio must be positive (negative for the default, 1)");
}

// What public REYES scenes say without declaring it (bucket sizes, grid sizes,
// hider jitter, displacement bounds, statistics) is accepted without a word, and the
// standard background imager sets the background.
TEST(SceneBuilder, ReyesNamesAndTheBackgroundImager) {
    char* buf = nullptr;
    size_t len = 0;
    FILE* mem = open_memstream(&buf, &len);
    Diagnostics diag;
    diag.setStream(mem);
    scene::BuilderOptions bo;
    bo.diagnostics = &diag;
    std::vector<scene::SceneDesc> frames;
    scene::SceneBuilder b([&](scene::SceneDesc&& f) { frames.push_back(std::move(f)); }, bo);
    b.parseString("Option \"limits\" \"bucketsize\" [16 16] \"eyesplits\" [10] \"gridsize\" [256]\n"
                  "Option \"statistics\" \"endofframe\" [1]\nHider \"hidden\" \"jitter\" [0] \"depthfilter\" \"midpoint\"\n"
                  "Imager \"background\" \"color\" [0.2 0.4 0.6]\nWorldBegin\n"
                  "Attribute \"displacementbound\" \"sphere\" [0.1] \"coordinatesystem\" \"object\"\nWorldEnd\n",
                  "reyes.rib");
    std::fclose(mem);
    const std::string err(buf, len);
    std::free(buf);
    EXPECT_EQ(err, "");
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].options.background, V3f(0.2f, 0.4f, 0.6f));
    EXPECT_EQ(frames[0].options.jitter, 0);
}

// What a scene can touch (issue 18 item 5, docs/cli.md): reads only under the
// scene's folder, the shader library and --allow-path folders, whatever "..",
// symbolic links or its own search paths say; writes only below the current
// folder or into allowed folders.
TEST(Confinement, ReadsAndWritesStayInsideTheRoots) {
    const std::string dir = tempDir("confine");
    fs::create_directories(dir + "/scene");
    const std::string outside = fs::path(dir).string() + "/secret";
    fs::create_directories(outside);
    writeFile(outside + "/part.rib", "Sphere 1 -1 1 360\n");
    fs::remove(dir + "/scene/link");
    fs::create_directory_symlink(outside, dir + "/scene/link");
    writeFile(dir + "/scene/link.rib", "WorldBegin\nReadArchive \"link/part.rib\"\nWorldEnd\n");
    writeFile(dir + "/scene/path.rib", "Option \"searchpath\" \"string archive\" [\"" + outside +
                                           ":&\"]\nWorldBegin\nReadArchive \"part.rib\"\nWorldEnd\n");
    auto run = [&](const std::string& file, const std::vector<std::string>& allow) {
        BuilderOptions o;
        o.extraRoots = allow;
        std::vector<SceneDesc> frames;
        return errorOf([&] {
            SceneBuilder sb([&](SceneDesc&& f) { frames.push_back(std::move(f)); }, o);
            sb.parseFile(dir + "/scene/" + file);
        });
    };
    // A symbolic link inside the scene's folder does not lead out of it.
    EXPECT_EQ(run("link.rib", {}), dir + "/scene/link.rib:2:1: error: ReadArchive: 'link/part.rib' is outside the "
                                         "folders this scene may read (its own folder, the shader library and "
                                         "--allow-path folders); pass --allow-path with its folder to allow it");
    // The scene's own search path is ignored (a warning), so the archive is not found.
    EXPECT_EQ(run("path.rib", {}), dir + "/scene/path.rib:3:1: error: ReadArchive: cannot find 'part.rib'");
    // Allowed on the command line, both read.
    EXPECT_EQ(run("link.rib", {outside}), "<no error>");
    EXPECT_EQ(run("path.rib", {outside}), "<no error>");

    PathRoots allowed;
    allowed.add(fs::current_path().string());
    EXPECT_EQ(whyWriteRefused("out/frame.exr", allowed), "");
    EXPECT_EQ(whyWriteRefused("out/../frame.exr", allowed), "");
    EXPECT_EQ(whyWriteRefused("../frame.exr", allowed), "leads out of the current folder");
    EXPECT_NE(whyWriteRefused(outside + "/frame.exr", allowed), "");
    allowed.add(outside);
    EXPECT_EQ(whyWriteRefused(outside + "/frame.exr", allowed), "");
    EXPECT_EQ(whyWriteRefused(fs::current_path().string() + "/frame.exr", allowed), "");
}

// Blobby (issue 17 item 3): a lone ellipsoid blob is a sphere of half its matrix's
// radius; two blend into one surface; leaf primitive variables blend by field;
// malformed programs are errors at the request.
TEST(Blobby, SphereBlendAndErrors) {
    auto world = [](const std::string& body) {
        return "Format 200 200 1\nProjection \"perspective\" \"fov\" [40]\nTranslate 0 0 10\nWorldBegin\n" + body +
               "\nWorldEnd\n";
    };
    const std::string one = "Blobby 1 [1001 0] [3 0 0 0 0 3 0 0 0 0 3 0 0.5 0.25 0 1] [\"\"]";
    const SceneDesc s = buildScene(world(one));
    ASSERT_EQ(s.meshes.size(), 1u);
    const Mesh& m = s.meshes[0];
    ASSERT_GT(m.triangleCount(), 500u);
    ASSERT_EQ(m.N.size(), m.P.size());
    float rmin = 1e9f, rmax = 0;
    for (size_t i = 0; i < m.P.size(); ++i) {
        const V3f d = m.P[i] - V3f(0.5f, 0.25f, 0);
        rmin = std::min(rmin, d.length()), rmax = std::max(rmax, d.length());
        // Normals point out of the blob.
        EXPECT_GT(m.N[i].dot(d.normalized()), 0.99f);
    }
    EXPECT_NEAR(rmin, 1.5f, 0.02f);
    EXPECT_NEAR(rmax, 1.5f, 0.02f);
    // Every triangle faces out (its winding agrees with N).
    for (size_t t = 0; t < m.triangleCount(); ++t) {
        const V3f a = m.P[m.indices[3 * t]], b = m.P[m.indices[3 * t + 1]], c = m.P[m.indices[3 * t + 2]];
        EXPECT_GT((b - a).cross(c - a).dot((a + b + c) / 3 - V3f(0.5f, 0.25f, 0)), 0.f);
    }

    // Two blobs 2.6 apart: added, one surface over the gap (its waist on the
    // midplane); multiplied, only the lens where both fields are strong.
    const std::string floats = "[3 0 0 0 0 3 0 0 0 0 3 0 -1.3 0 0 1  3 0 0 0 0 3 0 0 0 0 3 0 1.3 0 0 1] [\"\"]";
    auto waist = [&](const std::string& op) {
        const SceneDesc b = buildScene(world("Blobby 2 [1001 0 1001 16 " + op + " 2 0 1] " + floats +
                                             " \"vertex color Cs\" [1 0 0 0 0 1]"));
        if (b.meshes.empty()) return 0.f;
        float w = 0;
        for (const V3f& p : b.meshes[0].P)
            if (std::fabs(p.x) < 0.05f) w = std::max(w, std::hypot(p.y, p.z));
        return w;
    };
    // max: two spheres of 1.5 (their union) cut x = 0 in a circle of sqrt(1.5^2 - 1.3^2);
    // add: the fields sum, so a fillet fills the crease.
    EXPECT_NEAR(waist("2"), std::sqrt(1.5f * 1.5f - 1.3f * 1.3f), 0.1f);  // (the crease within half a cell)
    EXPECT_GT(waist("0"), waist("2") + 0.15f);
    const SceneDesc added = buildScene(world("Blobby 2 [1001 0 1001 16 0 2 0 1] " + floats +
                                             " \"vertex color Cs\" [1 0 0 0 0 1]"));
    const Primvar* cs = added.meshes.at(0).findPrimvar("Cs");
    ASSERT_NE(cs, nullptr);
    // The leftmost vertex is red, the rightmost blue, the waist a blend.
    size_t left = 0, right = 0;
    const auto& P = added.meshes[0].P;
    for (size_t i = 0; i < P.size(); ++i) {
        if (P[i].x < P[left].x) left = i;
        if (P[i].x > P[right].x) right = i;
    }
    EXPECT_GT(cs->data[3 * left], 0.99f);
    EXPECT_GT(cs->data[3 * right + 2], 0.99f);

    auto err = [&](const std::string& blob) { return errorOf([&] { buildScene(world(blob)); }); };
    EXPECT_EQ(err("Blobby 1 [1001 0 0 2 0 3] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"]"),
              "test.rib:5:1: error: Blobby: instruction 1 uses the value of instruction 3; an operator may only "
              "combine earlier instructions");
    EXPECT_EQ(err("Blobby 1 [1001 4] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"]"),
              "test.rib:5:1: error: Blobby: an ellipsoid's matrix reads floats 4..19, but there are 16");
    EXPECT_EQ(err("Blobby 2 [1001 0] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"]"),
              "test.rib:5:1: error: Blobby: nleaf is 2, but the code has 1 leaves");
    EXPECT_EQ(err("Blobby 1 [1001 0 77 1] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"]"),
              "test.rib:5:1: error: Blobby: unknown opcode 77 at entry 2 (leaves 1000-1003, operators 0-7)");
    EXPECT_EQ(err("Blobby 1 [1001 0 0 9 0] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"]"),
              "test.rib:5:1: error: Blobby: an operator at entry 2 combines 9 values, more than the code array holds");
    EXPECT_EQ(err("Blobby 1 [1001 0] [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1] [\"\"] \"vertex color Cs\" [1 0 0 1 0 0]"),
              "test.rib:5:58: error: Blobby: \"Cs\" needs 3 values (one per leaf), got 6");
}

namespace {

// RIB arrays of the rational quadratic unit circle (nine points, weights 1 and sqrt(1/2)).
struct RationalCircle {
    std::vector<double> x, y, w;
    RationalCircle() {
        const double r = std::sqrt(0.5);
        const double px[9] = {1, 1, 0, -1, -1, -1, 0, 1, 1}, py[9] = {0, 1, 1, 1, 0, -1, -1, -1, 0};
        for (int i = 0; i < 9; ++i) x.push_back(px[i]), y.push_back(py[i]), w.push_back(i % 2 ? r : 1);
    }
    static std::string knots() { return "[0 0 0 0.25 0.25 0.5 0.5 0.75 0.75 1 1 1]"; }
};

std::string ribArray(const std::vector<double>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%s%.9g", i ? " " : "", v[i]);
        s += buf;
    }
    return s + "]";
}

// A TrimCurve of one circle loop about (cu, cv) of radius r in parameter space.
std::string circleTrim(double cu, double cv, double r) {
    RationalCircle c;
    std::vector<double> u, v;
    for (size_t i = 0; i < 9; ++i) u.push_back((cu + r * c.x[i]) * c.w[i]), v.push_back((cv + r * c.y[i]) * c.w[i]);
    return "TrimCurve [1] [3] " + RationalCircle::knots() + " [0] [1] [9] " + ribArray(u) + " " + ribArray(v) + " " +
           ribArray(c.w) + "\n";
}

}  // namespace

// The basis functions of a non-uniform knot vector sum to one, their derivatives to
// zero, and the derivatives match finite differences.
TEST(NuPatch, BasisFunctions) {
    const std::vector<double> k = {0, 0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1, 1};  // 7 points, order 4
    for (double t = 0; t <= 1.0; t += 0.013) {
        const int span = findKnotSpan(7, 4, t, k);
        ASSERT_GE(span, 3);
        ASSERT_LE(span, 6);
        ASSERT_LE(k[size_t(span)], t);
        double N[4], dN[4], sum = 0, dsum = 0;
        bsplineBasis(span, t, 4, k, N, dN);
        for (int i = 0; i < 4; ++i) {
            sum += N[i], dsum += dN[i];
            EXPECT_GE(N[i], -1e-12);
        }
        EXPECT_NEAR(sum, 1, 1e-12);
        EXPECT_NEAR(dsum, 0, 1e-9);
        const double h = 1e-6;
        if (t > 0.01 && t < 0.99 && std::fabs(t - 0.3) > 0.01 && std::fabs(t - 0.7) > 0.01) {
            double a[4], b[4];
            bsplineBasis(span, t - h, 4, k, a, nullptr);
            bsplineBasis(span, t + h, 4, k, b, nullptr);
            for (int i = 0; i < 4; ++i) EXPECT_NEAR(dN[i], (b[i] - a[i]) / (2 * h), 1e-4) << t;
        }
    }
    EXPECT_EQ(findKnotSpan(7, 4, 1.0, k), 6);  // the end belongs to the last nonempty span
}

// A rational NuPatch sphere (a quadratic circle swept by a quadratic half circle)
// lies on the unit sphere exactly, with outward normals and knot-valued u, v.
TEST(NuPatch, RationalSphereIsExact) {
    RationalCircle c;
    const double r = std::sqrt(0.5);
    const double hr[5] = {0, 1, 1, 1, 0}, hz[5] = {-1, -1, 0, 1, 1}, hw[5] = {1, r, 1, r, 1};
    std::vector<double> pw;
    for (int j = 0; j < 5; ++j)
        for (int i = 0; i < 9; ++i) {
            const double w = c.w[size_t(i)] * hw[j];
            pw.insert(pw.end(), {c.x[size_t(i)] * hr[j] * w, c.y[size_t(i)] * hr[j] * w, hz[j] * w, w});
        }
    const std::string patch = "NuPatch 9 3 " + RationalCircle::knots() + " 0 1 5 3 [0 0 0 0.5 0.5 1 1 1] 0 1 \"Pw\" " +
                              ribArray(pw);
    const SceneDesc s = buildScene(world(patch));
    ASSERT_EQ(s.meshes.size(), 1u);
    const Mesh& m = s.meshes[0];
    ASSERT_GT(m.triangleCount(), 200u);
    EXPECT_TRUE(m.trim == nullptr);
    for (size_t i = 0; i < m.P.size(); ++i) {
        ASSERT_NEAR(m.P[i].length(), 1.f, 2e-6f);
        if (std::fabs(m.P[i].z) < 0.999f) {
            ASSERT_GT(m.N[i].dot(m.P[i]), 0.9999f) << i;
        }
        ASSERT_GE(m.uv[i].x, 0.f);
        ASSERT_LE(m.uv[i].y, 1.f);
    }
    // The area of the triangles approaches 4 pi from below.
    EXPECT_NEAR(meshArea(m), 4 * M_PI, 0.01 * 4 * M_PI);
    EXPECT_LT(meshArea(m), 4 * M_PI);

    // Primitive variables in RenderMan's counts: 9 x 5 vertex, (7 + 1) x (3 + 1) varying.
    const SceneDesc v = buildScene(world(patch + " \"vertex float height\" " + ribArray(std::vector<double>(45, 2.5)) +
                                         " \"uniform float seg\" " + ribArray(std::vector<double>(21, 1)) +
                                         " \"varying float ramp\" " + ribArray(std::vector<double>(32, 0.5))));
    const Primvar* h = v.meshes.at(0).findPrimvar("height");
    ASSERT_NE(h, nullptr);
    for (float x : h->data) ASSERT_NEAR(x, 2.5f, 1e-5f);
    EXPECT_EQ(errorOf([&] { buildScene(world(patch + " \"varying float ramp\" [1 2 3]")); }),
              "test.rib:2:" + std::to_string(patch.size() + 2) +
                  ": error: NuPatch: \"ramp\" (varying) needs 32 values of 1 floats, got 3");
}

// A trim loop cuts a patch exactly at the ray hits: a circle of radius 0.4 in
// parameter space keeps pi 0.4^2 of a frame-filling square, "outside" the rest,
// and a square loop with a square hole 0.8^2 - 0.2^2.
TEST(NuPatch, TrimCurvesCutThePatchAtTheHits) {
    auto coverage = [](const std::string& trim) {
        const std::string rib = "Format 200 200 1\nPixelSamples 4 4\nPixelFilter \"box\" 1 1\n"
                                "Projection \"orthographic\"\nScreenWindow -2 2 -2 2\nTranslate 0 0 5\nWorldBegin\n" +
                                trim +
                                "NuPatch 2 2 [0 0 1 1] 0 1 2 2 [0 0 1 1] 0 1 \"P\" [-2 -2 0  2 -2 0  -2 2 0  2 2 0]\n"
                                "WorldEnd\n";
        auto img = inkray::testing::renderRib(rib);
        double a = 0;
        for (int y = 0; y < 200; ++y)
            for (int x = 0; x < 200; ++x) a += inkray::testing::channel(img[0], x, y, "A");
        return a / (200.0 * 200.0);
    };
    EXPECT_NEAR(coverage(""), 1.0, 1e-6);
    EXPECT_NEAR(coverage(circleTrim(0.5, 0.5, 0.4)), M_PI * 0.16, 0.002);
    EXPECT_NEAR(coverage("Attribute \"trimcurve\" \"sense\" \"outside\"\n" + circleTrim(0.5, 0.5, 0.4)),
                1 - M_PI * 0.16, 0.002);
    EXPECT_NEAR(coverage("TrimCurve [1 1] [2 2] [0 0 1 2 3 4 4  0 0 1 2 3 4 4] [0 0] [4 4] [5 5] "
                         "[0.1 0.9 0.9 0.1 0.1  0.4 0.4 0.6 0.6 0.4] [0.1 0.1 0.9 0.9 0.1  0.4 0.6 0.6 0.4 0.4] "
                         "[1 1 1 1 1 1 1 1 1 1]\n"),
                0.64 - 0.04, 0.002);
    // A trim loop belongs to its attribute block.
    EXPECT_NEAR(coverage("AttributeBegin\n" + circleTrim(0.5, 0.5, 0.4) + "AttributeEnd\n"), 1.0, 1e-6);

    // Triangles wholly outside the loop are left out; only those near it are tested.
    const SceneDesc s = buildScene("Format 200 200 1\nProjection \"orthographic\"\nScreenWindow -2 2 -2 2\n"
                                   "Translate 0 0 5\n" +
                                   world(circleTrim(0.5, 0.5, 0.2) +
                                         "NuPatch 2 2 [0 0 1 1] 0 1 2 2 [0 0 1 1] 0 1 \"P\" [-2 -2 0  2 -2 0  -2 2 0  2 2 0]"));
    ASSERT_EQ(s.meshes.size(), 1u);
    ASSERT_TRUE(s.meshes[0].trim != nullptr);
    EXPECT_EQ(s.meshes[0].trimTested.size(), s.meshes[0].triangleCount());
}

TEST(NuPatch, BadInputIsAnError) {
    auto err = [&](const std::string& body) { return errorOf([&] { buildScene(world(body)); }); };
    const std::string P = " \"P\" [0 0 0 1 0 0 0 1 0 1 1 0]";
    EXPECT_EQ(err("NuPatch 2 2 [0 0 1] 0 1 2 2 [0 0 1 1] 0 1" + P),
              "test.rib:2:1: error: NuPatch (u): needs 4 knots (control points + order), got 3");
    EXPECT_EQ(err("NuPatch 2 2 [0 0 1 1] 0 1 2 2 [0 1 0 1] 0 1" + P),
              "test.rib:2:1: error: NuPatch (v): knots must not decrease (knot 2 is 0 after 1)");
    EXPECT_EQ(err("NuPatch 2 3 [0 0 0 1 1] 0 1 2 2 [0 0 1 1] 0 1" + P),
              "test.rib:2:1: error: NuPatch (u): 2 control points are too few for order 3");
    EXPECT_EQ(err("NuPatch 2 2 [0 0 1 1] 2 3 2 2 [0 0 1 1] 0 1" + P),
              "test.rib:2:1: error: NuPatch: [2, 3] lies outside the u knots' range [0, 1]");
    EXPECT_EQ(err("NuPatch 2 2 [0 0 1 1] 0 1 2 2 [0 0 1 1] 0 1 \"Pw\" [0 0 0 1  1 0 0 1  0 1 0 0  1 1 0 1]"),
              "test.rib:2:1: error: NuPatch: control point 2 has weight 0 (weights must be positive)");
    EXPECT_EQ(err("NuPatch 2 2 [0 0 1 1] 0 1 2 2 [0 0 1 1] 0 1"),
              "test.rib:2:1: error: NuPatch: requires a \"P\" or \"Pw\" parameter");
    EXPECT_EQ(err("TrimCurve [1] [2] [0 0 1 1] [0] [1] [2] [0 1] [0 1] [1]"),
              "test.rib:2:1: error: TrimCurve: needs 2 w values (one per control point), got 1");
    EXPECT_EQ(err("TrimCurve [1] [1] [0 0 1] [0] [1] [2] [0 1] [0 1] [1 1]"),
              "test.rib:2:1: error: TrimCurve: curve 0: order 1 is out of range (2 to 16)");
    EXPECT_EQ(err("TrimCurve [2] [2] [0 0 1 1] [0] [1] [2] [0 1] [0 1] [1 1]"),
              "test.rib:2:1: error: TrimCurve: needs 2 orders (one per curve), got 1");
}

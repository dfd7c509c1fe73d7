// Object-space strokes: the curvature field against surfaces whose curvatures are
// known (sphere, cylinder, torus).
#include <gtest/gtest.h>

#include "util/arena.h"
#include "util/spin_team.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "strokes/curvature.h"
#include "strokes/field.h"
#include "strokes/line_cache.h"
#include "strokes/streamlines.h"
#include "scene/mesh_io.h"

using namespace inkray;

namespace {

struct TestMesh {
    std::vector<V3f> P, N;
    std::vector<uint32_t> indices;
};

// A grid of (nu + 1) x (nv + 1) vertices mapped by f(s, t), with normals g(s, t);
// `wrapU` joins the seam in u.
template <class F, class G>
TestMesh grid(int nu, int nv, bool wrapU, F f, G g) {
    TestMesh m;
    const int cols = wrapU ? nu : nu + 1;
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i < cols; ++i) {
            const float s = float(i) / float(nu), t = float(j) / float(nv);
            m.P.push_back(f(s, t));
            m.N.push_back(g(s, t));
        }
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const uint32_t a = uint32_t(j * cols + i), b = uint32_t(j * cols + (i + 1) % cols);
            const uint32_t c = uint32_t((j + 1) * cols + (i + 1) % cols), d = uint32_t((j + 1) * cols + i);
            m.indices.insert(m.indices.end(), {a, b, c, a, c, d});
        }
    return m;
}

// A sphere of radius r, latitudes from pi*lo to pi*(lo + span) (open at the poles).
TestMesh sphereMesh(int nu, int nv, float r, float lo, float span) {
    const float pi = float(M_PI);
    auto unit = [=](float s, float t) {
        const float th = 2 * pi * s, ph = pi * (lo + span * t);
        return V3f(std::sin(ph) * std::cos(th), std::sin(ph) * std::sin(th), std::cos(ph));
    };
    return grid(nu, nv, true, [&](float s, float t) { return unit(s, t) * r; }, unit);
}

// A cylinder of radius r around z, from 0 to `height`, open at the ends.
TestMesh cylinderMesh(int nu, int nv, float r, float height) {
    const float pi = float(M_PI);
    return grid(nu, nv, true, [&](float s, float t) { return V3f(r * std::cos(2 * pi * s), r * std::sin(2 * pi * s), height * t); },
                [&](float s, float) { return V3f(std::cos(2 * pi * s), std::sin(2 * pi * s), 0); });
}

// A torus: tube radius a around a circle of radius R in the xy plane. Its last
// row repeats the first (not welded).
TestMesh torusMesh(int nu, int nv, float R, float a) {
    const float pi = float(M_PI);
    return grid(nu, nv, true,
                [&](float s, float t) {
                    const float u = 2 * pi * s, v = 2 * pi * t;
                    return V3f((R + a * std::cos(v)) * std::cos(u), (R + a * std::cos(v)) * std::sin(u), a * std::sin(v));
                },
                [&](float s, float t) {
                    const float u = 2 * pi * s, v = 2 * pi * t;
                    return V3f(std::cos(v) * std::cos(u), std::cos(v) * std::sin(u), std::sin(v));
                });
}

}  // namespace

TEST(Curvature, SphereIsUmbilic) {
    const float r = 2;
    auto m = sphereMesh(64, 32, r, 0.05f, 0.9f);
    auto c = strokes::vertexCurvatures(m.P, m.indices, m.N);
    int checked = 0;
    for (size_t i = 0; i < c.size(); ++i) {
        const float z = m.P[i].z / r;
        if (std::fabs(z) > 0.9f) continue;  // away from the open ends
        EXPECT_NEAR(c[i].k1, 1 / r, 0.02f) << i;
        EXPECT_NEAR(c[i].k2, 1 / r, 0.02f) << i;
        ++checked;
    }
    EXPECT_GT(checked, 1000);
}

TEST(Curvature, CylinderBendsAroundItsAxis) {
    const float r = 0.5f;
    auto m = cylinderMesh(48, 16, r, 3);
    auto c = strokes::vertexCurvatures(m.P, m.indices, m.N);
    double angleSum = 0;
    int n = 0;
    for (size_t i = 0; i < c.size(); ++i) {
        if (m.P[i].z < 0.3f || m.P[i].z > 2.7f) continue;  // the open ends
        EXPECT_NEAR(c[i].k1, 1 / r, 0.03f);
        EXPECT_NEAR(c[i].k2, 0, 0.03f);
        // The direction of larger curvature goes around: perpendicular to the axis.
        angleSum += std::asin(std::min(1.f, std::fabs(c[i].d1.z))) * 180 / M_PI;
        ++n;
    }
    ASSERT_GT(n, 100);
    EXPECT_LT(angleSum / n, 2.0) << "mean angle between the k1 direction and the circumference";
}

TEST(Curvature, TorusMatchesItsFormula) {
    // Tube radius a around a circle of radius R: k across the tube is 1/a; along it
    // cos(v) / (R + a cos(v)).
    const float R = 2, a = 0.5f, pi = float(M_PI);
    auto m = torusMesh(160, 48, R, a);
    // The grid repeats row 0 as the last row (not welded): skip those rows.
    auto c = strokes::vertexCurvatures(m.P, m.indices, m.N);
    int n = 0;
    for (size_t i = 0; i < c.size(); ++i) {
        const size_t row = i / 160;
        if (row < 2 || row > 46) continue;
        const float v = 2 * pi * float(row) / 48;
        const float along = std::cos(v) / (R + a * std::cos(v));
        const float hi = std::max(1 / a, along), lo = std::min(1 / a, along);
        EXPECT_NEAR(c[i].k1, hi, 0.05f) << row;
        EXPECT_NEAR(c[i].k2, lo, 0.05f) << row;
        ++n;
    }
    EXPECT_GT(n, 5000);
}

TEST(Curvature, DegenerateFacesAndLooseVerticesDoNotBreakIt) {
    std::vector<V3f> P = {V3f(0, 0, 0), V3f(1, 0, 0), V3f(0, 1, 0), V3f(2, 2, 2), V3f(0, 0, 0)};
    std::vector<uint32_t> idx = {0, 1, 2, 0, 0, 1, 4, 0, 1};  // one triangle, two degenerate ones
    auto c = strokes::vertexCurvatures(P, idx);
    ASSERT_EQ(c.size(), 5u);
    for (const auto& v : c) {
        EXPECT_TRUE(std::isfinite(v.k1) && std::isfinite(v.k2));
        EXPECT_NEAR(v.d1.length(), 1, 1e-4);
    }
    EXPECT_EQ(c[0].k1, 0.f);  // a flat triangle
}

namespace {

// How well neighbouring vertices' lines agree: the mean |cos| of the angle between
// them over the mesh edges (1: parallel everywhere).
double smoothness(const strokes::DirectionField& f, const std::vector<uint32_t>& idx) {
    double sum = 0;
    int n = 0;
    for (size_t t = 0; t + 2 < idx.size(); t += 3)
        for (int k = 0; k < 3; ++k) {
            const V3f a = f.direction[idx[t + size_t(k)]], b = f.direction[idx[t + size_t((k + 1) % 3)]];
            sum += std::fabs(a.dot(b)), ++n;
        }
    return sum / n;
}

}  // namespace

TEST(DirectionField, CylinderKeepsItsCurvatureDirections) {
    const float r = 0.5f;
    auto m = cylinderMesh(48, 16, r, 3);
    auto f = strokes::curvatureField(m.P, m.indices, m.N);
    double angle = 0;
    int n = 0, kept = 0;
    for (size_t i = 0; i < m.P.size(); ++i) {
        if (m.P[i].z < 0.3f || m.P[i].z > 2.7f) continue;
        angle += std::asin(std::min(1.f, std::fabs(f.direction[i].z))) * 180 / M_PI;
        kept += f.kept[i];
        ++n;
    }
    EXPECT_LT(angle / n, 2.0);   // lines go around the circumference
    EXPECT_GT(kept, n * 9 / 10);  // homogeneous: kept as measured
}

TEST(DirectionField, UmbilicAndFlatRegionsComeOutSmooth) {
    // A sphere: every direction is principal, the raw field is noise.
    auto sphere = sphereMesh(48, 24, 1, 0.1f, 0.8f);
    auto fs = strokes::curvatureField(sphere.P, sphere.indices, sphere.N);
    EXPECT_GT(smoothness(fs, sphere.indices), 0.97);
    // A plane: no curvature at all.
    auto plane = grid(20, 20, false, [](float s, float t) { return V3f(s * 2, t * 2, 0); },
                      [](float, float) { return V3f(0, 0, 1); });
    auto fp = strokes::curvatureField(plane.P, plane.indices, plane.N);
    EXPECT_GT(smoothness(fp, plane.indices), 0.999);
    for (const V3f& d : fp.direction) EXPECT_NEAR(d.z, 0, 1e-4);  // tangent
}

TEST(DirectionField, InterpolationAlignsLineSigns) {
    strokes::DirectionField f;
    f.direction = {V3f(1, 0, 0), V3f(-1, 0.1f, 0), V3f(-1, -0.1f, 0)};
    const std::vector<uint32_t> idx = {0, 1, 2};
    const V3f d = strokes::fieldAt(f, idx, 0, 1.f / 3, 1.f / 3);
    EXPECT_GT(d.x, 0.99f);  // not cancelled out by the flipped corners
}

namespace {

// For every line sample, the distance to the nearest sample of another line.
std::vector<float> nearestOtherLine(const std::vector<strokes::Streamline>& lines) {
    std::vector<float> out;
    for (size_t a = 0; a < lines.size(); ++a)
        for (const V3f& p : lines[a].points) {
            float best = 1e30f;
            for (size_t b = 0; b < lines.size(); ++b) {
                if (b == a) continue;
                for (const V3f& q : lines[b].points) best = std::min(best, (p - q).length());
            }
            out.push_back(best);
        }
    return out;
}

}  // namespace

// The arena behind the tracer's grid: many vectors growing side by side keep their
// values, allocations keep their alignment, one larger than a block gets a block of
// its own, and a second arena (given the first one's kept blocks) works the same.
TEST(Arena, VectorsGrowSideBySide) {
    for (int round = 0; round < 2; ++round) {
        MonotonicArena arena;
        std::vector<std::vector<double, ArenaAllocator<double>>> cells;
        for (int c = 0; c < 500; ++c) cells.emplace_back(ArenaAllocator<double>(&arena));
        for (int k = 0; k < 400; ++k)
            for (int c = 0; c < 500; ++c) cells[size_t(c)].push_back(c * 1000.0 + k);
        for (int c = 0; c < 500; ++c) {
            ASSERT_EQ(cells[size_t(c)].size(), 400u);
            EXPECT_EQ(reinterpret_cast<uintptr_t>(cells[size_t(c)].data()) % alignof(double), 0u);
            for (int k = 0; k < 400; ++k) ASSERT_EQ(cells[size_t(c)][size_t(k)], c * 1000.0 + k);
        }
        std::vector<char, ArenaAllocator<char>> big{ArenaAllocator<char>(&arena)};
        big.resize(size_t(9) << 20, 'x');  // more than a block
        EXPECT_EQ(big.front(), 'x');
        EXPECT_EQ(big.back(), 'x');
    }
}

TEST(Streamlines, TriangleNeighbours) {
    // Two triangles sharing an edge, a third hanging off one of them by a vertex only.
    const std::vector<uint32_t> idx = {0, 1, 2, 2, 1, 3, 3, 4, 5};
    auto nb = strokes::triangleNeighbors(idx);
    EXPECT_EQ(nb[1], 1);   // edge 1-2 of triangle 0
    EXPECT_EQ(nb[3], 0);   // edge 2-1 of triangle 1
    EXPECT_EQ(nb[0], -1);  // a boundary
    EXPECT_EQ(nb[6], -1);
    // Three triangles on one edge: non-manifold, no neighbours across it.
    auto fan = strokes::triangleNeighbors({0, 1, 2, 1, 0, 3, 0, 1, 4});
    EXPECT_EQ(fan[0], -1);
    EXPECT_EQ(fan[3], -1);
}

TEST(Streamlines, ConsistentOrientation) {
    const std::vector<uint32_t> good = {0, 1, 2, 2, 1, 3}, flipped = {0, 1, 2, 1, 2, 3};
    EXPECT_TRUE(strokes::consistentlyOriented(good, strokes::triangleNeighbors(good)));
    EXPECT_FALSE(strokes::consistentlyOriented(flipped, strokes::triangleNeighbors(flipped)));
    // The shuffled cube of ../shared is closed but not consistently oriented.
    const scene::Mesh cube = scene::loadMeshFile(std::string(INKRAY_SHARED_DIR) + "/models/cgal/cube-shuffled.obj");
    const auto nb = strokes::triangleNeighbors(cube.indices);
    EXPECT_TRUE(std::all_of(nb.begin(), nb.end(), [](int32_t t) { return t >= 0; }));
    EXPECT_FALSE(strokes::consistentlyOriented(cube.indices, nb));
}

TEST(Streamlines, CylinderLinesGoAround) {
    auto m = cylinderMesh(64, 32, 0.5f, 3);
    auto field = strokes::curvatureField(m.P, m.indices, m.N);
    strokes::StreamlineOptions o;
    o.spacing = 0.1f;
    auto lines = strokes::traceStreamlines(m.P, m.indices, field, o);
    ASSERT_GT(lines.size(), 10u);
    double angle = 0;
    int n = 0;
    for (const auto& l : lines)
        for (size_t k = 1; k < l.points.size(); ++k) {
            const V3f d = l.points[k] - l.points[k - 1];
            if (d.length() < 1e-6f) continue;
            angle += std::asin(std::min(1.f, std::fabs(d.normalized().z))) * 180 / M_PI;
            ++n;
        }
    EXPECT_LT(angle / n, 2.0) << "mean angle between the lines and the circumference";
    // Rings about 0.1 apart up the height of 3: close to 30 lines.
    EXPECT_GE(lines.size(), 20u);
    EXPECT_LE(lines.size(), 40u);
}

TEST(Streamlines, EvenSpacingOnASphereAndATorus) {
    auto sphere = sphereMesh(96, 48, 1, 0.02f, 0.96f);
    auto torus = torusMesh(128, 48, 1.2f, 0.45f);
    for (const TestMesh* m : {&sphere, &torus}) {
        auto field = strokes::curvatureField(m->P, m->indices, m->N);
        strokes::StreamlineOptions o;
        o.spacing = 0.12f;
        auto lines = strokes::traceStreamlines(m->P, m->indices, field, o);
        ASSERT_GT(lines.size(), 10u);
        auto d = nearestOtherLine(lines);
        int within = 0;
        float closest = 1e30f;
        for (float x : d) within += x >= 0.8f * o.spacing * 0.99f && x <= 1.6f * o.spacing, closest = std::min(closest, x);
        std::printf("%s: lines=%zu samples=%zu spacing_within=%.3f closest=%.3f\n", m == &sphere ? "sphere" : "torus", lines.size(),
                    d.size(), double(within) / double(d.size()), double(closest / o.spacing));
        EXPECT_GE(double(within) / double(d.size()), 0.95) << (m == &sphere ? "sphere" : "torus");
        // Lines never cross: every sample keeps its distance from the other lines.
        EXPECT_GT(closest, 0.5f * o.spacing);
    }
}

// Meshes with holes, non-manifold edges, degenerate faces and bad indices: finite
// results or no lines, never a crash.
TEST(Streamlines, AwkwardMeshesAreHandled) {
    auto m = cylinderMesh(32, 16, 1, 2);
    // A hole: drop a band of faces; a fan: three faces on one edge; degenerate faces.
    std::vector<uint32_t> idx;
    for (size_t f = 0; f < m.indices.size() / 3; ++f)
        if (f % 64 < 8 || f % 64 > 12) idx.insert(idx.end(), m.indices.begin() + long(3 * f), m.indices.begin() + long(3 * f + 3));
    m.P.push_back(V3f(5, 5, 5));
    const uint32_t extra = uint32_t(m.P.size() - 1);
    idx.insert(idx.end(), {0, 1, extra, 1, 0, extra, 2, 2, 3, 4, 4, 4});
    auto field = strokes::curvatureField(m.P, idx);
    for (const V3f& d : field.direction) ASSERT_TRUE(finite(d));
    strokes::StreamlineOptions o;
    o.spacing = 0.15f;
    auto lines = strokes::traceStreamlines(m.P, idx, field, o);
    EXPECT_GT(lines.size(), 0u);
    for (const auto& l : lines)
        for (const V3f& p : l.points) ASSERT_TRUE(finite(p));
    // Bad indices: no lines (and the field skips those faces).
    idx.push_back(999999), idx.push_back(0), idx.push_back(1);
    auto bad = strokes::curvatureField(m.P, idx);
    EXPECT_EQ(bad.direction.size(), m.P.size());
    EXPECT_TRUE(strokes::traceStreamlines(m.P, idx, bad, o).empty());
    o.spacing = 0;
    EXPECT_TRUE(strokes::traceStreamlines(m.P, m.indices, field, o).empty());
}

namespace {

// The nearest sample of another line among the first `count` lines, for each
// sample of the lines [from, count).
std::vector<float> nearestAmong(const std::vector<strokes::Streamline>& lines, size_t from, size_t count) {
    std::vector<float> out;
    for (size_t a = from; a < count; ++a)
        for (const V3f& p : lines[a].points) {
            float best = 1e30f;
            for (size_t b = 0; b < count; ++b) {
                if (b == a) continue;
                for (const V3f& q : lines[b].points) best = std::min(best, (p - q).length());
            }
            out.push_back(best);
        }
    return out;
}

bool sameLines(const strokes::LineSet& a, const strokes::LineSet& b, size_t count) {
    if (a.lines.size() < count || b.lines.size() < count) return false;
    for (size_t i = 0; i < count; ++i)
        if (a.lines[i].level != b.lines[i].level || a.lines[i].points != b.lines[i].points ||
            a.lines[i].triangles != b.lines[i].triangles)
            return false;
    return true;
}

}  // namespace

// Each level of a hierarchy is traced between the coarser lines at half their
// spacing: the lines of levels 0..m are an evenly spaced set at that level's
// spacing, and the coarser ones are left as they were.
TEST(StreamlineHierarchy, LevelsNestAndHalveTheSpacing) {
    strokes::LineMemory memory;  // a session's
    auto m = torusMesh(128, 48, 1.2f, 0.45f);
    strokes::StreamlineOptions o;
    o.spacing = 0.48f;
    o.unitCap = 0.12f;
    auto set = memory.lines(m.P, m.indices, m.N, {}, o, 3, "");
    ASSERT_EQ(set->levels, 3u);
    EXPECT_FLOAT_EQ(set->levelSpacing(2), 0.12f);
    size_t previousEnd = 0;
    for (uint32_t level = 0; level < 3; ++level) {
        const size_t end = set->levelEnd(level);
        ASSERT_GT(end, previousEnd) << "level " << level << " has lines";
        for (size_t i = previousEnd; i < end; ++i) ASSERT_EQ(set->lines[i].level, level);
        const float spacing = set->levelSpacing(level);
        const auto d = nearestAmong(set->lines, previousEnd, end);
        int within = 0;
        float closest = 1e30f;
        for (float x : d) within += x >= 0.8f * spacing * 0.99f && x <= 1.6f * spacing, closest = std::min(closest, x);
        std::printf("level %u: lines %zu..%zu spacing_within=%.3f closest=%.3f\n", level, previousEnd, end,
                    double(within) / double(d.size()), double(closest / spacing));
        // The new lines sit between the old ones, a spacing of their level away.
        EXPECT_GE(double(within) / double(d.size()), 0.9) << "level " << level;
        EXPECT_GT(closest, 0.5f * spacing) << "level " << level;
        previousEnd = end;
    }
    EXPECT_EQ(previousEnd, set->lines.size());
    // Gaps are per level, in that level's spacings: a level-0 line's gap among
    // levels 0..2 is mostly about one (its new neighbours), never over two.
    const auto& l0 = set->lines[0];
    float mean0 = 0, mean2 = 0;
    for (size_t k = 0; k < l0.points.size(); ++k) {
        EXPECT_LE(set->gap(0, 2, k), 2.f);
        mean0 += set->gap(0, 0, k), mean2 += set->gap(0, 2, k);
    }
    mean0 /= float(l0.points.size()), mean2 /= float(l0.points.size());
    EXPECT_GT(mean2, 0.6f);
    EXPECT_LT(mean2, 1.4f);
    EXPECT_GT(mean0, 0.f);
}

// More levels later (the camera came closer) are traced on top of the cached ones,
// in memory or from the disk cache, and give exactly the lines of a fresh trace.
TEST(StreamlineHierarchy, AddedLevelsMatchAFreshTrace) {
    auto m = torusMesh(96, 36, 1.2f, 0.45f);
    strokes::StreamlineOptions o;
    o.spacing = 0.6f;
    o.unitCap = 0.15f;
    strokes::LineMemory memory;
    const auto fresh = memory.lines(m.P, m.indices, m.N, {}, o, 3, "");
    memory.clear();
    const auto two = memory.lines(m.P, m.indices, m.N, {}, o, 2, "");
    EXPECT_EQ(two->levels, 2u);
    bool traced = false;
    const auto three = memory.lines(m.P, m.indices, m.N, {}, o, 3, "", &traced);
    EXPECT_TRUE(traced);
    EXPECT_EQ(three->lines.size(), fresh->lines.size());
    EXPECT_TRUE(sameLines(*three, *fresh, fresh->lines.size()));
    // Fewer levels than cached: the same hierarchy, nothing traced.
    EXPECT_EQ(memory.lines(m.P, m.indices, m.N, {}, o, 1, "", &traced), three);
    EXPECT_FALSE(traced);

    const std::string dir = ::testing::TempDir() + "/inkray_hierarchy_cache";
    std::filesystem::remove_all(dir);
    memory.clear();
    memory.lines(m.P, m.indices, m.N, {}, o, 2, dir);
    memory.clear();
    const auto extended = memory.lines(m.P, m.indices, m.N, {}, o, 3, dir, &traced);
    EXPECT_TRUE(traced);
    EXPECT_TRUE(sameLines(*extended, *fresh, fresh->lines.size()));
    memory.clear();
    const auto loaded = memory.lines(m.P, m.indices, m.N, {}, o, 3, dir, &traced);
    EXPECT_FALSE(traced);
    EXPECT_TRUE(loaded->fromCache);
    EXPECT_EQ(loaded->levels, 3u);
    EXPECT_TRUE(sameLines(*loaded, *fresh, fresh->lines.size()));
    for (size_t i = 0; i < fresh->lines.size(); ++i)
        for (size_t k = 0; k < fresh->lines[i].points.size(); ++k)
            ASSERT_EQ(loaded->gap(i, 2, k), fresh->gap(i, 2, k));
    std::filesystem::remove_all(dir);
    memory.clear();
}

// The in-memory line cache is bounded: past its budget of points the least
// recently used hierarchy goes (an animated deforming mesh makes a new key each
// frame), and the one just asked for always stays.
TEST(StreamlineHierarchy, MemoryCacheEvictsTheLeastRecentlyUsed) {
    auto m = torusMesh(64, 24, 1.2f, 0.45f);
    strokes::StreamlineOptions a, b;
    a.spacing = 0.6f, b.spacing = 0.5f;
    strokes::LineMemory memory;  // a session's
    bool traced = false;
    const auto first = memory.lines(m.P, m.indices, m.N, {}, a, 2, "", &traced);
    ASSERT_TRUE(traced);
    size_t points = 0;
    for (const auto& l : first->lines) points += l.points.size();
    EXPECT_EQ(memory.points(), points);
    // Room for about one set: the second evicts the first.
    memory.setBudget(points + points / 2);
    memory.lines(m.P, m.indices, m.N, {}, b, 2, "", &traced);
    EXPECT_TRUE(traced);
    EXPECT_LE(memory.points(), points + points / 2);
    memory.lines(m.P, m.indices, m.N, {}, b, 2, "", &traced);
    EXPECT_FALSE(traced) << "the most recent set stays";
    memory.lines(m.P, m.indices, m.N, {}, a, 2, "", &traced);
    EXPECT_TRUE(traced) << "the older set was evicted";
    // A budget under one set still keeps the set just asked for.
    memory.setBudget(1);
    EXPECT_GT(memory.points(), 0u);
    memory.lines(m.P, m.indices, m.N, {}, a, 2, "", &traced);
    EXPECT_FALSE(traced);
}

// The spin-barrier team: every member sees the others' writes after a barrier,
// whatever its size; one member where the pool is limited to one thread.
TEST(SpinTeam, BarriersOrderThePassesAndTheTeamFitsThePool) {
    std::vector<double> a(1000), b(1000, 0.0);
    for (size_t i = 0; i < a.size(); ++i) a[i] = double(i);
    util::SpinTeam team(2);
    team.run([&](int m) {
        int sense = 0;
        const auto [lo, hi] = team.share(a.size(), m);
        for (int pass = 0; pass < 50; ++pass) {
            for (size_t i = lo; i < hi; ++i) b[i] = a[(i + 1) % a.size()];  // reads the other member's part
            team.barrier(sense);
            for (size_t i = lo; i < hi; ++i) a[i] = b[i];
            team.barrier(sense);
        }
    });
    for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], double((i + 50) % a.size())) << i;
    EXPECT_GE(team.members(), 1);
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        EXPECT_EQ(util::SpinTeam::size(100, 2), 1);
    }
    EXPECT_EQ(util::SpinTeam::size(1, 2), 1);
}

// The field's smoothing and solve run in parallel with every sum in a fixed
// order: 1 and 2 threads give the same directions.
TEST(Field, SameBitsForOneAndTwoThreads) {
    const scene::Mesh bunny = scene::loadMeshFile(std::string(INKRAY_SHARED_DIR) + "/models/stanford-bunny.obj");
    strokes::FieldOptions fo;
    fo.smoothRadius = 0.01f, fo.flatCurvature = 1;
    strokes::DirectionField a, b;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        a = strokes::curvatureField(bunny.P, bunny.indices, bunny.N, fo);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        b = strokes::curvatureField(bunny.P, bunny.indices, bunny.N, fo);
    }
    EXPECT_EQ(a.direction, b.direction);
    EXPECT_EQ(a.kept, b.kept);
}

// The smoothing solves number the vertices along a space-filling curve (so two
// threads share few neighbours): the field does not depend on how the mesh
// numbers its vertices, up to rounding. A vertex order reversed and interleaved
// gives the same directions, each at its own vertex.
TEST(Field, VertexNumberingDoesNotChangeTheField) {
    const scene::Mesh bunny = scene::loadMeshFile(std::string(INKRAY_SHARED_DIR) + "/models/stanford-bunny.obj");
    strokes::FieldOptions fo;
    fo.smoothRadius = 0.01f, fo.flatCurvature = 1;
    const size_t nv = bunny.P.size();
    std::vector<uint32_t> to(nv);  // old vertex -> new number
    for (size_t i = 0; i < nv; ++i) to[i] = uint32_t(i % 2 ? i / 2 : nv - 1 - i / 2);
    std::vector<V3f> P(nv), N(bunny.N.size());
    for (size_t i = 0; i < nv; ++i) P[to[i]] = bunny.P[i];
    for (size_t i = 0; i < N.size(); ++i) N[to[i]] = bunny.N[i];
    std::vector<uint32_t> idx(bunny.indices.size());
    for (size_t k = 0; k < idx.size(); ++k) idx[k] = to[bunny.indices[k]];
    const auto a = strokes::curvatureField(bunny.P, bunny.indices, bunny.N, fo);
    const auto b = strokes::curvatureField(P, idx, N, fo);
    size_t off = 0;
    for (size_t i = 0; i < nv; ++i) off += std::fabs(a.direction[i].dot(b.direction[to[i]])) < 0.9999f;
    EXPECT_LE(off, nv / 1000);  // (a handful of near-singular vertices may turn)
    EXPECT_EQ(std::count(a.kept.begin(), a.kept.end(), 1), std::count(b.kept.begin(), b.kept.end(), 1));
}

// One layer's lines and their neighbour gaps (filled line by line in parallel)
// are the same bits on 1 and 2 threads.
TEST(StreamlineHierarchy, SameLinesAndGapsForOneAndTwoThreads) {
    auto m = torusMesh(96, 36, 1.2f, 0.45f);
    strokes::StreamlineOptions o;
    o.spacing = 0.6f;
    o.unitCap = 0.15f;
    std::shared_ptr<const strokes::LineSet> sets[2];
    for (int threads : {1, 2}) {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, size_t(threads));
        strokes::LineMemory memory;
        sets[threads - 1] = memory.lines(m.P, m.indices, m.N, {}, o, 3, "");
    }
    ASSERT_GT(sets[0]->lines.size(), 20u);
    ASSERT_EQ(sets[0]->lines.size(), sets[1]->lines.size());
    EXPECT_TRUE(sameLines(*sets[0], *sets[1], sets[0]->lines.size()));
    EXPECT_EQ(sets[0]->gaps, sets[1]->gaps);
}

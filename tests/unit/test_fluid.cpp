// Fluid-based hatching directions (strokes/fluid.h, issue 15): on a sphere and a
// torus with gravity along an axis the field is tangent, smooth, and early in
// the run gravity projected onto the tangent plane; triangle soups (duplicated
// vertices, flipped faces, several components) get a direction everywhere.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <cmath>

#include "scene/mesh_io.h"
#include "strokes/fluid.h"
#include "test_meshes.h"

using namespace inkray;
using namespace inkray::strokes;
using inkray::testing::Grid;
using inkray::testing::torus;
using inkray::testing::uvSphere;

namespace {

constexpr float kPiF = float(M_PI);

std::vector<V3f> vertexNormals(const Grid& g) {
    std::vector<V3f> n(g.P.size(), V3f(0, 0, 0));
    for (size_t t = 0; t < g.indices.size(); t += 3) {
        const V3f& a = g.P[g.indices[t]];
        const V3f f = (g.P[g.indices[t + 1]] - a).cross(g.P[g.indices[t + 2]] - a);
        for (int k = 0; k < 3; ++k) n[g.indices[t + k]] += f;
    }
    for (V3f& v : n) v = normalizedOr(v, V3f(0, 0, 1));
    return n;
}

float angleDeg(const V3f& a, const V3f& b) {  // between lines (d and -d alike)
    return std::acos(std::min(1.f, std::fabs(a.normalized().dot(b.normalized())))) * 180 / kPiF;
}

// The index of a vector field's singularities, face by face: the turning of the
// corners' directions (each moved into the face's plane) around the face, in
// whole turns. Away from singularities a face's turning is 0.
struct IndexCount {
    int sum = 0, singularFaces = 0;
};
IndexCount fieldIndex(const Grid& g, const DirectionField& f) {
    IndexCount c;
    for (size_t t = 0; t < g.indices.size(); t += 3) {
        const V3f& a = g.P[g.indices[t]];
        const V3f n = (g.P[g.indices[t + 1]] - a).cross(g.P[g.indices[t + 2]] - a).normalized();
        double turn = 0;
        for (int k = 0; k < 3; ++k) {
            V3f da = f.direction[g.indices[t + k]], db = f.direction[g.indices[t + (k + 1) % 3]];
            da -= n * da.dot(n), db -= n * db.dot(n);
            turn += std::atan2(double(n.dot(da.cross(db))), double(da.dot(db)));
        }
        const int w = int(std::lround(turn / (2 * M_PI)));
        c.sum += w, c.singularFaces += w != 0;
    }
    return c;
}

}  // namespace

TEST(Fluid, SphereAndTorusFieldsAreTangentSmoothAndFollowGravity) {
    for (int shape = 0; shape < 2; ++shape) {
        const Grid g = shape == 0 ? uvSphere(128, 64, 1) : torus(192, 64, 1, 0.35f);
        FluidOptions o;
        // Along an axis: the sphere's poles and four points of the torus's equators
        // are where it has no tangential part (the field's singularities).
        o.gravity = shape == 0 ? V3f(0, 0, -9.81f) : V3f(-9.81f, 0, 0);
        o.steps = 2;  // early in the run
        const DirectionField f = fluidField(g.P, g.indices, o);
        const std::vector<V3f> N = vertexNormals(g);
        size_t checked = 0, smooth = 0, edges = 0, followed = 0;
        for (size_t v = 0; v < g.P.size(); ++v) {
            const V3f& d = f.direction[v];
            ASSERT_TRUE(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z));
            EXPECT_LT(std::fabs(d.dot(f.normal[v])), 1e-3f) << v;
            // Gravity in the tangent plane, where it has one (away from the poles).
            const V3f gt = o.gravity - N[v] * o.gravity.dot(N[v]);
            if (gt.length() > 0.3f * o.gravity.length()) {
                ++checked;
                followed += angleDeg(d, gt) < 2;
            }
        }
        // Neighbours compared in one tangent plane (b's direction moved into a's:
        // the surface's own turning between them is not the field's), away from
        // the singularities (where the direction turns all the way round).
        auto regular = [&](uint32_t v) {
            return (o.gravity - N[v] * o.gravity.dot(N[v])).length() > 0.3f * o.gravity.length();
        };
        for (size_t t = 0; t < g.indices.size(); t += 3)
            for (int k = 0; k < 3; ++k) {
                const uint32_t a = g.indices[t + k], b = g.indices[t + (k + 1) % 3];
                if (!regular(a) || !regular(b)) continue;
                const V3f db = f.direction[b] - f.normal[a] * f.direction[b].dot(f.normal[a]);
                ++edges;
                smooth += angleDeg(f.direction[a], db) < 10;
            }
        EXPECT_GT(checked, g.P.size() / 2) << shape;
        EXPECT_GE(double(followed), 0.95 * double(checked)) << shape;
        EXPECT_GE(double(smooth), 0.95 * double(edges)) << shape;
    }
}

TEST(Fluid, SameBitsForOneAndTwoThreads) {
    const Grid g = torus(48, 16, 1, 0.35f);
    for (int steps : {2, 40}) {  // 40: the neighbour lists rebuilt on the way
        FluidOptions o;
        o.steps = steps;
        DirectionField a, b;
        {
            tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
            a = fluidField(g.P, g.indices, o);
        }
        {
            tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
            b = fluidField(g.P, g.indices, o);
        }
        EXPECT_EQ(a.direction, b.direction) << steps;
    }
}

TEST(Fluid, TriangleSoupsGetADirectionEverywhere) {
    for (const char* file : {"cgal/blobby-shuffled.obj", "cgal/blobby_3cc.obj", "cgal/elephant-with-holes.obj"}) {
        const scene::Mesh m = scene::loadMeshFile(std::string(INKRAY_SHARED_DIR) + "/models/" + file);
        const DirectionField f = fluidField(m.P, m.indices, {});
        std::vector<uint8_t> used(m.P.size(), 0);
        for (uint32_t i : m.indices) used[i] = 1;
        size_t bad = 0;
        for (size_t v = 0; v < m.P.size(); ++v)
            if (used[v] && !(std::fabs(f.direction[v].length() - 1) < 1e-3f)) ++bad;
        EXPECT_EQ(bad, 0u) << file;
    }
}

// Poincare-Hopf: the indices of the field's singularities sum to the surface's
// Euler characteristic (sphere 2: a source and a sink at the poles; torus 0: a
// source, a sink and two saddles on the equators), and there are no others.
TEST(Fluid, SingularitiesSumToTheEulerCharacteristic) {
    for (int shape = 0; shape < 2; ++shape) {
        const Grid g = shape == 0 ? uvSphere(128, 64, 1) : torus(192, 64, 1, 0.35f);
        FluidOptions o;
        o.gravity = shape == 0 ? V3f(0, 0, -9.81f) : V3f(-9.81f, 0, 0);
        const IndexCount c = fieldIndex(g, fluidField(g.P, g.indices, o));
        EXPECT_EQ(c.sum, shape == 0 ? 2 : 0) << shape;
        EXPECT_EQ(c.singularFaces, shape == 0 ? 2 : 4) << shape;
    }
}

// Long runs: the neighbour lists are rebuilt as the particles travel, and the
// field stays finite, tangent and on the surface.
TEST(Fluid, LongRunsStayOnTheSurface) {
    const Grid g = uvSphere(64, 32, 1);
    FluidOptions o;
    o.gravity = V3f(0, 0, -9.81f);
    o.steps = 120;
    const FluidParticles fp = runFluid(g.P, g.indices, o);
    float far = 0;
    for (const V3f& p : fp.position) far = std::max(far, std::fabs(p.length() - 1));
    EXPECT_LT(far, 0.01f);  // the facets' sag
    // They went somewhere: gravity pooled them towards the south pole.
    double meanZ = 0;
    for (const V3f& p : fp.position) meanZ += p.z;
    EXPECT_LT(meanZ / double(fp.position.size()), -0.01);
    const DirectionField f = fluidField(g.P, g.indices, o);
    for (size_t v = 0; v < g.P.size(); ++v) {
        ASSERT_NEAR(f.direction[v].length(), 1, 1e-3) << v;
        EXPECT_LT(std::fabs(f.direction[v].dot(f.normal[v])), 1e-3f) << v;
    }
}

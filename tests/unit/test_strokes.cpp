// Object-space strokes: the curvature field against surfaces whose curvatures are
// known (sphere, cylinder, torus).
#include <gtest/gtest.h>

#include <cmath>

#include "strokes/curvature.h"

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

}  // namespace

TEST(Curvature, SphereIsUmbilic) {
    const float r = 2;
    const float pi = float(M_PI);
    auto m = grid(64, 32, true,
                  [&](float s, float t) {
                      const float th = 2 * pi * s, ph = pi * (0.05f + 0.9f * t);
                      return V3f(std::sin(ph) * std::cos(th), std::sin(ph) * std::sin(th), std::cos(ph)) * r;
                  },
                  [&](float s, float t) {
                      const float th = 2 * pi * s, ph = pi * (0.05f + 0.9f * t);
                      return V3f(std::sin(ph) * std::cos(th), std::sin(ph) * std::sin(th), std::cos(ph));
                  });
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
    const float r = 0.5f, pi = float(M_PI);
    auto m = grid(48, 16, true, [&](float s, float t) { return V3f(r * std::cos(2 * pi * s), r * std::sin(2 * pi * s), 3 * t); },
                  [&](float s, float) { return V3f(std::cos(2 * pi * s), std::sin(2 * pi * s), 0); });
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
    auto m = grid(160, 48, true,
                  [&](float s, float t) {
                      const float u = 2 * pi * s, v = 2 * pi * t;
                      return V3f((R + a * std::cos(v)) * std::cos(u), (R + a * std::cos(v)) * std::sin(u), a * std::sin(v));
                  },
                  [&](float s, float t) {
                      const float u = 2 * pi * s, v = 2 * pi * t;
                      return V3f(std::cos(v) * std::cos(u), std::cos(v) * std::sin(u), std::sin(v));
                  });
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

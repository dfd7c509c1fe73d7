// Feature lines (strokes/contours.h): analytic cases with known answers.
#include <gtest/gtest.h>

#include <cmath>

#include "strokes/contours.h"

using namespace inkray;
using namespace inkray::strokes;

namespace {

// A UV sphere of radius r with its exact normals.
void uvSphere(float r, int rings, int segments, std::vector<V3f>& P, std::vector<V3f>& N, std::vector<uint32_t>& idx) {
    for (int i = 0; i <= rings; ++i)
        for (int j = 0; j < segments; ++j) {
            const float th = float(M_PI) * float(i) / float(rings), ph = 2 * float(M_PI) * float(j) / float(segments);
            const V3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
            P.push_back(n * r), N.push_back(n);
        }
    auto at = [&](int i, int j) { return uint32_t(i * segments + (j % segments)); };
    for (int i = 0; i < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            if (i > 0) idx.insert(idx.end(), {at(i, j), at(i + 1, j), at(i, j + 1)});
            if (i + 1 < rings) idx.insert(idx.end(), {at(i, j + 1), at(i + 1, j), at(i + 1, j + 1)});
        }
}

// A cube of side 2 centred on the origin, as triangles sharing its 8 corners.
void cube(std::vector<V3f>& P, std::vector<uint32_t>& idx) {
    P = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}};
    const uint32_t quads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
    for (const auto& q : quads) idx.insert(idx.end(), {q[0], q[1], q[2], q[0], q[2], q[3]});
}

float totalLength(const std::vector<Streamline>& lines) {
    float s = 0;
    for (const Streamline& l : lines)
        for (size_t k = 1; k < l.points.size(); ++k) s += (l.points[k] - l.points[k - 1]).length();
    return s;
}

}  // namespace

// Seen from an eye at distance D, a sphere's silhouette is the circle where the
// tangent cone touches it: radius r sqrt(1 - (r/D)^2) around the axis, at r^2/D
// from the centre towards the eye. One closed loop.
TEST(Contours, SphereSilhouetteIsTheTangentCircle) {
    std::vector<V3f> P, N;
    std::vector<uint32_t> idx;
    uvSphere(1, 90, 180, P, N, idx);
    const V3f eye(0.3f, -0.2f, 4);
    const float D = eye.length();
    const V3f axis = eye * (1 / D);
    const auto lines = smoothSilhouettes(P, idx, N, eye, true, V3f(0, 0, 1));
    ASSERT_EQ(lines.size(), 1u);
    const Streamline& l = lines[0];
    EXPECT_GT(l.points.size(), 100u);
    EXPECT_EQ(l.points.front(), l.points.back());  // closed
    const float radius = std::sqrt(1 - 1 / (D * D)), offset = 1 / D;
    for (const V3f& p : l.points) {
        const float along = p.dot(axis);
        EXPECT_NEAR(along, offset, 2e-3f);
        EXPECT_NEAR((p - axis * along).length(), radius, 2e-3f);
    }
    EXPECT_EQ(l.triangles.size(), l.points.size());
    // Orthographic: the great circle perpendicular to the view.
    const auto ortho = smoothSilhouettes(P, idx, N, V3f(0, 0, 0), false, V3f(0, 0, 1));
    ASSERT_EQ(ortho.size(), 1u);
    for (const V3f& p : ortho[0].points) EXPECT_NEAR(p.z, 0, 2e-3f);
}

// A cube's twelve edges are creases at 90 degrees (total length 24); at a crease
// angle above 90 there are none. Its faceted silhouette from a corner direction is
// the six edges of a hexagon (length 12).
TEST(Contours, CubeCreasesAndFacetSilhouette) {
    std::vector<V3f> P;
    std::vector<uint32_t> idx;
    cube(P, idx);
    FeatureOptions o;
    EXPECT_NEAR(totalLength(featureEdges(P, idx, o)), 24, 1e-4);
    o.creaseAngle = 95;
    EXPECT_TRUE(featureEdges(P, idx, o).empty());
    const auto sil = facetSilhouettes(P, idx, V3f(10, 11, 12), true, V3f(0, 0, 1));
    EXPECT_NEAR(totalLength(sil), 12, 1e-4);
    // A triangle soup's flipped face is compared as if it agreed: no false creases.
    std::swap(idx[1], idx[2]);  // flip the first triangle (coplanar with the second)
    o.creaseAngle = 30;
    EXPECT_NEAR(totalLength(featureEdges(P, idx, o)), 24, 1e-4);
}

// An open grid's border is its perimeter, one closed loop; with borders off, nothing.
TEST(Contours, BordersOfAnOpenSheet) {
    std::vector<V3f> P;
    std::vector<uint32_t> idx;
    const int n = 4;
    for (int y = 0; y <= n; ++y)
        for (int x = 0; x <= n; ++x) P.push_back(V3f(float(x), float(y), 0));
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            const uint32_t a = uint32_t(y * (n + 1) + x), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
            idx.insert(idx.end(), {a, b, d, a, d, c});
        }
    FeatureOptions o;
    const auto border = featureEdges(P, idx, o);
    ASSERT_EQ(border.size(), 1u);
    EXPECT_NEAR(totalLength(border), 16, 1e-4);
    EXPECT_EQ(border[0].points.front(), border[0].points.back());
    o.borders = false;
    EXPECT_TRUE(featureEdges(P, idx, o).empty());
    // Resampling keeps the shape and bounds the step.
    const Streamline r = resampled(border[0], 0.3f);
    EXPECT_NEAR(totalLength({r}), 16, 1e-4);
    for (size_t k = 1; k < r.points.size(); ++k) EXPECT_LE((r.points[k] - r.points[k - 1]).length(), 0.3f + 1e-5f);
}

// Perspective contouring (render/passes/contouring.h, issue 14): the emphasis
// rules' widths and spacings (value = s - d) within 1%, the silhouette's (s d),
// the function curves outside the ROIs, Chaikin reverse subdivision exact in
// double precision and smoothing a sketched stroke, the layer on a tube, and
// its bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "render/passes/contouring.h"
#include "strokes/sections.h"
#include "test_util.h"

using namespace inkray;
using namespace inkray::render;

namespace {

scene::ContouringRules noJitter() {
    scene::ContouringRules r;
    r.jitter = 0;
    return r;
}

// The lines on one side of the ROI, nearest the horizon first.
std::vector<ContourPlacement> side(const std::vector<ContourPlacement>& all, double centre, int sign) {
    std::vector<ContourPlacement> out;
    for (const ContourPlacement& c : all)
        if ((c.arc - centre) * sign > 1e-9) out.push_back(c);
    std::sort(out.begin(), out.end(), [&](const ContourPlacement& a, const ContourPlacement& b) {
        return std::fabs(a.arc - centre) < std::fabs(b.arc - centre);
    });
    return out;
}

}  // namespace

TEST(Contouring, RoiWidthsAndSpacingsFollowSMinusD) {
    const scene::ContouringRules r = noJitter();
    const double length = 10, spacing = 0.05, pixel = 0.01;
    const std::vector<RoiSpan> spans = roiSpans({RoiSpan{4, 6}}, length);
    const auto placed = contourPlacements(r, spans, length, spacing, pixel);
    const double c = 5, h = 1, s = r.scale * h;
    size_t checked = 0;
    for (int sign : {-1, 1}) {
        const auto lines = side(placed, c, sign);
        ASSERT_GT(lines.size(), 10u);
        double prevD = 0, prevW = r.horizonWidth;
        for (const ContourPlacement& l : lines) {
            const double d = std::fabs(l.arc - c);
            if (d > h) break;
            EXPECT_TRUE(l.inside);
            // Width: value = s - d, scaled to horizonwidth at the horizon, with d
            // where the line's near edge is (the paper's steps: the width first,
            // then half of it advanced to the line).
            const double dw = d - 0.5 * l.width * pixel;
            EXPECT_NEAR(l.width, r.horizonWidth * (s - dw) / s, 0.01 * r.horizonWidth * (s - dw) / s) << d;
            // Spacing between the two lines' edges, taken where the previous line ends.
            const double edge = prevD + 0.5 * prevW * pixel;
            const double gap = (d - 0.5 * l.width * pixel) - edge;
            const double want = r.horizonSpacing * spacing * (s - edge) / s;
            EXPECT_NEAR(gap, want, 0.01 * want) << d;
            prevD = d, prevW = l.width;
            ++checked;
        }
    }
    EXPECT_GE(checked, 20u);
}

TEST(Contouring, OutsideTheRoiTheFunctionCurvesRule) {
    scene::ContouringRules r = noJitter();
    r.spacingAfter = {0, 1, 1, 0.5f};  // halving towards the axis's end
    r.widthAfter = {0, 1, 0.5f, 2, 1, 2};
    const double length = 10, spacing = 0.05, pixel = 0.01;
    const std::vector<RoiSpan> spans = roiSpans({RoiSpan{2, 4}}, length);
    const auto placed = contourPlacements(r, spans, length, spacing, pixel);
    const double c = 3, h = 1, s = r.scale * h, extent = 10 - 4;
    const double borderWidth = r.horizonWidth * (s - h) / s, borderSpacing = r.horizonSpacing * spacing * (s - h) / s;
    const auto after = side(placed, c, 1);
    double prevD = 0, prevW = 0;
    size_t outside = 0;
    for (const ContourPlacement& l : after) {
        const double d = l.arc - c;
        if (prevW > 0 && d - h > 0.02) {
            EXPECT_FALSE(l.inside);
            const double edge = prevD + 0.5 * prevW * pixel;
            if (edge > h) {
                const double gap = (d - 0.5 * l.width * pixel) - edge;
                const double want = borderSpacing * functionCurve(r.spacingAfter, float((edge - h) / extent));
                EXPECT_NEAR(gap, want, 0.01 * want) << d;
                ++outside;
            }
            const double wWant = borderWidth * functionCurve(r.widthAfter, float((d - 0.5 * l.width * pixel - h) / extent));
            EXPECT_NEAR(l.width, wWant, 0.05 * wWant) << d;
        }
        prevD = d, prevW = l.width;
    }
    EXPECT_GT(outside, 20u);
    // The lines reach the axis's end and stop there; the other side stops at 0.
    EXPECT_LE(placed.back().arc, length);
    EXPECT_GT(placed.back().arc, length - 0.1);
    EXPECT_GE(placed.front().arc, 0);
    EXPECT_LT(placed.front().arc, 0.1);
}

TEST(Contouring, SilhouetteWidthFollowsSTimesD) {
    scene::ContouringRules r = noJitter();
    r.silhouette = 2;
    r.silhouetteBefore = {0, 1, 1, 3};
    const std::vector<RoiSpan> spans = roiSpans({RoiSpan{4, 6}}, 10);
    for (double d = 0; d <= 1; d += 0.05)
        for (int sign : {-1, 1}) EXPECT_NEAR(silhouetteWidth(r, spans, 10, 5 + sign * d), 2 * d, 0.01 * 2 * d + 1e-6);
    // Before it, the function curve from the border (x 0) to the axis's start (x 1).
    EXPECT_NEAR(silhouetteWidth(r, spans, 10, 2), 2 * (1 + 2 * 0.5), 1e-4);
    EXPECT_NEAR(silhouetteWidth(r, spans, 10, 0), 6, 1e-4);
    // After it, no curve: the border's width.
    EXPECT_NEAR(silhouetteWidth(r, spans, 10, 9), 2, 1e-4);
    // Two ROIs share the stretch between them halfway.
    const std::vector<RoiSpan> two = roiSpans({RoiSpan{1, 2}, RoiSpan{6, 7}}, 10);
    EXPECT_DOUBLE_EQ(two[0].outerHi, 4);
    EXPECT_DOUBLE_EQ(two[1].outerLo, 4);
}

TEST(Contouring, FunctionCurvesAreLinearBetweenTheirPoints) {
    const std::vector<float> f = {0, 1, 0.5f, 3, 1, 2};
    EXPECT_FLOAT_EQ(functionCurve(f, 0), 1);
    EXPECT_FLOAT_EQ(functionCurve(f, 0.25f), 2);
    EXPECT_FLOAT_EQ(functionCurve(f, 0.75f), 2.5f);
    EXPECT_FLOAT_EQ(functionCurve(f, 2), 2);
    EXPECT_FLOAT_EQ(functionCurve({}, 0.3f), 1);
}

TEST(Contouring, JitterIsSeededPerLine) {
    scene::ContouringRules r;
    r.jitter = 0.05f;
    const std::vector<RoiSpan> spans = roiSpans({RoiSpan{4, 6}}, 10);
    const auto a = contourPlacements(r, spans, 10, 0.05, 0.01), b = contourPlacements(r, spans, 10, 0.05, 0.01);
    ASSERT_EQ(a.size(), b.size());
    bool varies = false;
    for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].width, b[i].width);
        varies |= std::fabs(a[i].width - contourPlacements(noJitter(), spans, 10, 0.05, 0.01)[0].width) > 0;
    }
    EXPECT_TRUE(varies);
}

// Reverse subdivision gives back a quadratic B-spline's control points from
// its Chaikin-subdivided points to the last bits of a double.
TEST(Contouring, ChaikinReverseIsExactInDoublePrecision) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-10, 10);
    std::vector<V3d> control(17);
    for (V3d& p : control) p = V3d(u(rng), u(rng), u(rng));
    for (bool closed : {false, true}) {
        const std::vector<V3d> fine = strokes::chaikinSubdivide(control, 3, closed);
        const std::vector<V3d> back = strokes::chaikinReverse(fine, 3, closed);
        ASSERT_EQ(back.size(), control.size()) << closed;
        double worst = 0;
        for (size_t i = 0; i < control.size(); ++i) worst = std::max(worst, (back[i] - control[i]).length());
        EXPECT_LT(worst, 1e-12) << closed;
    }
}

// Three levels turn a jittered 1000-point pointer stroke (whole pixels, as a
// browser reports them, and a hand's tremor) into at most 130 control points
// whose B-spline stays within 2 pixels of the stroke.
TEST(Contouring, ThreeLevelsSmoothASketchedStroke) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> tremor(-0.4f, 0.4f);
    std::vector<V3f> stroke;
    for (int i = 0; i < 1000; ++i) {
        const float t = float(i) / 999;
        stroke.push_back(V3f(std::round(100 + 600 * t + tremor(rng)),
                             std::round(300 + 150 * std::sin(5 * t) + tremor(rng)), 0));
    }
    const std::vector<V3f> control = strokes::chaikinReverse(stroke, 3);
    EXPECT_LE(control.size(), 130u);
    const std::vector<V3f> curve = strokes::chaikinSubdivide(control, 5);
    // Hausdorff distance between the curve and the stroke, both ways.
    auto oneWay = [](const std::vector<V3f>& a, const std::vector<V3f>& b) {
        float worst = 0;
        for (const V3f& p : a) {
            float best = INFINITY;
            for (size_t i = 0; i + 1 < b.size(); ++i) {
                const V3f ab = b[i + 1] - b[i];
                const float t = std::clamp((p - b[i]).dot(ab) / std::max(ab.length2(), 1e-20f), 0.f, 1.f);
                best = std::min(best, (p - (b[i] + ab * t)).length());
            }
            worst = std::max(worst, best);
        }
        return worst;
    };
    EXPECT_LT(std::max(oneWay(curve, stroke), oneWay(stroke, curve)), 2.f);
}

namespace {

// A tube of radius r along z from -h to h (open ends), nu around, nv along.
scene::Mesh tubeMesh(int nu, int nv, float r, float h) {
    scene::Mesh m;
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const float a = 2 * float(M_PI) * float(i) / float(nu);
            m.P.push_back(V3f(r * std::cos(a), r * std::sin(a), -h + 2 * h * float(j) / float(nv)));
        }
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const uint32_t a = uint32_t(j * nu + i), b = uint32_t(j * nu + (i + 1) % nu);
            const uint32_t c = b + uint32_t(nu), d = a + uint32_t(nu);
            m.indices.insert(m.indices.end(), {a, b, c, a, c, d});
        }
    return m;
}

}  // namespace

// On a tube: every line a section across it at its rule's width; inside the ROI
// curve (drawn on the tube's +x side) the lines are cut open, their ends on the
// curve: the highlight.
TEST(Contouring, TubeLayerDrawsRulesAndTheHighlight) {
    const float r = 0.25f, h = 2;
    const scene::Mesh m = tubeMesh(64, 80, r, h);
    scene::StrokeLayer L;
    L.lines = scene::StrokeLines::Contouring;
    L.axis = {{0, 0, -h}, {0, 0, 0}, {0, 0, h}};
    L.axisSmoothing = 0;
    L.contouring.jitter = 0;
    L.contouring.silhouette = 0;
    std::vector<V3f>& curve = L.contouring.roiCurve;
    for (int i = 0; i < 32; ++i) {
        const float t = 2 * float(M_PI) * float(i) / 32, phi = 0.8f * std::cos(t);
        curve.push_back(V3f(r * std::cos(phi), r * std::sin(phi), 0.3f * std::sin(t)) * 1.02f);  // a little off the surface
    }
    const scene::SceneDesc sc;
    const CameraModel cam(sc.options, sc.camera);
    std::string problem;
    const auto set = contouringLines(m, m.P, {}, L, cam, 0.02, 0.002, problem);
    ASSERT_TRUE(set) << problem;
    size_t cutOpen = 0, loops = 0;
    for (const strokes::Streamline& l : set->lines) {
        ASSERT_FALSE(l.rule.empty());
        for (const V3f& p : l.points) EXPECT_NEAR(std::hypot(p.x, p.y), r, 1e-3f);
        const float z = l.points.front().z;
        if (strokes::isClosed(l)) {
            ++loops;
            EXPECT_FALSE(std::fabs(z) < 0.25f) << "a loop inside the highlight at z " << z;
        } else {
            ++cutOpen;
            EXPECT_LT(std::fabs(z), 0.31f);
            // Its ends lie on the curve (projected: x, y on the tube), within a step.
            for (const V3f& e : {l.points.front(), l.points.back()}) {
                float best = INFINITY;
                for (const V3f& c : curve) best = std::min(best, (V3f(c.x, c.y, c.z) / 1.02f - e).length());
                EXPECT_LT(best, 0.06f);
            }
        }
    }
    EXPECT_GT(cutOpen, 5u);
    EXPECT_GT(loops, 50u);
}

#include "render/passes/contouring.h"

#include <algorithm>
#include <cmath>

#include "render/passes/section_layer.h"
#include "strokes/contours.h"
#include "strokes/sections.h"
#include "strokes/skeleton.h"
#include "util/hash.h"

namespace inkray::render {

namespace {

V3f closestOnMesh(const V3f& p, const std::vector<V3f>& P, const std::vector<uint32_t>& indices) {
    V3f best = p;
    float bestD = INFINITY;
    for (size_t t = 0; t + 2 < indices.size(); t += 3) {
        const V3f q = closestOnTriangle(p, P[indices[t]], P[indices[t + 1]], P[indices[t + 2]]);
        const float d = (q - p).length2();
        if (d < bestD) bestD = d, best = q;
    }
    return best;
}

// A number in [0, 1) from integers, the same every frame.
float seeded(uint64_t a, uint64_t b, uint64_t c) {
    return float(mix64(a * 0x9e3779b97f4a7c15ull ^ mix64(b + 0x632be59bd9b4e019ull) ^ (c << 17)) >> 40) /
           float(1 << 24);
}

// The highlight: the part of a ROI line inside the projected ROI curve goes. The
// curve crosses the section's plane (normally twice); the line is cut at the
// crossings and the stretch between them nearer to the curve's centre dropped.
std::vector<strokes::Streamline> highlighted(strokes::Streamline line, const strokes::Plane& plane,
                                             const std::vector<V3f>& curve, const V3f& curveCentre) {
    std::vector<size_t> cuts;
    const size_t n = curve.size();
    const bool closed = strokes::isClosed(line);
    const size_t unique = line.points.size() - (closed ? 1 : 0);
    for (size_t i = 0; i < n; ++i) {
        const V3f &a = curve[i], &b = curve[(i + 1) % n];
        const float sa = plane.normal.dot(a) - plane.offset, sb = plane.normal.dot(b) - plane.offset;
        if ((sa < 0) == (sb < 0)) continue;
        const V3f x = a + (b - a) * (sa / (sa - sb));
        size_t k = 0;
        float best = INFINITY;
        for (size_t j = 0; j < unique; ++j)
            if (float d = (line.points[j] - x).length2(); d < best) best = d, k = j;
        cuts.push_back(k);
    }
    if (cuts.size() < 2) return {std::move(line)};
    std::sort(cuts.begin(), cuts.end());
    const size_t u = cuts.front(), v = cuts.back();
    auto piece = [&](size_t from, size_t to) {  // points from..to, wrapping on a loop
        strokes::Streamline s;
        for (size_t j = from;; j = (j + 1) % unique) {
            s.points.push_back(line.points[j]);
            if (j < line.triangles.size()) s.triangles.push_back(line.triangles[j]);
            if (j == to) break;
        }
        return s;
    };
    // Which stretch is inside: the one whose middle is nearer the curve's centre.
    const V3f inner = line.points[(u + v) / 2];
    std::vector<strokes::Streamline> out;
    if (closed) {
        const V3f outer = line.points[(v + (unique - v + u) / 2) % unique];
        if ((inner - curveCentre).length2() <= (outer - curveCentre).length2()) out.push_back(piece(v, u));
        else out.push_back(piece(u, v));
    } else if ((inner - curveCentre).length2() <= (line.points.front() - curveCentre).length2()) {
        if (u > 0) out.push_back(piece(0, u));
        if (v + 1 < line.points.size()) out.push_back(piece(v, line.points.size() - 1));
    } else {
        out.push_back(piece(u, v));
    }
    out.erase(std::remove_if(out.begin(), out.end(), [](const strokes::Streamline& s) { return s.points.size() < 2; }),
              out.end());
    return out;
}

}  // namespace

float functionCurve(const std::vector<float>& curve, float x) {
    if (curve.size() < 4) return 1;
    if (x <= curve[0]) return curve[1];
    for (size_t i = 2; i + 1 < curve.size(); i += 2)
        if (x <= curve[i]) {
            const float x0 = curve[i - 2], y0 = curve[i - 1], x1 = curve[i], y1 = curve[i + 1];
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
    return curve.back();
}

std::vector<RoiSpan> roiSpans(std::vector<RoiSpan> rois, double length) {
    for (size_t i = 0; i < rois.size(); ++i) {
        rois[i].outerLo = i == 0 ? 0 : 0.5 * (rois[i - 1].hi + rois[i].lo);
        rois[i].outerHi = i + 1 == rois.size() ? length : 0.5 * (rois[i].hi + rois[i + 1].lo);
    }
    return rois;
}

std::vector<ContourPlacement> contourPlacements(const scene::ContouringRules& rules, const std::vector<RoiSpan>& spans,
                                                double length, double spacing, double pixel, size_t limit) {
    std::vector<ContourPlacement> out;
    if (!(length > 0) || !(spacing > 0)) return out;
    auto jittered = [&](float w, uint64_t roi, uint64_t side, uint64_t k) {
        return w * (1 + rules.jitter * (2 * seeded(roi, side, k) - 1));
    };
    if (spans.empty()) {
        // No emphasis: even lines at the horizon's width.
        for (size_t k = 0; (double(k) + 0.5) * spacing <= length && out.size() < limit; ++k)
            out.push_back({(double(k) + 0.5) * spacing, jittered(rules.horizonWidth, 0, 0, k), -1, false});
        return out;
    }
    for (size_t r = 0; r < spans.size(); ++r) {
        const RoiSpan& roi = spans[r];
        const double c = roi.centre(), h = roi.half(), s = rules.scale * h;
        const double w0 = rules.horizonWidth, k0 = rules.horizonSpacing * spacing;
        auto widthIn = [&](double d) { return std::max(0.0, w0 * (s - d) / s); };
        auto spacingIn = [&](double d) { return std::max(0.0, k0 * (s - d) / s); };
        out.push_back({c, jittered(float(widthIn(0)), r, 2, 0), int(r), true});
        for (int side : {-1, 1}) {
            const double extent = side < 0 ? (c - h) - roi.outerLo : roi.outerHi - (c + h);
            const std::vector<float>& wCurve = side < 0 ? rules.widthBefore : rules.widthAfter;
            const std::vector<float>& sCurve = side < 0 ? rules.spacingBefore : rules.spacingAfter;
            auto width = [&](double d) {
                if (d <= h || !(extent > 0)) return widthIn(d);
                return widthIn(h) * double(functionCurve(wCurve, float((d - h) / extent)));
            };
            auto gap = [&](double d) {
                const double v = d <= h || !(extent > 0)
                                     ? spacingIn(d)
                                     : spacingIn(h) * double(functionCurve(sCurve, float((d - h) / extent)));
                return std::max(v, 0.05 * spacing);  // never a standstill
            };
            // After the horizon line: its other half width and a spacing.
            double d = 0.5 * widthIn(0) * pixel;
            d += gap(d);
            for (uint64_t k = 1; out.size() < limit; ++k) {
                const double w = width(d);
                d += 0.5 * w * pixel;
                if (d > h + std::max(extent, 0.0) || d > (side < 0 ? c : length - c)) break;
                out.push_back({c + side * d, jittered(float(w), r, uint64_t(side + 1), k), int(r), d <= h});
                d += 0.5 * w * pixel;
                d += gap(d);
            }
        }
    }
    std::sort(out.begin(), out.end(), [](const ContourPlacement& a, const ContourPlacement& b) { return a.arc < b.arc; });
    return out;
}

float silhouetteWidth(const scene::ContouringRules& rules, const std::vector<RoiSpan>& spans, double length,
                      double arc) {
    (void)length;
    if (spans.empty()) return rules.silhouette;
    for (const RoiSpan& roi : spans) {
        if (arc > roi.outerHi && &roi != &spans.back()) continue;
        const double c = roi.centre(), h = roi.half(), d = std::fabs(arc - c);
        if (d <= h || !(h > 0)) return float(rules.silhouette * (h > 0 ? d / h : 1.0));
        const bool before = arc < c;
        const double extent = before ? (c - h) - roi.outerLo : roi.outerHi - (c + h);
        const float x = extent > 0 ? float((d - h) / extent) : 1.f;
        return rules.silhouette * functionCurve(before ? rules.silhouetteBefore : rules.silhouetteAfter, x);
    }
    return rules.silhouette;
}

std::vector<V3f> contouringAxis(const scene::Mesh& m, const scene::StrokeLayer& L) {
    const M44d toObject = m.objectToWorld.inverse();
    std::vector<V3f> axis;
    for (const V3f& w : L.axis) axis.push_back(xformPoint(toObject, w));
    return strokes::chaikinSubdivide(strokes::chaikinReverse(axis, L.axisSmoothing), 4);
}

std::shared_ptr<const strokes::LineSet> contouringLines(const scene::Mesh& m, const std::vector<V3f>& P,
                                                        const std::vector<V3f>& N, const scene::StrokeLayer& L,
                                                        const CameraModel& camera, double spacing, double pixel,
                                                        std::string& problem) {
    const scene::ContouringRules& rules = L.contouring;
    auto set = std::make_shared<strokes::LineSet>();
    set->baseSpacing = float(spacing);
    set->levels = 1;
    if (L.axis.size() < 3) {
        problem = "Attribute \"strokes\": lines \"contouring\" need an axis curve of at least 3 points "
                  "(\"point axis\" [...]), got " + std::to_string(L.axis.size());
        return nullptr;
    }
    const std::vector<V3f> axis = contouringAxis(m, L);
    const double length = strokes::polylineLength(axis);
    if (!(length > 0)) return set;
    // The ROIs in arc length: the RIB's ranges and the ROI curve's extent along the axis.
    std::vector<RoiSpan> rois;
    for (const auto& [lo, hi] : rules.rois) rois.push_back({lo * length, hi * length});
    std::vector<V3f> curve;
    V3f curveCentre(0, 0, 0);
    if (!rules.roiCurve.empty()) {
        const M44d toObject = m.objectToWorld.inverse();
        RoiSpan span;
        span.lo = INFINITY, span.hi = -INFINITY, span.highlight = true;
        for (const V3f& w : rules.roiCurve) {
            const V3f q = closestOnMesh(xformPoint(toObject, w), P, m.indices);
            curve.push_back(q);
            curveCentre += q / float(rules.roiCurve.size());
            const double a = strokes::nearestOnPolyline(q, axis, false).arc;
            span.lo = std::min(span.lo, a), span.hi = std::max(span.hi, a);
        }
        if (!(span.hi - span.lo > 1e-6 * length)) {
            problem = "Attribute \"strokes\" \"roicurve\": the curve does not lie along the axis (projected onto "
                      "the surface, it covers no stretch of it)";
            return nullptr;
        }
        for (const RoiSpan& r : rois)
            if (span.lo < r.hi && r.lo < span.hi) {
                problem = "Attribute \"strokes\" \"roicurve\": the curve's stretch of the axis overlaps a \"roi\" range";
                return nullptr;
            }
        rois.push_back(span);
        std::sort(rois.begin(), rois.end(), [](const RoiSpan& a, const RoiSpan& b) { return a.lo < b.lo; });
    }
    const std::vector<RoiSpan> spans = roiSpans(rois, length);
    const std::vector<ContourPlacement> placed = contourPlacements(rules, spans, length, spacing, pixel, kMaxSectionPlanes + 1);
    if (placed.size() > kMaxSectionPlanes) {
        problem = "Attribute \"strokes\": more than " + std::to_string(kMaxSectionPlanes) +
                  " contour lines for this object (a larger spacing, or pixelspacing)";
        return nullptr;
    }
    std::vector<float> at;
    for (const ContourPlacement& c : placed) at.push_back(float(c.arc));
    std::vector<strokes::Plane> planes;
    for (const strokes::AxisFrame& f : strokes::axisFrames(axis, at))
        planes.push_back({f.tangent, f.tangent.dot(f.point), f.point});
    strokes::SectionOptions options;
    options.keepNear = L.keepNear;
    const strokes::SectionMesh mesh(P, m.indices);
    const std::vector<std::vector<strokes::Streamline>> cut = strokes::meshSections(mesh, planes, options);
    const float step = float(L.step * spacing);
    for (size_t i = 0; i < placed.size(); ++i)
        for (const strokes::Streamline& c : cut[i]) {
            std::vector<strokes::Streamline> pieces{c};
            if (placed[i].inside && spans[size_t(placed[i].roi)].highlight)
                pieces = highlighted(c, planes[i], curve, curveCentre);
            for (const strokes::Streamline& piece : pieces) {
                strokes::Streamline line = strokes::resampled(piece, step);
                line.rule.assign(line.points.size(), placed[i].width);
                set->lines.push_back(std::move(line));
            }
        }
    std::vector<int32_t> neighbors = strokes::triangleNeighbors(m.indices);
    set->closed = true;
    for (int32_t nb : neighbors) set->closed &= nb >= 0;
    // (No gaps: the rules set the widths, nothing tapers them; see the layer's defaults.)
    set->gaps.resize(set->lines.size());
    // The silhouette, each point as wide as the rules say at its nearest axis point.
    if (rules.silhouette > 0) {
        const M44d toObject = m.objectToWorld.inverse();
        const V3f eye = xformPoint(toObject, xformPoint(camera.cameraToWorld(), V3f(0, 0, 0)));
        const V3f view = normalizedOr(xformVector(toObject, xformVector(camera.cameraToWorld(), V3f(0, 0, 1))),
                                      V3f(0, 0, 1));
        std::vector<strokes::Streamline> sil =
            N.size() == P.size() ? strokes::smoothSilhouettes(P, m.indices, N, eye, camera.perspective(), view)
                                 : strokes::facetSilhouettes(P, m.indices, eye, camera.perspective(), view);
        for (strokes::Streamline& l : sil) {
            strokes::Streamline line = strokes::resampled(l, step);
            line.feature = true;
            line.rule.resize(line.points.size());
            for (size_t k = 0; k < line.points.size(); ++k)
                line.rule[k] =
                    silhouetteWidth(rules, spans, length, strokes::nearestOnPolyline(line.points[k], axis, false).arc);
            set->lines.push_back(std::move(line));
        }
    }
    set->gaps.resize(set->lines.size());
    return set;
}

}  // namespace inkray::render

#include "render/passes/section_layer.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "strokes/contours.h"
#include "strokes/sections.h"

namespace inkray::render {

namespace {

// The positions along the family (offsets along the normal, or arc lengths along
// the axis) in [lo, hi] of each level: level 0 at multiples of `base`, level l at
// the odd multiples of base / 2^l, so every level only adds planes between the
// coarser ones (and a zoom never moves a plane).
std::vector<std::pair<uint32_t, double>> placements(double lo, double hi, double base, uint32_t levels,
                                                    size_t limit, bool& tooMany) {
    std::vector<std::pair<uint32_t, double>> out;
    tooMany = false;
    for (uint32_t l = 0; l < levels; ++l) {
        const double step = std::ldexp(base, -int(l));
        const double first = std::ceil(lo / step), last = std::floor(hi / step);
        if (last - first + 1 > double(limit)) {
            tooMany = true;
            return out;
        }
        for (double k = first; k <= last; ++k) {
            const long long ki = (long long)k;
            if (l > 0 && (ki % 2 == 0)) continue;  // on a coarser level
            out.push_back({l, k * step});
            if (out.size() > limit) {
                tooMany = true;
                return out;
            }
        }
    }
    return out;
}

// Each skeleton plane hatches its own slice of the object: its chains keep the
// runs of points whose nearest skeleton point is on the plane's branch (near a
// junction, planes of several branches cut the same surface and would cross) and
// no further along the branch from the plane's own place than the point is from
// the branch (where a branch bends through a body, a plane across the bend would
// otherwise cut the body lengthwise).
void clipToBranches(std::vector<std::vector<strokes::Streamline>>& cut, const std::vector<uint32_t>& planeBranch,
                    const std::vector<float>& planeArc, const strokes::Skeleton& skeleton) {
    const auto& branches = skeleton.branches;
    std::vector<float> length(branches.size());
    for (size_t b = 0; b < branches.size(); ++b) {
        std::vector<V3f> axis = branches[b].points;
        if (branches[b].closed) axis.push_back(axis.front());
        length[b] = strokes::polylineLength(axis);
    }
    tbb::parallel_for(size_t(0), cut.size(), [&](size_t i) {
        const uint32_t own = planeBranch[i];
        std::vector<strokes::Streamline> kept;
        for (strokes::Streamline& c : cut[i]) {
            const bool closed = strokes::isClosed(c);
            std::vector<strokes::Streamline> runs;
            strokes::Streamline run;
            bool startsAtFirst = false;
            auto flush = [&] {
                if (!run.points.empty()) runs.push_back(std::move(run));
                run = strokes::Streamline{};
            };
            for (size_t k = 0; k < c.points.size(); ++k) {
                const V3f& p = c.points[k];
                const strokes::Nearest near = strokes::nearestOnPolyline(p, branches[own].points, branches[own].closed);
                float along = std::fabs(near.arc - planeArc[i]);
                if (branches[own].closed) along = std::min(along, length[own] - along);
                bool mine = along <= near.distance + 1e-6f * length[own];
                for (size_t b = 0; b < branches.size() && mine; ++b)
                    if (b != own && strokes::distanceToPolyline(p, branches[b].points, branches[b].closed) < near.distance)
                        mine = false;
                if (!mine) {
                    flush();
                    continue;
                }
                if (k == 0) startsAtFirst = true;
                run.points.push_back(p);
                if (k < c.triangles.size()) run.triangles.push_back(c.triangles[k]);
                if (k < c.curvature.size()) run.curvature.push_back(c.curvature[k]);
            }
            const bool endsAtLast = !run.points.empty();
            flush();
            // A loop cut open keeps its pieces across its seam as one.
            if (closed && runs.size() > 1 && startsAtFirst && endsAtLast) {
                strokes::Streamline& last = runs.back();
                strokes::Streamline& first = runs.front();
                last.points.insert(last.points.end(), first.points.begin() + 1, first.points.end());
                last.triangles.insert(last.triangles.end(), first.triangles.begin() + std::min<long>(1, long(first.triangles.size())), first.triangles.end());
                last.curvature.insert(last.curvature.end(), first.curvature.begin() + std::min<long>(1, long(first.curvature.size())), first.curvature.end());
                runs.erase(runs.begin());
            }
            for (strokes::Streamline& r : runs)
                if (r.points.size() >= 2) kept.push_back(std::move(r));
        }
        cut[i] = std::move(kept);
    });
}

}  // namespace

std::shared_ptr<const strokes::LineSet> sectionLines(const scene::Mesh& m, const std::vector<V3f>& P,
                                                     const scene::StrokeLayer& L, float baseSpacing,
                                                     uint32_t levels, float unitCap, std::string& problem,
                                                     const strokes::Skeleton* skeleton) {
    auto set = std::make_shared<strokes::LineSet>();
    set->baseSpacing = baseSpacing;
    set->levels = std::max<uint32_t>(levels, 1);
    std::vector<strokes::Plane> planes;
    std::vector<uint32_t> planeLevel;
    std::vector<uint32_t> planeBranch;  // planes "skeleton": the branch each follows, and where
    std::vector<float> planeArc;
    bool tooMany = false;
    strokes::SectionOptions options;
    if (L.planes == scene::SectionPlanes::Parallel) {
        V3f n = L.planeNormal;
        if (L.normalInWorld) n = normalizedOr(xformNormal(m.objectToWorld, n), n);
        double lo = INFINITY, hi = -INFINITY;
        for (const V3f& p : P) {
            const double s = double(n.dot(p));
            lo = std::min(lo, s), hi = std::max(hi, s);
        }
        if (!(lo <= hi)) return set;
        for (const auto& [level, t] : placements(lo, hi, baseSpacing, set->levels, kMaxSectionPlanes, tooMany)) {
            planes.push_back({n, float(t), n * float(t)});
            planeLevel.push_back(level);
        }
    } else if (L.planes == scene::SectionPlanes::Spline) {
        // The paper's interactive mode: `between` planes interpolated between each
        // two control planes, the points on a Catmull-Rom spline through theirs,
        // the normals blended (one level, the count fixed: no spacing).
        const M44d toObject = m.objectToWorld.inverse();
        std::vector<V3f> cp, cn;
        for (size_t i = 0; i < L.controlPoints.size(); ++i) {
            cp.push_back(xformPoint(toObject, L.controlPoints[i]));
            cn.push_back(normalizedOr(xformNormal(m.objectToWorld, L.controlNormals[i]), V3f(0, 0, 1)));
        }
        set->levels = 1;
        const size_t segments = cp.size() - 1, steps = size_t(L.between) + 1;
        if (segments * steps + 1 > kMaxSectionPlanes) tooMany = true;
        for (size_t s = 0; s < segments && !tooMany; ++s)
            for (size_t k = 0; k < steps + (s + 1 == segments ? 1 : 0); ++k) {
                const float u = float(k) / float(steps);
                const V3f p0 = cp[s > 0 ? s - 1 : s], p1 = cp[s], p2 = cp[s + 1], p3 = cp[std::min(s + 2, segments)];
                const V3f p = ((p1 * 2) + (p2 - p0) * u + (p0 * 2 - p1 * 5 + p2 * 4 - p3) * (u * u) +
                               (p1 * 3 - p0 - p2 * 3 + p3) * (u * u * u)) * 0.5f;
                V3f n = normalizedOr(cn[s] * (1 - u) + cn[s + 1] * u, cn[s]);
                planes.push_back({n, n.dot(p), p});
                planeLevel.push_back(0);
            }
        options.keepNear = L.keepNear;
    } else if (L.planes == scene::SectionPlanes::Skeleton) {
        // Each branch its own family, at uniform arc length along it (a closed
        // branch once round).
        if (!skeleton || !skeleton->complete) {
            problem = "Attribute \"strokes\": planes \"skeleton\": the skeleton was not found within the time limit";
            return nullptr;
        }
        if (skeleton->branches.empty()) {
            problem = "Attribute \"strokes\": planes \"skeleton\": this mesh has no skeleton (it collapses to a point)";
            return nullptr;
        }
        for (const strokes::SkeletonBranch& b : skeleton->branches) {
            std::vector<V3f> axis = b.points;
            if (b.closed) axis.push_back(b.points.front());
            const double length = strokes::polylineLength(axis);
            std::vector<float> at;
            std::vector<uint32_t> level;
            for (const auto& [l, t] : placements(0, length, baseSpacing, set->levels, kMaxSectionPlanes, tooMany)) {
                if (b.closed && t >= length - 1e-9 * length) continue;  // the start again
                at.push_back(float(t)), level.push_back(l);
            }
            if (tooMany || planes.size() + at.size() > kMaxSectionPlanes) {
                tooMany = true;
                break;
            }
            const std::vector<strokes::AxisFrame> frames = strokes::branchFrames(b, at);
            for (size_t k = 0; k < frames.size(); ++k) {
                planes.push_back({frames[k].tangent, frames[k].tangent.dot(frames[k].point), frames[k].point});
                planeLevel.push_back(level[k]);
                planeBranch.push_back(uint32_t(&b - skeleton->branches.data()));
                planeArc.push_back(at[k]);
            }
        }
        options.keepNear = L.keepNear;
        options.aroundOrigin = true;
    } else {
        // The axis in object space, smoothed, then planes at uniform arc length.
        const M44d toObject = m.objectToWorld.inverse();
        std::vector<V3f> axis;
        for (const V3f& w : L.axis) axis.push_back(xformPoint(toObject, w));
        axis = strokes::chaikinReverse(axis, L.axisSmoothing);
        const double length = strokes::polylineLength(axis);
        std::vector<float> at;
        for (const auto& [level, t] : placements(0, length, baseSpacing, set->levels, kMaxSectionPlanes, tooMany))
            at.push_back(float(t)), planeLevel.push_back(level);
        for (const strokes::AxisFrame& f : strokes::axisFrames(axis, at))
            planes.push_back({f.tangent, f.tangent.dot(f.point), f.point});
        options.keepNear = L.keepNear;
    }
    if (tooMany) {
        problem = "Attribute \"strokes\": more than " + std::to_string(kMaxSectionPlanes) +
                  " section planes for this object (a larger spacing, or pixelspacing)";
        return nullptr;
    }
    const strokes::SectionMesh mesh(P, m.indices);
    std::vector<std::vector<strokes::Streamline>> cut = strokes::meshSections(mesh, planes, options);
    if (!planeBranch.empty()) clipToBranches(cut, planeBranch, planeArc, *skeleton);
    // Lines level by level (the hierarchy's order), each level's planes in order.
    for (uint32_t l = 0; l < set->levels; ++l) {
        const float step = L.step * std::min(set->levelSpacing(l), unitCap);
        for (size_t i = 0; i < planes.size(); ++i) {
            if (planeLevel[i] != l) continue;
            for (strokes::Streamline& c : cut[i]) {
                strokes::Streamline line = strokes::resampled(c, step);
                line.level = l;
                set->lines.push_back(std::move(line));
            }
        }
    }
    std::vector<int32_t> neighbors = strokes::triangleNeighbors(m.indices);
    set->closed = true;
    for (int32_t nb : neighbors) set->closed &= nb >= 0;
    strokes::addLevelGaps(*set, 0);
    return set;
}

strokes::SkeletonOptions skeletonOptions(const scene::StrokeLayer& L) {
    strokes::SkeletonOptions o;
    o.minBranch = L.minBranch;
    o.timeLimitMs = 60000;
    return o;
}

}  // namespace inkray::render

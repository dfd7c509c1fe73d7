// Plane sections of a triangle mesh (issue 13; Deussen et al., "An illustration
// technique using hardware-based intersections and skeletons", GI 1999): the
// curves where a family of planes cuts the object, as polylines in object space
// that the stroke pass draws like streamlines (docs/sections.md).
//
// A section is the zero set of s(x) = n . x - d over the mesh: every vertex is on
// the negative side (s < 0) or not (s >= 0, so a vertex exactly on the plane counts
// as positive and a face lying in the plane gives nothing); an edge between the two
// sides holds one crossing point, computed from the edge's ends in a fixed order so
// both faces of the edge agree to the bit; each face with a crossing has exactly two
// and gives one segment. Segments are chained through the edges they share into
// closed loops on watertight meshes and into open chains that end at borders (edges
// with one face) or at non-manifold edges. Vertices at the same position are welded
// first, so triangle soups (duplicated vertices, any orientation) chain like the
// meshes they describe.
#pragma once
#include <cstdint>
#include <vector>

#include "strokes/streamlines.h"
#include "util/math.h"

namespace inkray::strokes {

// The mesh prepared for sections: its triangles over welded vertices (built once
// per mesh, used for any number of planes).
struct Plane;
struct SectionOptions;
class SectionMesh;
std::vector<std::vector<Streamline>> meshSections(const SectionMesh& mesh, const std::vector<Plane>& planes,
                                                  const SectionOptions& options);

class SectionMesh {
public:
    SectionMesh(const std::vector<V3f>& P, const std::vector<uint32_t>& indices);
    size_t triangleCount() const { return triVerts_.size() / 3; }

private:
    friend struct SectionCutter;
    friend std::vector<std::vector<Streamline>> meshSections(const SectionMesh&, const std::vector<Plane>&,
                                                             const SectionOptions&);
    const std::vector<V3f>& P_;
    std::vector<uint32_t> triVerts_;  // 3 welded vertices per triangle (~0u first: degenerate)
    struct Sphere {
        V3f centre;
        float radius;  // with a margin for float rounding: a plane further away cannot cross
    };
    std::vector<Sphere> bounds_;  // per triangle (planes alone on their normal skip by it)
};

struct Plane {
    V3f normal{0, 0, 1};  // unit
    float offset = 0;     // the plane is normal . x = offset
    V3f origin{0, 0, 0};  // a point of the plane that sections are measured from (keepNear)
};

struct SectionOptions {
    // When > 0, a plane keeps only the chains that come within keepNear times the
    // distance of the nearest chain to its origin (plus a tenth of that): planes
    // along an axis curve cut the part around the axis, not the rest of the object.
    float keepNear = 0;
    // When set, a plane keeps only the smallest closed chain that winds around its
    // origin, if one does (else keepNear applies): planes along a skeleton cut the
    // branch around it, not another part of the object passing close by.
    bool aroundOrigin = false;
};

// A closed chain seen in its plane (normal `n`) from `p`: how often it winds
// around p, its area and its area centroid.
struct LoopShape {
    int winding = 0;
    double area = 0;  // signed: positive when the chain turns counter-clockwise about n
    V3f centroid{0, 0, 0};
};
LoopShape loopShape(const Streamline& loop, const V3f& p, const V3f& n);

// Is every chain of the result closed? A chain is closed when it ends where it
// starts (its last point repeats the first).
inline bool isClosed(const Streamline& l) {
    return l.points.size() > 2 && l.points.front() == l.points.back();
}

// meshSections(mesh, planes, options): the sections of the mesh by every plane, one list of chains per plane, in
// parallel over the planes (TBB; the result does not depend on the thread
// count). Planes that share a normal are handled together: the vertices are
// projected on the normal once and each triangle goes only to the planes it
// crosses (found by binary search among the sorted offsets).
inline std::vector<std::vector<Streamline>> meshSections(const SectionMesh& mesh, const std::vector<Plane>& planes) {
    return meshSections(mesh, planes, SectionOptions{});
}

// Chaikin's reverse subdivision (Samavati and Bartels): each pair of fine points
// gives one coarse point q_j = -1/4 p_{i-1} + 3/4 p_i + 3/4 p_{i+1} - 1/4 p_{i+2};
// an open polyline keeps its end points, a closed one wraps. Applied `times` times
// (each about halves the point count; stops below 5 points, 8 when closed). Exact
// on points made by Chaikin subdivision: it gives back the quadratic B-spline's
// control points (in double precision to the last bits).
template <class V>
std::vector<V> chaikinReverse(const std::vector<V>& points, int times, bool closed = false) {
    using T = typename V::BaseType;
    const T a = T(-0.25), b = T(0.75);
    std::vector<V> p = points;
    for (int it = 0; it < times && p.size() > (closed ? 7u : 4u); ++it) {
        std::vector<V> q;
        const size_t n = p.size();
        if (closed) {
            // Coarse point j sits between fine points 2j - 1 and 2j.
            for (size_t j = 0; 2 * j + 1 < n; ++j) {
                const size_t i = (2 * j + n - 1) % n;
                q.push_back(p[(i + n - 1) % n] * a + p[i] * b + p[(i + 1) % n] * b + p[(i + 2) % n] * a);
            }
        } else {
            q.push_back(p.front());
            for (size_t i = 2; i + 2 < n; i += 2) q.push_back(p[i - 1] * a + p[i] * b + p[i + 1] * b + p[i + 2] * a);
            q.push_back(p.back());
        }
        p = std::move(q);
    }
    return p;
}

// Chaikin's corner cutting, `times` times: a control polygon refined towards its
// quadratic B-spline (an open curve keeps its end points as well, so that
// chaikinReverse undoes it exactly).
template <class V>
std::vector<V> chaikinSubdivide(const std::vector<V>& points, int times, bool closed = false) {
    using T = typename V::BaseType;
    const T a = T(0.75), b = T(0.25);
    std::vector<V> q = points;
    for (int it = 0; it < times && q.size() >= 3; ++it) {
        std::vector<V> r;
        const size_t n = q.size(), segments = closed ? n : n - 1;
        if (!closed) r.push_back(q.front());
        for (size_t i = 0; i < segments; ++i) {
            const V &p0 = q[i], &p1 = q[(i + 1) % n];
            r.push_back(p0 * a + p1 * b), r.push_back(p0 * b + p1 * a);
        }
        if (!closed) r.push_back(q.back());
        q = std::move(r);
    }
    return q;
}

// An axis polyline resampled at uniform arc length: the point and unit tangent at
// each of the arc lengths `at` (clamped to the curve).
struct AxisFrame {
    V3f point, tangent;
};
std::vector<AxisFrame> axisFrames(const std::vector<V3f>& axis, const std::vector<float>& at);
float polylineLength(const std::vector<V3f>& points);

}  // namespace inkray::strokes

// Vector and matrix types. Imath's conventions match RenderMan's: points are row
// vectors, p' = p * M, translation in the last row, so RIB matrices load unchanged.
#pragma once
#include <Imath/ImathBox.h>
#include <Imath/ImathMatrix.h>
#include <Imath/ImathVec.h>

#include <cmath>

namespace inkray {

using V2f = Imath::V2f;
using V3f = Imath::V3f;
using V3d = Imath::V3d;
using M44f = Imath::M44f;
using M44d = Imath::M44d;
using Box3f = Imath::Box3f;

constexpr float kPi = 3.14159265358979323846f;
inline float radians(float deg) { return deg * (kPi / 180.0f); }

inline V3f xformPoint(const M44d& m, const V3f& p) {
    V3d r;
    m.multVecMatrix(V3d(p.x, p.y, p.z), r);
    return V3f(float(r.x), float(r.y), float(r.z));
}
inline V3f xformVector(const M44d& m, const V3f& v) {
    V3d r;
    m.multDirMatrix(V3d(v.x, v.y, v.z), r);
    return V3f(float(r.x), float(r.y), float(r.z));
}
// Normals transform by the inverse transpose.
inline V3f xformNormal(const M44d& inverse, const V3f& n) {
    // n' = n * (M^-1)^T, i.e. multiply the column vector n by M^-1.
    V3d r(inverse[0][0] * n.x + inverse[0][1] * n.y + inverse[0][2] * n.z,
          inverse[1][0] * n.x + inverse[1][1] * n.y + inverse[1][2] * n.z,
          inverse[2][0] * n.x + inverse[2][1] * n.y + inverse[2][2] * n.z);
    return V3f(float(r.x), float(r.y), float(r.z));
}
// v / |v| with one division (Imath divides each component); `fallback` for zero.
inline V3f normalizedOr(const V3f& v, const V3f& fallback) {
    const float l2 = v.dot(v);
    if (!(l2 > 0)) return fallback;
    return v * (1.f / std::sqrt(l2));
}
inline bool finite(const V3f& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// The point of triangle (a, b, c) nearest to p, by the Voronoi regions of its
// corners and edges (Ericson, Real-Time Collision Detection, 5.1.5).
inline V3f closestOnTriangle(const V3f& p, const V3f& a, const V3f& b, const V3f& c) {
    const V3f ab = b - a, ac = c - a, ap = p - a;
    const float d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) return a;
    const V3f bp = p - b;
    const float d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0 && d4 <= d3) return b;
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const V3f cp = p - c;
    const float d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0 && d5 <= d6) return c;
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const float denom = 1 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

}  // namespace inkray

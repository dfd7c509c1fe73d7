// The bases of the Spline opcode, shared by the compiler (names, value counts) and
// the VM (the matrices). Cubic bases are RISpec 3.2's (section 5.1.1, RiBasis):
// a segment is four values p0..p3 and, at u in [0, 1],
//   value = [u^3 u^2 u 1] * M * [p0 p1 p2 p3]^T,
// the next segment starting `step` values on. Linear and constant use the middle
// two values of each window of four, as Catmull-Rom does (its end values only
// shape the slope), so the same values give curves over the same range.
#pragma once
#include <string>

#include "opcodes.h"

namespace inkray::slo {

struct SplineBasisInfo {
    const char* name;
    int step;
    float m[4][4];  // rows: the coefficients of u^3, u^2, u, 1
};

inline const SplineBasisInfo& splineBasisInfo(SplineBasis b) {
    static const SplineBasisInfo kBases[int(SplineBasis::Count)] = {
        {"catmull-rom", 1, {{-0.5f, 1.5f, -1.5f, 0.5f}, {1, -2.5f, 2, -0.5f}, {-0.5f, 0, 0.5f, 0}, {0, 1, 0, 0}}},
        {"bezier", 3, {{-1, 3, -3, 1}, {3, -6, 3, 0}, {-3, 3, 0, 0}, {1, 0, 0, 0}}},
        {"bspline", 1,
         {{-1 / 6.f, 3 / 6.f, -3 / 6.f, 1 / 6.f}, {3 / 6.f, -6 / 6.f, 3 / 6.f, 0}, {-3 / 6.f, 0, 3 / 6.f, 0},
          {1 / 6.f, 4 / 6.f, 1 / 6.f, 0}}},
        {"hermite", 2, {{2, 1, -2, 1}, {-3, -2, 3, -1}, {0, 1, 0, 0}, {1, 0, 0, 0}}},
        {"power", 4, {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}},
        {"linear", 1, {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, -1, 1, 0}, {0, 1, 0, 0}}},
        {"constant", 1, {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 1, 0, 0}}},
    };
    return kBases[int(b) < int(SplineBasis::Count) ? int(b) : 0];
}

inline int splineBasisStep(SplineBasis b) { return splineBasisInfo(b).step; }

// The basis a shader names: RSL's names and RenderMan's spellings of them.
inline bool splineBasisByName(const std::string& name, SplineBasis& out) {
    static const std::pair<const char*, SplineBasis> kNames[] = {
        {"catmull-rom", SplineBasis::CatmullRom}, {"catmullrom", SplineBasis::CatmullRom},
        {"bezier", SplineBasis::Bezier},          {"bspline", SplineBasis::BSpline},
        {"b-spline", SplineBasis::BSpline},       {"hermite", SplineBasis::Hermite},
        {"power", SplineBasis::Power},            {"linear", SplineBasis::Linear},
        {"constant", SplineBasis::Constant}};
    for (const auto& [n, b] : kNames)
        if (name == n) return out = b, true;
    return false;
}

// The number of segments `count` values make (count >= 4, (count - 4) % step == 0).
inline int splineSegments(SplineBasis b, int count) { return (count - 4) / splineBasisStep(b) + 1; }

}  // namespace inkray::slo

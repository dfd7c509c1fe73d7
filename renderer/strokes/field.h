// The hatching direction field on a mesh (Zander et al. 2004, "High Quality
// Hatching"): per vertex, the principal direction of the larger |curvature| (chosen
// by the sign of the mean curvature); kept where the neighbourhood is homogeneous
// (clearly anisotropic and agreeing with its neighbours), and everywhere else
// replaced by the smoothest field that fits the kept ones: a 2-RoSy (line, 180°
// symmetric) field solved as a sparse least-squares problem over the mesh edges,
// directions compared after parallel transport between the vertices' frames.
#pragma once
#include <cstdint>
#include <vector>

#include "strokes/curvature.h"

namespace inkray::strokes {

struct FieldOptions {
    // A vertex keeps its curvature direction when (k1 - k2) / (|k1| + |k2|) is above
    // `anisotropy` and its direction agrees with its neighbours' (the mean of
    // cos 2(angle difference)) above `homogeneity`.
    float anisotropy = 0.2f;
    float homogeneity = 0.8f;
    float fitWeight = 10;  // how strongly kept directions hold against smoothing
    int iterations = 400;  // conjugate-gradient iterations of the smoothing solve
    // Object units: before the homogeneity test, the directions are averaged over
    // about this radius (as curvature tensors: weighted by k1 - k2, compared after
    // transport), and homogeneity is then the coherence |sum z| / sum |z| there.
    // 0 keeps the one-ring test. The stroke pass uses twice the line spacing.
    float smoothRadius = 0;
    // 1 / object units: where |k1 - k2| (smoothed, with smoothRadius) is below this
    // the surface counts as flat and its directions come from the solve. 0: no test.
    float flatCurvature = 0;
    // The field's source: the curvature (above), or an SPH fluid run over the
    // surface (strokes/fluid.h; Paiva et al. 2009), which needs no curvature.
    bool fluid = false;
    V3f gravity{0, -9.81f, 0};  // fluid: object space
    float fluidSmoothing = 0;   // fluid: h, object units (0: from the particle spacing)
    int fluidSteps = 2;
};

struct DirectionField {
    std::vector<V3f> direction;  // unit tangent per vertex (a line: d and -d are the same)
    std::vector<V3f> normal;
    std::vector<uint8_t> kept;   // 1 where the curvature direction was kept
    std::vector<VertexCurvature> curvature;
};

DirectionField curvatureField(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                              const std::vector<V3f>& N = {}, const FieldOptions& options = {});

// The line direction at a point of triangle `tri` with barycentrics (b1, b2):
// the corners' directions aligned to the first corner's sign, then interpolated.
V3f fieldAt(const DirectionField& f, const std::vector<uint32_t>& indices, uint32_t tri, float b1, float b2);

}  // namespace inkray::strokes

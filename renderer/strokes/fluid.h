// Fluid-based hatching directions (Paiva, Vital Brazil, Petronetto and Sousa,
// "Fluid-based hatching for tone mapping in line illustrations", 2009; issue 15,
// docs/fluid.md): an inviscid, weakly compressible SPH fluid runs over the
// surface under gravity, and its tangential velocity is the hatching direction
// (the cross field, v_tan x n, is the same field turned 90 degrees: a layer's
// "rotation" 90). It needs no curvature, so it works on any triangle soup:
// non-manifold, several components, sharp features, inconsistent orientation.
//
// Particles sit at the mesh's vertices and at 0, 1 or 4 Gauss points per
// triangle (by its size against the smoothing length). Each step: density by the
// continuity equation, pressure p = c^2 (rho - rho0), the symmetric pressure
// force and gravity, explicit integration, XSPH velocity correction, then each
// particle is kept on the surface (its nearest triangle, found through a hash
// grid; the velocity loses its part along the surface's smooth normal there, the
// corners' normals blended, so a coarse mesh's facets do not tilt the flow). Sums run over neighbours in a fixed
// order, so the result does not depend on the thread count.
#pragma once
#include <cstdint>
#include <vector>

#include "strokes/field.h"
#include "util/math.h"

namespace inkray::strokes {

struct FluidOptions {
    V3f gravity{0, -9.81f, 0};  // object space; its direction sets the drawing direction
    float smoothing = 0;        // h, object units (0: 2.5 x the mean particle spacing)
    int steps = 2;              // solver steps ("a few iterations"; longer runs grow noisy here, see docs/fluid.md)
    float restDensity = 1000;   // rho0
    float soundSpeed = 20;      // c
    float massFraction = 0.2f;  // total mass = this x the bounding box's volume x rho0
    float xsph = 0.5f;          // epsilon of the XSPH correction
};

struct FluidParticles {
    std::vector<V3f> position, velocity;
    std::vector<float> density;
    std::vector<uint32_t> triangle;  // the triangle each lies on
    size_t vertexParticles = 0;      // the first ones sit at the mesh's vertices, in order
};

// The particles after the run.
FluidParticles runFluid(const std::vector<V3f>& P, const std::vector<uint32_t>& indices, const FluidOptions& options);

// The hatching field of the run: per vertex the tangential velocity of its
// particle, normalized, in the plane of the smoothed normal n_S = sum m_j/rho_j
// n_T,j W; where it vanishes (a stagnation point), the mean of the neighbours'.
DirectionField fluidField(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                          const FluidOptions& options);

}  // namespace inkray::strokes

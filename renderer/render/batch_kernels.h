// The vector part of filling a shading batch (renderer.cpp's buildBatch): loops over
// structure-of-arrays columns, built for AVX-512, AVX2 and the baseline and picked
// at load time, with the same IEEE operations in every build (no contraction), so
// a point's values do not depend on the machine or on which lane it fell in.
#pragma once
#include <cstddef>
#include <cstdint>

namespace inkray::render::kernels {

// (x, y, z)[i] normalized in place; where its length is not positive, (fx, fy, fz).
void normalizeOr(size_t n, float* x, float* y, float* z, float fx, float fy, float fz);

// N = fromVertex[i] ? normalize(N) (or Ng where that has no length) : Ng.
void smoothNormals(size_t n, const uint8_t* fromVertex, float* nx, float* ny, float* nz, const float* gx,
                   const float* gy, const float* gz);

// The step of P to a neighbouring pixel's ray, for the rays (O + dO, D + dD) and
// (O - dO, D - dD), where they meet the tangent plane at P: the central difference
// when both meet it, else the one that does, else 0. The plane is the smooth
// normal's unless the ray grazes it (|D.N| <= 0.05 |D|), then the facet's.
struct PixelStepInputs {
    const float *Ox, *Oy, *Oz, *Dx, *Dy, *Dz, *Px, *Py, *Pz;
    const float *Nx, *Ny, *Nz, *Gx, *Gy, *Gz;
    float dO[3], dD[3];
};
void pixelSteps(size_t n, const PixelStepInputs& in, float* sx, float* sy, float* sz);

}  // namespace inkray::render::kernels

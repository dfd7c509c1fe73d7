#include "render/batch_kernels.h"

#include <cmath>

// Clang builds (the fuzzers and sanitizers) take the baseline only.
#if defined(__clang__)
#define INKRAY_CLONES
#else
#define INKRAY_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif

namespace inkray::render::kernels {

INKRAY_CLONES void normalizeOr(size_t n, float* __restrict x, float* __restrict y, float* __restrict z, float fx,
                               float fy, float fz) {
    for (size_t i = 0; i < n; ++i) {
        const float l2 = x[i] * x[i] + y[i] * y[i] + z[i] * z[i];
        const bool ok = l2 > 0;
        const float inv = 1.f / std::sqrt(ok ? l2 : 1.f);
        x[i] = ok ? x[i] * inv : fx;
        y[i] = ok ? y[i] * inv : fy;
        z[i] = ok ? z[i] * inv : fz;
    }
}

INKRAY_CLONES void smoothNormals(size_t n, const uint8_t* __restrict fromVertex, float* __restrict nx,
                                 float* __restrict ny, float* __restrict nz, const float* __restrict gx,
                                 const float* __restrict gy, const float* __restrict gz) {
    for (size_t i = 0; i < n; ++i) {
        const float l2 = nx[i] * nx[i] + ny[i] * ny[i] + nz[i] * nz[i];
        const bool ok = fromVertex[i] && l2 > 0;
        const float inv = 1.f / std::sqrt(ok ? l2 : 1.f);
        nx[i] = ok ? nx[i] * inv : gx[i];
        ny[i] = ok ? ny[i] * inv : gy[i];
        nz[i] = ok ? nz[i] * inv : gz[i];
    }
}

INKRAY_CLONES void pixelSteps(size_t n, const PixelStepInputs& in, float* __restrict sx, float* __restrict sy,
                              float* __restrict sz) {
    const float* __restrict Ox = in.Ox;
    const float* __restrict Oy = in.Oy;
    const float* __restrict Oz = in.Oz;
    const float* __restrict Dx = in.Dx;
    const float* __restrict Dy = in.Dy;
    const float* __restrict Dz = in.Dz;
    const float* __restrict Px = in.Px;
    const float* __restrict Py = in.Py;
    const float* __restrict Pz = in.Pz;
    const float* __restrict Nx = in.Nx;
    const float* __restrict Ny = in.Ny;
    const float* __restrict Nz = in.Nz;
    const float* __restrict Gx = in.Gx;
    const float* __restrict Gy = in.Gy;
    const float* __restrict Gz = in.Gz;
    const float dOx = in.dO[0], dOy = in.dO[1], dOz = in.dO[2];
    const float dDx = in.dD[0], dDy = in.dD[1], dDz = in.dD[2];
    for (size_t i = 0; i < n; ++i) {
        const float dx = Dx[i], dy = Dy[i], dz = Dz[i];
        const float dlen = std::sqrt(dx * dx + dy * dy + dz * dz);
        const float dn = dx * Nx[i] + dy * Ny[i] + dz * Nz[i];
        const bool smooth = std::fabs(dn) > 0.05f * dlen;
        const float qx = smooth ? Nx[i] : Gx[i], qy = smooth ? Ny[i] : Gy[i], qz = smooth ? Nz[i] : Gz[i];
        // Ahead: (O + dO, D + dD); behind: (O - dO, D - dD).
        const float ax = Ox[i] + dOx, ay = Oy[i] + dOy, az = Oz[i] + dOz;
        const float adx = dx + dDx, ady = dy + dDy, adz = dz + dDz;
        const float bx = Ox[i] + -dOx, by = Oy[i] + -dOy, bz = Oz[i] + -dOz;
        const float bdx = dx + -dDx, bdy = dy + -dDy, bdz = dz + -dDz;
        const float aden = adx * qx + ady * qy + adz * qz;
        const float bden = bdx * qx + bdy * qy + bdz * qz;
        const bool aok0 = std::fabs(aden) >= 1e-12f, bok0 = std::fabs(bden) >= 1e-12f;
        const float at = ((Px[i] - ax) * qx + (Py[i] - ay) * qy + (Pz[i] - az) * qz) / (aok0 ? aden : 1.f);
        const float bt = ((Px[i] - bx) * qx + (Py[i] - by) * qy + (Pz[i] - bz) * qz) / (bok0 ? bden : 1.f);
        const bool aok = aok0 && at > 0, bok = bok0 && bt > 0;
        const float aheadx = ax + adx * at - Px[i], aheady = ay + ady * at - Py[i], aheadz = az + adz * at - Pz[i];
        const float behindx = bx + bdx * bt - Px[i], behindy = by + bdy * bt - Py[i], behindz = bz + bdz * bt - Pz[i];
        const float cx = (aheadx - behindx) * 0.5f, cy = (aheady - behindy) * 0.5f, cz = (aheadz - behindz) * 0.5f;
        sx[i] = aok && bok ? cx : aok ? aheadx : bok ? -behindx : 0.f;
        sy[i] = aok && bok ? cy : aok ? aheady : bok ? -behindy : 0.f;
        sz[i] = aok && bok ? cz : aok ? aheadz : bok ? -behindz : 0.f;
    }
}

}  // namespace inkray::render::kernels

// Noise over whole runs of points: plain loops over the inline noise functions,
// built for AVX-512, AVX2 and the baseline, picked at load time (GCC target_clones), so
// the loops vectorize where the machine allows. Same IEEE operations either way.
#include "shading/vm/noise_batch.h"

#include "shading/vm/noise.h"

// Clang builds (the fuzzers) take the baseline only.
#if defined(__clang__)
#define INKRAY_CLONES
#else
#define INKRAY_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif

namespace inkray::vm::noise {

INKRAY_CLONES void batch1(int n, const float* __restrict x, uint32_t seed,
                                                              float* __restrict out) {
    for (int i = 0; i < n; ++i) out[i] = unsignedNoise(perlin1(x[i], seed));
}

INKRAY_CLONES void batch2(int n, const float* __restrict x, const float* __restrict y,
                                                              uint32_t seed, float* __restrict out) {
    for (int i = 0; i < n; ++i) out[i] = unsignedNoise(perlin2(x[i], y[i], seed));
}

INKRAY_CLONES void batch3(int n, const float* __restrict x, const float* __restrict y,
                                                              const float* __restrict z, uint32_t seed, float* __restrict out) {
    for (int i = 0; i < n; ++i) out[i] = unsignedNoise(perlin3(x[i], y[i], z[i], seed));
}

// The three components of a vector noise in one loop: the lattice cell, the fades
// and the seed-free parts of the hashes are shared (the same bits as three calls).
INKRAY_CLONES void batch3x3(int n, const float* __restrict x, const float* __restrict y,
                            const float* __restrict z, const uint32_t seeds[3], float* __restrict o0,
                            float* __restrict o1, float* __restrict o2) {
    const uint32_t s0 = seeds[0], s1 = seeds[1], s2 = seeds[2];
    for (int i = 0; i < n; ++i) {
        o0[i] = unsignedNoise(perlin3(x[i], y[i], z[i], s0));
        o1[i] = unsignedNoise(perlin3(x[i], y[i], z[i], s1));
        o2[i] = unsignedNoise(perlin3(x[i], y[i], z[i], s2));
    }
}

}  // namespace inkray::vm::noise

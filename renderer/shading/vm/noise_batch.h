// Noise for a dense run of n points (structure of arrays), vectorized; see noise.h.
#pragma once
#include <cstdint>

namespace inkray::vm::noise {

void batch1(int n, const float* x, uint32_t seed, float* out);
void batch2(int n, const float* x, const float* y, uint32_t seed, float* out);
void batch3(int n, const float* x, const float* y, const float* z, uint32_t seed, float* out);
// batch3 for seeds[0..2] into o0, o1, o2 (a vector noise), in one pass.
void batch3x3(int n, const float* x, const float* y, const float* z, const uint32_t seeds[3], float* o0, float* o1,
              float* o2);

}  // namespace inkray::vm::noise

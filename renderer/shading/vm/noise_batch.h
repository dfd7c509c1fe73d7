// Noise for a dense run of n points (structure of arrays), vectorized; see noise.h.
#pragma once
#include <cstdint>

namespace inkray::vm::noise {

void batch1(int n, const float* x, uint32_t seed, float* out);
void batch2(int n, const float* x, const float* y, uint32_t seed, float* out);
void batch3(int n, const float* x, const float* y, const float* z, uint32_t seed, float* out);

}  // namespace inkray::vm::noise

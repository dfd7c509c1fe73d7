// Counter-based random numbers: every value is a pure function of
// (seed, frame, pixel, sample), never of thread state, so renders are
// bit-identical whatever the thread count or tile order.
#pragma once
#include <cstdint>

namespace inkray {

// SplitMix64 finalizer: mixes the 64-bit seed and frame once per frame.
inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

// A fast 32-bit integer hash (the "lowbias32" constants found by Chris Wellons'
// hash prospector): one per sample, so it sits on the hot path.
inline uint32_t mix32(uint32_t x) {
    x ^= x >> 16;
    x *= 0x7feb352dU;
    x ^= x >> 15;
    x *= 0x846ca68bU;
    x ^= x >> 16;
    return x;
}

struct SampleKey {
    static uint64_t frameHash(uint64_t seed, int64_t frame) {
        return mix64(mix64(seed + 0x1234567ULL) ^ (uint64_t(frame) * 0x9e3779b97f4a7c15ULL));
    }
    // Not mixed itself: sampleHash mixes the pixel key and the sample index together.
    static uint32_t pixelKey(uint64_t frameHash, int32_t px, int32_t py) {
        return uint32_t(frameHash) ^ (uint32_t(px) * 0x9e3779b1U) ^ (uint32_t(py) * 0x85ebca77U) ^
               uint32_t(frameHash >> 32);
    }
    static uint32_t sampleHash(uint32_t pixelKey, uint32_t sample) {
        return mix32(pixelKey + (sample + 1) * 0xc2b2ae3dU);
    }
};

// Two uniform floats in [0, 1) from the halves of one sample hash: 16 bits of
// jitter is 1/65536 of a pixel stratum, far below anything visible.
inline float uniformHigh(uint32_t h) { return float(int32_t(h >> 16)) * (1.0f / 65536.0f); }
inline float uniformLow(uint32_t h) { return float(int32_t(h & 0xffffu)) * (1.0f / 65536.0f); }

}  // namespace inkray

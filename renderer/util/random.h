// Counter-based random numbers: every value is a pure function of
// (seed, frame, pixel, sample, dimension), never of thread state, so renders are
// bit-identical whatever the thread count or tile order.
#pragma once
#include <cstdint>

namespace inkray {

// SplitMix64 finalizer: a good 64-bit mixing function.
inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

inline uint64_t hashCombine(uint64_t h, uint64_t v) { return mix64(h ^ (v + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2))); }

struct SampleKey {
    uint64_t seed = 0;
    int64_t frame = 0;
    int32_t px = 0, py = 0;
    uint32_t sample = 0;

    uint64_t base() const { return sampleHash(pixelHash(frameHash(seed, frame), px, py), sample); }

    static uint64_t frameHash(uint64_t seed, int64_t frame) {
        return mix64(mix64(seed + 0x1234567ULL) ^ (uint64_t(frame) * 0x9e3779b97f4a7c15ULL));
    }
    // Not mixed itself: sampleHash mixes the pixel key and the sample index together.
    static uint64_t pixelHash(uint64_t frameHash, int32_t px, int32_t py) {
        return frameHash ^ ((uint64_t(uint32_t(px)) << 32) | uint32_t(py));
    }
    static uint64_t sampleHash(uint64_t pixelHash, uint32_t sample) {
        return mix64(pixelHash + (uint64_t(sample) + 1) * 0xd1b54a32d192ed03ULL);
    }
};

// Two uniform floats in [0,1) from the two halves of one hashed sample key.
// (24-bit values go through int32 so the conversion is one instruction.)
inline float uniformHigh(uint64_t h) { return float(int32_t(h >> 40)) * (1.0f / 16777216.0f); }
inline float uniformLow(uint64_t h) { return float(int32_t((h >> 8) & 0xffffff)) * (1.0f / 16777216.0f); }

// A uniform float in [0,1) for one dimension of one sample.
inline float uniformFloat(uint64_t base, uint32_t dimension) {
    return uniformHigh(mix64(base ^ (uint64_t(dimension) * 0xd1b54a32d192ed03ULL)));
}

}  // namespace inkray

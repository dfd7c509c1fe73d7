// Gradient noise (Perlin's improved noise, 2002: quintic fade, 12 edge gradients)
// in 1-4 dimensions, periodic variants and cell noise. Lattice points are hashed
// with integer arithmetic instead of a permutation table, so a loop over a batch of
// points has no table lookups and vectorizes. Results follow RSL: noise in [0, 1]
// around 0.5, cellnoise in [0, 1).
#pragma once
#include <cmath>
#include <cstdint>

// Forced inline so loops over points (noise_batch.cpp) vectorize.
#define INKRAY_NOISE_INLINE inline __attribute__((always_inline))

namespace inkray::vm::noise {

// A 32-bit integer hash of lattice coordinates (a murmur3-style finalizer).
INKRAY_NOISE_INLINE uint32_t hash(uint32_t a, uint32_t b = 0, uint32_t c = 0, uint32_t d = 0, uint32_t seed = 0) {
    uint32_t h = seed * 0x9e3779b9u + 0x7f4a7c15u;
    h ^= a * 0xcc9e2d51u;
    h = (h << 13) | (h >> 19);
    h = h * 5 + 0xe6546b64u;
    h ^= b * 0x1b873593u;
    h = (h << 15) | (h >> 17);
    h = h * 5 + 0x85ebca6bu;
    h ^= c * 0xcc9e2d51u;
    h = (h << 13) | (h >> 19);
    h = h * 5 + 0xc2b2ae35u;
    h ^= d * 0x1b873593u;
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    h ^= h >> 16;
    return h;
}

INKRAY_NOISE_INLINE float fade(float t) { return t * t * t * (t * (t * 6 - 15) + 10); }
INKRAY_NOISE_INLINE float lerp(float t, float a, float b) { return a + t * (b - a); }

// Perlin's gradient selection, branch free.
INKRAY_NOISE_INLINE float grad1(uint32_t h, float x) { return (h & 8) ? -x * float(1 + (h & 7)) / 8 : x * float(1 + (h & 7)) / 8; }
INKRAY_NOISE_INLINE float grad2(uint32_t h, float x, float y) {
    const float u = (h & 1) ? x : y, v = (h & 1) ? y : x;
    return ((h & 2) ? -u : u) + ((h & 4) ? -2 * v : 2 * v) * 0.5f;
}
INKRAY_NOISE_INLINE float grad3(uint32_t h, float x, float y, float z) {
    const uint32_t k = h & 15;
    const float u = k < 8 ? x : y;
    const float v = k < 4 ? y : ((k == 12 || k == 14) ? x : z);
    return ((k & 1) ? -u : u) + ((k & 2) ? -v : v);
}
INKRAY_NOISE_INLINE float grad4(uint32_t h, float x, float y, float z, float w) {
    const uint32_t k = h & 31;
    const float a = k < 24 ? x : y, b = k < 16 ? y : z, c = k < 8 ? z : w;
    return ((k & 1) ? -a : a) + ((k & 2) ? -b : b) + ((k & 4) ? -c : c);
}

INKRAY_NOISE_INLINE int floorInt(float x) {
    // Far from the origin noise repeats anyway; clamping keeps the conversion defined.
    x = !(x >= -1.0e9f) ? -1.0e9f : (x > 1.0e9f ? 1.0e9f : x);  // NaN too
    const int i = int(x);
    return i - (x < float(i));
}
// The lattice coordinate, wrapped to a period (0: none).
INKRAY_NOISE_INLINE uint32_t wrap(int i, int period) {
    if (period <= 0) return uint32_t(i);
    int r = i % period;
    return uint32_t(r < 0 ? r + period : r);
}

// Signed noise, about [-1, 1]; `seed` selects an independent noise (triple results).
INKRAY_NOISE_INLINE float perlin1(float x, uint32_t seed, int px = 0) {
    const int ix = floorInt(x);
    const float fx = x - float(ix);
    const float u = fade(fx);
    const float a = grad1(hash(wrap(ix, px), 0, 0, 0, seed), fx);
    const float b = grad1(hash(wrap(ix + 1, px), 0, 0, 0, seed), fx - 1);
    return lerp(u, a, b) * 2.0f;
}

INKRAY_NOISE_INLINE float perlin2(float x, float y, uint32_t seed, int px = 0, int py = 0) {
    const int ix = floorInt(x), iy = floorInt(y);
    const float fx = x - float(ix), fy = y - float(iy);
    const float u = fade(fx), v = fade(fy);
    const uint32_t x0 = wrap(ix, px), x1 = wrap(ix + 1, px), y0 = wrap(iy, py), y1 = wrap(iy + 1, py);
    const float n00 = grad2(hash(x0, y0, 0, 0, seed), fx, fy);
    const float n10 = grad2(hash(x1, y0, 0, 0, seed), fx - 1, fy);
    const float n01 = grad2(hash(x0, y1, 0, 0, seed), fx, fy - 1);
    const float n11 = grad2(hash(x1, y1, 0, 0, seed), fx - 1, fy - 1);
    return lerp(v, lerp(u, n00, n10), lerp(u, n01, n11));
}

INKRAY_NOISE_INLINE float perlin3(float x, float y, float z, uint32_t seed, int px = 0, int py = 0, int pz = 0) {
    const int ix = floorInt(x), iy = floorInt(y), iz = floorInt(z);
    const float fx = x - float(ix), fy = y - float(iy), fz = z - float(iz);
    const float u = fade(fx), v = fade(fy), w = fade(fz);
    const uint32_t x0 = wrap(ix, px), x1 = wrap(ix + 1, px), y0 = wrap(iy, py), y1 = wrap(iy + 1, py);
    const uint32_t z0 = wrap(iz, pz), z1 = wrap(iz + 1, pz);
    const float n000 = grad3(hash(x0, y0, z0, 0, seed), fx, fy, fz);
    const float n100 = grad3(hash(x1, y0, z0, 0, seed), fx - 1, fy, fz);
    const float n010 = grad3(hash(x0, y1, z0, 0, seed), fx, fy - 1, fz);
    const float n110 = grad3(hash(x1, y1, z0, 0, seed), fx - 1, fy - 1, fz);
    const float n001 = grad3(hash(x0, y0, z1, 0, seed), fx, fy, fz - 1);
    const float n101 = grad3(hash(x1, y0, z1, 0, seed), fx - 1, fy, fz - 1);
    const float n011 = grad3(hash(x0, y1, z1, 0, seed), fx, fy - 1, fz - 1);
    const float n111 = grad3(hash(x1, y1, z1, 0, seed), fx - 1, fy - 1, fz - 1);
    const float a = lerp(v, lerp(u, n000, n100), lerp(u, n010, n110));
    const float b = lerp(v, lerp(u, n001, n101), lerp(u, n011, n111));
    return lerp(w, a, b) * 0.982f;
}

INKRAY_NOISE_INLINE float perlin4(float x, float y, float z, float t, uint32_t seed, int px = 0, int py = 0, int pz = 0, int pt = 0) {
    const int ix = floorInt(x), iy = floorInt(y), iz = floorInt(z), it = floorInt(t);
    const float f[4] = {x - float(ix), y - float(iy), z - float(iz), t - float(it)};
    const float u = fade(f[0]), v = fade(f[1]), w = fade(f[2]), s = fade(f[3]);
    const uint32_t xs[2] = {wrap(ix, px), wrap(ix + 1, px)}, ys[2] = {wrap(iy, py), wrap(iy + 1, py)};
    const uint32_t zs[2] = {wrap(iz, pz), wrap(iz + 1, pz)}, ts[2] = {wrap(it, pt), wrap(it + 1, pt)};
    float layer[2];
    for (int l = 0; l < 2; ++l) {
        float n[8];
        for (int c = 0; c < 8; ++c) {
            const int a = c & 1, b = (c >> 1) & 1, d = (c >> 2) & 1;
            n[c] = grad4(hash(xs[a], ys[b], zs[d], ts[l], seed), f[0] - float(a), f[1] - float(b), f[2] - float(d), f[3] - float(l));
        }
        const float lo = lerp(v, lerp(u, n[0], n[1]), lerp(u, n[2], n[3]));
        const float hi = lerp(v, lerp(u, n[4], n[5]), lerp(u, n[6], n[7]));
        layer[l] = lerp(w, lo, hi);
    }
    return lerp(s, layer[0], layer[1]) * 0.87f;
}

// RSL noise: [0, 1] around 0.5.
INKRAY_NOISE_INLINE float unsignedNoise(float signedValue) {
    const float v = 0.5f + 0.5f * signedValue;
    return v < 0 ? 0 : (v > 1 ? 1 : v);
}

// Cell noise: one value in [0, 1) per unit cell.
INKRAY_NOISE_INLINE float cell(uint32_t h) { return float(h >> 8) * (1.0f / 16777216.0f); }

}  // namespace inkray::vm::noise

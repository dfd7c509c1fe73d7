// Hashes shared by the caches (compiled shaders, stroke lines, per-mesh BVHs) and
// the spatial grids of the stroke code: FNV-1a over bytes, and the key of an
// integer grid cell.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace inkray {

// FNV-1a, 64 bits: bytes, values and vectors fed in order.
struct Fnv1a {
    uint64_t h = 1469598103934665603ull;
    void bytes(const void* p, size_t n) {
        const auto* c = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
    }
    template <class T>
    void value(const T& v) {
        bytes(&v, sizeof v);
    }
    template <class T>
    void vec(const std::vector<T>& v) {
        value(uint64_t(v.size()));
        if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
    }
    void text(const std::string& s) { bytes(s.data(), s.size()); }
};

// A hash key for the cell (x, y, z) of a uniform 3-D grid (Teschner et al.'s primes).
// A 64-bit integer's bits well mixed (the splitmix64 finalizer): seeds from indices.
inline uint64_t mix64(uint64_t x) {
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ull;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

inline int64_t gridCellKey(int x, int y, int z) {
    return (int64_t(x) * 73856093) ^ (int64_t(y) * 19349663) ^ (int64_t(z) * 83492791);
}

}  // namespace inkray

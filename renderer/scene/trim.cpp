#include "scene/trim.h"

#include <algorithm>
#include <cmath>

namespace inkray::scene {

TrimRegion::TrimRegion(std::vector<std::vector<V2f>> loops, bool keepInside)
    : loops_(std::move(loops)), keepInside_(keepInside) {
    float vmin = INFINITY, vmax = -INFINITY;
    for (const auto& loop : loops_) {
        for (size_t i = 0; i < loop.size(); ++i) {
            const V2f& a = loop[i];
            const V2f& b = loop[(i + 1) % loop.size()];
            if (a == b) continue;
            all_.push_back({a, b});
            vmin = std::min({vmin, a.y, b.y});
            vmax = std::max({vmax, a.y, b.y});
        }
    }
    if (all_.empty()) return;
    // About four segments per band on average, at most 4096 bands.
    const int bands = std::clamp(int(all_.size() / 4), 1, 4096);
    v0_ = vmin;
    bandHeight_ = std::max((vmax - vmin) / float(bands), 1e-30f);
    bands_.resize(size_t(bands));
    for (const Segment& s : all_) {
        const float lo = std::min(s.a.y, s.b.y), hi = std::max(s.a.y, s.b.y);
        const int b0 = std::clamp(int(std::floor((lo - v0_) / bandHeight_)), 0, bands - 1);
        const int b1 = std::clamp(int(std::floor((hi - v0_) / bandHeight_)), 0, bands - 1);
        for (int b = b0; b <= b1; ++b) bands_[size_t(b)].push_back(s);
    }
}

bool TrimRegion::kept(float u, float v) const {
    bool inside = false;
    if (!bands_.empty()) {
        const int b = int(std::floor((v - v0_) / bandHeight_));
        if (b >= 0 && b < int(bands_.size()))
            // Count the segments that straddle the line v = const to the left of u; a
            // vertex exactly on the line counts for the segment above it only.
            for (const Segment& s : bands_[size_t(b)]) {
                if ((s.a.y > v) == (s.b.y > v)) continue;
                const float x = s.a.x + (v - s.a.y) / (s.b.y - s.a.y) * (s.b.x - s.a.x);
                if (x < u) inside = !inside;
            }
    }
    return inside == keepInside_;
}

void TrimRegion::markCrossedCells(const std::vector<double>& us, const std::vector<double>& vs,
                                  std::vector<uint8_t>& crossed) const {
    const size_t nu = us.size() - 1, nv = vs.size() - 1;
    crossed.assign(nu * nv, 0);
    if (nu == 0 || nv == 0) return;
    double minCell = INFINITY;
    for (size_t i = 0; i < nu; ++i) minCell = std::min(minCell, us[i + 1] - us[i]);
    for (size_t j = 0; j < nv; ++j) minCell = std::min(minCell, vs[j + 1] - vs[j]);
    minCell = std::max(minCell, 1e-12);
    // The cell index range [first, last] holding [lo, hi] along one axis.
    auto range = [](const std::vector<double>& edges, double lo, double hi, size_t& first, size_t& last) {
        const size_t n = edges.size() - 1;
        if (hi < edges.front() || lo > edges.back()) return false;
        auto a = std::upper_bound(edges.begin(), edges.end(), lo);
        auto b = std::upper_bound(edges.begin(), edges.end(), hi);
        first = a == edges.begin() ? 0 : std::min(n - 1, size_t(a - edges.begin()) - 1);
        last = b == edges.begin() ? 0 : std::min(n - 1, size_t(b - edges.begin()) - 1);
        return true;
    };
    for (const Segment& s : all_) {
        const V2f d = s.b - s.a;
        const double len = std::sqrt(double(d.x) * d.x + double(d.y) * d.y);
        const int pieces = int(std::clamp(std::ceil(len / minCell), 1.0, 4096.0));
        for (int k = 0; k < pieces; ++k) {
            const V2f p = s.a + d * (float(k) / float(pieces)), q = s.a + d * (float(k + 1) / float(pieces));
            size_t i0, i1, j0, j1;
            if (!range(us, std::min(p.x, q.x), std::max(p.x, q.x), i0, i1) ||
                !range(vs, std::min(p.y, q.y), std::max(p.y, q.y), j0, j1))
                continue;
            // A piece on a cell edge may belong to either side.
            if (i0 > 0) --i0;
            if (j0 > 0) --j0;
            i1 = std::min(nu - 1, i1 + 1), j1 = std::min(nv - 1, j1 + 1);
            for (size_t j = j0; j <= j1; ++j)
                for (size_t i = i0; i <= i1; ++i) crossed[j * nu + i] = 1;
        }
    }
}

}  // namespace inkray::scene

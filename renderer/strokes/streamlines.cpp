#include "strokes/streamlines.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <numeric>
#include <unordered_map>

#include "util/arena.h"
#include "util/big_buffer.h"
#include "util/hash.h"

namespace inkray::strokes {

std::vector<int32_t> triangleNeighbors(const std::vector<uint32_t>& indices) {
    const size_t nt = indices.size() / 3;
    std::vector<int32_t> nb(nt * 3, -1);
    // Every (triangle, edge) by its sorted vertex pair; an edge with exactly two
    // uses joins them, one use is a boundary, more are non-manifold (no neighbours).
    std::vector<std::pair<uint64_t, uint32_t>> uses;
    uses.reserve(indices.size());
    for (size_t t = 0; t < nt; ++t)
        for (int k = 0; k < 3; ++k) {
            uint32_t a = indices[3 * t + size_t(k)], b = indices[3 * t + size_t((k + 1) % 3)];
            if (a == b) continue;
            if (a > b) std::swap(a, b);
            uses.push_back({uint64_t(a) << 32 | b, uint32_t(3 * t + size_t(k))});
        }
    tbb::parallel_sort(uses.begin(), uses.end());  // (the pairs are distinct: one order)
    for (size_t i = 0; i < uses.size();) {
        size_t j = i;
        while (j < uses.size() && uses[j].first == uses[i].first) ++j;
        if (j - i == 2) {
            nb[uses[i].second] = int32_t(uses[i + 1].second / 3);
            nb[uses[i + 1].second] = int32_t(uses[i].second / 3);
        }
        i = j;
    }
    return nb;
}

bool consistentlyOriented(const std::vector<uint32_t>& indices, const std::vector<int32_t>& neighbors) {
    for (size_t e = 0; e < neighbors.size(); ++e) {
        if (neighbors[e] < 0) continue;
        const size_t t = e / 3, k = e % 3;
        const uint32_t a = indices[3 * t + k], b = indices[3 * t + (k + 1) % 3];
        const uint32_t* u = &indices[3 * size_t(neighbors[e])];
        for (int c = 0; c < 3; ++c)  // u's corner b must be followed by a
            if (u[c] == b && u[(c + 1) % 3] != a) return false;
    }
    return true;
}

namespace {

struct Location {
    uint32_t tri = 0;
    float b[3] = {1, 0, 0};  // barycentric weights of the corners
};

struct Seed {
    Location at;
    bool dead = false;  // already near a line: it can only stay so
};

// Cells -> the samples in them: open addressing on the cell key (a step's stop
// query looks up about six cells, the tracing's main cost). The cells' samples
// live in an arena of the table's own.
template <class Item>
class CellTable {
public:
    using Items = std::vector<Item, ArenaAllocator<Item>>;
    const Items* find(int64_t key) const {
        if (keys_.empty()) return nullptr;
        for (size_t h = slot(key);; h = (h + 1) & mask_) {
            if (bucket_[h] == kEmpty) return nullptr;
            if (keys_[h] == key) return &items_[bucket_[h]];
        }
    }
    Items& operator[](int64_t key) {
        if (2 * (items_.size() + 1) > keys_.size()) grow();
        size_t h = slot(key);
        for (; bucket_[h] != kEmpty; h = (h + 1) & mask_)
            if (keys_[h] == key) return items_[bucket_[h]];
        keys_[h] = key, bucket_[h] = uint32_t(items_.size());
        return items_.emplace_back(ArenaAllocator<Item>(&arena_));
    }

private:
    static constexpr uint32_t kEmpty = ~0u;
    size_t slot(int64_t key) const { return size_t((uint64_t(key) * 0x9E3779B97F4A7C15ull) >> 17) & mask_; }
    void grow() {
        const size_t capacity = std::max<size_t>(64, 2 * keys_.size());
        std::vector<int64_t> keys(capacity);
        std::vector<uint32_t> bucket(capacity, kEmpty);
        mask_ = capacity - 1;
        for (size_t h = 0; h < keys_.size(); ++h) {
            if (bucket_[h] == kEmpty) continue;
            size_t g = slot(keys_[h]);
            while (bucket[g] != kEmpty) g = (g + 1) & mask_;
            keys[g] = keys_[h], bucket[g] = bucket_[h];
        }
        keys_.swap(keys), bucket_.swap(bucket);
    }
    std::vector<int64_t> keys_;
    std::vector<uint32_t> bucket_;  // index into items_, or kEmpty
    MonotonicArena arena_;  // (before items_: it outlives them)
    std::vector<Items> items_;
    size_t mask_ = 0;
};

class Tracer {
public:
    Tracer(const std::vector<V3f>& P, const std::vector<uint32_t>& idx, const DirectionField& f, const StreamlineOptions& o,
           const std::vector<int32_t>* neighbors)
        : P_(P), idx_(idx), f_(f), o_(o), nb_(neighbors && neighbors->size() == idx.size() ? *neighbors : triangleNeighbors(idx)),
          cell_(std::max(o.spacing, 1e-6f)) {
        unit_ = std::min(o.spacing, o.unitCap);
        const float a = o.rotation * float(M_PI) / 180;
        cosA_ = std::cos(a), sinA_ = std::sin(a);
        normals_.resize(idx.size() / 3);
        for (size_t t = 0; t < normals_.size(); ++t) {
            const V3f n = (P[idx[3 * t + 1]] - P[idx[3 * t]]).cross(P[idx[3 * t + 2]] - P[idx[3 * t]]);
            normals_[t] = n;  // zero for degenerate triangles
        }
        unitNormals_.resize(normals_.size());
        for (size_t t = 0; t < normals_.size(); ++t) unitNormals_[t] = normalizedOr(normals_[t], V3f(0, 0, 1));
    }

    std::vector<Streamline> run(const std::vector<Streamline>& existing) {
        std::vector<Streamline> lines;
        const size_t nt = idx_.size() / 3;
        std::deque<Seed> seeds;
        // Coarser lines block the new ones like finished lines do; their ids follow
        // the new lines' range (negative), so no new line mistakes one for itself.
        // Their side seeds are made in parallel while one thread inserts them (the
        // seeds do not depend on the grid), then queued in the lines' order.
        std::vector<size_t> usable;
        for (size_t i = 0; i < existing.size(); ++i) {
            const Streamline& line = existing[i];
            if (line.points.size() != line.triangles.size()) continue;
            bool inMesh = true;
            for (uint32_t t : line.triangles) inMesh &= t < nt;
            if (inMesh) usable.push_back(i);
        }
        std::vector<std::deque<Seed>> sideSeeds(usable.size());
        tbb::parallel_invoke([&] { for (size_t i : usable) insertLine(existing[i], -2 - int(i)); },
                             [&] {
                                 tbb::parallel_for(size_t(0), usable.size(),
                                                   [&](size_t k) { spawnSeeds(existing[usable[k]], sideSeeds[k]); });
                             });
        for (std::deque<Seed>& q : sideSeeds) seeds.insert(seeds.end(), q.begin(), q.end());
        // Face centroids in a scattered order (a fixed stride through the faces).
        size_t stride = 7919 % std::max<size_t>(nt, 1);
        if (stride == 0) stride = 1;
        while (nt > 1 && std::gcd(stride, nt) != 1) ++stride;
        size_t nextFace = 0, facesTried = 0;
        // Face centroids are checked ahead in parallel batches: one near a line stays
        // near one (lines are only added), and one clear of the lines is still clear
        // at its turn if no line was added since (`version` counts the lines added).
        // (On one thread a batch only checks faces again after a line: one at a time.)
        const bool alone = tbb::this_task_arena::max_concurrency() == 1;
        std::vector<uint8_t> faceNear(nt, 0);
        std::vector<uint32_t> faceClearAt(nt, 0);
        uint32_t version = 1;
        size_t batch = alone ? 1 : kFirstFaceBatch;
        std::vector<uint32_t> ahead;
        auto checkFacesAhead = [&] {
            ahead.clear();
            for (size_t t = nextFace, k = facesTried; k < nt && ahead.size() < batch; ++k, t = (t + stride) % nt)
                if (!faceNear[t] && normals_[t].length2() > 0) ahead.push_back(uint32_t(t));
            auto check = [&](const tbb::blocked_range<size_t>& r) {
                for (size_t k = r.begin(); k != r.end(); ++k) {
                    const uint32_t t = ahead[k];
                    if (nearOthers(position(centroid(t)), o_.spacing * 0.999f, -1, false))
                        faceNear[t] = 1;
                    else
                        faceClearAt[t] = version;
                }
            };
            const tbb::blocked_range<size_t> all(0, ahead.size(), 64);
            if (alone)
                check(all);
            else
                tbb::parallel_for(all, check);
        };
        // Each line depends on every line before it, so they are traced one by one,
        // their two halves at once. While one grows (the lines are not changed
        // then), the thread of its backward half, once done, queues the side seeds
        // of the line kept before it and, while the forward half still grows on
        // another thread, marks queued seeds that a line is already near: they are
        // still near one at their turn (lines are only added), so they are dropped
        // unchecked. The same lines for any thread count.
        std::deque<Seed> beside;  // the side seeds of line `pending`
        size_t pending = SIZE_MAX;
        bool besideMade = false;
        auto queuePending = [&] {
            if (pending == SIZE_MAX) return;
            if (!besideMade) spawnSeeds(lines[pending], beside);
            for (Seed& b : beside) seeds.push_back(b);
            beside.clear(), pending = SIZE_MAX, besideMade = false;
        };
        auto alongside = [&](const std::atomic<bool>& spare) {
            if (pending != SIZE_MAX && !besideMade) spawnSeeds(lines[pending], beside), besideMade = true;
            for (Seed& q : seeds) {
                if (!spare.load(std::memory_order_relaxed)) break;
                if (!q.dead && nearOthers(position(q.at), o_.spacing * 0.999f, -1, false)) q.dead = true;
            }
        };
        for (;;) {
            Location seed;
            bool checked = false;  // seed is clear of the lines
            while (!seeds.empty() && seeds.front().dead) seeds.pop_front();
            if (seeds.empty()) queuePending();  // (fresh seeds: none is marked)
            if (!seeds.empty()) {
                seed = seeds.front().at;
                seeds.pop_front();
            } else {
                if (facesTried >= nt) break;
                const size_t t = nextFace;
                const bool usableFace = normals_[t].length2() > 0;
                if (usableFace && !faceNear[t] && faceClearAt[t] != version) {
                    checkFacesAhead();
                    // A batch wholly near the lines: look further ahead next time.
                    if (!alone) batch = faceNear[t] ? std::min(2 * batch, kLastFaceBatch) : kFirstFaceBatch;
                }
                nextFace = (nextFace + stride) % nt;
                ++facesTried;
                if (!usableFace || faceNear[t]) continue;
                seed = centroid(uint32_t(t));  // (checked against the lines as they are)
                checked = true;
            }
            if (!checked && nearOthers(position(seed), o_.spacing * 0.999f, -1, false)) continue;
            Streamline line = traceFrom(seed, int(lines.size()), alongside);
            queuePending();
            float length = 0;
            for (size_t k = 1; k < line.points.size(); ++k) length += (line.points[k] - line.points[k - 1]).length();
            if (length < o_.minLength * unit_) continue;
            insertLine(line, int(lines.size()));
            ++version;
            lines.push_back(std::move(line));
            pending = lines.size() - 1;
        }
        queuePending();
        // Each point's curvature, interpolated from the corners (for stroke shading);
        // the lines are independent here.
        tbb::parallel_for(size_t(0), lines.size(), [&](size_t li) {
            Streamline& line = lines[li];
            line.curvature.resize(line.points.size(), 0.f);
            for (size_t k = 0; k < line.points.size(); ++k) {
                Location l;
                l.tri = line.triangles[k];
                if (!locate(line.points[k], l)) continue;
                const uint32_t* t = &idx_[3 * size_t(l.tri)];
                float c = 0;
                for (int i = 0; i < 3; ++i) {
                    const VertexCurvature& vc = f_.curvature.size() > t[i] ? f_.curvature[t[i]] : VertexCurvature();
                    c += l.b[i] * std::max(std::fabs(vc.k1), std::fabs(vc.k2));
                }
                line.curvature[k] = c;
            }
        });
        return lines;
    }

private:
    // Faces checked ahead at a time: the first batch, and at most (doubling while
    // whole batches are near the lines).
    static constexpr size_t kFirstFaceBatch = 256, kLastFaceBatch = 8192;

    static Location centroid(uint32_t t) {
        Location l;
        l.tri = t;
        l.b[0] = l.b[1] = l.b[2] = 1.f / 3;
        return l;
    }
    V3f position(const Location& l) const {
        const uint32_t* t = &idx_[3 * size_t(l.tri)];
        return P_[t[0]] * l.b[0] + P_[t[1]] * l.b[1] + P_[t[2]] * l.b[2];
    }
    const V3f& unitNormal(uint32_t t) const { return unitNormals_[t]; }

    // The field's line direction at a location, turned by the layer's rotation and
    // laid into the triangle's plane; zero if there is none.
    V3f fieldDirection(const Location& l) const {
        const V3f n = unitNormal(l.tri);
        V3f d = fieldAt(f_, idx_, l.tri, l.b[1], l.b[2]);
        d = d * cosA_ + n.cross(d) * sinA_;
        d -= n * d.dot(n);
        return d.length2() > 1e-12f ? d.normalized() : V3f(0, 0, 0);
    }

    // Walks `h` along direction `dir` (re-laid into each triangle's plane),
    // crossing edges; appends the crossings to `line` when given. Returns false at a
    // boundary.
    bool walk(Location& l, V3f dir, float h, Streamline* line) const {
        for (int guard = 0; guard < 64 && h > 0; ++guard) {
            const uint32_t* t = &idx_[3 * size_t(l.tri)];
            const V3f n = unitNormal(l.tri);
            dir -= n * dir.dot(n);
            if (!(dir.length2() > 1e-12f)) return false;
            dir.normalize();
            const V3f p0 = P_[t[0]], e1 = P_[t[1]] - p0, e2 = P_[t[2]] - p0;
            // Barycentric change per unit of motion along dir (in the plane).
            const float d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2);
            const float det = d11 * d22 - d12 * d12;
            if (!(det > 0)) return false;
            const float r1 = dir.dot(e1), r2 = dir.dot(e2);
            const float db1 = (d22 * r1 - d12 * r2) / det, db2 = (d11 * r2 - d12 * r1) / det;
            const float db[3] = {-db1 - db2, db1, db2};
            // The first corner weight to reach zero.
            float s = h;
            int exitCorner = -1;
            for (int k = 0; k < 3; ++k)
                if (db[k] < 0) {
                    const float sk = -l.b[k] / db[k];
                    if (sk < s) s = sk, exitCorner = k;
                }
            for (int k = 0; k < 3; ++k) l.b[k] = std::max(0.f, l.b[k] + db[k] * s);
            const float sum = l.b[0] + l.b[1] + l.b[2];
            for (float& w : l.b) w /= sum;
            h -= s;
            if (exitCorner < 0) return true;
            // Across the edge opposite the exit corner, into the neighbour.
            l.b[exitCorner] = 0;
            const int edge = (exitCorner + 1) % 3;
            const int32_t next = nb_[3 * size_t(l.tri) + size_t(edge)];
            if (next < 0) return false;
            if (line) line->points.push_back(position(l)), line->triangles.push_back(l.tri);
            const uint32_t va = t[(exitCorner + 1) % 3], vb = t[(exitCorner + 2) % 3];
            const float wa = l.b[(exitCorner + 1) % 3], wb = l.b[(exitCorner + 2) % 3];
            Location m;
            m.tri = uint32_t(next);
            const uint32_t* u = &idx_[3 * size_t(next)];
            for (int k = 0; k < 3; ++k) m.b[k] = u[k] == va ? wa : (u[k] == vb ? wb : 0.f);
            l = m;
            if (!(normals_[l.tri].length2() > 0)) return false;
        }
        return h <= 0;
    }

    // One line through the seed, its forward and backward halves at once (the line
    // is not among the lines while it grows, so they are independent). `alongside`
    // runs after the backward half, given a flag that is set while the forward half
    // grows on another thread.
    template <class Alongside>
    Streamline traceFrom(const Location& seed, int id, Alongside&& alongside) const {
        Streamline halves[2];
        auto half = [&](int side) {
            Streamline& s = halves[side];
            Location l = seed;
            V3f prev = fieldDirection(l) * (side ? -1.f : 1.f);
            if (!(prev.length2() > 0)) return;
            s.points.push_back(position(l)), s.triangles.push_back(l.tri);
            const float h = o_.step * unit_;
            while (s.points.size() < o_.maxPoints / 2) {
                // Classic RK4 on the surface: the field sampled at the start, twice
                // half a step ahead and a whole step ahead, each probe walked over
                // the mesh and sign-aligned to the previous direction (a line field).
                auto probe = [&](const V3f& along, float dist, V3f& out) {
                    Location q = l;
                    if (dist > 0 && !walk(q, along, dist, nullptr)) return false;
                    out = fieldDirection(q);
                    if (out.dot(prev) < 0) out = -out;
                    return out.length2() > 0 && out.dot(prev) >= 0.5f;  // else a singularity or a U-turn
                };
                V3f k1, k2, k3, k4;
                if (!probe(prev, 0, k1) || !probe(k1, h * 0.5f, k2) || !probe(k2, h * 0.5f, k3) || !probe(k3, h, k4)) break;
                V3f d = k1 + (k2 + k3) * 2.f + k4;
                if (!(d.length2() > 1e-12f)) break;
                d.normalize();
                if (!walk(l, d, h, &s)) break;
                const V3f p = position(l);
                if (nearOthers(p, o_.stopDistance * o_.spacing, id, true)) break;
                s.points.push_back(p), s.triangles.push_back(l.tri);
                prev = d;
            }
        };
        // `busy`: the forward half is growing on another thread (none waits on this one).
        std::atomic<bool> busy{false};
        if (fieldDirection(seed).length2() > 0) {  // (else neither half starts: no line)
            tbb::parallel_invoke(
                [&] {
                    busy.store(true, std::memory_order_relaxed);
                    half(0);
                    busy.store(false, std::memory_order_relaxed);
                },
                [&] {
                    half(1);
                    alongside(busy);
                });
        } else {
            alongside(busy);
        }
        Streamline line;
        for (size_t k = halves[1].points.size(); k-- > 1;)
            line.points.push_back(halves[1].points[k]), line.triangles.push_back(halves[1].triangles[k]);
        line.points.insert(line.points.end(), halves[0].points.begin(), halves[0].points.end());
        line.triangles.insert(line.triangles.end(), halves[0].triangles.begin(), halves[0].triangles.end());
        return line;
    }

    // Seed candidates a spacing to either side of the line, about every spacing.
    void spawnSeeds(const Streamline& line, std::deque<Seed>& seeds) const {
        float along = o_.spacing;
        for (size_t k = 1; k < line.points.size(); ++k) {
            along += (line.points[k] - line.points[k - 1]).length();
            if (along < o_.spacing) continue;
            along = 0;
            Location l;
            l.tri = line.triangles[k];
            if (!locate(line.points[k], l)) continue;
            const V3f d = line.points[k] - line.points[k - 1];
            const V3f side = unitNormal(l.tri).cross(d);
            for (float sign : {1.f, -1.f}) {
                Location s = l;
                if (walk(s, side * sign, o_.spacing, nullptr)) seeds.push_back({s});
            }
        }
    }

    // Each sample remembers how far it is from its line's nearer tip: a growing
    // line may come closer there (the lines then taper into the gap).
    void insertLine(const Streamline& line, int id) {
        const size_t n = line.points.size();
        float length = 0;
        for (size_t k = 1; k < n; ++k) length += (line.points[k] - line.points[k - 1]).length();
        // Chords of up to an eighth of a spacing (the steps of a hierarchy's coarse
        // lines are much shorter than their spacing): fewer samples per cell, and a
        // chord strays from the line by a negligible fraction of the stop distance.
        const float chord = o_.spacing / 8;
        float fromStart = 0, sinceLast = 0;
        size_t last = 0;
        for (size_t k = 1; k < n; ++k) {
            const float d = (line.points[k] - line.points[k - 1]).length();
            fromStart += d, sinceLast += d;
            if (k + 1 < n && sinceLast + (line.points[k + 1] - line.points[k]).length() <= chord) continue;
            insert(line.points[last], line.points[k], id, std::min(fromStart, length - fromStart));
            last = k, sinceLast = 0;
        }
        if (n == 1) insert(line.points[0], line.points[0], id, 0);
    }

    // Barycentrics of a point of triangle l.tri.
    bool locate(const V3f& p, Location& l) const {
        const uint32_t* t = &idx_[3 * size_t(l.tri)];
        const V3f p0 = P_[t[0]], e1 = P_[t[1]] - p0, e2 = P_[t[2]] - p0, w = p - p0;
        const float d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2), det = d11 * d22 - d12 * d12;
        if (!(det > 0)) return false;
        const float w1 = w.dot(e1), w2 = w.dot(e2);
        const float b1 = (d22 * w1 - d12 * w2) / det, b2 = (d11 * w2 - d12 * w1) / det;
        l.b[1] = std::clamp(b1, 0.f, 1.f), l.b[2] = std::clamp(b2, 0.f, 1.f - l.b[1]), l.b[0] = 1 - l.b[1] - l.b[2];
        return true;
    }

    // Every accepted line's segments, each the axis of a cylinder (a capsule) a
    // growing line may not enter, hashed into every cell (of a spacing) its box
    // touches, so a query looks at the cells within its radius.
    struct Sample {
        V3f a, b;
        int line;
        float tip;     // arc length to the nearer end of its line
        V3f mid;     // (a + b) / 2
        float half;  // |b - a| / 2: no point of the segment is farther from mid
    };
    static int64_t key(int x, int y, int z) { return gridCellKey(x, y, z); }
    int cellOf(float v) const { return int(std::floor(v / cell_)); }
    void insert(const V3f& a, const V3f& b, int line, float tip) {
        for (int z = cellOf(std::min(a.z, b.z)); z <= cellOf(std::max(a.z, b.z)); ++z)
            for (int y = cellOf(std::min(a.y, b.y)); y <= cellOf(std::max(a.y, b.y)); ++y)
                for (int x = cellOf(std::min(a.x, b.x)); x <= cellOf(std::max(a.x, b.x)); ++x)
                    grid_[key(x, y, z)].push_back({a, b, line, tip, (a + b) * 0.5f, (b - a).length() * 0.5f});
    }
    static float segmentDistance2(const V3f& p, const V3f& a, const V3f& b) {
        const V3f ab = b - a;
        const float l2 = ab.length2();
        const float t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.f, 1.f) : 0.f;
        return (a + ab * t - p).length2();
    }
    // `nearTips`: a growing line may come to `tipApproach` of the distance where the
    // other line ends within a spacing (it then tapers into the gap); seeds may not.
    bool nearOthers(const V3f& p, float r, int self, bool nearTips) const {
        const int cx = int(std::floor(p.x / cell_)), cy = int(std::floor(p.y / cell_)), cz = int(std::floor(p.z / cell_));
        const int reach = int(std::ceil(r / cell_));
        const float scale = cell_ + std::fabs(p.x) + std::fabs(p.y) + std::fabs(p.z);  // of the rounding
        const float margin = r * 1e-3f + 1e-5f * scale;
        auto inCell = [&](int x, int y, int z) {
            const auto* cell = grid_.find(key(x, y, z));
            if (!cell) return false;
            for (const Sample& s : *cell) {
                if (s.line == self) continue;
                const float rr = nearTips && s.tip < o_.spacing ? r * o_.tipApproach : r;
                // A sample whose ball around its middle is clear of the query's by a
                // margin (well past the test's rounding) is farther than rr: skipped.
                const float clear = rr + s.half + margin;
                if ((p - s.mid).length2() > clear * clear) continue;
                if (segmentDistance2(p, s.a, s.b) < rr * rr) return true;
            }
            return false;
        };
        // The point's own cell first: most hits are there. Then the cells the ball
        // of radius r touches (a segment within r has a point in one of them; the
        // ball is padded against rounding): at most 8 when r is under a cell.
        if (inCell(cx, cy, cz)) return true;
        const float pad = r * 1e-3f + 1e-6f * scale;
        const float rr = (nearTips ? r * std::max(1.f, o_.tipApproach) : r) + pad;  // the largest radius asked
        const int x0 = std::max(cx - reach, cellOf(p.x - rr)), x1 = std::min(cx + reach, cellOf(p.x + rr));
        const int y0 = std::max(cy - reach, cellOf(p.y - rr)), y1 = std::min(cy + reach, cellOf(p.y + rr));
        const int z0 = std::max(cz - reach, cellOf(p.z - rr)), z1 = std::min(cz + reach, cellOf(p.z + rr));
        for (int z = z0; z <= z1; ++z)
            for (int y = y0; y <= y1; ++y)
                for (int x = x0; x <= x1; ++x)
                    if ((x != cx || y != cy || z != cz) && inCell(x, y, z)) return true;
        return false;
    }

    const std::vector<V3f>& P_;
    const std::vector<uint32_t>& idx_;
    const DirectionField& f_;
    StreamlineOptions o_;
    std::vector<int32_t> nb_;
    std::vector<V3f> normals_, unitNormals_;
    float cell_;
    float cosA_ = 1, sinA_ = 0;
    float unit_ = 0;  // of step and minLength
    CellTable<Sample> grid_;
};

}  // namespace

std::vector<Streamline> traceStreamlines(const std::vector<V3f>& P, const std::vector<uint32_t>& indices,
                                         const DirectionField& field, const StreamlineOptions& options,
                                         const std::vector<Streamline>& existing,
                                         const std::vector<int32_t>* neighbors) {
    if (indices.size() < 3 || field.direction.size() != P.size() || !(options.spacing > 0) || !std::isfinite(options.spacing))
        return {};
    for (uint32_t i : indices)
        if (i >= P.size()) return {};  // documented: a mesh with bad indices gets no lines
    return Tracer(P, indices, field, options, neighbors).run(existing);
}

}  // namespace inkray::strokes

namespace inkray::strokes {

std::vector<std::vector<float>> neighbourGaps(const std::vector<Streamline>& lines, float reach, size_t count) {
    const size_t nl = std::min(count, lines.size());
    std::vector<std::vector<float>> gaps(nl);
    if (!(reach > 0)) return gaps;
    // Chords hashed into every cell (of size `reach`) their bounding boxes touch,
    // so a query looks at the 27 cells around a point. All chords are known before
    // the first query: each line's (cell, chord) pairs are made in parallel, sorted
    // by cell in parallel, and a table of the distinct cells points at each cell's
    // run of chords (a gap is the least over a cell's chords: their order in it
    // does not matter).
    struct Seg {
        V3f a, b;  // a chord between two of the line's points
        uint32_t line;
    };
    struct Placed {
        int64_t cell;
        Seg seg;
    };
    const float inv = 1 / reach;
    auto cellOf = [&](float v) { return int(std::floor(v * inv)); };
    const auto key = gridCellKey;
    // Chords of up to reach / 4: a line sampled much finer than the reach (a
    // hierarchy's coarse levels) puts fewer segments in each cell, and where a
    // chord crosses the query's plane is within a sagitta of the line's crossing.
    const float chord = reach / 4;
    auto forEachChord = [&](size_t i, auto&& f) {
        const auto& pts = lines[i].points;
        size_t last = 0;
        float since = 0;
        for (size_t k = 1; k < pts.size(); ++k) {
            since += (pts[k] - pts[k - 1]).length();
            if (k + 1 < pts.size() && since + (pts[k + 1] - pts[k]).length() <= chord) continue;
            const V3f a = pts[last], b = pts[k];
            for (int z = cellOf(std::min(a.z, b.z)); z <= cellOf(std::max(a.z, b.z)); ++z)
                for (int y = cellOf(std::min(a.y, b.y)); y <= cellOf(std::max(a.y, b.y)); ++y)
                    for (int x = cellOf(std::min(a.x, b.x)); x <= cellOf(std::max(a.x, b.x)); ++x)
                        f(Placed{key(x, y, z), Seg{a, b, uint32_t(i)}});
            last = k, since = 0;
        }
    };
    // Each line's count, then its pairs in its own range.
    std::vector<size_t> lineStart(nl + 1, 0);
    tbb::parallel_for(size_t(0), nl, [&](size_t i) { forEachChord(i, [&](const Placed&) { ++lineStart[i + 1]; }); });
    for (size_t i = 0; i < nl; ++i) lineStart[i + 1] += lineStart[i];
    std::vector<Placed, DefaultInitAllocator<Placed>> placed(lineStart[nl]);
    tbb::parallel_for(size_t(0), nl, [&](size_t i) {
        size_t at = lineStart[i];
        forEachChord(i, [&](const Placed& p) { placed[at++] = p; });
    });
    tbb::parallel_sort(placed.begin(), placed.end(), [](const Placed& x, const Placed& y) { return x.cell < y.cell; });
    std::vector<Seg, DefaultInitAllocator<Seg>> segs(placed.size());
    tbb::parallel_for(size_t(0), placed.size(), [&](size_t j) { segs[j] = placed[j].seg; });
    // Open addressing over the distinct cells, at most half full: slot -> cell key,
    // and its range of chords.
    size_t cells = 0;
    for (size_t j = 0; j < placed.size(); ++j) cells += j == 0 || placed[j].cell != placed[j - 1].cell;
    size_t capacity = 16;
    while (capacity < 2 * cells) capacity *= 2;
    const size_t mask = capacity - 1;
    std::vector<int64_t> slotKey(capacity, 0);
    std::vector<uint8_t> used(capacity, 0);
    std::vector<uint32_t> first(capacity, 0), past(capacity, 0);
    auto slotOf = [&](int64_t k, bool insert) -> int64_t {
        size_t h = size_t(uint64_t(k) * 0x9E3779B97F4A7C15ull >> 20) & mask;
        for (;; h = (h + 1) & mask) {
            if (!used[h]) {
                if (!insert) return -1;
                used[h] = 1, slotKey[h] = k;
                return int64_t(h);
            }
            if (slotKey[h] == k) return int64_t(h);
        }
    };
    for (size_t j = 0; j < placed.size();) {
        size_t e = j + 1;
        while (e < placed.size() && placed[e].cell == placed[j].cell) ++e;
        const size_t h = size_t(slotOf(placed[j].cell, true));
        first[h] = uint32_t(j), past[h] = uint32_t(e);
        j = e;
    }
    placed = {};
    // The gap at points about reach / 2 (a spacing) apart along each line,
    // interpolated between (it changes over spacings, not steps).
    auto gapAt = [&](size_t i, size_t k) {
        const auto& pts = lines[i].points;
        const V3f p = pts[k];
        const V3f t = normalizedOr(pts[std::min(k + 1, pts.size() - 1)] - pts[k > 0 ? k - 1 : 0], V3f(0, 0, 0));
        if (t.length2() == 0) return reach;
        const int cx = cellOf(p.x), cy = cellOf(p.y), cz = cellOf(p.z);
        float best2 = reach * reach;
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const int64_t h = slotOf(key(cx + dx, cy + dy, cz + dz), false);
                    if (h < 0) continue;
                    for (uint32_t j = first[size_t(h)]; j < past[size_t(h)]; ++j) {
                        const Seg& sg = segs[j];
                        if (sg.line == i) continue;
                        const float da = (sg.a - p).dot(t), db = (sg.b - p).dot(t);
                        if ((da > 0 && db > 0) || (da < 0 && db < 0) || da == db) continue;
                        const V3f q = sg.a + (sg.b - sg.a) * (da / (da - db));
                        best2 = std::min(best2, (q - p).length2());
                    }
                }
        return std::sqrt(best2);
    };
    const float stride = reach * 0.5f;
    // (Each line's gaps on their own: the chords are all placed.)
    tbb::parallel_for(size_t(0), nl, [&](size_t i) {
        const auto& pts = lines[i].points;
        const size_t n = pts.size();
        gaps[i].assign(n, reach);
        if (n == 0) return;
        std::vector<float> arc(n, 0.f);
        for (size_t k = 1; k < n; ++k) arc[k] = arc[k - 1] + (pts[k] - pts[k - 1]).length();
        size_t prev = 0;
        gaps[i][0] = gapAt(i, 0);
        for (size_t k = 1; k < n; ++k) {
            if (arc[k] - arc[prev] < stride && k + 1 < n) continue;
            gaps[i][k] = gapAt(i, k);
            for (size_t j = prev + 1; j < k; ++j) {
                const float u = arc[k] > arc[prev] ? (arc[j] - arc[prev]) / (arc[k] - arc[prev]) : 0.f;
                gaps[i][j] = gaps[i][prev] + (gaps[i][k] - gaps[i][prev]) * u;
            }
            prev = k;
        }
    });
    return gaps;
}

}  // namespace inkray::strokes

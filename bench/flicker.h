// Temporal coherence of hatching (issue 6, docs/animation.md): how much of the ink
// of frame t+1 is not the ink of frame t carried along with the surface.
//
// Every pixel of frame t+1 inside a moving object gets its reference position: the
// surface point in the object's own space (P, or Pref where the mesh has one,
// through the inverse of the object's transform in that frame). The same point is
// found in frame t (the nearest reference position among that object's pixels,
// refined to a sub-pixel position by the local linear fit of the reference
// positions) and the ink there is resampled (Catmull-Rom). flicker = the mean absolute
// difference of the ink over those pixels. Ink is the pen-and-ink pass's `hatch`
// layer combined with the `strokes` layer's coverage. Shared by bench/flicker_bench
// and the tests.
#pragma once
#include "bench_roots.h"
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "output/image.h"
#include "render/camera.h"
#include "bench_session.h"
#include "render/renderer.h"
#include "scene/scene_builder.h"
#include "util/hash.h"

namespace inkray::flicker {

struct Frame {
    output::Image image;
    scene::SceneDesc scene;
};

// Renders frames `wanted` of a RIB text (named `path`, for relative paths) at
// res x res*aspect (0: as the file says).
// `spp` overrides PixelSamples (0: as the file says).
inline std::map<int, Frame> renderFrames(const std::string& text, const std::string& path,
                                         const std::set<int>& wanted, int xres = 0, int yres = 0,
                                         int threads = 2, int spp = 0) {
    std::map<int, Frame> out;
    rib::FrameControl fc;
    fc.wanted = [&](int f) { return wanted.count(f) > 0; };
    scene::BuilderOptions bo = bench::builderOptions();
    bo.frames = &fc;
    scene::SceneBuilder b(
        [&](scene::SceneDesc&& s) {
            if (xres > 0) s.options.xres = xres, s.options.yres = yres;
            render::RenderSettings rs;
            rs.session = &bench::session();
            rs.threads = threads;
            rs.samplesOverride = spp;
            render::Renderer r(s, rs);
            Frame f;
            f.image = r.render().at(0);
            f.scene = std::move(s);
            out[f.scene.options.frame] = std::move(f);
        },
        bo);
    b.parseString(text, path);
    return out;
}

inline std::string readText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// The screen-space baseline of the same animation: every Surface "penink" becomes
// Surface "screenhatch" (lines fixed to the raster) and the stroke layers go.
inline std::string screenSpaceVersion(const std::string& rib) {
    std::istringstream in(rib);
    std::string line, out;
    while (std::getline(in, line)) {
        if (line.find("Attribute \"strokes\"") != std::string::npos) continue;
        const size_t s = line.find("Surface \"penink\"");
        if (s != std::string::npos)
            line = line.substr(0, s) + "Surface \"screenhatch\" \"float spacing\" [8]";
        out += line + "\n";
    }
    return out;
}

struct Result {
    double flicker = 0;  // mean |ink(t+1) - ink(t) carried along|
    double ink = 0;      // mean ink of frame t+1 over the same pixels
    double relative() const {
        return ink > 0 ? flicker / ink : 0;
    }                   // the share of the ink that does not follow
    size_t pixels = 0;  // pixels compared
    std::map<std::string, double> perObject;
};

namespace detail {

inline int chan(const output::Image& im, const std::string& n) {
    return im.channelIndex(n);
}

// Ink per pixel: 1 - (1 - hatch)(1 - strokes.A).
// A Gaussian of one pixel first: the sub-pixel resampling of the carried frame
// must not count as change (lines a few pixels apart keep their contrast).
inline std::vector<float> ink(const output::Image& im) {
    const int h = chan(im, "hatch"), s = chan(im, "strokes.A");
    const int W = im.width, H = im.height;
    std::vector<float> v(size_t(W) * size_t(H), 0.f), t(v.size());
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float* p = im.at(x, y);
            const float a = h >= 0 ? p[h] : 0.f, b = s >= 0 ? p[s] : 0.f;
            v[size_t(y) * size_t(W) + size_t(x)] = 1 - (1 - a) * (1 - b);
        }
    const float k[5] = {0.0545f, 0.2442f, 0.4026f, 0.2442f, 0.0545f};  // sigma = 1 px, normalized
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s2 = 0;
            for (int i = -2; i <= 2; ++i)
                s2 += k[i + 2] * v[size_t(y * W + std::clamp(x + i, 0, W - 1))];
            t[size_t(y * W + x)] = s2;
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s2 = 0;
            for (int i = -2; i <= 2; ++i)
                s2 += k[i + 2] * t[size_t(std::clamp(y + i, 0, H - 1) * W + x)];
            v[size_t(y * W + x)] = s2;
        }
    return v;
}

// Reference positions per pixel (object space), and the object id; pixels at an
// object's edge (a neighbour with another id) get id 0 (P is blended there).
inline void references(const Frame& f, std::vector<V3f>& ref, std::vector<uint32_t>& ids) {
    const output::Image& im = f.image;
    const int W = im.width, H = im.height;
    const int pc = chan(im, "P.R"), rc = chan(im, "Pref.R"), ic = chan(im, "id");
    ref.assign(size_t(W * H), V3f(0));
    ids.assign(size_t(W * H), 0);
    if (pc < 0 || ic < 0) return;
    std::map<uint32_t, const scene::Mesh*> byId;
    for (const scene::Mesh& m : f.scene.meshes) byId[m.objectId] = &m;
    std::map<uint32_t, M44d> inverse;
    for (auto& [id, m] : byId) inverse[id] = m->objectToWorld.inverse();
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float* p = im.at(x, y);
            const uint32_t id = uint32_t(std::lround(p[ic]));
            bool interior = id != 0 && byId.count(id);
            for (int dy = -1; dy <= 1 && interior; ++dy)
                for (int dx = -1; dx <= 1 && interior; ++dx) {
                    const int xx = std::clamp(x + dx, 0, W - 1), yy = std::clamp(y + dy, 0, H - 1);
                    interior = uint32_t(std::lround(im.at(xx, yy)[ic])) == id;
                }
            if (!interior) continue;
            const scene::Mesh& m = *byId[id];
            const bool hasPref = rc >= 0 && m.findPrimvar("Pref");
            const V3f w =
                hasPref ? V3f(p[rc], p[rc + 1], p[rc + 2]) : V3f(p[pc], p[pc + 1], p[pc + 2]);
            ref[size_t(y * W + x)] = xformPoint(inverse[id], w);
            ids[size_t(y * W + x)] = id;
        }
}

// Catmull-Rom resampling (bilinear would smear patterns a few pixels wide and
// count that as change). (x, y) in pixel-centre coordinates.
inline float bicubic(const std::vector<float>& v, int W, int H, float x, float y) {
    auto w = [](float t, float* k) {
        const float t2 = t * t, t3 = t2 * t;
        k[0] = 0.5f * (-t3 + 2 * t2 - t);
        k[1] = 0.5f * (3 * t3 - 5 * t2 + 2);
        k[2] = 0.5f * (-3 * t3 + 4 * t2 + t);
        k[3] = 0.5f * (t3 - t2);
    };
    const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
    float kx[4], ky[4];
    w(x - float(x0), kx), w(y - float(y0), ky);
    float sum = 0;
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
            const int xx = std::clamp(x0 - 1 + i, 0, W - 1), yy = std::clamp(y0 - 1 + j, 0, H - 1);
            sum += kx[i] * ky[j] * v[size_t(yy * W + xx)];
        }
    return sum;
}

}  // namespace detail

// Frame a (t) carried onto frame b (t + 1), over the objects named in `objects`
// (Attribute "identifier" names; empty: every object that moves).
// `errors` (optional): per pixel of b, the difference (-1 where not compared).
inline Result measure(const Frame& a, const Frame& b, const std::set<std::string>& objects = {},
                      std::vector<float>* errors = nullptr) {
    Result r;
    const int W = b.image.width, H = b.image.height;
    if (a.image.width != W || a.image.height != H) return r;
    std::vector<V3f> refA, refB;
    std::vector<uint32_t> idA, idB;
    detail::references(a, refA, idA);
    detail::references(b, refB, idB);
    const std::vector<float> inkA = detail::ink(a.image), inkB = detail::ink(b.image);
    // Object names by id (ids are 1-based indices into objectNames).
    auto nameOf = [&](uint32_t id) {
        return id >= 1 && id <= b.scene.objectNames.size() ? b.scene.objectNames[id - 1]
                                                           : std::string();
    };
    // Frame a's pixels hashed by reference position, per object, in cells of about
    // two pixel footprints: the 99th percentile of the steps between neighbouring
    // pixels (the largest is a jump across a fold of the object: a cell that size
    // would hold most of it, and the search would take quadratic time).
    std::map<uint32_t, std::vector<float>> steps;
    for (int y = 0; y + 1 < H; ++y)
        for (int x = 0; x + 1 < W; ++x) {
            const size_t i = size_t(y * W + x);
            if (!idA[i] || idA[i + 1] != idA[i]) continue;
            steps[idA[i]].push_back((refA[i + 1] - refA[i]).length());
        }
    std::map<uint32_t, float> cellOf;
    for (auto& [id, v] : steps) {
        auto at = v.begin() + long(v.size() * 99 / 100);
        std::nth_element(v.begin(), at, v.end());
        cellOf[id] = 2 * *at;
    }
    const auto key = gridCellKey;
    std::map<uint32_t, std::unordered_map<int64_t, std::vector<uint32_t>>> grid;
    for (size_t i = 0; i < refA.size(); ++i) {
        if (!idA[i] || !(cellOf[idA[i]] > 0)) continue;
        const float c = cellOf[idA[i]];
        const V3f q = refA[i] / c;
        grid[idA[i]][key(int(std::floor(q.x)), int(std::floor(q.y)), int(std::floor(q.z)))]
            .push_back(uint32_t(i));
    }
    // Objects without Pref move rigidly: their object-to-world transform in frame a.
    std::map<uint32_t, M44d> rigid;
    for (const scene::Mesh& m : a.scene.meshes)
        if (!m.findPrimvar("Pref")) rigid[m.objectId] = m.objectToWorld;
    const render::CameraModel camA(a.scene.options, a.scene.camera);
    std::map<std::string, std::pair<double, size_t>> sums;
    double inkSum = 0;
    if (errors) errors->assign(size_t(W) * size_t(H), -1.f);
    // Pixel i of frame b against the ink carried from frame a.
    auto add = [&](size_t i, const std::string& name, float carried) {
        const double e = std::fabs(double(inkB[i]) - double(carried));
        auto& s = sums[name];
        s.first += e, ++s.second;
        inkSum += inkB[i];
        if (errors) (*errors)[i] = float(e);
    };
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y * W + x);
            const uint32_t id = idB[i];
            if (!id || !grid.count(id)) continue;
            const std::string name = nameOf(id);
            if (!objects.empty() && !objects.count(name)) continue;
            const float c = cellOf[id];
            const V3f q = refB[i] / c;
            const int cx = int(std::floor(q.x)), cy = int(std::floor(q.y)),
                      cz = int(std::floor(q.z));
            float best = c * c;
            int bj = -1;
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        auto it = grid[id].find(key(cx + dx, cy + dy, cz + dz));
                        if (it == grid[id].end()) continue;
                        for (uint32_t j : it->second) {
                            const float d = (refA[j] - refB[i]).length2();
                            if (d < best) best = d, bj = int(j);
                        }
                    }
            if (bj < 0) continue;  // not seen in frame a (disoccluded)
            const int x0 = bj % W, y0 = bj / W;
            // Rigid objects: the exact position in frame a, projected.
            if (rigid.count(id)) {
                V2f ra;
                float depth;
                if (!camA.project(xformPoint(rigid[id], refB[i]), ra, depth)) continue;
                add(i, name, detail::bicubic(inkA, W, H, ra.x - 0.5f, ra.y - 0.5f));
                continue;
            }
            // Deforming ones: ref(y0 + delta) ~ ref(y0) + J delta, least squares.
            const int xs = x0 + 1 < W ? 1 : -1, ys = y0 + 1 < H ? 1 : -1;
            const V3f r0 = refA[size_t(bj)], ex = (refA[size_t(bj + xs)] - r0) * float(xs),
                      ey = (refA[size_t(bj + ys * W)] - r0) * float(ys);
            const V3f d = refB[i] - r0;
            const float a11 = ex.dot(ex), a12 = ex.dot(ey), a22 = ey.dot(ey),
                        det = a11 * a22 - a12 * a12;
            float u = 0, v = 0;
            if (det > 1e-30f) {
                u = (a22 * ex.dot(d) - a12 * ey.dot(d)) / det;
                v = (a11 * ey.dot(d) - a12 * ex.dot(d)) / det;
            }
            u = std::clamp(u, -1.f, 1.f), v = std::clamp(v, -1.f, 1.f);
            add(i, name, detail::bicubic(inkA, W, H, float(x0) + u, float(y0) + v));
        }
    double total = 0;
    for (auto& [name, s] : sums) {
        r.perObject[name] = s.second ? s.first / double(s.second) : 0;
        total += s.first, r.pixels += s.second;
    }
    r.flicker = r.pixels ? total / double(r.pixels) : 0;
    r.ink = r.pixels ? inkSum / double(r.pixels) : 0;
    return r;
}

}  // namespace inkray::flicker

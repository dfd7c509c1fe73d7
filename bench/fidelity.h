// Picture fidelity of pen-and-ink hatching, measured the way an illustrator would
// look at it (issue 11, docs/penink.md "Measured"): a ground plane running to the
// horizon (grey wash, ink runs wider than a pen, moire), a sphere (pole blobs, tone
// by angle to each family's planes), a tone ramp (tone error, the darkest coverage,
// whether light lines are dark or grey) and a cube (creases outlined). The scenes
// are scenes/fidelity/*.rib; bench/fidelity_bench prints the figures and the unit
// tests hold them. Shared by both.
#pragma once
#include "bench_roots.h"
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "output/image.h"
#include "bench_session.h"
#include "render/renderer.h"
#include "flicker.h"
#include "scene/scene_builder.h"

namespace inkray::fidelity {

inline std::string sceneDir() { return std::string(INKRAY_SOURCE_DIR) + "/scenes/fidelity/"; }

// Renders scenes/fidelity/<name>.rib with `prefix` RIB before it (options that
// override the file's), `spp` samples per pixel (0: the file's).
inline output::Image renderScene(const std::string& name, const std::string& prefix = "", int spp = 0,
                                 strokes::StrokeSet* strokesOut = nullptr) {
    const std::string path = sceneDir() + name + ".rib";
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    scene::SceneDesc s;
    scene::SceneBuilder b([&](scene::SceneDesc&& f) { s = std::move(f); }, bench::builderOptions());
    b.parseString(prefix + "\n" + text.str(), path);
    render::RenderSettings rs;
    rs.session = &bench::session();
    rs.samplesOverride = spp;
    render::Renderer r(s, rs);
    output::Image img = r.render().at(0);
    if (strokesOut) *strokesOut = r.strokes();
    return img;
}

// One channel of an image as a W x H plane.
inline std::vector<float> plane(const output::Image& img, const std::string& channel) {
    const int c = img.channelIndex(channel);
    std::vector<float> v(size_t(img.width) * size_t(img.height), 0.f);
    if (c < 0) return v;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) v[size_t(y) * size_t(img.width) + size_t(x)] = img.at(x, y)[c];
    return v;
}

// Separable Gaussian blur of `v` weighted by `mask` (normalized over the mask, so
// what is outside does not leak in); pixels outside the mask come out 0.
inline std::vector<float> maskedBlur(const std::vector<float>& v, const std::vector<float>& mask, int W, int H,
                                     float sigma) {
    const int r = int(std::ceil(3 * sigma));
    std::vector<float> k(size_t(2 * r + 1));
    for (int i = -r; i <= r; ++i) k[size_t(i + r)] = std::exp(-0.5f * float(i * i) / (sigma * sigma));
    const size_t n = size_t(W) * size_t(H);
    std::vector<float> a(n), m(n), ta(n), tm(n);
    for (size_t i = 0; i < n; ++i) a[i] = v[i] * mask[i], m[i] = mask[i];
    auto pass = [&](const std::vector<float>& src, std::vector<float>& dst, bool horizontal) {
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                double s = 0;
                for (int i = -r; i <= r; ++i) {
                    const int xx = horizontal ? x + i : x, yy = horizontal ? y : y + i;
                    if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
                    s += k[size_t(i + r)] * src[size_t(yy) * size_t(W) + size_t(xx)];
                }
                dst[size_t(y) * size_t(W) + size_t(x)] = float(s);
            }
    };
    pass(a, ta, true), pass(ta, a, false), pass(m, tm, true), pass(tm, m, false);
    std::vector<float> out(n, 0.f);
    for (size_t i = 0; i < n; ++i) out[i] = mask[i] > 0 && m[i] > 1e-6f ? a[i] / m[i] : 0.f;
    return out;
}

// 1-D squared distance transform (Felzenszwalb and Huttenlocher): d[i] = min_j
// (i - j)^2 + f[j].
inline void distance1d(const std::vector<double>& f, std::vector<double>& d) {
    const int n = int(f.size());
    std::vector<int> v(static_cast<size_t>(n));
    std::vector<double> z(static_cast<size_t>(n) + 1);
    int k = 0;
    v[0] = 0, z[0] = -1e30, z[1] = 1e30;
    for (int q = 1; q < n; ++q) {
        double s;
        while (true) {
            const int p = v[size_t(k)];
            s = ((f[size_t(q)] + double(q) * q) - (f[size_t(p)] + double(p) * p)) / (2.0 * q - 2.0 * p);
            if (s <= z[size_t(k)] && k > 0) --k;
            else break;
        }
        if (s <= z[size_t(k)]) {  // k == 0 and the new parabola is lower everywhere
            v[0] = q, z[1] = 1e30;
            continue;
        }
        ++k, v[size_t(k)] = q, z[size_t(k)] = s, z[size_t(k) + 1] = 1e30;
    }
    k = 0;
    for (int q = 0; q < n; ++q) {
        while (z[size_t(k) + 1] < q) ++k;
        const int p = v[size_t(k)];
        d[size_t(q)] = double(q - p) * (q - p) + f[size_t(p)];
    }
}

// For each pixel of `on`, the width of its ink region across the narrow side: twice
// the Euclidean distance to the nearest pixel not in the set, less one (a strip w
// pixels wide gives w, a crossing of two such strips at most w sqrt 2, a blob its
// size; a row or column run would call a crossing as long as the lines). 0 off
// the set.
inline std::vector<int> runWidths(const std::vector<char>& on, int W, int H) {
    const double inf = 1e20;
    std::vector<double> g(on.size());
    for (size_t i = 0; i < on.size(); ++i) g[i] = on[i] ? inf : 0;
    std::vector<double> f(size_t(std::max(W, H))), d(f.size());
    for (int x = 0; x < W; ++x) {
        f.resize(size_t(H)), d.resize(size_t(H));
        for (int y = 0; y < H; ++y) f[size_t(y)] = g[size_t(y) * size_t(W) + size_t(x)];
        distance1d(f, d);
        for (int y = 0; y < H; ++y) g[size_t(y) * size_t(W) + size_t(x)] = d[size_t(y)];
    }
    std::vector<int> out(on.size(), 0);
    for (int y = 0; y < H; ++y) {
        f.resize(size_t(W)), d.resize(size_t(W));
        for (int x = 0; x < W; ++x) f[size_t(x)] = g[size_t(y) * size_t(W) + size_t(x)];
        distance1d(f, d);
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * size_t(W) + size_t(x);
            if (on[i]) out[i] = std::max(1, int(std::lround(2 * std::sqrt(std::min(d[size_t(x)], 1e12)) - 1)));
        }
    }
    return out;
}

// The first row (from the top) where the ground covers the middle of the frame.
inline int horizonRow(const output::Image& img) {
    const int a = img.channelIndex("A");
    for (int y = 0; y < img.height; ++y) {
        int covered = 0;
        for (int x = 0; x < img.width; ++x) covered += img.at(x, y)[a] > 0.99f;
        if (covered > img.width / 2) return y;
    }
    return img.height;
}

struct Ground {
    double greyMax = 0;   // worst 16-row band's fraction of ground pixels with 0.2 < ink < 0.8
    int runMaxPx = 0;     // widest ink run (ink > 0.5) across its narrow side
    int horizon = 0;      // the horizon's row
    int runX = 0, runY = 0;  // where the widest run is
};

inline Ground measureGround(const output::Image& img) {
    Ground g;
    const int W = img.width, H = img.height;
    const std::vector<float> ink = plane(img, "ink"), a = plane(img, "A");
    g.horizon = horizonRow(img);
    std::vector<char> on(ink.size(), 0);
    for (size_t i = 0; i < ink.size(); ++i) on[i] = a[i] > 0.99f && ink[i] > 0.5f;
    const std::vector<int> runs = runWidths(on, W, H);
    for (int y0 = g.horizon + 2; y0 + 16 <= H; y0 += 16) {
        int grey = 0, all = 0;
        for (int y = y0; y < y0 + 16; ++y)
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * size_t(W) + size_t(x);
                if (a[i] < 0.99f) continue;
                ++all, grey += ink[i] > 0.2f && ink[i] < 0.8f;
                if (runs[i] > g.runMaxPx) g.runMaxPx = runs[i], g.runX = x, g.runY = y;
            }
        if (all) g.greyMax = std::max(g.greyMax, double(grey) / all);
    }
    return g;
}

// The mean |Gaussian-blurred difference| of two renders' ink over the ground
// (sigma in pixels): low-frequency error such as moire, not per-pixel sampling.
// Only the first `rows` rows count; the rows below give the blur its context (at
// a crop's edge it would see half its window and leave unmatched line edges).
inline double blurredResidual(const output::Image& a, const output::Image& b, float sigma, int rows = 1 << 30) {
    const int W = a.width, H = a.height;
    const std::vector<float> ia = plane(a, "ink"), ib = plane(b, "ink"), al = plane(a, "A"), bl = plane(b, "A");
    std::vector<float> d(ia.size()), m(ia.size());
    for (size_t i = 0; i < ia.size(); ++i) m[i] = al[i] > 0.99f && bl[i] > 0.99f, d[i] = ia[i] - ib[i];
    const std::vector<float> bd = maskedBlur(d, m, W, H, sigma);
    double s = 0;
    int n = 0;
    for (size_t i = 0; i < std::min(bd.size(), size_t(W) * size_t(std::min(rows, H))); ++i)
        if (m[i] > 0) s += std::fabs(bd[i]), ++n;
    return n ? s / n : 0;
}

// Moire under the horizon of the ground scene: the band of 48 rows under the
// horizon (a crop of the same frame, with 12 rows more below for the blur's
// context), its 1-spp render's blurred residual against an 8x8-spp render, and the
// same for a second 8x8 render of another seed (the sampling noise floor). With
// `otherPrefix`, a second 1-spp render with it added is measured against the same
// references (residualOther).
struct Horizon {
    double residual1 = 0, residual8x8 = 0, residualOther = 0;
    output::Image band1, band8x8;  // the 1-spp and 8x8-spp renders of the band
    double ratio() const { return residual8x8 > 0 ? residual1 / residual8x8 : 0.0; }
    double ratioOther() const { return residual8x8 > 0 ? residualOther / residual8x8 : 0.0; }
};
inline Horizon measureHorizon(const std::string& name, const std::string& prefix, int horizonRow, int height,
                              const std::string& otherPrefix = "") {
    const int bandRows = 48, contextRows = 12;
    const float y0 = float(horizonRow + 2) / float(height), y1 = float(horizonRow + 2 + bandRows + contextRows) / float(height);
    char crop[96];
    std::snprintf(crop, sizeof crop, "CropWindow 0 1 %.5f %.5f\n", double(y0), double(y1));
    Horizon h;
    h.band1 = renderScene(name, prefix + crop, 1);
    h.band8x8 = renderScene(name, prefix + crop, 64);
    const output::Image ref2 = renderScene(name, prefix + crop + "Option \"inkray\" \"int seed\" [7]\n", 64);
    h.residual1 = blurredResidual(h.band1, h.band8x8, 3, bandRows);
    h.residual8x8 = blurredResidual(ref2, h.band8x8, 3, bandRows);
    if (!otherPrefix.empty())
        h.residualOther = blurredResidual(renderScene(name, prefix + otherPrefix + crop, 1), h.band8x8, 3, bandRows);
    return h;
}

inline double percentile(std::vector<float> v, double q) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[size_t(q * double(v.size() - 1))];
}

// penink's default plane normals (shaders/penink.sl), normalized.
inline std::vector<V3f> defaultDirections() {
    const float k = 0.26795f;
    return {V3f(1, -1, -k).normalized(), V3f(1, k, 1).normalized(), V3f(-k, -1, 1).normalized()};
}

struct Sphere {
    double poleBinErrMax = 0;  // worst 10-degree bin (angle to a family's planes) |mean ink - mean target|
    int solidMaxPx = 0;        // widest solid-ink region (ink > 0.95) where the target is below 0.7
    double lightInkP95 = 0;    // 95th percentile ink of the inked pixels (> 0.05) where the target is below 0.3
};

// scenes/fidelity/sphere.rib: world-space N and P; the light from (-1, 1, -1); the
// target tone min(1 - N.L, 0.9).
inline Sphere measureSphere(const output::Image& img, float maxCoverage = 0.9f) {
    Sphere r;
    const int W = img.width, H = img.height;
    const std::vector<float> ink = plane(img, "ink"), a = plane(img, "A"), nx = plane(img, "N.R"), ny = plane(img, "N.G"),
                             nz = plane(img, "N.B");
    const V3f toLight = V3f(-1, 1, -1).normalized();
    const std::vector<V3f> dirs = defaultDirections();
    std::vector<float> target(ink.size(), 0.f);
    std::vector<char> solid(ink.size(), 0);
    std::vector<float> light;
    // Sums per family and bin: ink, target, count.
    std::vector<double> si(dirs.size() * 9, 0), st(dirs.size() * 9, 0), sn(dirs.size() * 9, 0);
    for (int y = 2; y < H - 2; ++y)
        for (int x = 2; x < W - 2; ++x) {
            const size_t i = size_t(y) * size_t(W) + size_t(x);
            if (a[i] < 0.999f) continue;
            const V3f n = V3f(nx[i], ny[i], nz[i]).normalized();
            target[i] = std::min(1 - std::max(0.f, n.dot(toLight)), maxCoverage);
            solid[i] = ink[i] > 0.95f && target[i] < 0.7f;
            if (target[i] < 0.3f && ink[i] > 0.05f) light.push_back(ink[i]);
            for (size_t f = 0; f < dirs.size(); ++f) {
                const float ang = std::acos(std::min(1.f, std::fabs(n.dot(dirs[f])))) * 180 / float(M_PI);
                const size_t bin = f * 9 + size_t(std::min(8, int(ang / 10)));
                si[bin] += ink[i], st[bin] += target[i], sn[bin] += 1;
            }
        }
    for (size_t b = 0; b < si.size(); ++b)
        if (sn[b] >= 400) r.poleBinErrMax = std::max(r.poleBinErrMax, std::fabs(si[b] - st[b]) / sn[b]);
    for (int w : runWidths(solid, W, H)) r.solidMaxPx = std::max(r.solidMaxPx, w);
    r.lightInkP95 = percentile(light, 0.95);
    return r;
}

struct Ramp {
    double errMax = 0;          // worst patch |mean ink - target|
    double darkCoverageMax = 0; // the darkest patch's mean ink
    double lightInkP95 = 0;     // 95th percentile ink of the inked pixels of the light patches (target <= 0.35)
    std::vector<double> mean, target;
};

// scenes/fidelity/ramp.rib: ten patches 100 px wide, patch k lit at k/9.
inline Ramp measureRamp(const output::Image& img, float maxCoverage = 0.9f, const std::string& channel = "ink") {
    Ramp r;
    const std::vector<float> ink = plane(img, channel);
    std::vector<float> light;
    const int W = img.width, H = img.height, pw = W / 10;
    for (int k = 0; k < 10; ++k) {
        const double target = std::min(1.0 - k / 9.0, double(maxCoverage));
        double s = 0;
        int n = 0;
        for (int y = H / 10; y < H - H / 10; ++y)
            for (int x = k * pw + pw / 10; x < (k + 1) * pw - pw / 10; ++x) {
                const float v = ink[size_t(y) * size_t(W) + size_t(x)];
                s += v, ++n;
                if (target > 0 && target <= 0.35 && v > 0.05f) light.push_back(v);
            }
        r.mean.push_back(s / n), r.target.push_back(target);
        r.errMax = std::max(r.errMax, std::fabs(s / n - target));
        r.darkCoverageMax = std::max(r.darkCoverageMax, s / n);
    }
    r.lightInkP95 = percentile(light, 0.95);
    return r;
}

// scenes/fidelity/cube.rib: a crease lies between two pixels two apart, both wholly
// on the cube, whose geometric normals (Ng) differ by more than 30 degrees (the
// alpha is not kept after the pen-and-ink pass, so "on the cube" is a unit Ng);
// the figure is the fraction of them with ink in `channel` (> 0.5: the outline
// pass's "outline", or the stroke layer's "strokes.A") within a pixel of the pixel
// between.
inline double measureCreases(const output::Image& img, const std::string& channel = "outline") {
    const int W = img.width, H = img.height;
    const std::vector<float> outline = plane(img, channel), gx = plane(img, "Ng.R"), gy = plane(img, "Ng.G"),
                             gz = plane(img, "Ng.B");
    auto ng = [&](int x, int y) {
        const size_t i = size_t(y) * size_t(W) + size_t(x);
        return V3f(gx[i], gy[i], gz[i]);
    };
    auto onCube = [](const V3f& n) { return n.length() > 0.99f; };
    int creases = 0, drawn = 0;
    const float cos30 = std::cos(30 * float(M_PI) / 180);
    auto check = [&](int x0, int y0, int x1, int y1) {
        const V3f p = ng(x0, y0), q = ng(x1, y1);
        if (!onCube(p) || !onCube(q) || p.normalized().dot(q.normalized()) >= cos30) return;
        ++creases;
        const int cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
        float best = 0;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) best = std::max(best, outline[size_t(cy + dy) * size_t(W) + size_t(cx + dx)]);
        drawn += best > 0.5f;
    };
    for (int y = 2; y < H - 3; ++y)
        for (int x = 2; x < W - 3; ++x) check(x, y, x + 2, y), check(x, y, x, y + 2);
    return creases ? double(drawn) / creases : 0;
}

struct Silhouette {
    double shortPiecesFrac = 0;  // solid pieces shorter than 4 px, of all solid pieces
    double inkRatio = 0;         // mean stroke ink within 2 px of the silhouette over the body's (> 4 px inside)
    size_t pieces = 0;
};

// Stroke pieces of a render (the Renderer's strokes()) and its image: the
// object's coverage (A) gives the silhouette.
inline Silhouette measureSilhouette(const output::Image& img, const strokes::StrokeSet& set) {
    Silhouette r;
    size_t shortOnes = 0;
    for (const strokes::StrokePiece& p : set.pieces) {
        if (p.dot || p.points.size() < 2) continue;
        float len = 0;
        for (size_t k = 1; k < p.points.size(); ++k) len += (p.points[k] - p.points[k - 1]).length();
        ++r.pieces, shortOnes += len < 4;
    }
    r.shortPiecesFrac = r.pieces ? double(shortOnes) / double(r.pieces) : 0;
    const int W = img.width, H = img.height;
    const std::vector<float> a = plane(img, "A"), ink = plane(img, "strokes.A");
    std::vector<char> inside(a.size());
    for (size_t i = 0; i < a.size(); ++i) inside[i] = a[i] > 0.5f;
    // runWidths is 2 d - 1 for the distance d to the nearest outside pixel.
    const std::vector<int> w = runWidths(inside, W, H);
    double nearSum = 0, bodySum = 0;
    size_t nearN = 0, bodyN = 0;
    for (size_t i = 0; i < w.size(); ++i) {
        if (!inside[i]) continue;
        const double d = (w[i] + 1) / 2.0;
        if (d <= 2) nearSum += ink[i], ++nearN;
        else if (d > 4) bodySum += ink[i], ++bodyN;
    }
    const double body = bodyN ? bodySum / double(bodyN) : 0;
    r.inkRatio = body > 0 && nearN ? nearSum / double(nearN) / body : 0;
    return r;
}

// A 9-frame dolly, 2% closer each frame, towards `object` (default: a sphere) lit
// from the upper left: `surface` binds the look (a shader, or a stroke layer over
// the default surface).
inline std::string dollyScene(const std::string& surface, const std::string& object = "Sphere 1 -1 1 360") {
    std::string rib =
        "Option \"searchpath\" \"string archive\" [\"../../../shared/models:&\"]\n"
        "Option \"penink\" \"int composite\" [1]\nOption \"strokes\" \"string composite\" [\"over\"] "
        "\"string cache\" [\"off\"]\nFormat 480 480 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\n"
        "Projection \"perspective\" \"fov\" [30]\n";
    for (int f = 1; f <= 9; ++f) {
        char cam[64];
        std::snprintf(cam, sizeof cam, "Translate 0 0 %.6f\n", 4.2 * std::pow(0.98, f - 1));
        rib += "FrameBegin " + std::to_string(f) + "\nDisplay \"dolly.exr\" \"openexr\" \"rgba\"\n"
               "Display \"+dolly.exr\" \"openexr\" \"P\"\nDisplay \"+dolly.exr\" \"openexr\" \"id\"\n" +
               cam + "WorldBegin\nLightSource \"distantlight\" 1 \"from\" [-1 1 -1] \"to\" [0 0 0]\n"
               "Attribute \"identifier\" \"name\" [\"ball\"]\n" + surface + "\n" + object +
               "\nWorldEnd\nFrameEnd\n";
    }
    return rib;
}

// The worst frame-to-frame change of the dolly (frame t carried onto t + 1 through
// P, bench/flicker.h) over the median: 1 when nothing pops.
inline double dollyPopRatio(const std::string& surface, const std::string& object,
                            std::vector<double>* perPair = nullptr) {
    std::set<int> frames;
    for (int f = 1; f <= 9; ++f) frames.insert(f);
    const auto F = flicker::renderFrames(dollyScene(surface, object), sceneDir() + "dolly.rib", frames);
    std::vector<double> d;
    for (int f = 1; f < 9; ++f)
        if (F.count(f) && F.count(f + 1)) d.push_back(flicker::measure(F.at(f), F.at(f + 1), {"ball"}).flicker);
    if (perPair) *perPair = d;
    if (d.empty()) return 0;
    std::vector<double> sorted = d;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted[sorted.size() / 2];
    return median > 0 ? sorted.back() / median : 0;
}

}  // namespace inkray::fidelity

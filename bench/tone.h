// Tone fidelity of hatching: the ink coverage a hatching shader draws on a lit
// sphere, blurred with a Gaussian of about the line spacing, against the tone it
// should give, 1 - diffuse (N.L). Shared by bench/tone_bench and the tests.
#pragma once
#include "bench_roots.h"
#include <cmath>
#include <string>
#include <vector>

#include "bench_session.h"
#include "output/image.h"
#include "render/renderer.h"
#include "scene/scene_builder.h"

namespace inkray::tone {

// A unit sphere 5 units in front of the camera, lit by one distant light from the
// upper left, hatched by `surface` (a Surface request with its parameters).
inline std::string sphereScene(const std::string& surface, int res, int spp) {
    return "Format " + std::to_string(res) + " " + std::to_string(res) + " 1\n" +
           "PixelSamples " + std::to_string(spp) + " 1\nPixelFilter \"box\" 1 1\n"
           "Projection \"perspective\" \"fov\" [30]\n"
           "Display \"tone.exr\" \"openexr\" \"rgba\"\nDisplayChannel \"float ink\"\n"
           "Display \"+tone.exr\" \"openexr\" \"ink\"\nDisplay \"+tone.exr\" \"openexr\" \"N\"\n"
           "Translate 0 0 5\nWorldBegin\n"
           "LightSource \"distantlight\" 1 \"from\" [-1 1 -1] \"to\" [0 0 0] \"intensity\" [1]\n" +
           surface + "\nSphere 1 -1 1 360\nWorldEnd\n";
}

struct Result {
    double mae = 0;  // mean |blurred ink - (1 - N.L)| over the sphere
    int pixels = 0;
    // Per pixel (W x H, -1 off the sphere): the blurred ink and the target tone.
    std::vector<float> blurred, target;
};

// `sigma` in pixels. The blur is normalized over the sphere's pixels only, so the
// background does not leak in at the silhouette.
inline Result measure(const output::Image& img, float sigma) {
    const int W = img.width, H = img.height;
    const int ink = img.channelIndex("ink"), a = img.channelIndex("A");
    const int nx = img.channelIndex("N.R"), ny = img.channelIndex("N.G"), nz = img.channelIndex("N.B");
    Result r;
    if (ink < 0 || a < 0 || nx < 0) return r;
    const V3f L = V3f(1, -1, 1).normalized() * -1.f;  // toward the light
    const int rad = int(std::ceil(3 * sigma));
    std::vector<float> k(size_t(2 * rad + 1));
    for (int i = -rad; i <= rad; ++i) k[size_t(i + rad)] = std::exp(-0.5f * float(i * i) / (sigma * sigma));
    auto at = [&](int x, int y, int c) { return img.at(x, y)[c]; };
    // Separable blur of ink * mask and of mask.
    std::vector<float> m(size_t(W * H)), v(size_t(W * H)), tm(size_t(W * H)), tv(size_t(W * H));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float inside = at(x, y, a) >= 0.999f ? 1.f : 0.f;
            m[size_t(y * W + x)] = inside, v[size_t(y * W + x)] = inside * at(x, y, ink);
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float sm = 0, sv = 0;
            for (int i = -rad; i <= rad; ++i) {
                const int xx = x + i;
                if (xx < 0 || xx >= W) continue;
                sm += k[size_t(i + rad)] * m[size_t(y * W + xx)], sv += k[size_t(i + rad)] * v[size_t(y * W + xx)];
            }
            tm[size_t(y * W + x)] = sm, tv[size_t(y * W + x)] = sv;
        }
    double sum = 0;
    r.blurred.assign(size_t(W * H), -1.f), r.target.assign(size_t(W * H), -1.f);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (m[size_t(y * W + x)] < 1) continue;
            float sm = 0, sv = 0;
            for (int i = -rad; i <= rad; ++i) {
                const int yy = y + i;
                if (yy < 0 || yy >= H) continue;
                sm += k[size_t(i + rad)] * tm[size_t(yy * W + x)], sv += k[size_t(i + rad)] * tv[size_t(yy * W + x)];
            }
            const V3f n = V3f(at(x, y, nx), at(x, y, ny), at(x, y, nz)).normalized();
            const float target = 1 - std::max(0.f, n.dot(L));
            sum += std::fabs(sv / sm - target);
            r.blurred[size_t(y * W + x)] = sv / sm, r.target[size_t(y * W + x)] = target;
            ++r.pixels;
        }
    r.mae = r.pixels ? sum / r.pixels : 0;
    return r;
}

inline output::Image render(const std::string& rib) {
    scene::SceneDesc s;
    scene::SceneBuilder b([&](scene::SceneDesc&& f) { s = std::move(f); }, bench::builderOptions());
    b.parseString(rib, "tone.rib");
    render::RenderSettings rs;
    rs.session = &bench::session();
    render::Renderer r(s, rs);
    return r.render().at(0);
}

}  // namespace inkray::tone

#include "render/passes/penink_pass.h"

#include <algorithm>
#include <cmath>

#include "output/oiio_backend.h"
#include "shading/vm/noise.h"
#include "util/diagnostics.h"

namespace inkray::render {

namespace {

// Separable Gaussian blur of a W x H float plane.
void blur(std::vector<float>& v, int W, int H, float sigma) {
    if (sigma <= 0) return;
    const int r = int(std::ceil(3 * sigma));
    std::vector<float> k(size_t(2 * r + 1));
    float sum = 0;
    for (int i = -r; i <= r; ++i) sum += k[size_t(i + r)] = std::exp(-0.5f * float(i * i) / (sigma * sigma));
    for (float& w : k) w /= sum;
    std::vector<float> t(v.size());
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -r; i <= r; ++i) s += k[size_t(i + r)] * v[size_t(y) * size_t(W) + size_t(std::clamp(x + i, 0, W - 1))];
            t[size_t(y) * size_t(W) + size_t(x)] = s;
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -r; i <= r; ++i) s += k[size_t(i + r)] * t[size_t(std::clamp(y + i, 0, H - 1)) * size_t(W) + size_t(x)];
            v[size_t(y) * size_t(W) + size_t(x)] = s;
        }
}

}  // namespace

PeninkLayers peninkPass(const scene::PeninkOptions& o, float* image, int W, int H, int C, int ciOffset, int alphaOffset,
                        int edgeOffset, int inkOffset, int normalOffset) {
    PeninkLayers L;
    const size_t n = size_t(W) * size_t(H);
    L.hatch.assign(n, 0.f), L.outline.assign(n, 0.f), L.paper.assign(n * 3, 0.f);
    auto px = [&](int x, int y) { return image + (size_t(y) * size_t(W) + size_t(x)) * size_t(C); };
    // Edge pixels: a facing-ratio or depth gradient above its threshold, a change of
    // object (central differences, one pixel each way), or a crease: the shading
    // normals one pixel either side, both on the surface, more than the crease
    // angle apart. (Two faces at equal angles to the view have the same facing
    // ratio, so the edge buffer alone can never find the crease between them.)
    const bool creases = normalOffset >= 0 && o.creaseAngle > 0 && o.creaseAngle < 180;
    const float creaseCos = std::cos(o.creaseAngle * float(M_PI) / 180.f);
    // Unit normals of the pixels wholly on a surface (zero elsewhere), found once.
    std::vector<V3f> unit(creases ? n : 0, V3f(0, 0, 0));
    if (creases)
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const float* p = px(x, y);
                if (p[alphaOffset] < 0.99f) continue;
                const V3f N(p[normalOffset], p[normalOffset + 1], p[normalOffset + 2]);
                const float len = N.length();
                if (len > 1e-6f) unit[size_t(y) * size_t(W) + size_t(x)] = N * (1 / len);
            }
    auto crease = [&](int x0, int y0, int x1, int y1) {
        const V3f& a = unit[size_t(y0) * size_t(W) + size_t(x0)];
        const V3f& b = unit[size_t(y1) * size_t(W) + size_t(x1)];
        return a.length2() > 0 && b.length2() > 0 && a.dot(b) < creaseCos;
    };
    std::vector<float> edge(n, 0.f);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float* c = px(x, y) + edgeOffset;
            const float* l = px(std::max(x - 1, 0), y) + edgeOffset;
            const float* r = px(std::min(x + 1, W - 1), y) + edgeOffset;
            const float* u = px(x, std::max(y - 1, 0)) + edgeOffset;
            const float* d = px(x, std::min(y + 1, H - 1)) + edgeOffset;
            const float gf = std::hypot(r[0] - l[0], d[0] - u[0]) * 0.5f;
            const float gd = std::hypot(r[1] - l[1], d[1] - u[1]) * 0.5f;
            const float gi = std::max({std::fabs(r[2] - c[2]), std::fabs(l[2] - c[2]), std::fabs(d[2] - c[2]), std::fabs(u[2] - c[2])});
            const bool bent = creases && ((x > 0 && x + 1 < W && crease(x - 1, y, x + 1, y)) ||
                                          (y > 0 && y + 1 < H && crease(x, y - 1, x, y + 1)));
            edge[size_t(y) * size_t(W) + size_t(x)] =
                (gf > o.facingThreshold || gd > o.depthThreshold || gi > o.objectThreshold || bent) ? 1.f : 0.f;
        }
    // The pen's width: every pixel within half the width of an edge pixel.
    const float radius = std::max(0.f, o.outlineWidth * 0.5f);
    const int ri = int(std::ceil(radius));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float v = 0;
            for (int dy = -ri; dy <= ri && v < 1; ++dy)
                for (int dx = -ri; dx <= ri && v < 1; ++dx) {
                    const int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
                    if (float(dx * dx + dy * dy) > radius * radius + 0.25f) continue;
                    v = std::max(v, edge[size_t(yy) * size_t(W) + size_t(xx)]);
                }
            L.outline[size_t(y) * size_t(W) + size_t(x)] = v;
        }
    blur(L.outline, W, H, o.outlineSoftness);
    // Paper: colour x image x grain.
    output::Image tex;
    bool hasTex = false;
    if (!o.paperTexture.empty()) {
        std::string why;
        output::OiioBackend* oiio = output::oiioBackendOrNull(&why);
        hasTex = oiio && oiio->read(o.paperTexture, tex).empty() && tex.width > 0 && tex.height > 0 && tex.channels() > 0;
        if (!hasTex)
            L.warnings.push_back({SourceLoc{}, "Option \"penink\" \"papertexture\": cannot read " + o.paperTexture + "; plain paper"});
    }
    // The paper image stretched over the frame, bilinear between its pixel centres.
    auto paperAt = [&](float u, float v) {
        const float fx = std::clamp(u * float(tex.width) - 0.5f, 0.f, float(tex.width - 1));
        const float fy = std::clamp(v * float(tex.height) - 0.5f, 0.f, float(tex.height - 1));
        const int x0 = int(fx), y0 = int(fy), x1 = std::min(x0 + 1, tex.width - 1), y1 = std::min(y0 + 1, tex.height - 1);
        const float ax = fx - float(x0), ay = fy - float(y0);
        const int nc = tex.channels();
        V3f c;
        for (int k = 0; k < 3; ++k) {
            const int ch = nc >= 3 ? k : 0;
            const float top = tex.at(x0, y0)[ch] * (1 - ax) + tex.at(x1, y0)[ch] * ax;
            const float bottom = tex.at(x0, y1)[ch] * (1 - ax) + tex.at(x1, y1)[ch] * ax;
            c[k] = top * (1 - ay) + bottom * ay;
        }
        return c;
    };
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            V3f paper = o.paperColor;
            if (hasTex) paper *= paperAt((float(x) + 0.5f) / float(W), (float(y) + 0.5f) / float(H));
            if (o.paperGrain > 0) {
                // Fibres: fine noise stretched along x, and a coarser mottling.
                const float g = 0.6f * vm::noise::perlin2(float(x) * 0.35f, float(y) * 1.1f, 11) +
                                0.4f * vm::noise::perlin2(float(x) * 0.06f, float(y) * 0.06f, 12);
                paper *= 1 - o.paperGrain * 0.5f * (0.5f + 0.5f * g);
            }
            const size_t i = size_t(y) * size_t(W) + size_t(x);
            L.paper[3 * i] = paper.x, L.paper[3 * i + 1] = paper.y, L.paper[3 * i + 2] = paper.z;
        }
    // The composite: the shaded surface (its hatching already in it) over paper,
    // printed on the paper's texture, under the outlines.
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * size_t(W) + size_t(x);
            float* p = px(x, y);
            const float a = std::clamp(p[alphaOffset], 0.f, 1.f);
            L.hatch[i] = p[inkOffset];
            const float line = std::clamp(L.outline[i] * o.outlineStrength, 0.f, 1.f);
            for (int c = 0; c < 3; ++c) {
                const float paperC = L.paper[3 * i + size_t(c)];
                const float base = o.paperColor[c] > 0 ? paperC / o.paperColor[c] : 0.f;  // the paper's texture alone
                const float surface = p[ciOffset + c] * base + (1 - a) * paperC;       // over the paper
                p[ciOffset + c] = surface * (1 - line) + o.penColor[c] * line;
            }
            p[alphaOffset] = 1;
        }
    return L;
}

}  // namespace inkray::render

#include "shading/default_surface.h"

#include "shading/builtin_lights.h"

#include <algorithm>
#include <cmath>

namespace inkray::shading {

void DefaultSurface::shade(const ShadingContext& ctx, const ShadingBatch& b, ShadingOutputs& out) {
    const size_t n = b.count;
    const scene::SceneDesc& scene = *ctx.scene;
    out.resize(n);
    // Accumulated irradiance factor per point (before Cs), and the shading normal
    // faced toward the viewer.
    auto& rr = rr_, &rg = rg_, &rb = rb_;
    auto& lit = lit_;
    rr.assign(n, 0.f), rg.assign(n, 0.f), rb.assign(n, 0.f), lit.assign(n, 0);
    // The shading normal faced toward the viewer (faceforward(N, I)).
    auto facing = [&](size_t i) {
        const V3f nn = b.N.get(i);
        return nn.dot(b.I.get(i)) > 0 ? -nn : nn;
    };
    for (uint32_t li = 0; li < scene.lights.size(); ++li) {
        const scene::Light& L = scene.lights[li];
        who_.resize(n);
        size_t count = 0;
        uint32_t lastAttr = UINT32_MAX;
        bool lastOn = false;
        for (size_t i = 0; i < n; ++i) {
            if (b.attributes[i] != lastAttr) {  // runs of one attribute set are common
                lastAttr = b.attributes[i];
                const auto& ls = scene.attributes[lastAttr].lights;
                lastOn = std::find(ls.begin(), ls.end(), li) != ls.end();
            }
            who_[count] = uint32_t(i);
            count += lastOn;
        }
        who_.resize(count);
        if (who_.empty()) continue;
        if (L.type == scene::LightType::Ambient) {
            for (uint32_t i : who_) {
                rr[i] += L.color.x, rg[i] += L.color.y, rb[i] += L.color.z;
                lit[i] = 1;
            }
            continue;
        }
        // One pass: the cosine term, and a shadow ray only where it is positive.
        const size_t cap = who_.size();
        ox_.resize(cap), oy_.resize(cap), oz_.resize(cap), dx_.resize(cap), dy_.resize(cap), dz_.resize(cap);
        tn_.resize(cap), tf_.resize(cap), vis_.resize(cap), cos_.resize(cap);
        const LightCone cone(L);
        size_t m = 0;
        for (size_t k = 0; k < cap; ++k) {
            const uint32_t i = who_[k];
            lit[i] = 1;
            const V3f P = b.P.get(i);
            V3f toLight;
            float dist, atten;
            cone.toward(L, P, toLight, dist, atten);
            const float cosine = facing(i).dot(toLight) * atten;
            if (!(cosine > 0)) continue;
            who_[m] = i;
            cos_[m] = cosine;
            vis_[m] = 1;
            if (L.shadows) {
                // Shadow ray offset along the geometric normal; near the terminator
                // (the facet at 60 degrees or more from the light) it leaves from the
                // smooth surface instead, or the neighbouring facets would shadow it.
                V3f ng = b.Ng.get(i);
                float ngl = ng.dot(toLight);
                if (ngl < 0) ng = -ng, ngl = -ngl;
                const V3f o = ngl < 0.5f ? b.shadowOrigin(i, toLight) : P;
                const float eps = 1e-4f * (1.f + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
                ox_[m] = o.x + ng.x * eps, oy_[m] = o.y + ng.y * eps, oz_[m] = o.z + ng.z * eps;
                dx_[m] = toLight.x, dy_[m] = toLight.y, dz_[m] = toLight.z;
                tn_[m] = 0;
                tf_[m] = std::isfinite(dist) ? dist * (1 - 1e-4f) : INFINITY;
            }
            ++m;
        }
        if (L.shadows && m)
            ctx.tracer->occluded(m, ox_.data(), oy_.data(), oz_.data(), dx_.data(), dy_.data(), dz_.data(),
                                 tn_.data(), tf_.data(), vis_.data(), ctx.rayDepth);
        for (size_t k = 0; k < m; ++k) {
            uint32_t i = who_[k];
            float w = cos_[k] * vis_[k];
            rr[i] += L.color.x * w, rg[i] += L.color.y * w, rb[i] += L.color.z * w;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        if (!lit[i]) {
            // Headlight: light from the eye.
            float il = std::sqrt(b.I.x[i] * b.I.x[i] + b.I.y[i] * b.I.y[i] + b.I.z[i] * b.I.z[i]);
            float c = il > 0 ? -facing(i).dot(b.I.get(i)) / il : 1.f;
            rr[i] = rg[i] = rb[i] = std::max(c, 0.f);
        }
        float ox = b.Os.x[i], oy = b.Os.y[i], oz = b.Os.z[i];
        out.Oi.x[i] = ox, out.Oi.y[i] = oy, out.Oi.z[i] = oz;
        out.Ci.x[i] = b.Cs.x[i] * rr[i] * ox;
        out.Ci.y[i] = b.Cs.y[i] * rg[i] * oy;
        out.Ci.z[i] = b.Cs.z[i] * rb[i] * oz;
    }
}

}  // namespace inkray::shading

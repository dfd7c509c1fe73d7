#include "shading/default_surface.h"

#include <algorithm>
#include <cmath>

namespace inkray::shading {

void DefaultSurface::shade(const ShadingContext& ctx, const ShadingBatch& b, ShadingOutputs& out) {
    const size_t n = b.count;
    const scene::SceneDesc& scene = *ctx.scene;
    out.resize(n);
    // Accumulated irradiance factor per point (before Cs).
    std::vector<float> rr(n, 0.f), rg(n, 0.f), rb(n, 0.f);
    std::vector<uint8_t> lit(n, 0);
    // Shading normal faced toward the viewer.
    std::vector<float> nx(n), ny(n), nz(n);
    for (size_t i = 0; i < n; ++i) {
        float fx = b.N.x[i], fy = b.N.y[i], fz = b.N.z[i];
        if (fx * b.I.x[i] + fy * b.I.y[i] + fz * b.I.z[i] > 0) fx = -fx, fy = -fy, fz = -fz;
        nx[i] = fx, ny[i] = fy, nz[i] = fz;
    }
    for (uint32_t li = 0; li < scene.lights.size(); ++li) {
        const scene::Light& L = scene.lights[li];
        who_.clear();
        for (size_t i = 0; i < n; ++i) {
            const auto& ls = scene.attributes[b.attributes[i]].lights;
            if (std::find(ls.begin(), ls.end(), li) != ls.end()) who_.push_back(uint32_t(i));
        }
        if (who_.empty()) continue;
        if (L.type == scene::LightType::Ambient) {
            for (uint32_t i : who_) {
                rr[i] += L.color.x, rg[i] += L.color.y, rb[i] += L.color.z;
                lit[i] = 1;
            }
            continue;
        }
        size_t m = who_.size();
        ox_.resize(m), oy_.resize(m), oz_.resize(m), dx_.resize(m), dy_.resize(m), dz_.resize(m);
        tn_.resize(m), tf_.resize(m), vis_.assign(m, 1.f), cos_.resize(m);
        V3f dir = (L.to - L.from);
        dir = dir.length() > 0 ? dir.normalized() : V3f(0, 0, 1);
        float cosOuter = std::cos(L.coneAngle), cosInner = std::cos(std::max(0.f, L.coneAngle - L.coneDeltaAngle));
        for (size_t k = 0; k < m; ++k) {
            uint32_t i = who_[k];
            lit[i] = 1;
            V3f P = b.P.get(i);
            V3f toLight;
            float dist, atten = 1;
            if (L.type == scene::LightType::Distant) {
                toLight = -dir;
                dist = INFINITY;
            } else {
                toLight = L.from - P;
                dist = toLight.length();
                toLight = dist > 0 ? toLight / dist : V3f(0, 0, 1);
                atten = 1.f / std::max(dist * dist, 1e-12f);
                if (L.type == scene::LightType::Spot) {
                    float c = -toLight.dot(dir);
                    float cone = c <= cosOuter ? 0.f
                                 : c >= cosInner ? 1.f
                                                 : [&] {
                                                       float t = (c - cosOuter) / (cosInner - cosOuter);
                                                       return t * t * (3 - 2 * t);
                                                   }();
                    atten *= std::pow(std::max(c, 0.f), L.beamDistribution) * cone;
                }
            }
            float cosine = nx[i] * toLight.x + ny[i] * toLight.y + nz[i] * toLight.z;
            cos_[k] = cosine > 0 ? cosine * atten : 0.f;
            // Shadow ray from the surface, offset along the geometric normal.
            V3f ng = b.Ng.get(i);
            if (ng.dot(toLight) < 0) ng = -ng;
            float eps = 1e-4f * (1.f + std::max({std::fabs(P.x), std::fabs(P.y), std::fabs(P.z)}));
            V3f o = P + ng * eps;
            ox_[k] = o.x, oy_[k] = o.y, oz_[k] = o.z;
            dx_[k] = toLight.x, dy_[k] = toLight.y, dz_[k] = toLight.z;
            tn_[k] = 0;
            tf_[k] = std::isfinite(dist) ? dist * (1 - 1e-4f) : INFINITY;
            if (cos_[k] <= 0) tf_[k] = -1;  // not lit: skip its shadow ray
        }
        if (L.shadows) {
            // Compact to the rays worth tracing, then trace them 16 at a time.
            size_t q = 0;
            for (size_t k = 0; k < m; ++k) {
                if (tf_[k] < 0) continue;
                ox_[q] = ox_[k], oy_[q] = oy_[k], oz_[q] = oz_[k], dx_[q] = dx_[k], dy_[q] = dy_[k], dz_[q] = dz_[k];
                tn_[q] = tn_[k], tf_[q] = tf_[k], who_[q] = who_[k], cos_[q] = cos_[k];
                ++q;
            }
            ctx.tracer->occluded(q, ox_.data(), oy_.data(), oz_.data(), dx_.data(), dy_.data(), dz_.data(),
                                 tn_.data(), tf_.data(), vis_.data());
            m = q;
        }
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
            float c = il > 0 ? -(nx[i] * b.I.x[i] + ny[i] * b.I.y[i] + nz[i] * b.I.z[i]) / il : 1.f;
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

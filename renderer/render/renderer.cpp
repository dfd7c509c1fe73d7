#include "render/renderer.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "accel/embree_scene.h"
#include "render/camera.h"
#include "render/filter.h"
#include "shading/default_surface.h"
#include "util/diagnostics.h"
#include "util/random.h"

namespace inkray::render {

using shading::ShadingBatch;
using shading::ShadingOutputs;

void samplesToStrata(int total, int& xs, int& ys) {
    total = std::max(1, total);
    xs = int(std::sqrt(double(total)));
    while (xs > 1 && total % xs != 0) --xs;
    ys = total / xs;
}

namespace {

constexpr int kTile = 16;

struct EmbreeTracer : shading::Tracer {
    const accel::EmbreeScene* scene;
    mutable std::atomic<uint64_t> rays{0};
    void occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                  const float* dz, const float* tn, const float* tf, float* vis) const override {
        rays += n;
        scene->occluded(n, ox, oy, oz, dx, dy, dz, tn, tf, vis);
    }
};

// A tile's filtered accumulation over its pixels plus the filter's reach.
struct TileAccum {
    int x0 = 0, y0 = 0, w = 0, h = 0;  // padded rectangle, raster coordinates
    std::vector<float> sum;            // w * h * (filtered components + 1 weight)
};

}  // namespace

struct Renderer::Impl {
    const scene::SceneDesc& scene;
    RenderSettings settings;
    CameraModel camera;
    PixelFilter filter;
    int xs = 1, ys = 1;
    PixelRange crop;
    // Per-AOV layout in a sample's value vector and in the filtered accumulator.
    std::vector<int> filteredOffset;  // per AOV: offset among filtered comps, or -1
    int filteredComponents = 0;
    int total = 0;
    std::vector<float> missValues;
    int border = 0;

    Impl(const scene::SceneDesc& s, RenderSettings st, const AovTable& aovs)
        : scene(s),
          settings(std::move(st)),
          camera(s.options, s.camera),
          filter(s.options.filter, s.options.filterWidth[0], s.options.filterWidth[1]) {
        if (settings.samplesOverride > 0) samplesToStrata(settings.samplesOverride, xs, ys);
        else xs = std::max(1, int(s.options.xsamples)), ys = std::max(1, int(s.options.ysamples));
        crop = camera.crop();
        total = aovs.totalComponents;
        for (const AovSpec& a : aovs.aovs) {
            if (a.combine == PixelCombine::Filter) {
                filteredOffset.push_back(filteredComponents);
                filteredComponents += a.components;
            } else {
                filteredOffset.push_back(-1);
            }
        }
        missValues.assign(size_t(total), 0.f);
        for (const AovSpec& a : aovs.aovs) {
            if (a.source == AovSource::Ci) {
                missValues[size_t(a.offset)] = s.options.background.x;
                missValues[size_t(a.offset) + 1] = s.options.background.y;
                missValues[size_t(a.offset) + 2] = s.options.background.z;
            }
            if (a.source == AovSource::Z) missValues[size_t(a.offset)] = INFINITY;
        }
        border = int(std::ceil(std::max(filter.radiusX(), filter.radiusY()) - 0.5f + 1e-4f));
        border = std::max(border, 0);
    }
};

Renderer::Renderer(const scene::SceneDesc& scene, RenderSettings settings) {
    aovs_ = buildAovTable(scene, settings.mainOutput);
    impl_ = std::make_unique<Impl>(scene, std::move(settings), aovs_);
}

Renderer::~Renderer() = default;

namespace {

// Fills the shading batch for the hits of one tile.
void buildBatch(const scene::SceneDesc& scene, const accel::EmbreeScene& es, const CameraModel& cam,
                const std::vector<uint32_t>& hitSample, const std::vector<float>& org, const std::vector<float>& dir,
                const std::vector<RTCHit>& hits, const std::vector<float>& tHit, ShadingBatch& b) {
    const size_t n = hitSample.size();
    b.resize(n);
    const M44d& w2c = cam.worldToCamera();
    for (size_t k = 0; k < n; ++k) {
        uint32_t s = hitSample[k];
        const RTCHit& h = hits[s];
        unsigned inst = h.instID[0];
        const scene::Mesh& m = es.mesh(inst, h.geomID);
        const M44d* toWorld = es.instanceTransform(inst);
        const M44d* toInst = es.instanceInverse(inst);
        const uint32_t tri = h.primID;
        const uint32_t i0 = m.indices[3 * tri], i1 = m.indices[3 * tri + 1], i2 = m.indices[3 * tri + 2];
        const float b1 = h.u, b2 = h.v, b0 = 1 - b1 - b2;
        V3f D(dir[3 * s], dir[3 * s + 1], dir[3 * s + 2]);
        V3f O(org[3 * s], org[3 * s + 1], org[3 * s + 2]);
        float t = tHit[s];
        V3f P = O + D * t;
        const V3f &p0 = m.P[i0], &p1 = m.P[i1], &p2 = m.P[i2];
        V3f e1 = p1 - p0, e2 = p2 - p0;
        V3f ng = e1.cross(e2);
        V3f n = m.N.empty() ? ng : m.N[i0] * b0 + m.N[i1] * b1 + m.N[i2] * b2;
        V3f dpdu, dpdv;
        float u, v;
        if (!m.uv.empty()) {
            V2f uv = m.uv[i0] * b0 + m.uv[i1] * b1 + m.uv[i2] * b2;
            u = uv.x, v = uv.y;
        } else {
            u = b1, v = b2;
        }
        if (!m.dPdu.empty()) {
            dpdu = m.dPdu[i0] * b0 + m.dPdu[i1] * b1 + m.dPdu[i2] * b2;
            dpdv = m.dPdv[i0] * b0 + m.dPdv[i1] * b1 + m.dPdv[i2] * b2;
        } else {
            dpdu = e1, dpdv = e2;
        }
        if (toWorld) {
            ng = xformNormal(*toInst, ng);
            n = xformNormal(*toInst, n);
            dpdu = xformVector(*toWorld, dpdu);
            dpdv = xformVector(*toWorld, dpdv);
            // Mirroring instance transforms flip the winding-derived normal.
            if (toWorld->determinant() < 0) ng = -ng;
        }
        if (m.flipNormals) ng = -ng;
        float ngl = ng.length();
        ng = ngl > 0 ? ng / ngl : V3f(0, 0, 1);
        float nl = n.length();
        n = nl > 0 ? n / nl : ng;
        b.P.set(k, P);
        b.Ng.set(k, ng);
        b.N.set(k, n);
        b.I.set(k, D * t);
        b.dPdu.set(k, dpdu);
        b.dPdv.set(k, dpdv);
        // Ray differentials: where the neighbouring pixels' rays meet the tangent plane.
        auto transfer = [&](const V3f& dO, const V3f& dD) {
            V3f o2 = O + dO, d2 = D + dD;
            float den = d2.dot(ng);
            if (std::fabs(den) < 1e-12f) return V3f(0, 0, 0);
            float t2 = (P - o2).dot(ng) / den;
            return o2 + d2 * t2 - P;
        };
        b.dPdx.set(k, transfer(cam.dOdx, cam.dDdx));
        b.dPdy.set(k, transfer(cam.dOdy, cam.dDdy));
        b.u[k] = u, b.v[k] = v, b.s[k] = u, b.t[k] = v;
        b.depth[k] = xformPoint(w2c, P).z;
        b.objectId[k] = m.objectId;
        b.attributes[k] = m.attributes;
        b.where[k] = shading::SurfaceRef{&m, tri, b1, b2, toWorld};
        const scene::Attributes& at = scene.attributes[m.attributes];
        b.Cs.set(k, at.color);
        b.Os.set(k, at.opacity);
    }
    // Primitive variables that override globals.
    std::vector<float> tmp;
    std::vector<uint8_t> has;
    if (b.primvar("Cs", tmp, &has) == 3)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.Cs.set(k, V3f(tmp[3 * k], tmp[3 * k + 1], tmp[3 * k + 2]));
    if (b.primvar("Os", tmp, &has) == 3)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.Os.set(k, V3f(tmp[3 * k], tmp[3 * k + 1], tmp[3 * k + 2]));
    if (b.primvar("st", tmp, &has) == 2)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.s[k] = tmp[2 * k], b.t[k] = tmp[2 * k + 1];
    if (b.primvar("s", tmp, &has) == 1)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.s[k] = tmp[k];
    if (b.primvar("t", tmp, &has) == 1)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.t[k] = tmp[k];
}

// Writes the AOV values of hit k (batch index) into `out` (one sample's vector).
void sampleValues(const AovTable& aovs, const ShadingBatch& b, const ShadingOutputs& o, size_t k,
                  const std::vector<std::vector<float>>& primvarData, const std::vector<int>& primvarComps,
                  float* out) {
    for (size_t ai = 0; ai < aovs.aovs.size(); ++ai) {
        const AovSpec& a = aovs.aovs[ai];
        float* d = out + a.offset;
        auto put3 = [&](const shading::Vec3Array& v) { d[0] = v.x[k], d[1] = v.y[k], d[2] = v.z[k]; };
        switch (a.source) {
            case AovSource::Ci: put3(o.Ci); break;
            case AovSource::Oi: put3(o.Oi); break;
            case AovSource::Alpha: d[0] = (o.Oi.x[k] + o.Oi.y[k] + o.Oi.z[k]) * (1.f / 3); break;
            case AovSource::Z: d[0] = b.depth[k]; break;
            case AovSource::P: put3(b.P); break;
            case AovSource::N: put3(b.N); break;
            case AovSource::Ng: put3(b.Ng); break;
            case AovSource::St: d[0] = b.s[k], d[1] = b.t[k]; break;
            case AovSource::S: d[0] = b.s[k]; break;
            case AovSource::T: d[0] = b.t[k]; break;
            case AovSource::U: d[0] = b.u[k]; break;
            case AovSource::V: d[0] = b.v[k]; break;
            case AovSource::ObjectId: d[0] = float(b.objectId[k]); break;
            case AovSource::Cs: put3(b.Cs); break;
            case AovSource::Os: put3(b.Os); break;
            case AovSource::DPdu: put3(b.dPdu); break;
            case AovSource::DPdv: put3(b.dPdv); break;
            case AovSource::Primvar: {
                int c = primvarComps[ai];
                for (int j = 0; j < a.components; ++j)
                    d[j] = j < c ? primvarData[ai][k * size_t(c) + size_t(j)] : 0.f;
                break;
            }
            case AovSource::ShaderAov: {
                auto it = o.aovs.find(a.name);
                for (int j = 0; j < a.components; ++j)
                    d[j] = it != o.aovs.end() && j < it->second.components
                               ? it->second.data[k * size_t(it->second.components) + size_t(j)]
                               : 0.f;
                break;
            }
        }
    }
}

}  // namespace

std::vector<output::Image> Renderer::render(RenderStats* statsOut) {
    Impl& I = *impl_;
    RenderStats stats;
    auto t0 = std::chrono::steady_clock::now();
    accel::EmbreeScene es(I.scene);
    auto t1 = std::chrono::steady_clock::now();
    stats.buildMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
    stats.triangles = es.triangleCount();
    stats.xsamples = I.xs, stats.ysamples = I.ys;

    const PixelRange crop = I.crop;
    const int tilesX = (crop.width() + kTile - 1) / kTile, tilesY = (crop.height() + kTile - 1) / kTile;
    const int ntiles = tilesX * tilesY;
    const int spp = I.xs * I.ys;
    const int C = I.total, CF = I.filteredComponents;
    const int W = crop.width(), H = crop.height();
    std::vector<TileAccum> accums(static_cast<size_t>(ntiles));
    // Unfiltered AOVs (Min / Nearest) are written straight into the final image.
    std::vector<float> image(size_t(W) * size_t(H) * size_t(C), 0.f);
    std::vector<float> nearestDist(size_t(W) * size_t(H), INFINITY);
    std::vector<uint8_t> minSet(size_t(W) * size_t(H), 0);

    EmbreeTracer tracer;
    tracer.scene = &es;
    shading::ShadingContext ctx{&I.scene, &tracer};
    tbb::enumerable_thread_specific<std::unique_ptr<shading::ShadingStage>> stages([&] {
        return I.settings.makeStage ? I.settings.makeStage()
                                    : std::unique_ptr<shading::ShadingStage>(new shading::DefaultSurface());
    });
    std::atomic<uint64_t> primary{0}, hitCount{0};
    std::atomic<int> tilesDone{0};
    std::mutex progressMutex;
    int lastPercent = -1;
    const uint64_t seed = I.scene.options.seed;
    const int64_t frame = I.scene.options.frame;

    auto renderTile = [&](int ti) {
        const int tx = ti % tilesX, ty = ti / tilesX;
        const int px0 = crop.x0 + tx * kTile, py0 = crop.y0 + ty * kTile;
        const int px1 = std::min(px0 + kTile, crop.x1), py1 = std::min(py0 + kTile, crop.y1);
        // Samples in 4x4-pixel blocks, sample index outside pixel: coherent packets.
        std::vector<float> rx, ry;
        rx.reserve(size_t((px1 - px0) * (py1 - py0) * spp));
        ry.reserve(rx.capacity());
        for (int by = py0; by < py1; by += 4)
            for (int bx = px0; bx < px1; bx += 4)
                for (int s = 0; s < spp; ++s)
                    for (int y = by; y < std::min(by + 4, py1); ++y)
                        for (int x = bx; x < std::min(bx + 4, px1); ++x) {
                            SampleKey key{seed, frame, x, y, uint32_t(s)};
                            uint64_t h = key.base();
                            int sx = s % I.xs, sy = s / I.xs;
                            rx.push_back(float(x) + (float(sx) + uniformFloat(h, 0)) / float(I.xs));
                            ry.push_back(float(y) + (float(sy) + uniformFloat(h, 1)) / float(I.ys));
                        }
        const size_t ns = rx.size();
        std::vector<float> org(3 * ns), dir(3 * ns), tHit(ns);
        std::vector<RTCHit> hits(ns);
        std::vector<uint32_t> hitSample;
        RTCIntersectContext ictx;
        rtcInitIntersectContext(&ictx);
        ictx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        alignas(64) RTCRayHit16 rh;
        alignas(64) int valid[16];
        for (size_t base = 0; base < ns; base += 16) {
            size_t m = std::min<size_t>(16, ns - base);
            for (size_t k = 0; k < 16; ++k) {
                size_t i = base + std::min(k, m - 1);
                V3f o, d;
                I.camera.ray(rx[i], ry[i], o, d);
                if (k < m) {
                    org[3 * i] = o.x, org[3 * i + 1] = o.y, org[3 * i + 2] = o.z;
                    dir[3 * i] = d.x, dir[3 * i + 1] = d.y, dir[3 * i + 2] = d.z;
                }
                valid[k] = k < m ? -1 : 0;
                rh.ray.org_x[k] = o.x, rh.ray.org_y[k] = o.y, rh.ray.org_z[k] = o.z;
                rh.ray.dir_x[k] = d.x, rh.ray.dir_y[k] = d.y, rh.ray.dir_z[k] = d.z;
                rh.ray.tnear[k] = I.camera.nearClip(), rh.ray.tfar[k] = I.camera.farClip();
                rh.ray.time[k] = 0, rh.ray.mask[k] = 0xffffffff, rh.ray.id[k] = unsigned(k), rh.ray.flags[k] = 0;
                rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect16(valid, es.handle(), &ictx, &rh);
            for (size_t k = 0; k < m; ++k) {
                size_t i = base + k;
                RTCHit& h = hits[i];
                h.geomID = rh.hit.geomID[k];
                if (h.geomID == RTC_INVALID_GEOMETRY_ID) continue;
                h.primID = rh.hit.primID[k];
                h.instID[0] = rh.hit.instID[0][k];
                h.u = rh.hit.u[k], h.v = rh.hit.v[k];
                tHit[i] = rh.ray.tfar[k];
                hitSample.push_back(uint32_t(i));
            }
        }
        primary += ns;
        hitCount += hitSample.size();
        // Shade all hits of the tile as one batch.
        ShadingBatch batch;
        ShadingOutputs outs;
        buildBatch(I.scene, es, I.camera, hitSample, org, dir, hits, tHit, batch);
        if (batch.count) stages.local()->shade(ctx, batch, outs);
        std::vector<std::vector<float>> pvData(aovs_.aovs.size());
        std::vector<int> pvComps(aovs_.aovs.size(), 0);
        for (size_t ai = 0; ai < aovs_.aovs.size(); ++ai)
            if (aovs_.aovs[ai].source == AovSource::Primvar)
                pvComps[ai] = batch.primvar(aovs_.aovs[ai].name, pvData[ai]);
        std::vector<float> values(ns * size_t(C));
        for (size_t i = 0; i < ns; ++i) std::copy(I.missValues.begin(), I.missValues.end(), values.begin() + long(i * size_t(C)));
        for (size_t k = 0; k < hitSample.size(); ++k)
            sampleValues(aovs_, batch, outs, k, pvData, pvComps, &values[size_t(hitSample[k]) * size_t(C)]);
        // Reconstruct.
        TileAccum& acc = accums[size_t(ti)];
        acc.x0 = px0 - I.border, acc.y0 = py0 - I.border;
        acc.w = (px1 - px0) + 2 * I.border, acc.h = (py1 - py0) + 2 * I.border;
        const int stride = CF + 1;
        acc.sum.assign(size_t(acc.w) * size_t(acc.h) * size_t(stride), 0.f);
        const float frx = I.filter.radiusX(), fry = I.filter.radiusY();
        for (size_t i = 0; i < ns; ++i) {
            const float sx = rx[i], sy = ry[i];
            const float* val = &values[i * size_t(C)];
            int ix0 = int(std::ceil(sx - 0.5f - frx)), ix1 = int(std::floor(sx - 0.5f + frx));
            int iy0 = int(std::ceil(sy - 0.5f - fry)), iy1 = int(std::floor(sy - 0.5f + fry));
            ix0 = std::max(ix0, acc.x0), iy0 = std::max(iy0, acc.y0);
            ix1 = std::min(ix1, acc.x0 + acc.w - 1), iy1 = std::min(iy1, acc.y0 + acc.h - 1);
            for (int py = iy0; py <= iy1; ++py)
                for (int px = ix0; px <= ix1; ++px) {
                    float w = I.filter.eval(float(px) + 0.5f - sx, float(py) + 0.5f - sy);
                    if (w == 0) continue;
                    float* a = &acc.sum[(size_t(py - acc.y0) * size_t(acc.w) + size_t(px - acc.x0)) * size_t(stride)];
                    for (size_t ai = 0; ai < aovs_.aovs.size(); ++ai) {
                        int fo = I.filteredOffset[ai];
                        if (fo < 0) continue;
                        const AovSpec& spec = aovs_.aovs[ai];
                        for (int c = 0; c < spec.components; ++c) a[fo + c] += w * val[spec.offset + c];
                    }
                    a[CF] += w;
                }
            // Min / Nearest use the pixel's own samples.
            int opx = int(std::floor(sx)), opy = int(std::floor(sy));
            size_t pix = size_t(opy - crop.y0) * size_t(W) + size_t(opx - crop.x0);
            float* img = &image[pix * size_t(C)];
            float dc = (sx - float(opx) - 0.5f) * (sx - float(opx) - 0.5f) + (sy - float(opy) - 0.5f) * (sy - float(opy) - 0.5f);
            bool nearer = dc < nearestDist[pix];
            if (nearer) nearestDist[pix] = dc;
            for (const AovSpec& spec : aovs_.aovs) {
                if (spec.combine == PixelCombine::Nearest && nearer) {
                    for (int c = 0; c < spec.components; ++c) img[spec.offset + c] = val[spec.offset + c];
                } else if (spec.combine == PixelCombine::Min) {
                    if (!minSet[pix] || val[spec.offset] < img[spec.offset])
                        for (int c = 0; c < spec.components; ++c) img[spec.offset + c] = val[spec.offset + c];
                }
            }
            minSet[pix] = 1;
        }
        int done = ++tilesDone;
        if (I.settings.progress) {
            int percent = int(100.0 * done / ntiles);
            std::lock_guard<std::mutex> lock(progressMutex);
            if (percent > lastPercent) {
                lastPercent = percent;
                I.settings.progress(percent);
            }
        }
    };

    int threads = I.settings.threads > 0 ? I.settings.threads : int(std::max(1u, std::thread::hardware_concurrency()));
    stats.threads = threads;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1),
                          [&](const tbb::blocked_range<int>& r) {
                              for (int ti = r.begin(); ti != r.end(); ++ti) renderTile(ti);
                          },
                          tbb::simple_partitioner());
        // Merge the tiles' filtered sums row by row, adding tiles in index order so
        // every pixel's sum is formed in the same order whatever the thread count.
        const int stride = CF + 1;
        tbb::parallel_for(tbb::blocked_range<int>(0, H, 4), [&](const tbb::blocked_range<int>& r) {
            std::vector<float> row(size_t(W) * size_t(stride));
            for (int yy = r.begin(); yy != r.end(); ++yy) {
                int y = crop.y0 + yy;
                std::fill(row.begin(), row.end(), 0.f);
                int tyLo = std::max(0, (yy - I.border) / kTile - 1), tyHi = std::min(tilesY - 1, (yy + I.border) / kTile + 1);
                for (int ty = tyLo; ty <= tyHi; ++ty)
                    for (int tx = 0; tx < tilesX; ++tx) {
                        const TileAccum& a = accums[size_t(ty * tilesX + tx)];
                        if (y < a.y0 || y >= a.y0 + a.h) continue;
                        for (int x = std::max(a.x0, crop.x0); x < std::min(a.x0 + a.w, crop.x1); ++x) {
                            const float* src = &a.sum[(size_t(y - a.y0) * size_t(a.w) + size_t(x - a.x0)) * size_t(stride)];
                            float* dst = &row[size_t(x - crop.x0) * size_t(stride)];
                            for (int c = 0; c < stride; ++c) dst[c] += src[c];
                        }
                    }
                for (int x = 0; x < W; ++x) {
                    const float* s = &row[size_t(x) * size_t(stride)];
                    float w = s[CF];
                    float inv = std::fabs(w) > 1e-12f ? 1.f / w : 0.f;
                    float* img = &image[(size_t(yy) * size_t(W) + size_t(x)) * size_t(C)];
                    for (size_t ai = 0; ai < aovs_.aovs.size(); ++ai) {
                        int fo = I.filteredOffset[ai];
                        if (fo < 0) continue;
                        const AovSpec& spec = aovs_.aovs[ai];
                        for (int c = 0; c < spec.components; ++c) img[spec.offset + c] = s[fo + c] * inv;
                    }
                }
            }
        });
    });
    auto t2 = std::chrono::steady_clock::now();
    stats.renderMs = std::chrono::duration<double, std::milli>(t2 - t1).count();
    stats.primaryRays = primary;
    stats.shadowRays = tracer.rays;
    stats.hits = hitCount;

    // Exposure on the colour: (gain * Ci) ^ (1 / gamma).
    const float gain = I.scene.options.gain, gamma = I.scene.options.gamma;
    if (gain != 1 || gamma != 1)
        for (const AovSpec& spec : aovs_.aovs) {
            if (spec.source != AovSource::Ci) continue;
            for (size_t p = 0; p < size_t(W) * size_t(H); ++p)
                for (int c = 0; c < 3; ++c) {
                    float& v = image[p * size_t(C) + size_t(spec.offset + c)];
                    v = std::pow(std::max(0.f, v * gain), 1.f / gamma);
                }
        }

    // One image per output file.
    std::vector<output::Image> images;
    for (const OutputFile& f : aovs_.files) {
        output::Image img;
        img.fullWidth = I.scene.options.xres, img.fullHeight = I.scene.options.yres;
        img.x = crop.x0, img.y = crop.y0, img.width = W, img.height = H;
        std::vector<std::pair<int, int>> map;  // (offset in sample vector) per channel
        for (int ai : f.aovs) {
            const AovSpec& spec = aovs_.aovs[size_t(ai)];
            for (int c = 0; c < spec.components; ++c) {
                img.channelNames.push_back(spec.channelNames[size_t(c)]);
                img.formats.push_back(spec.format);
                map.push_back({spec.offset + c, 0});
            }
        }
        const size_t nc = map.size();
        img.pixels.resize(size_t(W) * size_t(H) * nc);
        for (size_t p = 0; p < size_t(W) * size_t(H); ++p)
            for (size_t c = 0; c < nc; ++c) img.pixels[p * nc + c] = image[p * size_t(C) + size_t(map[c].first)];
        images.push_back(std::move(img));
    }
    if (statsOut) *statsOut = stats;
    return images;
}

}  // namespace inkray::render

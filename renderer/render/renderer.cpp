#include "render/renderer.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <climits>
#include <cstring>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <set>
#include <thread>

#include "accel/embree_scene.h"
#include "render/batch_kernels.h"
#include "render/camera.h"
#include "render/filter.h"
#include "output/stroke_draw.h"
#include "render/passes/penink_pass.h"
#include "render/passes/post_passes.h"
#include "render/passes/stroke_pass.h"
#include "render/session.h"
#include "shading/default_surface.h"
#include "shading/sl_shading.h"
#include "util/diagnostics.h"
#include "util/memory.h"
#include "util/random.h"

namespace inkray::render {

using shading::ShadingBatch;
using shading::ShadingOutputs;

float stratumPosition(int pixel, float stratum, float invStrata, float u) {
    // Rounding pixel + 0.99999 can give pixel + 1: keep the sample in its pixel.
    const float p = float(pixel) + (stratum + u) * invStrata;
    // The float below pixel + 1 (std::nextafter, without the library call: for a
    // positive finite float it is the bit pattern one less; 0 goes to 0's neighbour).
    const float top = float(pixel + 1);
    if (top > 0) {
        uint32_t bits;
        std::memcpy(&bits, &top, 4);
        --bits;
        float below;
        std::memcpy(&below, &bits, 4);
        return std::min(p, below);
    }
    return std::min(p, std::nextafter(top, float(pixel)));
}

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
    const scene::SceneDesc* desc = nullptr;
    const std::set<std::string>* primvarNames = nullptr;
    const CameraModel* camera = nullptr;
    std::function<std::unique_ptr<shading::ShadingStage>()> makeStage;
    mutable std::atomic<uint64_t> rays{0};
    // Per thread and bounce: the stage shading trace() hits, and its buffers.
    struct Bounce {
        std::unique_ptr<shading::ShadingStage> stage;
        shading::ShadingBatch batch;
        shading::ShadingOutputs outs;
        std::vector<RTCHit> hits;
        std::vector<float> tHit;
        std::vector<uint32_t> hitIndex;
    };
    mutable tbb::enumerable_thread_specific<std::vector<std::unique_ptr<Bounce>>> bounces;
    mutable tbb::enumerable_thread_specific<std::vector<std::unique_ptr<Bounce>>> shadowBounces;  // by depth
    // Per attribute set: whether its surfaces may let light through (Opacity below 1,
    // or a shader that computes Oi); meshes with an "Os" primitive variable too.
    std::vector<uint8_t> seeThrough;
    bool anySeeThrough = false;
    int maxDepth = 2;
    void occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                  const float* dz, const float* tn, const float* tf, float* vis, int depth) const override {
        if (!anySeeThrough) {
            rays += n;
            scene->occluded(n, ox, oy, oz, dx, dy, dz, tn, tf, vis);
            return;
        }
        occludedThrough(n, ox, oy, oz, dx, dy, dz, tn, tf, vis, depth);
    }
    void occludedThrough(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                         const float* dz, const float* tn, const float* tf, float* vis, int depth) const;
    bool letsLightThrough(const scene::Mesh& m) const {
        return (m.attributes < seeThrough.size() && seeThrough[m.attributes]) || m.findPrimvar("Os") != nullptr;
    }
    void occludedSides(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                       const float* dz, const float* tn, const float* tf, int sides, float* vis) const override;
    void trace(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
               const float* dz, const float* tfar, int depth, float* rgb, float* alpha) const override {
        traceLayers(n, ox, oy, oz, dx, dy, dz, depth, 0, rgb, alpha, tfar);
    }
    void firstHits(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                   const float* dz, const float* tfar, float* t, float* ng) const override {
        rays += n;
        std::vector<RTCHit> hits(n);
        std::vector<float> tHit(n);
        scene->intersect(n, ox, oy, oz, dx, dy, dz, 0, INFINITY, hits.data(), tHit.data(), accel::kCameraRays, false,
                         tfar);
        for (size_t i = 0; i < n; ++i) {
            const bool hit = hits[i].geomID != RTC_INVALID_GEOMETRY_ID;
            t[i] = hit ? tHit[i] : INFINITY;
            if (!ng) continue;
            const V3f g = hit ? normalizedOr(scene->frontNormal(hits[i]), V3f(0, 0, 0)) : V3f(0, 0, 0);
            ng[3 * i] = g.x, ng[3 * i + 1] = g.y, ng[3 * i + 2] = g.z;
        }
    }
    // Shades the first hits of the rays, and behind partly transparent ones (Oi < 1)
    // the next surfaces, up to kMaxLayers deep, composited front to back. `alpha`
    // (optional) receives the accumulated opacity.
    static constexpr int kMaxLayers = 16;
    void traceLayers(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                     const float* dz, int depth, int layer, float* rgb, float* alpha, const float* tfar = nullptr) const;
};

// Where rays that passed through partly transparent surfaces continue: a little
// beyond each hit, in the same direction. Returns how many; fills the index list.
size_t transparentHits(const shading::ShadingBatch& b, const shading::ShadingOutputs& o, std::vector<uint32_t>& which,
                       std::vector<float>& buf) {
    which.clear();
    for (size_t k = 0; k < b.count; ++k) {
        const V3f oi = o.Oi.get(k);
        if (oi.x < 1 - 1e-6f || oi.y < 1 - 1e-6f || oi.z < 1 - 1e-6f) which.push_back(uint32_t(k));
    }
    const size_t m = which.size();
    buf.resize(m * 6);
    for (size_t j = 0; j < m; ++j) {
        const uint32_t k = which[j];
        const V3f P = b.P.get(k);
        const V3f d = normalizedOr(b.I.get(k), V3f(0, 0, 1));
        const float eps = 1e-4f * (1 + std::max({std::fabs(P.x), std::fabs(P.y), std::fabs(P.z)}));
        const V3f o2 = P + d * eps;
        buf[j] = o2.x, buf[m + j] = o2.y, buf[2 * m + j] = o2.z;
        buf[3 * m + j] = d.x, buf[4 * m + j] = d.y, buf[5 * m + j] = d.z;
    }
    return m;
}


// One tile's rectangle and a worker's scratch (below).
struct TileRect;
struct TileScratch;

}  // namespace

struct Renderer::Impl {
    const scene::SceneDesc& scene;
    RenderSettings settings;
    std::unique_ptr<Session> ownSession;  // when the settings give none
    Session& session;
    CameraModel camera;
    PixelFilter filter;
    int xs = 1, ys = 1;
    PixelRange crop;    // the pixels written out
    PixelRange region;  // the pixels sampled: the crop plus the filter's reach, so a
                        // crop render matches the same pixels of a full render
    // Per-AOV layout in a sample's value vector and in the filtered accumulator.
    std::vector<int> filteredOffset;  // per AOV: offset among filtered comps, or -1
    int filteredComponents = 0;
    int total = 0;
    std::vector<float> missValues;
    int border = 0;
    bool boxFastPath = false;              // box filter within the pixel: no splatting, no merge
    // Adaptive sampling (PixelVariance > 0 and more strata than minsamples).
    bool adaptive = false;
    int minSamples = 4;
    std::vector<uint16_t> progressive;  // the strata in the order a pixel takes them
    // Footprint refinement (one sample per pixel, docs/rib.md "Hider"): the strata
    // per side a strongly non-linear pixel adds (0: off), and the relative depth
    // change to a neighbour that marks it.
    int footprintStrata = 0;
    float footprintDepth = 0.02f;
    std::vector<int> varianceFloats;    // the sample floats whose variance decides (Ci, alpha)
    std::vector<std::pair<int, int>> filterMap;  // (sample offset, accumulator offset) per filtered float
    std::vector<int> minAovs, nearestAovs;      // AOV indices combined without the filter
    std::set<std::string> primvarNames;         // every primvar name in the scene
    uint32_t aovGlobals = 0;                    // globals the AOVs read
    const AovTable& aovs_;                      // the Renderer's (it outlives this)

    void setUpAdaptiveSampling(const scene::Options& o, const AovTable& aovs) {
        const int spp = xs * ys;
        // Hider "minsamples", by default the square root of the strata (at least
        // 4); a variance needs two.
        const int byDefault = std::max(4, int(std::lround(std::sqrt(double(spp)))));
        minSamples = std::clamp(o.minSamples > 0 ? o.minSamples : byDefault, 2, spp);
        adaptive = o.pixelVariance > 0 && spp > minSamples;
        footprintStrata = spp == 1 && o.footprintSamples >= 2 ? o.footprintSamples : 0;
        footprintDepth = o.footprintDepth;
        if (!adaptive) return;
        // Farthest-point order of the strata's centres, from the one nearest the
        // pixel's centre: every prefix covers the pixel evenly.
        const size_t strata = size_t(spp);
        std::vector<float> cx(strata), cy(strata), nearest(strata, INFINITY);
        for (int k = 0; k < spp; ++k) cx[size_t(k)] = (float(k % xs) + 0.5f) / float(xs), cy[size_t(k)] = (float(k / xs) + 0.5f) / float(ys);
        int next = 0;
        float best = INFINITY;
        for (int k = 0; k < spp; ++k) {
            const float d = (cx[size_t(k)] - 0.5f) * (cx[size_t(k)] - 0.5f) + (cy[size_t(k)] - 0.5f) * (cy[size_t(k)] - 0.5f);
            if (d < best) best = d, next = k;
        }
        std::vector<uint8_t> taken(strata, 0);
        for (int n = 0; n < spp; ++n) {
            progressive.push_back(uint16_t(next));
            taken[size_t(next)] = 1;
            int far = -1;
            for (int k = 0; k < spp; ++k) {
                if (taken[size_t(k)]) continue;
                const float dx = cx[size_t(k)] - cx[size_t(next)], dy = cy[size_t(k)] - cy[size_t(next)];
                nearest[size_t(k)] = std::min(nearest[size_t(k)], dx * dx + dy * dy);
                if (far < 0 || nearest[size_t(k)] > nearest[size_t(far)]) far = k;
            }
            next = far;
        }
        for (const AovSpec& a : aovs.aovs)
            if (a.combine == PixelCombine::Filter && (a.source == AovSource::Ci || a.source == AovSource::Alpha))
                for (int c = 0; c < a.components; ++c) varianceFloats.push_back(a.offset + c);
        if (varianceFloats.empty())  // no colour or alpha written: every filtered float
            for (const auto& fm : filterMap) varianceFloats.push_back(fm.first);
    }

    // One frame's sampling (Renderer::render): its buffers and constants, and the
    // stages every tile goes through (defined below, with the scratch types).
    struct Frame;

    Impl(const scene::SceneDesc& s, RenderSettings st, const AovTable& aovs)
        : scene(s),
          settings(std::move(st)),
          ownSession(settings.session ? nullptr : std::make_unique<Session>()),
          session(settings.session ? *settings.session : *ownSession),
          camera(s.options, s.camera),
          filter(s.options.filter, s.options.filterWidth[0], s.options.filterWidth[1]),
          aovs_(aovs) {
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
        border = int(std::ceil(std::max(filter.radiusX(), filter.radiusY()) - 0.5f - 1e-4f));
        border = std::max(border, 0);
        boxFastPath = filter.name() == "box" && filter.radiusX() <= 0.5f && filter.radiusY() <= 0.5f;
        for (size_t ai = 0; ai < aovs.aovs.size(); ++ai) {
            const AovSpec& a = aovs.aovs[ai];
            if (a.combine == PixelCombine::Filter)
                for (int c = 0; c < a.components; ++c) filterMap.push_back({a.offset + c, filteredOffset[ai] + c});
            else (a.combine == PixelCombine::Min ? minAovs : nearestAovs).push_back(int(ai));
        }
        for (const auto& m : s.meshes)
            for (const auto& pv : m.primvars) primvarNames.insert(pv.name);
        setUpAdaptiveSampling(s.options, aovs);
        region = crop;
        region.x0 = std::max(0, crop.x0 - border), region.y0 = std::max(0, crop.y0 - border);
        region.x1 = std::min(s.options.xres, crop.x1 + border), region.y1 = std::min(s.options.yres, crop.y1 + border);
        using namespace shading;
        for (const AovSpec& a : aovs.aovs) {
            switch (a.source) {
                case AovSource::Z: aovGlobals |= kUseDepth; break;
                case AovSource::P: aovGlobals |= kUseP; break;
                case AovSource::N: aovGlobals |= kUseN; break;
                case AovSource::Ng: aovGlobals |= kUseNg; break;
                case AovSource::St:
                case AovSource::S:
                case AovSource::T: aovGlobals |= kUseST; break;
                case AovSource::U:
                case AovSource::V: aovGlobals |= kUseUV; break;
                case AovSource::ObjectId: aovGlobals |= kUseObjectId; break;
                case AovSource::Cs: aovGlobals |= kUseCs; break;
                case AovSource::Os: aovGlobals |= kUseOs; break;
                case AovSource::DPdu:
                case AovSource::DPdv: aovGlobals |= kUseDPduv; break;
                default: break;
            }
        }
    }
};

Renderer::Renderer(const scene::SceneDesc& scene, RenderSettings settings) {
    aovs_ = buildAovTable(scene, settings.mainOutput);
    impl_ = std::make_unique<Impl>(scene, std::move(settings), aovs_);
    for (const Diagnostic& d : aovs_.warnings) impl_->session.diagnostics.report(d);
}

Renderer::~Renderer() = default;

namespace {

// Camera rays, recomputed from the raster positions: they are affine in the
// raster position, cheaper to recompute for the hits than to store for every sample.
struct CameraRays {
    const CameraModel& cam;
    const std::vector<float>& rx;
    const std::vector<float>& ry;
    void ray(uint32_t s, V3f& O, V3f& D) const { cam.ray(rx[s], ry[s], O, D); }
    bool differentials(V3f& dOdx, V3f& dDdx, V3f& dOdy, V3f& dDdy) const {
        dOdx = cam.dOdx, dDdx = cam.dDdx, dOdy = cam.dOdy, dDdy = cam.dDdy;
        return true;
    }
};

// Rays given one by one (trace()): unit directions, no differentials.
struct GivenRays {
    const float *ox, *oy, *oz, *dx, *dy, *dz;
    void ray(uint32_t s, V3f& O, V3f& D) const { O = V3f(ox[s], oy[s], oz[s]), D = V3f(dx[s], dy[s], dz[s]); }
    bool differentials(V3f&, V3f&, V3f&, V3f&) const { return false; }
};

// Fills the shading batch for the hits of one tile; only the globals in `use`.
template <class Rays>
void buildBatch(const scene::SceneDesc& scene, const std::set<std::string>& primvarNames, uint32_t use,
                const accel::EmbreeScene& es, const CameraModel& cam, const std::vector<uint32_t>& hitSample,
                const Rays& rays, const std::vector<RTCHit>& hits, const std::vector<float>& tHit, ShadingBatch& b) {
    V3f dOdx, dDdx, dOdy, dDdy;
    const bool hasDifferentials = rays.differentials(dOdx, dDdx, dOdy, dDdy);
    using namespace shading;
    const size_t n = hitSample.size();
    b.resize(n);
    const bool needN = use & (kUseN | kUseDPdxy), needDP = use & kUseDPduv, needUV = use & (kUseUV | kUseST);
    const bool needSteps = (use & kUseDPdxy) && hasDifferentials;
    // Ray origins and directions (for the pixel steps) and whether N comes from the
    // vertices, per point; the vector passes below finish N, Ng and the steps.
    thread_local std::vector<float> rayO, rayD;
    thread_local std::vector<uint8_t> fromVertex;
    if (needSteps) rayO.resize(3 * n), rayD.resize(3 * n);
    fromVertex.resize(n);
    // One surface's points come in runs: the mesh lookup is repeated only when the
    // (instance, geometry) changes.
    unsigned lastInst = ~0u, lastGeom = ~0u;
    const scene::Mesh* mp = nullptr;
    const M44d *toWorld = nullptr, *toInst = nullptr;
    const scene::Attributes* at = nullptr;
    for (size_t k = 0; k < n; ++k) {
        const uint32_t s = hitSample[k];
        const RTCHit& h = hits[s];
        const unsigned inst = h.instID[0];
        if (inst != lastInst || h.geomID != lastGeom) {
            lastInst = inst, lastGeom = h.geomID;
            mp = &es.mesh(inst, h.geomID);
            toWorld = es.instanceTransform(inst);
            toInst = toWorld ? es.instanceInverse(inst) : nullptr;
            at = &scene.attributes[mp->attributes];
        }
        const scene::Mesh& m = *mp;
        const uint32_t tri = h.primID;
        const uint32_t* idx = &m.indices[3 * size_t(tri)];
        const float b1 = h.u, b2 = h.v, b0 = 1 - b1 - b2;
        V3f O, D;
        rays.ray(s, O, D);
        const float t = tHit[s];
        const V3f P = O + D * t;
        if (needSteps) {
            rayO[k] = O.x, rayO[n + k] = O.y, rayO[2 * n + k] = O.z;
            rayD[k] = D.x, rayD[n + k] = D.y, rayD[2 * n + k] = D.z;
        }
        b.P.set(k, P);
        // Embree's Ng for world-space meshes (normalized below), the vertices' for instances.
        b.Ng.set(k, toWorld ? es.frontNormal(h) : (m.flipNormals ? -V3f(h.Ng_x, h.Ng_y, h.Ng_z)
                                                                  : V3f(h.Ng_x, h.Ng_y, h.Ng_z)));
        b.I.set(k, D * t);
        // The smooth (interpolated vertex) normal, for N and for the ray differentials.
        fromVertex[k] = !m.N.empty() && needN;
        if (fromVertex[k]) {
            V3f ni = m.N[idx[0]] * b0 + m.N[idx[1]] * b1 + m.N[idx[2]] * b2;
            if (toInst) ni = xformNormal(*toInst, ni);
            b.N.set(k, ni);
        }
        if (needUV) {
            float u = b1, v = b2;
            if (!m.uv.empty()) {
                V2f uv = m.uv[idx[0]] * b0 + m.uv[idx[1]] * b1 + m.uv[idx[2]] * b2;
                u = uv.x, v = uv.y;
            }
            b.u[k] = u, b.v[k] = v, b.s[k] = u, b.t[k] = v;
        }
        if (needDP) {
            V3f dpdu, dpdv;
            if (!m.dPdu.empty()) {
                dpdu = m.dPdu[idx[0]] * b0 + m.dPdu[idx[1]] * b1 + m.dPdu[idx[2]] * b2;
                dpdv = m.dPdv[idx[0]] * b0 + m.dPdv[idx[1]] * b1 + m.dPdv[idx[2]] * b2;
            } else {
                dpdu = m.P[idx[1]] - m.P[idx[0]], dpdv = m.P[idx[2]] - m.P[idx[0]];
            }
            if (toWorld) dpdu = xformVector(*toWorld, dpdu), dpdv = xformVector(*toWorld, dpdv);
            b.dPdu.set(k, dpdu);
            b.dPdv.set(k, dpdv);
        }
        if (use & kUseDepth) b.depth[k] = cam.depth(P);
        b.objectId[k] = m.objectId;
        b.attributes[k] = m.attributes;
        b.where[k] = shading::SurfaceRef{&m, tri, b1, b2, toWorld, toInst};
        if (use & (kUseCs | kUseOs)) {
            b.Cs.set(k, at->color);
            b.Os.set(k, at->opacity);
        }
    }
    // Unit normals: the facet's (or +z where it has no length), then the smooth one
    // (or the facet's).
    kernels::normalizeOr(n, b.Ng.x.data(), b.Ng.y.data(), b.Ng.z.data(), 0.f, 0.f, 1.f);
    if (needN)
        kernels::smoothNormals(n, fromVertex.data(), b.N.x.data(), b.N.y.data(), b.N.z.data(), b.Ng.x.data(),
                               b.Ng.y.data(), b.Ng.z.data());
    if ((use & kUseDPdxy) && !hasDifferentials) {
        std::fill(b.dPdx.x.begin(), b.dPdx.x.end(), 0.f), std::fill(b.dPdx.y.begin(), b.dPdx.y.end(), 0.f);
        std::fill(b.dPdx.z.begin(), b.dPdx.z.end(), 0.f), std::fill(b.dPdy.x.begin(), b.dPdy.x.end(), 0.f);
        std::fill(b.dPdy.y.begin(), b.dPdy.y.end(), 0.f), std::fill(b.dPdy.z.begin(), b.dPdy.z.end(), 0.f);
    } else if (needSteps) {
        // Where the neighbouring pixels' rays meet the tangent plane: the smooth
        // surface's (the interpolated vertex normals') where the mesh has them, so
        // that derivatives, and the level of detail of the shaders that read them,
        // do not jump from facet to facet of a tessellated curved surface (at
        // grazing angles the facet's own plane is the safer one). The step is the
        // central difference of the pixels on either side: on a plane running to
        // the horizon one pixel's far side is much farther than its near side, and
        // a one-sided step would centre the footprint off the pixel. Where one
        // side's ray misses the plane (it passes above the horizon) the other side
        // alone gives the step.
        kernels::PixelStepInputs in{rayO.data(), rayO.data() + n, rayO.data() + 2 * n,
                                    rayD.data(), rayD.data() + n, rayD.data() + 2 * n,
                                    b.P.x.data(), b.P.y.data(), b.P.z.data(),
                                    b.N.x.data(), b.N.y.data(), b.N.z.data(),
                                    b.Ng.x.data(), b.Ng.y.data(), b.Ng.z.data(),
                                    {dOdx.x, dOdx.y, dOdx.z}, {dDdx.x, dDdx.y, dDdx.z}};
        kernels::pixelSteps(n, in, b.dPdx.x.data(), b.dPdx.y.data(), b.dPdx.z.data());
        in.dO[0] = dOdy.x, in.dO[1] = dOdy.y, in.dO[2] = dOdy.z;
        in.dD[0] = dDdy.x, in.dD[1] = dDdy.y, in.dD[2] = dDdy.z;
        kernels::pixelSteps(n, in, b.dPdy.x.data(), b.dPdy.y.data(), b.dPdy.z.data());
    }
    // Primitive variables that override globals (only looked up if some mesh has them).
    std::vector<float> tmp;
    std::vector<uint8_t> has;
    auto any = [&](const char* name, uint32_t bit) { return (use & bit) && primvarNames.count(name) > 0; };
    if (any("Cs", kUseCs) && b.primvar("Cs", tmp, &has) == 3)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.Cs.set(k, V3f(tmp[3 * k], tmp[3 * k + 1], tmp[3 * k + 2]));
    if (any("Os", kUseOs) && b.primvar("Os", tmp, &has) == 3)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.Os.set(k, V3f(tmp[3 * k], tmp[3 * k + 1], tmp[3 * k + 2]));
    if (any("st", kUseST) && b.primvar("st", tmp, &has) == 2)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.s[k] = tmp[2 * k], b.t[k] = tmp[2 * k + 1];
    if (any("s", kUseST) && b.primvar("s", tmp, &has) == 1)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.s[k] = tmp[k];
    if (any("t", kUseST) && b.primvar("t", tmp, &has) == 1)
        for (size_t k = 0; k < n; ++k)
            if (has[k]) b.t[k] = tmp[k];
}

// Shadow-like rays walked surface by surface: buffer slot j holds ray live[j];
// after each closest-hit pass the rays that go on are moved, just beyond their
// hit, down to the front of the buffers.
struct SurfaceWalk {
    std::vector<uint32_t> live;
    std::vector<float> buf;
    std::vector<RTCHit> hits;
    float *Ox, *Oy, *Oz, *Dx, *Dy, *Dz, *Tf, *Th;
    size_t next = 0;
    SurfaceWalk(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                const float* dz, const float* tn, const float* tf)
        : live(n), buf(n * 8), hits(n) {
        Ox = buf.data(), Oy = Ox + n, Oz = Oy + n, Dx = Oz + n, Dy = Dx + n, Dz = Dy + n, Tf = Dz + n, Th = Tf + n;
        for (size_t i = 0; i < n; ++i) {
            live[i] = uint32_t(i);
            const float t0 = tn ? tn[i] : 0.f;
            Ox[i] = ox[i] + dx[i] * t0, Oy[i] = oy[i] + dy[i] * t0, Oz[i] = oz[i] + dz[i] * t0;
            Dx[i] = dx[i], Dy[i] = dy[i], Dz[i] = dz[i], Tf[i] = tf[i] - t0;
        }
    }
    size_t size() const { return live.size(); }
    // The closest hits of the live rays (masked as shadow rays).
    void intersect(const accel::EmbreeScene& es) {
        es.intersect(live.size(), Ox, Oy, Oz, Dx, Dy, Dz, 0, INFINITY, hits.data(), Th, accel::kShadowRays, false, Tf);
        next = 0;
    }
    bool hit(size_t j) const { return hits[j].geomID != RTC_INVALID_GEOMETRY_ID; }
    // The ray in slot j goes on from just beyond its hit.
    void goOn(size_t j) {
        const V3f P(Ox[j] + Dx[j] * Th[j], Oy[j] + Dy[j] * Th[j], Oz[j] + Dz[j] * Th[j]);
        const float eps = 1e-4f * (1 + std::max({std::fabs(P.x), std::fabs(P.y), std::fabs(P.z)}));
        Ox[next] = P.x + Dx[j] * eps, Oy[next] = P.y + Dy[j] * eps, Oz[next] = P.z + Dz[j] * eps;
        Dx[next] = Dx[j], Dy[next] = Dy[j], Dz[next] = Dz[j], Tf[next] = Tf[j] - Th[j] - eps;
        live[next++] = live[j];
    }
    void endPass() { live.resize(next); }
};

void EmbreeTracer::occludedSides(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                                 const float* dy, const float* dz, const float* tn, const float* tf, int sides,
                                 float* vis) const {
    rays += n;
    if ((sides & 3) == 3) return scene->occluded(n, ox, oy, oz, dx, dy, dz, tn, tf, vis);  // every surface counts
    // A ray whose hit is on a side that does not count goes on beyond it (a few
    // times: each pass is one more surface along the ray).
    std::fill(vis, vis + n, 1.f);
    SurfaceWalk w(n, ox, oy, oz, dx, dy, dz, tn, tf);
    for (int pass = 0; pass < 8 && w.size(); ++pass) {
        w.intersect(*scene);
        for (size_t j = 0; j < w.size(); ++j) {
            if (!w.hit(j)) continue;
            const bool front = scene->frontNormal(w.hits[j]).dot(V3f(w.Dx[j], w.Dy[j], w.Dz[j])) < 0;
            if (sides & (front ? kFrontSide : kBackSide)) vis[w.live[j]] = 0;
            else w.goOn(j);
        }
        w.endPass();
    }
}

// Shadow rays through partly transparent surfaces: closest hits, layer by layer; an
// opaque surface blocks, one that may let light through is shaded (its surface
// shader, one bounce deeper) and passes 1 - Oi (the mean of its channels). Beyond
// the trace depth such surfaces pass 1 - Os without being shaded.
void EmbreeTracer::occludedThrough(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                                   const float* dy, const float* dz, const float* tn, const float* tf, float* vis,
                                   int depth) const {
    std::fill(vis, vis + n, 1.f);
    SurfaceWalk w(n, ox, oy, oz, dx, dy, dz, tn, tf);
    const bool shade = depth + 1 <= maxDepth;
    std::vector<uint32_t> shadeSlots;
    for (int layer = 0; layer <= kMaxLayers && w.size(); ++layer) {
        const size_t m = w.size();
        rays += m;
        w.intersect(*scene);
        shadeSlots.clear();
        for (size_t j = 0; j < m; ++j) {
            if (!w.hit(j)) continue;
            const scene::Mesh& mesh = scene->mesh(w.hits[j].instID[0], w.hits[j].geomID);
            if (!letsLightThrough(mesh) || layer == kMaxLayers) {
                vis[w.live[j]] = 0;
            } else if (shade) {
                shadeSlots.push_back(uint32_t(j));
            } else {
                const V3f os = desc->attributes[mesh.attributes].opacity;
                vis[w.live[j]] *= 1 - (os.x + os.y + os.z) * (1.f / 3);
            }
        }
        if (!shadeSlots.empty()) {
            auto& perDepth = shadowBounces.local();
            const size_t slot = size_t(depth + 1);
            while (perDepth.size() <= slot) perDepth.push_back(std::make_unique<Bounce>());
            Bounce& B = *perDepth[slot];
            if (!B.stage) B.stage = makeStage ? makeStage() : std::unique_ptr<shading::ShadingStage>(new shading::DefaultSurface());
            B.hits.assign(w.hits.begin(), w.hits.begin() + long(m));
            B.tHit.assign(w.Th, w.Th + m);
            B.hitIndex = shadeSlots;
            buildBatch(*desc, *primvarNames, B.stage->globalsUsed() | shading::kUseOs, *scene, *camera, B.hitIndex,
                       GivenRays{w.Ox, w.Oy, w.Oz, w.Dx, w.Dy, w.Dz}, B.hits, B.tHit, B.batch);
            for (size_t k = 0; k < B.batch.count; ++k)
                B.batch.sampleKey[k] =
                    uint32_t(w.live[B.hitIndex[k]]) * 2654435761u + uint32_t(depth + 1) * 97u + uint32_t(layer);
            B.outs.aovs.clear();
            shading::ShadingContext ctx{desc, this, depth + 1};
            B.stage->shade(ctx, B.batch, B.outs);
            for (size_t k = 0; k < B.batch.count; ++k) {
                const V3f oi = B.outs.Oi.get(k);
                vis[w.live[B.hitIndex[k]]] *= std::clamp(1 - (oi.x + oi.y + oi.z) * (1.f / 3), 0.f, 1.f);
            }
        }
        // Rays that crossed a surface and still carry light go on beyond it.
        for (size_t j = 0; j < m; ++j) {
            if (!w.hit(j)) continue;
            if (vis[w.live[j]] > 1e-4f) w.goOn(j);
            else vis[w.live[j]] = 0;
        }
        w.endPass();
    }
}

void EmbreeTracer::traceLayers(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                               const float* dy, const float* dz, int depth, int layer, float* rgb, float* alpha,
                               const float* tfar) const {
    rays += n;
    auto& perDepth = bounces.local();
    const size_t slot = size_t(depth) * (kMaxLayers + 1) + size_t(layer);
    while (perDepth.size() <= slot) perDepth.push_back(std::make_unique<Bounce>());
    Bounce& B = *perDepth[slot];
    if (!B.stage) B.stage = makeStage ? makeStage() : std::unique_ptr<shading::ShadingStage>(new shading::DefaultSurface());
    B.hits.resize(n);
    B.tHit.resize(n);
    B.hitIndex.clear();
    scene->intersect(n, ox, oy, oz, dx, dy, dz, 0, INFINITY, B.hits.data(), B.tHit.data(), accel::kCameraRays,
                     false, tfar);
    const V3f bg = desc->options.background;
    for (size_t i = 0; i < n; ++i) {
        rgb[3 * i] = bg.x, rgb[3 * i + 1] = bg.y, rgb[3 * i + 2] = bg.z;
        if (alpha) alpha[i] = 0;
        if (B.hits[i].geomID == RTC_INVALID_GEOMETRY_ID) continue;
        B.hitIndex.push_back(uint32_t(i));
    }
    if (B.hitIndex.empty()) return;
    buildBatch(*desc, *primvarNames, B.stage->globalsUsed(), *scene, *camera, B.hitIndex, GivenRays{ox, oy, oz, dx, dy, dz},
               B.hits, B.tHit, B.batch);
    for (size_t k = 0; k < B.batch.count; ++k) B.batch.sampleKey[k] = uint32_t(B.hitIndex[k]) * 2654435761u + uint32_t(depth);
    B.outs.aovs.clear();
    shading::ShadingContext ctx{desc, this, depth};
    B.stage->shade(ctx, B.batch, B.outs);
    for (size_t k = 0; k < B.batch.count; ++k) {
        const V3f c = B.outs.Ci.get(k), oi = B.outs.Oi.get(k);
        const size_t i = B.hitIndex[k];
        rgb[3 * i] = c.x, rgb[3 * i + 1] = c.y, rgb[3 * i + 2] = c.z;
        if (alpha) alpha[i] = (oi.x + oi.y + oi.z) * (1.f / 3);
    }
    if (layer >= kMaxLayers) return;
    std::vector<uint32_t> which;
    std::vector<float> buf;
    const size_t m = transparentHits(B.batch, B.outs, which, buf);
    if (!m) return;
    std::vector<float> behind(3 * m), behindAlpha(m), oi(3 * m), rest;
    if (tfar) rest.resize(m);
    for (size_t j = 0; j < m; ++j) {
        const V3f o = B.outs.Oi.get(which[j]);
        oi[3 * j] = o.x, oi[3 * j + 1] = o.y, oi[3 * j + 2] = o.z;
        which[j] = B.hitIndex[which[j]];  // ray index: B is reused by the next layer
        if (tfar) rest[j] = std::max(0.f, tfar[which[j]] - B.tHit[which[j]]);
    }
    traceLayers(m, buf.data(), buf.data() + m, buf.data() + 2 * m, buf.data() + 3 * m, buf.data() + 4 * m,
                buf.data() + 5 * m, depth, layer + 1, behind.data(), behindAlpha.data(), tfar ? rest.data() : nullptr);
    for (size_t j = 0; j < m; ++j) {
        const size_t i = which[j];
        for (int c = 0; c < 3; ++c) rgb[3 * i + size_t(c)] += (1 - oi[3 * j + size_t(c)]) * behind[3 * j + size_t(c)];
        if (alpha) alpha[i] += (1 - alpha[i]) * behindAlpha[j];
    }
}

// AOVs that come from the shader (shared between the samples of a shading cell)
// rather than from the sample's own hit.
bool isShadingAov(AovSource s) {
    return s == AovSource::Ci || s == AovSource::Oi || s == AovSource::Alpha || s == AovSource::ShaderAov;
}

// Writes every AOV of every sample to dst[sample] (C floats each): AOV by AOV over
// the hits (tight loops), background values for the misses.
// The values of the AOVs that show a primitive variable, at the batch's points
// (data[ai], with comps[ai] components; 0 where the AOV is not one or no mesh has it).
void readPrimvarAovs(const AovTable& aovs, const ShadingBatch& b, std::vector<std::vector<float>>& data,
                     std::vector<int>& comps) {
    data.resize(aovs.aovs.size());
    comps.assign(aovs.aovs.size(), 0);
    for (size_t ai = 0; ai < aovs.aovs.size(); ++ai)
        if (aovs.aovs[ai].source == AovSource::Primvar) comps[ai] = b.primvar(aovs.aovs[ai].name, data[ai]);
}

void fillSampleValues(const AovTable& aovs, const ShadingBatch& b, const ShadingOutputs& o,
                      const std::vector<uint32_t>& hitSample, size_t ns, const std::vector<float>& miss,
                      const std::vector<std::vector<float>>& primvarData, const std::vector<int>& primvarComps,
                      const std::vector<float*>& dst, bool geometryOnly = false) {
    const size_t nh = hitSample.size();
    for (size_t i = 0, k = 0; i < ns && !geometryOnly; ++i) {
        if (k < nh && hitSample[k] == i) {
            ++k;
            continue;
        }
        std::copy(miss.begin(), miss.end(), dst[i]);
    }
    for (size_t ai = 0; ai < aovs.aovs.size(); ++ai) {
        const AovSpec& a = aovs.aovs[ai];
        if (geometryOnly && isShadingAov(a.source)) continue;
        const size_t off = size_t(a.offset);
        auto put3 = [&](const shading::Vec3Array& v) {
            for (size_t k = 0; k < nh; ++k) {
                float* d = dst[hitSample[k]] + off;
                d[0] = v.x[k], d[1] = v.y[k], d[2] = v.z[k];
            }
        };
        auto put1 = [&](auto&& f) {
            for (size_t k = 0; k < nh; ++k) dst[hitSample[k]][off] = f(k);
        };
        switch (a.source) {
            case AovSource::Ci: put3(o.Ci); break;
            case AovSource::Oi: put3(o.Oi); break;
            case AovSource::Alpha: put1([&](size_t k) { return (o.Oi.x[k] + o.Oi.y[k] + o.Oi.z[k]) * (1.f / 3); }); break;
            case AovSource::Z: put1([&](size_t k) { return b.depth[k]; }); break;
            case AovSource::P: put3(b.P); break;
            case AovSource::N: put3(b.N); break;
            case AovSource::Ng: put3(b.Ng); break;
            case AovSource::St:
                for (size_t k = 0; k < nh; ++k) {
                    float* d = dst[hitSample[k]] + off;
                    d[0] = b.s[k], d[1] = b.t[k];
                }
                break;
            case AovSource::S: put1([&](size_t k) { return b.s[k]; }); break;
            case AovSource::T: put1([&](size_t k) { return b.t[k]; }); break;
            case AovSource::U: put1([&](size_t k) { return b.u[k]; }); break;
            case AovSource::V: put1([&](size_t k) { return b.v[k]; }); break;
            case AovSource::ObjectId: put1([&](size_t k) { return float(b.objectId[k]); }); break;
            case AovSource::Cs: put3(b.Cs); break;
            case AovSource::Os: put3(b.Os); break;
            case AovSource::DPdu: put3(b.dPdu); break;
            case AovSource::DPdv: put3(b.dPdv); break;
            case AovSource::Primvar:
            case AovSource::ShaderAov: {
                const float* src = nullptr;
                int c = 0;
                if (a.source == AovSource::Primvar) {
                    c = primvarComps[ai];
                    src = c ? primvarData[ai].data() : nullptr;
                } else if (auto it = o.aovs.find(a.name); it != o.aovs.end()) {
                    c = it->second.components;
                    src = it->second.data.data();
                }
                for (size_t k = 0; k < nh; ++k) {
                    float* d = dst[hitSample[k]] + off;
                    for (int j = 0; j < a.components; ++j) d[j] = j < c ? src[k * size_t(c) + size_t(j)] : 0.f;
                }
                break;
            }
        }
    }
}

// Per-thread buffers reused from tile to tile.
struct TileScratch {
    std::vector<float> rx, ry, tHit, values;
    // Adaptive sampling: per pixel of the tile, samples taken and wanted and the
    // sums of the deciding floats; every round's samples gathered.
    std::vector<uint16_t> taken, wanted;
    std::vector<uint8_t> unsettled;
    std::vector<uint8_t> refine;  // footprint samples: the tile's pixels that take them
    std::vector<float> footprintDepth;     // and, per pixel, its first hit's camera depth
    std::vector<uint64_t> footprintObject;  // and what it hit
    std::vector<double> sum, sumSq;
    std::vector<float> allRx, allRy, allValues;
    std::vector<uint16_t> allSampleIndex;
    std::vector<uint32_t> slots;
    std::vector<float> ox, oy, oz, dx, dy, dz;  // the camera rays
    std::vector<uint16_t> sampleIndex;
    std::vector<uint32_t> order;
    std::vector<float*> dst;
    std::vector<RTCHit> hits;
    std::vector<uint32_t> hitSample;
    ShadingBatch batch;
    ShadingOutputs outs;
    std::vector<std::vector<float>> pvData;
    std::vector<int> pvComps;
    std::unique_ptr<shading::ShadingStage> stage;
    std::vector<uint32_t> layerWhich;  // transparent hits and the rays behind them
    std::vector<float> layerRays, layerRgb, layerAlpha;
    // Shared shading (an explicit ShadingRate): the tile's shading cells so far. Per
    // pixel of the tile, a short list of the surfaces met there, each with a block of
    // n x n codes: the cell's slot in cellValues (C floats), -1 where its centre ray
    // met another surface (its samples are shaded one by one), -2 - k while pending
    // (k-th cell first met this round), kUnseen before.
    struct CellTable {
        static constexpr int32_t kUnseen = INT32_MIN;
        struct Block {
            uint64_t surface;  // instance and geometry ids
            uint32_t next;     // the pixel's next block, or ~0u
            uint32_t offset;   // of its codes
        };
        std::vector<uint32_t> head;  // per pixel: its first block, or ~0u
        std::vector<Block> blocks;
        std::vector<int32_t> codes;
        void reset(size_t pixels) { head.assign(pixels, ~0u), blocks.clear(), codes.clear(); }
        // The index in codes of cell (cx, cy) of `surface` in pixel p (a surface has
        // the same n cells per side wherever it is met); a new block is unseen.
        uint32_t at(uint64_t surface, size_t p, int n, int cx, int cy) {
            uint32_t b = head[p];
            while (b != ~0u && blocks[b].surface != surface) b = blocks[b].next;
            if (b == ~0u) {
                b = uint32_t(blocks.size());
                blocks.push_back({surface, head[p], uint32_t(codes.size())});
                head[p] = b;
                codes.resize(codes.size() + size_t(n) * size_t(n), kUnseen);
            }
            return blocks[b].offset + uint32_t(cy * n + cx);
        }
    } cells;
    std::vector<float> cellValues;
    std::vector<int32_t> hitCell;                  // per hit of the round: slot, -1, or -2 - pending
    std::vector<uint32_t> pendingCode;             // cells first met this round: their codes' indices
    std::vector<uint64_t> pendingSurface;          // and surfaces
    std::vector<float> pendingRx, pendingRy, pendingT, pendingRays, pendingTHit;
    std::vector<RTCHit> pendingHits;
    std::vector<int32_t> pendingSlot;
    std::vector<uint32_t> shadeList, followers;    // identity list of the shaded entries; samples that take cells
    std::vector<float> shadeRx, shadeRy, shadeT;   // what is shaded: lone samples, then cell centres
    std::vector<RTCHit> shadeHits;
    std::vector<float*> shadeDst;
    ShadingBatch followerBatch;                    // the followers' own geometry, for geometric AOVs
    // Per sample of the round: what it hit (~0: nothing) and whether its values are
    // its surface's cell's (or the background's); per pixel of the tile, whether every
    // sample so far did so on one surface (adaptive sampling, below).
    std::vector<uint64_t> sampleSurface, pixelSurface;
    std::vector<uint8_t> sampleShared, pixelUniform, pixelSeen, pixelCells, pixelSplatted, pixelComplete;
    std::vector<float> pixelDepth;
    std::vector<std::pair<uint32_t, int32_t>> pixelCode;  // completeCells: (pixel, pending code)
    std::vector<uint32_t> loneSamples;
};


struct TileRect {
    int ti = 0;
    int gx0 = 0, gy0 = 0;                  // its cell of the tile grid
    int px0 = 0, py0 = 0, px1 = 0, py1 = 0;  // the pixels it samples
    size_t ns = 0;                         // its samples
    bool direct = false;                   // 1 spp, box filter: samples are pixels
    bool refining = false;                 // some pixels will take footprint samples (S.refine)
    bool refined = false;                  // they took them (S.taken)
};


}  // namespace

struct Renderer::Impl::Frame {
    Frame(const Impl& impl, const accel::EmbreeScene& scene, EmbreeTracer& t) : I(impl), es(scene), tracer(t) {}

    // Every tile goes through sampleTile (positions, camera rays, shading,
    // reconstruction, own-sample AOVs); then the tiles are merged.
    void sampleTile(TileScratch& S, int ti);
    void tileRect(TileRect& T);
    void clearTileImage(const TileRect& T);
    void placeSamples(TileScratch& S, TileRect& T);
    void sampleAdaptively(TileScratch& S, TileRect& T);
    void markFootprints(TileScratch& S, TileRect& T);
    void refineFootprints(TileScratch& S, TileRect& T);
    void splatOrder(TileScratch& S, const TileRect& T) const;
    void traceCameraRays(TileScratch& S, const TileRect& T);
    void shadeSamples(TileScratch& S, TileRect& T);
    void shadeSharedSamples(TileScratch& S, TileRect& T);
    int32_t cellCode(TileScratch& S, uint64_t surface, size_t p, int x, int y, int cx, int cy, int n,
                     float tExpect) const;
    void resolveCells(TileScratch& S);
    void shadeCells(TileScratch& S, const std::vector<uint32_t>& lone);
    void completeCells(TileScratch& S, const TileRect& T);
    void splatPixelCells(TileScratch& S, const TileRect& T, size_t p, int x, int y, float* acc = nullptr, int ax0 = 0,
                         int ay0 = 0);
    static uint64_t surfaceOf(const RTCHit& h) { return (uint64_t(h.instID[0]) << 32) | h.geomID; }
    static constexpr uint64_t kNoSurface = ~uint64_t(0);
    void shadeBatch(TileScratch& S, const std::vector<uint32_t>& list, const std::vector<float>& rx,
                    const std::vector<float>& ry, const std::vector<RTCHit>& hits, const std::vector<float>& tHit);
    void reconstruct(TileScratch& S, const TileRect& T);
    void ownSampleAovs(TileScratch& S, const TileRect& T);
    void reportProgress();
    void mergeTiles();

    const Impl& I;
    PixelRange crop;  // the sampled region
    int tileX0 = 0, tileY0 = 0, tilesX = 0, tilesY = 0, ntiles = 0;
    int spp = 1, C = 0, CF = 0, W = 0, H = 0, stride = 1, padded = 0;
    output::FloatBuffer accum, image;  // zeroed tile by tile by the workers (first touch)
    std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
    std::atomic<bool> timedOut{false};
    std::vector<float> nearestDist;
    std::vector<uint8_t> minSet;
    const accel::EmbreeScene& es;
    EmbreeTracer& tracer;
    shading::ShadingContext ctx;
    std::function<std::unique_ptr<shading::ShadingStage>()> makeStage;
    std::atomic<uint64_t> primary{0}, hitCount{0}, refinedPixels{0}, shadedPoints{0}, cellRays{0};
    // Shared shading: per attribute set, shading cells per pixel side (0: every
    // sample shaded); meshes with an "Os" primitive variable are always per sample.
    std::vector<uint8_t> cellsPerSide;
    bool sharing = false;
    // Under adaptive sampling, pixels wholly on one surface's cells are splatted
    // cell by cell (a separable filter or the box fast path).
    bool splatCells = false;
    int cellReach = 0;                                    // pixels a cell's splat reaches either way
    std::vector<std::vector<float>> cellWeightX, cellWeightY;  // by cells per side (splatPixelCells)
    bool geometricAovs = false;  // some AOV is the sample's own geometry (Z, N, ...)
    std::set<const scene::Mesh*> seeThroughMeshes;
    std::atomic<int> fewestSamples{1 << 30}, mostSamples{0};
    std::atomic<int> tilesDone{0};
    std::mutex progressMutex;
    int lastPercent = -1;
    uint64_t frameHash = 0;
    float frx = 0, fry = 0, tnear = 0, tfar = 0;
};

void Renderer::Impl::Frame::sampleTile(TileScratch& S, int ti) {
    if (timedOut || (deadline != std::chrono::steady_clock::time_point::max() && std::chrono::steady_clock::now() > deadline)) {
        timedOut = true;
        return;
    }
    if (I.settings.cancel && I.settings.cancel->load(std::memory_order_relaxed)) return;
    if (!S.stage) S.stage = makeStage();
    if (sharing) S.cells.reset(size_t(kTile) * size_t(kTile)), S.cellValues.clear();
    TileRect T;
    T.ti = ti;
    tileRect(T);
    if (I.adaptive) {
        sampleAdaptively(S, T);
    } else {
        placeSamples(S, T);
        traceCameraRays(S, T);
        if (I.footprintStrata) markFootprints(S, T);
        shadeSamples(S, T);
        if (T.refining) refineFootprints(S, T);
    }
    if (!T.direct) clearTileImage(T);
    reconstruct(S, T);
    ownSampleAovs(S, T);
    reportProgress();
}

// The tile's pixels.
void Renderer::Impl::Frame::tileRect(TileRect& T) {
    const int tx = T.ti % tilesX, ty = T.ti / tilesX;
    T.gx0 = (tileX0 + tx) * kTile, T.gy0 = (tileY0 + ty) * kTile;  // grid cell origin
    T.px0 = std::max(T.gx0, crop.x0), T.py0 = std::max(T.gy0, crop.y0);
    T.px1 = std::min(T.gx0 + kTile, crop.x1), T.py1 = std::min(T.gy0 + kTile, crop.y1);
}

// The tile's pixels of the image, zeroed (a direct tile writes every one instead).
void Renderer::Impl::Frame::clearTileImage(const TileRect& T) {
    for (int y = T.py0; y < T.py1; ++y) {
        float* row = &image[(size_t(y - crop.y0) * size_t(W) + size_t(T.px0 - crop.x0)) * size_t(C)];
        std::fill(row, row + size_t(T.px1 - T.px0) * size_t(C), 0.f);
    }
}

// Sample positions in 4x4-pixel blocks, sample index outside pixel (coherent
// packets), from (seed, frame, pixel, sample).
void Renderer::Impl::Frame::placeSamples(TileScratch& S, TileRect& T) {
    const int px0 = T.px0, py0 = T.py0, px1 = T.px1, py1 = T.py1;
    T.ns = size_t(px1 - px0) * size_t(py1 - py0) * size_t(spp);
    const size_t ns = T.ns;
    S.rx.resize(ns), S.ry.resize(ns), S.sampleIndex.resize(ns);
    {
        const float invXs = 1.f / float(I.xs), invYs = 1.f / float(I.ys);
        // One sample per pixel sits at the pixel centre unless jitter is asked for:
        // shaders that filter over the pixel then match a supersampled render.
        const int jitterOpt = I.scene.options.jitter;
        const bool jitter = jitterOpt == 1 || (jitterOpt == -1 && spp > 1);
        size_t i = 0;
        for (int by = py0; by < py1; by += 4)
            for (int bx = px0; bx < px1; bx += 4) {
                const int bw = std::min(4, px1 - bx), bh = std::min(4, py1 - by);
                for (int s = 0; s < spp; ++s) {
                    const float sx = float(s % I.xs), sy = float(s / I.xs);
                    for (int y = by; y < by + bh; ++y)
                        for (int x = bx; x < bx + bw; ++x, ++i) {
                            const uint32_t h =
                                jitter ? SampleKey::sampleHash(SampleKey::pixelKey(frameHash, x, y), uint32_t(s)) : 0;
                            S.rx[i] = stratumPosition(x, sx, invXs, jitter ? uniformHigh(h) : 0.5f);
                            S.ry[i] = stratumPosition(y, sy, invYs, jitter ? uniformLow(h) : 0.5f);
                            S.sampleIndex[i] = uint16_t(s);
                        }
                }
            }
    }
}

// Adaptive sampling (PixelVariance): every pixel takes minsamples strata in the
// progressive order, then rounds double the samples of the pixels whose value's
// estimated variance (the deciding floats' sample variance over the count, the
// largest) is above PixelVariance, and of their neighbours in the tile, up to
// every stratum. A pixel's samples are the same strata at the same positions as
// without adaptive sampling, so what it takes depends only on (seed, frame,
// pixel): the same bits for any thread count.
void Renderer::Impl::Frame::sampleAdaptively(TileScratch& S, TileRect& T) {
    const int px0 = T.px0, py0 = T.py0, px1 = T.px1, py1 = T.py1, tw = px1 - px0, th = py1 - py0;
    const size_t np = size_t(tw) * size_t(th), nv = I.varianceFloats.size();
    S.taken.assign(np, 0), S.wanted.assign(np, uint16_t(I.minSamples)), S.unsettled.assign(np, 0);
    S.sum.assign(np * nv, 0.0), S.sumSq.assign(np * nv, 0.0);
    if (sharing) {
        S.pixelUniform.assign(np, 1), S.pixelSurface.assign(np, kNoSurface), S.pixelSeen.assign(np, 0);
        S.pixelCells.assign(np, 0), S.pixelDepth.assign(np, 0.f), S.pixelComplete.assign(np, 0);
    }
    S.allRx.clear(), S.allRy.clear(), S.allValues.clear(), S.allSampleIndex.clear();
    const float invXs = 1.f / float(I.xs), invYs = 1.f / float(I.ys);
    const int jitterOpt = I.scene.options.jitter;
    const bool jitter = jitterOpt != 0;  // (adaptive means more than one sample)
    const double limit = double(I.scene.options.pixelVariance);
    for (;;) {
        // This round's samples: each pixel's next strata, in 4x4 blocks, rank outside pixel.
        S.rx.clear(), S.ry.clear(), S.sampleIndex.clear();
        int most = 0;
        for (size_t p = 0; p < np; ++p) most = std::max(most, int(S.wanted[p]));
        for (int by = py0; by < py1; by += 4)
            for (int bx = px0; bx < px1; bx += 4) {
                const int bw = std::min(4, px1 - bx), bh = std::min(4, py1 - by);
                for (int rank = 0; rank < most; ++rank)
                    for (int y = by; y < by + bh; ++y)
                        for (int x = bx; x < bx + bw; ++x) {
                            const size_t p = size_t(y - py0) * size_t(tw) + size_t(x - px0);
                            if (rank < S.taken[p] || rank >= S.wanted[p]) continue;
                            const int st = I.progressive[size_t(rank)];
                            const uint32_t h = SampleKey::sampleHash(SampleKey::pixelKey(frameHash, x, y), uint32_t(st));
                            S.rx.push_back(stratumPosition(x, float(st % I.xs), invXs, jitter ? uniformHigh(h) : 0.5f));
                            S.ry.push_back(stratumPosition(y, float(st / I.xs), invYs, jitter ? uniformLow(h) : 0.5f));
                            S.sampleIndex.push_back(uint16_t(st));
                        }
            }
        T.ns = S.rx.size();
        if (T.ns == 0) break;
        traceCameraRays(S, T);
        shadeSamples(S, T);
        for (size_t i = 0; i < T.ns; ++i) {
            const size_t p = size_t(int(S.ry[i]) - py0) * size_t(tw) + size_t(int(S.rx[i]) - px0);
            const float* v = &S.values[i * size_t(C)];
            for (size_t c = 0; c < nv; ++c) {
                const double x = double(v[I.varianceFloats[c]]);
                S.sum[p * nv + c] += x, S.sumSq[p * nv + c] += x * x;
            }
            if (sharing) {
                if (!S.pixelSeen[p]) {
                    S.pixelSeen[p] = 1, S.pixelSurface[p] = S.sampleSurface[i], S.pixelDepth[p] = S.tHit[i];
                    if (S.sampleSurface[i] != kNoSurface)
                        S.pixelCells[p] = cellsPerSide[es.mesh(S.hits[i].instID[0], S.hits[i].geomID).attributes];
                }
                if (!S.sampleShared[i] || S.pixelSurface[p] != S.sampleSurface[i]) S.pixelUniform[p] = 0;
            }
        }
        S.allRx.insert(S.allRx.end(), S.rx.begin(), S.rx.end());
        S.allRy.insert(S.allRy.end(), S.ry.begin(), S.ry.end());
        S.allSampleIndex.insert(S.allSampleIndex.end(), S.sampleIndex.begin(), S.sampleIndex.end());
        S.allValues.insert(S.allValues.end(), S.values.begin(), S.values.begin() + std::ptrdiff_t(T.ns * size_t(C)));
        for (size_t p = 0; p < np; ++p) {
            S.taken[p] = S.wanted[p];
            const double n = double(S.taken[p]);
            double worst = 0;
            for (size_t c = 0; c < nv; ++c) {
                const double mean = S.sum[p * nv + c] / n;
                const double var = std::max(0.0, (S.sumSq[p * nv + c] - n * mean * mean) / (n - 1));
                worst = std::max(worst, var / n);
            }
            S.unsettled[p] = worst > limit;
        }
        // Shared shading: a pixel whose every sample took its values from the cells of
        // one surface (or all missed) is settled whatever their spread: it is
        // splatted cell by cell, each by its area under the filter, so more samples
        // would not change it. Where its neighbour saw another surface, an edge runs
        // between them: both go on.
        if (splatCells) completeCells(S, T);
        if (splatCells)
            for (int y = 0; y < th; ++y)
                for (int x = 0; x < tw; ++x) {
                    const size_t p = size_t(y) * size_t(tw) + size_t(x);
                    if (!S.pixelUniform[p]) continue;
                    bool edge = false;
                    static const int ex[4] = {1, -1, 0, 0}, ey[4] = {0, 0, 1, -1};
                    for (int k = 0; k < 4 && !edge; ++k) {
                        const int qx = x + ex[k], qy = y + ey[k];
                        if (qx < 0 || qy < 0 || qx >= tw || qy >= th) continue;
                        const size_t q = size_t(qy) * size_t(tw) + size_t(qx);
                        edge = S.pixelUniform[q] && S.pixelSurface[q] != S.pixelSurface[p];
                    }
                    S.unsettled[p] = edge && S.taken[p] < spp;
                }
        // A pixel whose samples agree but whose mean stands apart from a
        // neighbour's (a pattern finer than its samples, aliased) is not settled
        // either: the two pixels' samples together would have a variance of about
        // a quarter of the difference squared.
        for (int y = 0; y < th; ++y)
            for (int x = 0; x < tw; ++x) {
                const size_t p = size_t(y) * size_t(tw) + size_t(x);
                if (S.unsettled[p] || S.taken[p] >= spp || (splatCells && S.pixelUniform[p])) continue;
                const double n = double(S.taken[p]);
                static const int nx[4] = {1, -1, 0, 0}, ny[4] = {0, 0, 1, -1};
                for (int k = 0; k < 4 && !S.unsettled[p]; ++k) {
                    const int qx = x + nx[k], qy = y + ny[k];
                    if (qx < 0 || qy < 0 || qx >= tw || qy >= th) continue;
                    const size_t q = size_t(qy) * size_t(tw) + size_t(qx);
                    for (size_t c = 0; c < nv; ++c) {
                        const double d = S.sum[p * nv + c] / n - S.sum[q * nv + c] / double(S.taken[q]);
                        if (d * d / 4 / n > limit) {
                            S.unsettled[p] = 1;
                            break;
                        }
                    }
                }
            }
        // The unsettled pixels and their neighbours take twice as many.
        for (int y = 0; y < th; ++y)
            for (int x = 0; x < tw; ++x) {
                const size_t p = size_t(y) * size_t(tw) + size_t(x);
                bool more = false;
                for (int dy = -1; dy <= 1 && !more; ++dy)
                    for (int dx = -1; dx <= 1 && !more; ++dx) {
                        const int qx = x + dx, qy = y + dy;
                        more = qx >= 0 && qy >= 0 && qx < tw && qy < th && S.unsettled[size_t(qy) * size_t(tw) + size_t(qx)];
                    }
                if (more) S.wanted[p] = uint16_t(std::min(spp, 2 * int(S.taken[p])));
            }
    }
    S.rx.swap(S.allRx), S.ry.swap(S.allRy), S.sampleIndex.swap(S.allSampleIndex), S.values.swap(S.allValues);
    T.ns = S.rx.size();
    int fewest = 1 << 30, mostTaken = 0;
    for (size_t p = 0; p < np; ++p) fewest = std::min(fewest, int(S.taken[p])), mostTaken = std::max(mostTaken, int(S.taken[p]));
    for (int f = fewestSamples.load(); fewest < f && !fewestSamples.compare_exchange_weak(f, fewest);) {
    }
    for (int m = mostSamples.load(); mostTaken > m && !mostSamples.compare_exchange_weak(m, mostTaken);) {
    }
}

// Footprint refinement: after the tile's one sample per pixel, a pixel whose
// surface's camera depth differs from a neighbour's on the same object by more than
// footprintDepth of its own (the footprint is far from the plane its derivatives
// describe) takes K x K more samples, jittered in strata over the pixel (sample
// numbers 1 ..), all weighing alike. Other pixels keep their one sample, bit for
// bit. Which pixels refine depends only on the tile's first samples: the same for
// any thread count.
// Which pixels refine, from the camera rays' hits (before shading, so a tile
// with none keeps the direct path).
void Renderer::Impl::Frame::markFootprints(TileScratch& S, TileRect& T) {
    const int px0 = T.px0, py0 = T.py0, px1 = T.px1, py1 = T.py1, tw = px1 - px0, th = py1 - py0;
    const size_t np = size_t(tw) * size_t(th), n0 = T.ns;
    std::vector<float>& depth = S.footprintDepth;
    std::vector<uint64_t>& object = S.footprintObject;
    depth.assign(np, INFINITY);
    object.resize(np);
    for (uint32_t i : S.hitSample) {
        if (i >= n0) break;
        const RTCHit& h = S.hits[i];
        const size_t p = size_t(int(S.ry[i]) - py0) * size_t(tw) + size_t(int(S.rx[i]) - px0);
        const V3f at = V3f(S.ox[i], S.oy[i], S.oz[i]) + V3f(S.dx[i], S.dy[i], S.dz[i]) * S.tHit[i];
        depth[p] = I.camera.depth(at);
        object[p] = (uint64_t(h.instID[0]) << 32) | h.geomID;
    }
    std::vector<uint8_t>& refine = S.refine;
    refine.assign(np, 0);
    // Each pair of neighbours once (right, below): either side refines when the
    // other's depth is more than footprintDepth of its own away.
    const float k = I.footprintDepth;
    bool any = false;
    auto pair = [&](size_t p, size_t q) {
        const float zp = depth[p], zq = depth[q];
        if (!(zp > 0) || !(zq > 0) || !std::isfinite(zp) || !std::isfinite(zq) || object[p] != object[q]) return;
        const float d = std::fabs(zq - zp);
        if (d > k * zp) refine[p] = 1, any = true;
        if (d > k * zq) refine[q] = 1, any = true;
    };
    for (int y = 0; y < th; ++y)
        for (int x = 0; x < tw; ++x) {
            const size_t p = size_t(y) * size_t(tw) + size_t(x);
            if (x + 1 < tw) pair(p, p + 1);
            if (y + 1 < th) pair(p, p + size_t(tw));
        }
    T.refining = any;
}

void Renderer::Impl::Frame::refineFootprints(TileScratch& S, TileRect& T) {
    const int px0 = T.px0, py0 = T.py0, px1 = T.px1, py1 = T.py1, tw = px1 - px0;
    const size_t np = size_t(tw) * size_t(py1 - py0), n0 = T.ns;
    const int K = I.footprintStrata;
    const std::vector<uint8_t>& refine = S.refine;
    S.taken.assign(np, 1);
    S.allRx.swap(S.rx), S.allRy.swap(S.ry), S.allSampleIndex.swap(S.sampleIndex);
    S.allValues.assign(S.values.begin(), S.values.begin() + std::ptrdiff_t(n0 * size_t(C)));
    S.rx.clear(), S.ry.clear(), S.sampleIndex.clear();
    const float inv = 1.f / float(K);
    // In 4x4-pixel blocks, stratum outside pixel (coherent packets).
    for (int by = py0; by < py1; by += 4)
        for (int bx = px0; bx < px1; bx += 4) {
            const int bw = std::min(4, px1 - bx), bh = std::min(4, py1 - by);
            for (int st = 0; st < K * K; ++st)
                for (int y = by; y < by + bh; ++y)
                    for (int x = bx; x < bx + bw; ++x) {
                        if (!refine[size_t(y - py0) * size_t(tw) + size_t(x - px0)]) continue;
                        const uint32_t h = SampleKey::sampleHash(SampleKey::pixelKey(frameHash, x, y), uint32_t(1 + st));
                        S.rx.push_back(stratumPosition(x, float(st % K), inv, uniformHigh(h)));
                        S.ry.push_back(stratumPosition(y, float(st / K), inv, uniformLow(h)));
                        S.sampleIndex.push_back(uint16_t(1 + st));
                    }
        }
    for (size_t p = 0; p < np; ++p)
        if (refine[p]) S.taken[p] = uint16_t(1 + K * K);
    T.ns = S.rx.size();
    traceCameraRays(S, T);
    shadeSamples(S, T);
    S.allRx.insert(S.allRx.end(), S.rx.begin(), S.rx.end());
    S.allRy.insert(S.allRy.end(), S.ry.begin(), S.ry.end());
    S.allSampleIndex.insert(S.allSampleIndex.end(), S.sampleIndex.begin(), S.sampleIndex.end());
    S.allValues.insert(S.allValues.end(), S.values.begin(), S.values.begin() + std::ptrdiff_t(T.ns * size_t(C)));
    S.rx.swap(S.allRx), S.ry.swap(S.allRy), S.sampleIndex.swap(S.allSampleIndex), S.values.swap(S.allValues);
    T.ns = S.rx.size();
    T.refined = true;
    refinedPixels += std::count(refine.begin(), refine.end(), uint8_t(1));
}

// The tile's samples in (y, x, stratum) order, whatever order they were taken in.
void Renderer::Impl::Frame::splatOrder(TileScratch& S, const TileRect& T) const {
    const int tw = T.px1 - T.px0;
    const size_t ns = T.ns;
    S.order.resize(ns);
    if (!I.adaptive && !T.refined) {  // every pixel has every stratum: place them directly
        for (size_t i = 0; i < ns; ++i) {
            const int x = int(S.rx[i]), y = int(S.ry[i]);
            S.order[(size_t(y - T.py0) * size_t(tw) + size_t(x - T.px0)) * size_t(spp) + size_t(S.sampleIndex[i])] = uint32_t(i);
        }
        return;
    }
    // A slot per (pixel, stratum), filled, then read in order.
    const size_t slots = T.refined ? 1 + size_t(I.footprintStrata) * size_t(I.footprintStrata) : size_t(spp);
    S.slots.assign(size_t(tw) * size_t(T.py1 - T.py0) * slots, ~0u);
    for (size_t i = 0; i < ns; ++i) {
        const size_t p = size_t(int(S.ry[i]) - T.py0) * size_t(tw) + size_t(int(S.rx[i]) - T.px0);
        S.slots[p * slots + S.sampleIndex[i]] = uint32_t(i);
    }
    size_t j = 0;
    for (uint32_t i : S.slots)
        if (i != ~0u) S.order[j++] = i;
}

// The camera rays of the tile's samples, 16 at a time; the samples that hit.
void Renderer::Impl::Frame::traceCameraRays(TileScratch& S, const TileRect& T) {
    const size_t ns = T.ns;
    S.tHit.resize(ns), S.hits.resize(ns);
    S.hitSample.clear();
    for (auto* v : {&S.ox, &S.oy, &S.oz, &S.dx, &S.dy, &S.dz}) v->resize(ns);
    for (size_t i = 0; i < ns; ++i) {
        V3f o, d;
        I.camera.ray(S.rx[i], S.ry[i], o, d);
        S.ox[i] = o.x, S.oy[i] = o.y, S.oz[i] = o.z, S.dx[i] = d.x, S.dy[i] = d.y, S.dz[i] = d.z;
    }
    es.intersect(ns, S.ox.data(), S.oy.data(), S.oz.data(), S.dx.data(), S.dy.data(), S.dz.data(), tnear,
                 tfar, S.hits.data(), S.tHit.data());
    for (size_t i = 0; i < ns; ++i)
        if (S.hits[i].geomID != RTC_INVALID_GEOMETRY_ID) S.hitSample.push_back(uint32_t(i));
    primary += ns;
    hitCount += S.hitSample.size();
}

// Every hit of the tile shaded as one batch (transparent surfaces composited
// over what lies behind them), and every sample's AOV values.
void Renderer::Impl::Frame::shadeSamples(TileScratch& S, TileRect& T) {
    if (sharing && !T.refining) return shadeSharedSamples(S, T);
    const size_t ns = T.ns;
    // Shade all hits of the tile as one batch.
    shadeBatch(S, S.hitSample, S.rx, S.ry, S.hits, S.tHit);
    // One sample per pixel with a box filter: the samples are the pixels, so their
    // values go straight into the image. Otherwise into the tile's sample buffer.
    T.direct = I.boxFastPath && spp == 1 && !T.refining;
    const bool direct = T.direct;
    S.dst.resize(ns);
    if (direct) {
        for (size_t i = 0; i < ns; ++i)
            S.dst[i] = &image[(size_t(int(S.ry[i]) - crop.y0) * size_t(W) + size_t(int(S.rx[i]) - crop.x0)) * size_t(C)];
    } else {
        S.values.resize(ns * size_t(C));
        for (size_t i = 0; i < ns; ++i) S.dst[i] = &S.values[i * size_t(C)];
    }
    fillSampleValues(I.aovs_, S.batch, S.outs, S.hitSample, ns, I.missValues, S.pvData, S.pvComps, S.dst);
}

// Shared shading (ShadingRate given, more than one sample a pixel, as REYES shades
// micropolygons): a pixel is cut into n x n cells, n = 1 / sqrt(ShadingRate)
// rounded (1 to 16); each cell of a surface is shaded once, where the ray through
// the cell's centre meets it, and every sample of the pixel that hits that surface
// in that cell takes the shaded values (its own geometry for geometric AOVs). The
// cells live for the tile, so later rounds of adaptive sampling reuse them. Where
// the centre ray meets another surface, or lies far from the sample's depth (a
// silhouette, a fold), the cell's samples are shaded one by one. What a cell
// shades depends only on (pixel, cell, surface): the same for any sample count
// and any thread count.
void Renderer::Impl::Frame::shadeSharedSamples(TileScratch& S, TileRect& T) {
    const size_t ns = T.ns;
    const int tw = T.px1 - T.px0;
    S.hitCell.clear(), S.pendingCode.clear(), S.pendingSurface.clear(), S.pendingRx.clear(), S.pendingRy.clear();
    S.pendingT.clear();
    for (uint32_t i : S.hitSample) {
        const RTCHit& h = S.hits[i];
        const scene::Mesh& m = es.mesh(h.instID[0], h.geomID);
        const int n = cellsPerSide[m.attributes];
        if (n == 0 || (!seeThroughMeshes.empty() && seeThroughMeshes.count(&m))) {
            S.hitCell.push_back(-1);
            continue;
        }
        const int x = int(S.rx[i]), y = int(S.ry[i]);
        const int cx = std::min(n - 1, int((S.rx[i] - float(x)) * float(n)));
        const int cy = std::min(n - 1, int((S.ry[i] - float(y)) * float(n)));
        S.hitCell.push_back(
            cellCode(S, surfaceOf(h), size_t((y - T.py0) * tw + (x - T.px0)), x, y, cx, cy, n, S.tHit[i]));
    }
    resolveCells(S);
    // What is shaded on its own: samples without a cell.
    S.followers.clear();
    std::vector<uint32_t>& lone = S.loneSamples;
    lone.clear();
    for (size_t k = 0; k < S.hitSample.size(); ++k) {
        int32_t& c = S.hitCell[k];
        if (c <= -2) c = S.pendingSlot[size_t(-2 - c)];
        (c >= 0 ? S.followers : lone).push_back(S.hitSample[k]);
    }
    S.values.resize(ns * size_t(C));
    shadeCells(S, lone);
    // Misses, and the samples that take a cell's values.
    S.sampleSurface.resize(ns), S.sampleShared.resize(ns);
    for (size_t i = 0, k = 0; i < ns; ++i) {
        if (k < S.hitSample.size() && S.hitSample[k] == i) {
            const int32_t c = S.hitCell[k];
            if (c >= 0) {
                const float* from = &S.cellValues[size_t(c) * size_t(C)];
                std::copy(from, from + C, &S.values[i * size_t(C)]);
            }
            S.sampleSurface[i] = surfaceOf(S.hits[i]);
            S.sampleShared[i] = c >= 0;
            ++k;
            continue;
        }
        std::copy(I.missValues.begin(), I.missValues.end(), &S.values[i * size_t(C)]);
        S.sampleSurface[i] = kNoSurface, S.sampleShared[i] = 1;
    }
    // The followers' own geometry where an AOV shows it.
    if (geometricAovs && !S.followers.empty()) {
        ShadingBatch& fb = S.followerBatch;
        buildBatch(I.scene, I.primvarNames, I.aovGlobals, es, I.camera, S.followers, CameraRays{I.camera, S.rx, S.ry},
                   S.hits, S.tHit, fb);
        readPrimvarAovs(I.aovs_, fb, S.pvData, S.pvComps);
        S.dst.resize(ns);
        for (size_t i = 0; i < ns; ++i) S.dst[i] = &S.values[i * size_t(C)];
        fillSampleValues(I.aovs_, fb, S.outs, S.followers, ns, I.missValues, S.pvData, S.pvComps, S.dst, true);
    }
    T.direct = false;
}

// A cell's slot, -1, or (first met this round) -2 - its index among the pending.
int32_t Renderer::Impl::Frame::cellCode(TileScratch& S, uint64_t surface, size_t p, int x, int y, int cx, int cy,
                                        int n, float tExpect) const {
    const uint32_t at = S.cells.at(surface, p, n, cx, cy);
    int32_t& code = S.cells.codes[at];
    if (code == TileScratch::CellTable::kUnseen) {
        code = -2 - int32_t(S.pendingCode.size());
        S.pendingCode.push_back(at), S.pendingSurface.push_back(surface);
        S.pendingRx.push_back(float(x) + (float(cx) + 0.5f) / float(n));
        S.pendingRy.push_back(float(y) + (float(cy) + 0.5f) / float(n));
        S.pendingT.push_back(tExpect);
    }
    return code;
}

// The pending cells' centre rays: a cell gets a slot where its ray meets the
// surface of its key near the expected depth (-1 otherwise).
void Renderer::Impl::Frame::resolveCells(TileScratch& S) {
    const size_t np = S.pendingCode.size();
    S.pendingSlot.assign(np, -1);
    if (!np) return;
    int32_t slots = int32_t(S.cellValues.size() / size_t(C));
    S.pendingRays.resize(6 * np), S.pendingHits.resize(np), S.pendingTHit.resize(np);
    float* r = S.pendingRays.data();
    for (size_t p = 0; p < np; ++p) {
        V3f o, d;
        I.camera.ray(S.pendingRx[p], S.pendingRy[p], o, d);
        r[p] = o.x, r[np + p] = o.y, r[2 * np + p] = o.z, r[3 * np + p] = d.x, r[4 * np + p] = d.y, r[5 * np + p] = d.z;
    }
    es.intersect(np, r, r + np, r + 2 * np, r + 3 * np, r + 4 * np, r + 5 * np, tnear, tfar, S.pendingHits.data(),
                 S.pendingTHit.data());
    cellRays += np;
    for (size_t p = 0; p < np; ++p) {
        const RTCHit& h = S.pendingHits[p];
        const bool same = h.geomID != RTC_INVALID_GEOMETRY_ID && surfaceOf(h) == S.pendingSurface[p] &&
                          std::fabs(S.pendingTHit[p] - S.pendingT[p]) <= 0.1f * S.pendingT[p];
        if (same) S.pendingSlot[p] = slots++;
        S.cells.codes[S.pendingCode[p]] = S.pendingSlot[p];
    }
    S.cellValues.resize(size_t(slots) * size_t(C));
}

// Shades, as one batch, the given samples on their own (their values into
// S.values) and the cells resolved this round (into their slots).
void Renderer::Impl::Frame::shadeCells(TileScratch& S, const std::vector<uint32_t>& lone) {
    S.shadeRx.clear(), S.shadeRy.clear(), S.shadeT.clear(), S.shadeHits.clear(), S.shadeDst.clear();
    for (uint32_t i : lone) {
        S.shadeRx.push_back(S.rx[i]), S.shadeRy.push_back(S.ry[i]), S.shadeT.push_back(S.tHit[i]);
        S.shadeHits.push_back(S.hits[i]);
        S.shadeDst.push_back(&S.values[size_t(i) * size_t(C)]);
    }
    for (size_t p = 0; p < S.pendingCode.size(); ++p)
        if (S.pendingSlot[p] >= 0) {
            S.shadeRx.push_back(S.pendingRx[p]), S.shadeRy.push_back(S.pendingRy[p]);
            S.shadeT.push_back(S.pendingTHit[p]), S.shadeHits.push_back(S.pendingHits[p]);
            S.shadeDst.push_back(&S.cellValues[size_t(S.pendingSlot[p]) * size_t(C)]);
        }
    const size_t na = S.shadeRx.size();
    if (!na) return;
    S.shadeList.resize(na);
    for (size_t k = 0; k < na; ++k) S.shadeList[k] = uint32_t(k);
    shadeBatch(S, S.shadeList, S.shadeRx, S.shadeRy, S.shadeHits, S.shadeT);
    shadedPoints += na;
    fillSampleValues(I.aovs_, S.batch, S.outs, S.shadeList, na, I.missValues, S.pvData, S.pvComps, S.shadeDst);
}

// Adaptive sampling with shared shading: every cell of each pixel whose samples
// all took cells of one surface, so the pixel can be splatted cell by cell (its
// value then does not depend on where its samples fell). A pixel with a cell
// whose centre meets another surface is no longer uniform.
void Renderer::Impl::Frame::completeCells(TileScratch& S, const TileRect& T) {
    const int tw = T.px1 - T.px0, th = T.py1 - T.py0;
    S.pendingCode.clear(), S.pendingSurface.clear(), S.pendingRx.clear(), S.pendingRy.clear(), S.pendingT.clear();
    S.pixelCode.clear();
    for (int y = 0; y < th; ++y)
        for (int x = 0; x < tw; ++x) {
            const size_t p = size_t(y) * size_t(tw) + size_t(x);
            if (!S.pixelUniform[p] || S.pixelComplete[p] || S.pixelSurface[p] == kNoSurface) continue;
            S.pixelComplete[p] = 1;  // (undone below if a cell fails)
            const int n = S.pixelCells[p];
            for (int cy = 0; cy < n; ++cy)
                for (int cx = 0; cx < n; ++cx) {
                    const int32_t c = cellCode(S, S.pixelSurface[p], p, T.px0 + x, T.py0 + y, cx, cy, n, S.pixelDepth[p]);
                    if (c == -1) S.pixelUniform[p] = 0;
                    if (c <= -2) S.pixelCode.push_back({uint32_t(p), c});
                }
        }
    resolveCells(S);
    for (const auto& [p, c] : S.pixelCode)
        if (S.pendingSlot[size_t(-2 - c)] < 0) S.pixelUniform[p] = 0;
    shadeCells(S, {});
}

// Builds and shades one batch: the hits list[k] of the given raster positions;
// leaves S.batch, S.outs (transparent surfaces composited over what lies behind
// them) and the primitive-variable AOVs' data.
void Renderer::Impl::Frame::shadeBatch(TileScratch& S, const std::vector<uint32_t>& list, const std::vector<float>& rx,
                                       const std::vector<float>& ry, const std::vector<RTCHit>& hits,
                                       const std::vector<float>& tHit) {
    ShadingBatch& batch = S.batch;
    ShadingOutputs& outs = S.outs;
    outs.aovs.clear();
    buildBatch(I.scene, I.primvarNames, S.stage->globalsUsed() | I.aovGlobals, es, I.camera, list,
               CameraRays{I.camera, rx, ry}, hits, tHit, batch);
    for (size_t k = 0; k < batch.count; ++k) {
        // random(): from the sample's raster position, itself a function of
        // (seed, frame, pixel, sample).
        uint32_t bx, by;
        std::memcpy(&bx, &rx[list[k]], 4);
        std::memcpy(&by, &ry[list[k]], 4);
        batch.sampleKey[k] = SampleKey::sampleHash(bx * 0x9e3779b1u ^ by, uint32_t(frameHash));
    }
    if (batch.count) S.stage->shade(ctx, batch, outs);
    // Partly transparent surfaces: what lies behind them, composited.
    if (const size_t m = batch.count ? transparentHits(batch, outs, S.layerWhich, S.layerRays) : 0) {
        S.layerRgb.resize(3 * m), S.layerAlpha.resize(m);
        const float* r = S.layerRays.data();
        tracer.traceLayers(m, r, r + m, r + 2 * m, r + 3 * m, r + 4 * m, r + 5 * m, 0, 1, S.layerRgb.data(), S.layerAlpha.data());
        for (size_t j = 0; j < m; ++j) {
            const uint32_t k = S.layerWhich[j];
            V3f ci = outs.Ci.get(k), oi = outs.Oi.get(k);
            for (int c = 0; c < 3; ++c) {
                ci[c] += (1 - oi[c]) * S.layerRgb[3 * j + size_t(c)];
                oi[c] += (1 - oi[c]) * S.layerAlpha[j];
            }
            outs.Ci.set(k, ci);
            outs.Oi.set(k, oi);
        }
    }
    readPrimvarAovs(I.aovs_, batch, S.pvData, S.pvComps);
}

// The samples' filtered AOVs into the image (box fast path) or splatted with the
// pixel filter into the tile's padded accumulator, in (y, x, sample) order.
void Renderer::Impl::Frame::reconstruct(TileScratch& S, const TileRect& T) {
    const int ti = T.ti;
    const int gx0 = T.gx0;
    const int gy0 = T.gy0;
    const int px0 = T.px0;
    const int py0 = T.py0;
    const int px1 = T.px1;
    const size_t ns = T.ns;
    const bool direct = T.direct;
    // Reconstruct.
    if (direct) {
        // Done: every channel of every pixel holds its one sample.
    } else if (I.boxFastPath) {
        // Every sample lands in its own pixel with weight 1: average in place
        // (adaptive: over the pixel's own count, in stratum order).
        float inv = 1.f / float(spp);
        const bool allFiltered = I.filterMap.size() == size_t(C);  // then the map is 0..C-1
        const bool counted = I.adaptive || T.refined;  // pixels took different counts
        if (counted) splatOrder(S, T);
        if (splatCells) S.pixelSplatted.assign(S.pixelUniform.size(), 0);
        for (size_t j = 0; j < ns; ++j) {
            const size_t i = counted ? S.order[j] : j;
            const int opx = int(S.rx[i]), opy = int(S.ry[i]);
            if (splatCells) {
                const size_t p = size_t(opy - py0) * size_t(px1 - px0) + size_t(opx - px0);
                if (S.pixelUniform[p]) {
                    if (!S.pixelSplatted[p]) splatPixelCells(S, T, p, opx, opy);
                    continue;
                }
            }
            if (counted) inv = 1.f / float(S.taken[size_t(opy - py0) * size_t(px1 - px0) + size_t(opx - px0)]);
            float* img = &image[(size_t(opy - crop.y0) * size_t(W) + size_t(opx - crop.x0)) * size_t(C)];
            const float* val = &S.values[i * size_t(C)];
            if (allFiltered)
                for (int c = 0; c < C; ++c) img[c] += val[c] * inv;
            else
                for (const auto& fm : I.filterMap) img[fm.first] += val[fm.first] * inv;
        }
    } else {
        const int ax0 = gx0 - I.border, ay0 = gy0 - I.border;
        float* acc = &accum[size_t(ti) * size_t(padded) * size_t(padded) * size_t(stride)];
        std::fill(acc, acc + size_t(padded) * size_t(padded) * size_t(stride), 0.f);
        // Splat in (y, x, sample) order, whatever order the packets took.
        splatOrder(S, T);
        if (splatCells) S.pixelSplatted.assign(S.pixelUniform.size(), 0);
        for (size_t j = 0; j < ns; ++j) {
            const size_t i = S.order[j];
            const float sx = S.rx[i], sy = S.ry[i];
            if (splatCells) {
                const size_t p = size_t(int(sy) - py0) * size_t(px1 - px0) + size_t(int(sx) - px0);
                if (S.pixelUniform[p]) {
                    if (!S.pixelSplatted[p]) splatPixelCells(S, T, p, int(sx), int(sy), acc, ax0, ay0);
                    continue;
                }
            }
            const float* val = &S.values[i * size_t(C)];
            int ix0 = std::max(int(std::ceil(sx - 0.5f - frx)), ax0);
            int ix1 = std::min(int(std::floor(sx - 0.5f + frx)), ax0 + padded - 1);
            int iy0 = std::max(int(std::ceil(sy - 0.5f - fry)), ay0);
            int iy1 = std::min(int(std::floor(sy - 0.5f + fry)), ay0 + padded - 1);
            // Adaptive: a sample stands for its pixel's area over the pixel's count,
            // so a pixel that took few samples weighs as much as one that took many.
            const float share =
                I.adaptive || T.refined
                    ? float(spp) / float(S.taken[size_t(int(sy) - py0) * size_t(px1 - px0) + size_t(int(sx) - px0)])
                    : 1.f;
            // Separable filters: the row and column factors once, from the tables.
            float wx[64], wy[64];
            const bool separable = I.filter.separable() && ix1 - ix0 < 64 && iy1 - iy0 < 64;
            if (separable) {
                for (int px = ix0; px <= ix1; ++px) wx[px - ix0] = I.filter.weightX(float(px) + 0.5f - sx);
                for (int py = iy0; py <= iy1; ++py) wy[py - iy0] = share * I.filter.weightY(float(py) + 0.5f - sy);
            }
            for (int py = iy0; py <= iy1; ++py)
                for (int px = ix0; px <= ix1; ++px) {
                    const float w = separable ? wy[py - iy0] * wx[px - ix0]
                                              : share * I.filter.eval(float(px) + 0.5f - sx, float(py) + 0.5f - sy);
                    if (w == 0) continue;
                    float* a = &acc[(size_t(py - ay0) * size_t(padded) + size_t(px - ax0)) * size_t(stride)];
                    for (const auto& [src, dst] : I.filterMap) a[dst] += w * val[src];
                    a[CF] += w;
                }
        }
    }
}

// A pixel wholly on one surface's shading cells (adaptive sampling with shared
// shading), in place of its samples: each cell weighs its area under the filter
// (times the strata, as a full pixel's samples weigh), so the pixel's value does not
// depend on where its samples fell. On the box fast path, the mean of its cells;
// else into the accumulator `acc` whose corner is pixel (ax0, ay0). Its background
// (every sample missed) is one constant over the pixel.
void Renderer::Impl::Frame::splatPixelCells(TileScratch& S, const TileRect& T, size_t p, int x, int y, float* acc,
                                            int ax0, int ay0) {
    S.pixelSplatted[p] = 1;
    const bool background = S.pixelSurface[p] == kNoSurface;
    const int n = background ? 1 : S.pixelCells[p];
    const float inv = 1.f / float(n);
    for (int cy = 0; cy < n; ++cy)
        for (int cx = 0; cx < n; ++cx) {
            const float* val = I.missValues.data();
            if (!background) {
                val = &S.cellValues[size_t(S.cells.codes[S.cells.at(S.pixelSurface[p], p, n, cx, cy)]) * size_t(C)];
            }
            if (!acc) {  // box fast path
                float* img = &image[(size_t(y - crop.y0) * size_t(W) + size_t(x - crop.x0)) * size_t(C)];
                const float w = inv * inv;
                for (const auto& fm : I.filterMap) img[fm.first] += val[fm.first] * w;
                continue;
            }
            // Weights from the frame's tables: a cell's area under the filter of each
            // pixel within reach depends only on the pixel's offset.
            const int D = cellReach;
            const float* wx = &cellWeightX[size_t(n)][size_t(cx) * size_t(2 * D + 1)];
            const float* wy = &cellWeightY[size_t(n)][size_t(cy) * size_t(2 * D + 1)];
            const int ix0 = std::max(x - D, ax0), ix1 = std::min(x + D, ax0 + padded - 1);
            const int iy0 = std::max(y - D, ay0), iy1 = std::min(y + D, ay0 + padded - 1);
            for (int py = iy0; py <= iy1; ++py) {
                const float wyp = wy[py - y + D];
                if (wyp == 0) continue;
                for (int px = ix0; px <= ix1; ++px) {
                    const float w = wyp * wx[px - x + D];
                    if (w == 0) continue;
                    float* a = &acc[(size_t(py - ay0) * size_t(padded) + size_t(px - ax0)) * size_t(stride)];
                    for (const auto& [src, dst] : I.filterMap) a[dst] += w * val[src];
                    a[CF] += w;
                }
            }
        }
    (void)T;
}

// Min and Nearest AOVs (depth, ids) from the pixel's own samples.
void Renderer::Impl::Frame::ownSampleAovs(TileScratch& S, const TileRect& T) {
    const size_t ns = T.ns;
    const bool direct = T.direct;
    // Min / Nearest use the pixel's own samples.
    if (!direct && (!I.minAovs.empty() || !I.nearestAovs.empty())) {
        for (size_t i = 0; i < ns; ++i) {
            const float sx = S.rx[i], sy = S.ry[i];
            const float* val = &S.values[i * size_t(C)];
            const int opx = int(sx), opy = int(sy);
            const size_t pix = size_t(opy - crop.y0) * size_t(W) + size_t(opx - crop.x0);
            float* img = &image[pix * size_t(C)];
            if (!I.nearestAovs.empty()) {
                float dx = sx - float(opx) - 0.5f, dy = sy - float(opy) - 0.5f;
                float dc = dx * dx + dy * dy;
                if (dc < nearestDist[pix]) {
                    nearestDist[pix] = dc;
                    for (int ai : I.nearestAovs) {
                        const AovSpec& spec = I.aovs_.aovs[size_t(ai)];
                        for (int c = 0; c < spec.components; ++c) img[spec.offset + c] = val[spec.offset + c];
                    }
                }
            }
            for (int ai : I.minAovs) {
                const AovSpec& spec = I.aovs_.aovs[size_t(ai)];
                if (!minSet[pix] || val[spec.offset] < img[spec.offset])
                    for (int c = 0; c < spec.components; ++c) img[spec.offset + c] = val[spec.offset + c];
            }
            if (!I.minAovs.empty()) minSet[pix] = 1;
        }
    }
}

// Progress, once per whole percent.
void Renderer::Impl::Frame::reportProgress() {
    int done = ++tilesDone;
    if (I.settings.progress) {
        int percent = int(100.0 * done / ntiles);
        std::lock_guard<std::mutex> lock(progressMutex);
        if (percent > lastPercent) {
            lastPercent = percent;
            I.settings.progress(percent);
        }
    }
}

// The tiles' filtered sums merged row by row, adding tiles in index order so
// every pixel's sum is formed in the same order whatever the thread count.
void Renderer::Impl::Frame::mergeTiles() {
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 4), [&](const tbb::blocked_range<int>& r) {
        std::vector<float> row(size_t(W) * size_t(stride));
        for (int yy = r.begin(); yy != r.end(); ++yy) {
            const int y = crop.y0 + yy;
            std::fill(row.begin(), row.end(), 0.f);
            const int tyLo = std::max(0, (y - I.border) / kTile - tileY0 - 1);
            const int tyHi = std::min(tilesY - 1, (y + I.border) / kTile - tileY0 + 1);
            for (int ty = tyLo; ty <= tyHi; ++ty) {
                const int ay0 = (tileY0 + ty) * kTile - I.border;
                if (y < ay0 || y >= ay0 + padded) continue;
                for (int tx = 0; tx < tilesX; ++tx) {
                    const int ax0 = (tileX0 + tx) * kTile - I.border;
                    const float* a = &accum[(size_t(ty * tilesX + tx) * size_t(padded) + size_t(y - ay0)) *
                                            size_t(padded) * size_t(stride)];
                    const int xa = std::max(ax0, crop.x0), xb = std::min(ax0 + padded, crop.x1);
                    for (int x = xa; x < xb; ++x) {
                        const float* src = a + size_t(x - ax0) * size_t(stride);
                        float* dst = &row[size_t(x - crop.x0) * size_t(stride)];
                        for (int c = 0; c < stride; ++c) dst[c] += src[c];
                    }
                }
            }
            for (int x = 0; x < W; ++x) {
                const float* s = &row[size_t(x) * size_t(stride)];
                const float w = s[CF];
                const float inv = std::fabs(w) > 1e-12f ? 1.f / w : 0.f;
                float* img = &image[(size_t(yy) * size_t(W) + size_t(x)) * size_t(C)];
                for (const auto& [src, dst] : I.filterMap) img[src] = s[dst] * inv;
            }
        }
    });
}

namespace {

// The frame's buffers at their peak: the tiles' filtered sums, the frame, each
// file's image and a stroke layer. Linux grants more than it has and kills the
// process when the pages are touched, so a frame larger than the memory left
// fails here, with what it needs, before anything is allocated.
void checkFrameMemory(const AovTable& aovs, bool strokes, uint64_t tileSums, int W, int H, int C) {
    const uint64_t pixels = uint64_t(W) * uint64_t(H);
    uint64_t floats = pixels * uint64_t(C) + tileSums;
    for (const OutputFile& f : aovs.files)
        for (int ai : f.aovs) floats += pixels * uint64_t(aovs.aovs[size_t(ai)].components);
    if (strokes) floats += 4 * pixels;
    const uint64_t need = 4 * floats, available = util::availableMemoryBytes();
    if (need > available)
        throw InkrayError(kExitRenderedWithErrors,
                          "the frame's buffers need about " + util::describeBytes(need) + ", more than the " +
                              util::describeBytes(available) +
                              " of memory available (lower its resolution or the channels it writes); it is not "
                              "rendered");
}

}  // namespace

std::vector<output::Image> Renderer::render(RenderStats* statsOut) {
    Impl& I = *impl_;
    RenderStats stats;
    // Tiles sit on a grid anchored at raster (0, 0), so a crop render forms every
    // pixel's sums in the same order as the full frame. The frame's buffers are
    // measured against the memory left before anything is built.
    const PixelRange& region = I.region;  // the sampling region; I.crop is written out
    const int tileX0 = region.x0 / kTile, tileY0 = region.y0 / kTile;
    const int tilesX = (region.x1 + kTile - 1) / kTile - tileX0, tilesY = (region.y1 + kTile - 1) / kTile - tileY0;
    const int padded = kTile + 2 * I.border, stride = I.filteredComponents + 1;
    // Filtered sums of every tile over its padded rectangle (not needed on the box fast path).
    const uint64_t tileSums =
        I.boxFastPath ? 0 : uint64_t(tilesX) * uint64_t(tilesY) * uint64_t(padded) * uint64_t(padded) * uint64_t(stride);
    checkFrameMemory(aovs_, sceneHasStrokes(I.scene), tileSums, region.width(), region.height(), I.total);
    auto t0 = std::chrono::steady_clock::now();
    accel::EmbreeScene es(I.scene, I.session.geometry.get());
    auto t1 = std::chrono::steady_clock::now();
    stats.buildMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
    stats.triangles = es.triangleCount();
    stats.xsamples = I.xs, stats.ysamples = I.ys;

    EmbreeTracer tracer;
    tracer.scene = &es;
    tracer.desc = &I.scene;
    tracer.primvarNames = &I.primvarNames;
    tracer.camera = &I.camera;
    Impl::Frame F(I, es, tracer);
    F.crop = region;
    const PixelRange& crop = F.crop;
    F.tileX0 = tileX0, F.tileY0 = tileY0, F.tilesX = tilesX, F.tilesY = tilesY;
    F.ntiles = F.tilesX * F.tilesY;
    F.spp = I.xs * I.ys;
    F.C = I.total, F.CF = I.filteredComponents;
    F.W = crop.width(), F.H = crop.height();
    F.stride = stride;
    const int W = F.W, H = F.H, C = F.C;
    F.padded = padded;
    F.accum.resize(size_t(tileSums));
    F.image.resize(size_t(W) * size_t(H) * size_t(C));
    F.nearestDist.assign(I.nearestAovs.empty() ? 0 : size_t(W) * size_t(H), INFINITY);
    F.minSet.assign(I.minAovs.empty() ? 0 : size_t(W) * size_t(H), 0);

    F.ctx = shading::ShadingContext{&I.scene, &tracer};
    // Shading-language shaders: found and compiled once, shared by the workers.
    std::shared_ptr<shading::SlScene> slScene;
    if (!I.settings.makeStage)
        slScene = std::make_shared<shading::SlScene>(I.scene, I.camera.worldToCamera(), I.session.shaders,
                                                     I.session.diagnostics);
    F.makeStage = [&]() {
        return I.settings.makeStage ? I.settings.makeStage()
                                    : std::unique_ptr<shading::ShadingStage>(new shading::SlShading(slScene));
    };
    tracer.makeStage = F.makeStage;
    // Which surfaces shadow rays must shade to see how much light passes them.
    {
        const auto probe = F.makeStage();
        tracer.seeThrough.assign(I.scene.attributes.size(), 0);
        for (size_t a = 0; a < I.scene.attributes.size(); ++a) {
            const V3f os = I.scene.attributes[a].opacity;
            tracer.seeThrough[a] = os.x < 1 || os.y < 1 || os.z < 1 || probe->computesOpacity(uint32_t(a));
        }
        tracer.anySeeThrough = false;
        for (const scene::Mesh& m : I.scene.meshes)
            tracer.anySeeThrough = tracer.anySeeThrough || tracer.letsLightThrough(m);
        tracer.maxDepth = I.scene.options.traceMaxDepth;
        // Shared shading where ShadingRate was given (opaque surfaces, more than
        // one sample a pixel): cells of about ShadingRate pixels, at most 16 x 16.
        F.cellsPerSide.assign(I.scene.attributes.size(), 0);
        if (F.spp > 1 && !I.scene.options.everySampleShaded)
            for (size_t a = 0; a < I.scene.attributes.size(); ++a) {
                const scene::Attributes& at = I.scene.attributes[a];
                if (!at.shadingRateGiven || tracer.seeThrough[a]) continue;
                const double rate = std::isfinite(at.shadingRate) ? std::max(1.0 / 256, double(at.shadingRate)) : 1.0;
                const long n = std::clamp(std::lround(1 / std::sqrt(rate)), 1L, 16L);
                // Fewer than two samples a cell share nothing: shading them one by one
                // costs less than the cells' centre rays.
                if (F.spp < 2 * n * n) continue;
                F.cellsPerSide[a] = uint8_t(n);
                F.sharing = true;
            }
        for (const scene::Mesh& m : I.scene.meshes)
            if (m.findPrimvar("Os")) F.seeThroughMeshes.insert(&m);
        for (const AovSpec& a : aovs_.aovs) F.geometricAovs = F.geometricAovs || !isShadingAov(a.source);
        F.splatCells = F.sharing && I.adaptive &&
                       (I.boxFastPath || (I.filter.separable() && I.filter.radiusX() < 30 && I.filter.radiusY() < 30));
        if (F.splatCells && !I.boxFastPath) {
            // Per cells-per-side n, cell c and pixel offset d (-reach..reach): the
            // cell's area under the filter of the pixel d away (y times the strata,
            // as a pixel's samples weigh).
            const int D = F.cellReach = int(std::ceil(std::max(I.filter.radiusX(), I.filter.radiusY()))) + 1;
            F.cellWeightX.assign(17, {}), F.cellWeightY.assign(17, {});
            for (int n = 1; n <= 16; ++n) {
                F.cellWeightX[size_t(n)].resize(size_t(n) * size_t(2 * D + 1));
                F.cellWeightY[size_t(n)].resize(size_t(n) * size_t(2 * D + 1));
                for (int c = 0; c < n; ++c)
                    for (int d = -D; d <= D; ++d) {
                        const float a = float(c) / float(n) - float(d) - 0.5f, b = float(c + 1) / float(n) - float(d) - 0.5f;
                        const size_t at = size_t(c) * size_t(2 * D + 1) + size_t(d + D);
                        F.cellWeightX[size_t(n)][at] = I.filter.areaX(a, b);
                        F.cellWeightY[size_t(n)][at] = float(F.spp) * I.filter.areaY(a, b);
                    }
            }
        }
    }
    // Option "limits" "float frameseconds": past it, shader runs stop and no more
    // tiles start; the frame fails.
    if (I.scene.options.frameSeconds > 0) {
        F.deadline = t1 + std::chrono::microseconds(int64_t(double(I.scene.options.frameSeconds) * 1e6));
        if (slScene) slScene->services.deadline = F.deadline, slScene->services.frameSeconds = I.scene.options.frameSeconds;
    }
    tbb::enumerable_thread_specific<TileScratch> scratch;
    F.frameHash = SampleKey::frameHash(I.scene.options.seed, I.scene.options.frame);
    F.frx = I.filter.radiusX(), F.fry = I.filter.radiusY();
    F.tnear = I.camera.nearClip(), F.tfar = I.camera.farClip();

    int threads = I.settings.threads > 0 ? I.settings.threads : int(std::max(1u, std::thread::hardware_concurrency()));
    stats.threads = threads;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, F.ntiles, 1),
                          [&](const tbb::blocked_range<int>& r) {
                              for (int ti = r.begin(); ti != r.end(); ++ti) F.sampleTile(scratch.local(), ti);
                          },
                          tbb::simple_partitioner());
        if (!I.boxFastPath && !F.timedOut) F.mergeTiles();
    });
    if (F.timedOut) {
        char secs[32];
        std::snprintf(secs, sizeof secs, "%g", double(I.scene.options.frameSeconds));
        throw InkrayError(kExitRenderedWithErrors, std::string("the frame passed its time limit of ") + secs +
                                                       " s (Option \"limits\" \"float frameseconds\"); it is not written");
    }
    auto t2 = std::chrono::steady_clock::now();
    if (slScene) shaderFiles_ = slScene->library->filesRead();
    if (I.settings.cancel && I.settings.cancel->load()) return {};
    stats.renderMs = std::chrono::duration<double, std::milli>(t2 - t1).count();
    stats.primaryRays = F.primary + F.cellRays;
    stats.shadedPoints = F.sharing ? F.shadedPoints.load() : F.hitCount.load();
    const double sampled = double(crop.width()) * double(crop.height());
    stats.samplesPerPixel = sampled > 0 ? double(F.primary) / sampled : 0;
    stats.minPixelSamples = I.adaptive ? F.fewestSamples.load() : F.spp;
    stats.maxPixelSamples = I.adaptive                            ? F.mostSamples.load()
                            : F.refinedPixels > 0               ? 1 + I.footprintStrata * I.footprintStrata
                                                                : F.spp;
    stats.footprintPixels = F.refinedPixels;
    stats.shadowRays = tracer.rays;
    stats.hits = F.hitCount;

    // The post passes on the merged frame (passes/post_passes.h), then the files.
    FrameBuffer frame;
    frame.pixels = F.image.data(), frame.width = W, frame.height = H, frame.channels = C;
    frame.region = crop, frame.aovs = &aovs_;
    std::vector<ExtraLayer> extras;
    exposurePass(I.scene.options, frame);
    const std::map<std::string, ToneImage> tones =
        sceneHasStrokes(I.scene) ? toneImages(I.scene, frame) : std::map<std::string, ToneImage>();
    const PeninkLayers penink = peninkPostPass(I.scene.options, frame, extras, I.session.diagnostics);
    // Object-space strokes, drawn and composited over the frame (docs/strokes.md).
    output::FloatBuffer strokeLayer;
    strokes_ = strokes::StrokeSet();
    if (sceneHasStrokes(I.scene)) {
        strokes_ = strokePass(I.scene, es, I.camera, slScene, threads, I.session, &tones);
        strokeLayer = output::rasterizeStrokes(strokes_, crop.x0, crop.y0, W, H);
        strokesPostPass(I.scene.options, strokeLayer, frame, extras);
        stats.strokes = strokes_.stats;
    }
    std::vector<output::Image> images = assembleOutputs(I.scene.options, frame, std::move(F.image), I.crop, extras);
    if (statsOut) *statsOut = stats;
    return images;
}

}  // namespace inkray::render

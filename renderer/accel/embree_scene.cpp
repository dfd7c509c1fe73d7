#include "accel/embree_scene.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>

#include "util/diagnostics.h"
#include "util/hash.h"
#include "util/math.h"

namespace inkray::accel {

namespace {

std::mutex errorMutex;
std::string pendingError;

// Embree calls this from inside its C API: never throw through it; record and let
// checkDevice() raise the error after the call returns.
void errorCallback(void*, RTCError code, const char* str) {
    if (code == RTC_ERROR_NONE) return;
    std::lock_guard<std::mutex> lock(errorMutex);
    if (pendingError.empty())
        pendingError = std::string("Embree: ") + (str ? str : "unknown error") + " (code " + std::to_string(int(code)) + ")";
}

void checkDevice() {
    std::lock_guard<std::mutex> lock(errorMutex);
    if (pendingError.empty()) return;
    std::string e;
    e.swap(pendingError);
    throw InkrayError(kExitRenderedWithErrors, e);
}

}  // namespace

// What a mesh's hit filter needs: Sides 1 (hits on the back of a one-sided surface
// are ignored by camera rays) and trim curves (hits on trimmed-away parts of a
// NuPatch are ignored by every ray).
struct HitFilter {
    bool oneSided = false, flip = false;
    const scene::Mesh* trimmed = nullptr;
};

namespace {

// Whether hit i (of the N in the arguments) lies on a kept part of a trimmed patch.
bool keptByTrim(const scene::Mesh& m, const RTCFilterFunctionNArguments* args, unsigned i) {
    const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    if (!m.trimTested[prim]) return true;
    const float b1 = RTCHitN_u(args->hit, args->N, i), b2 = RTCHitN_v(args->hit, args->N, i);
    const uint32_t* t = &m.indices[3 * size_t(prim)];
    const V2f uv = m.uv[t[0]] * (1 - b1 - b2) + m.uv[t[1]] * b1 + m.uv[t[2]] * b2;
    return m.trim->kept(uv.x, uv.y);
}

void intersectFilter(const RTCFilterFunctionNArguments* args) {
    const HitFilter* f = static_cast<const HitFilter*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        if (f->oneSided) {
            float ngx = RTCHitN_Ng_x(args->hit, args->N, i), ngy = RTCHitN_Ng_y(args->hit, args->N, i),
                  ngz = RTCHitN_Ng_z(args->hit, args->N, i);
            float dx = RTCRayN_dir_x(args->ray, args->N, i), dy = RTCRayN_dir_y(args->ray, args->N, i),
                  dz = RTCRayN_dir_z(args->ray, args->N, i);
            // Embree's Ng is (p1-p0)x(p2-p0), as RenderMan's; front faces face the ray.
            float facing = -(ngx * dx + ngy * dy + ngz * dz);
            if (f->flip) facing = -facing;
            if (facing < 0) {
                args->valid[i] = 0;
                continue;
            }
        }
        if (f->trimmed && !keptByTrim(*f->trimmed, args, i)) args->valid[i] = 0;
    }
}

void occludedFilter(const RTCFilterFunctionNArguments* args) {
    const HitFilter* f = static_cast<const HitFilter*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i)
        if (args->valid[i] == -1 && !keptByTrim(*f->trimmed, args, i)) args->valid[i] = 0;
}

int deviceThreads = 0;  // set before the device is made

}  // namespace

void setDeviceThreads(int threads) { deviceThreads = threads; }

RTCDevice device() {
    static RTCDevice dev = [] {
        std::string config = "verbose=0";
        if (deviceThreads > 0) config += ",threads=" + std::to_string(deviceThreads);
        RTCDevice d = rtcNewDevice(config.c_str());
        if (!d) throw InkrayError(kExitRenderedWithErrors, "Embree: cannot create a device");
        rtcSetDeviceErrorFunction(d, errorCallback, nullptr);
        return d;
    }();
    return dev;
}

unsigned EmbreeScene::attachMesh(RTCScene target, const scene::Mesh& m) {
    RTCDevice dev = device();
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m.P.size()));
    std::memcpy(v, m.P.data(), m.P.size() * sizeof(V3f));
    unsigned* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                   3 * sizeof(unsigned), m.triangleCount()));
    std::memcpy(idx, m.indices.data(), m.indices.size() * sizeof(uint32_t));
    const bool oneSided = attributesSides_ && (*attributesSides_)[m.attributes] == 1;
    const bool trimmed = m.trim && m.trimTested.size() == m.triangleCount();
    if (trimmed) {
        // Points into this frame's mesh: trimmed meshes are never kept in the cache.
        filters_.push_back(std::make_unique<HitFilter>());
        HitFilter& f = *filters_.back();
        f.oneSided = oneSided, f.flip = m.flipNormals, f.trimmed = &m;
        rtcSetGeometryUserData(g, &f);
        rtcSetGeometryIntersectFilterFunction(g, intersectFilter);
        rtcSetGeometryOccludedFilterFunction(g, occludedFilter);
    } else if (oneSided) {
        // Static: a cached BVH outlives the scene that made it.
        static const HitFilter kOneSided[2] = {{true, false, nullptr}, {true, true, nullptr}};
        rtcSetGeometryUserData(g, const_cast<HitFilter*>(&kOneSided[m.flipNormals ? 1 : 0]));
        rtcSetGeometryIntersectFilterFunction(g, intersectFilter);
    }
    rtcSetGeometryMask(g, (m.cameraVisible ? kCameraRays : 0u) | (m.castsShadows ? kShadowRays : 0u));
    rtcCommitGeometry(g);
    unsigned id = rtcAttachGeometry(target, g);
    rtcReleaseGeometry(g);
    triangles_ += m.triangleCount();
    return id;
}

GeometryCache::~GeometryCache() {
    for (Entry& e : entries_) rtcReleaseScene(e.scene);
}

RTCScene GeometryCache::find(uint64_t key) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t i = 0; i < entries_.size(); ++i)
        if (entries_[i].key == key) {
            Entry e = entries_[i];
            entries_.erase(entries_.begin() + long(i));
            entries_.push_back(e);
            rtcRetainScene(e.scene);
            ++hits_;
            return e.scene;
        }
    ++misses_;
    return nullptr;
}

void GeometryCache::insert(uint64_t key, RTCScene scene, size_t triangles) {
    std::lock_guard<std::mutex> lock(mutex_);
    rtcRetainScene(scene);
    entries_.push_back({key, scene, triangles});
    triangles_ += triangles;
    while (triangles_ > maxTriangles_ && entries_.size() > 1) {
        triangles_ -= entries_.front().triangles;
        rtcReleaseScene(entries_.front().scene);
        entries_.erase(entries_.begin());
    }
}

bool GeometryCache::seenBefore(uint64_t key) {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::binary_search(previous_.begin(), previous_.end(), key);
}

void GeometryCache::endFrame(std::vector<uint64_t> keys) {
    std::sort(keys.begin(), keys.end());
    std::lock_guard<std::mutex> lock(mutex_);
    previous_ = std::move(keys);
}

namespace {

constexpr size_t kCachedMeshMinTriangles = 4096;

// What a per-mesh BVH depends on: points, triangles, ray masks, one-sidedness.
uint64_t meshKey(const scene::Mesh& m, bool oneSided) {
    Fnv1a h;
    h.vec(m.P), h.vec(m.indices);
    const uint8_t flags[4] = {uint8_t(m.cameraVisible), uint8_t(m.castsShadows), uint8_t(oneSided), uint8_t(m.flipNormals)};
    h.bytes(flags, sizeof flags);
    return h.h;
}

}  // namespace

EmbreeScene::EmbreeScene(const scene::SceneDesc& scene, GeometryCache* cache) {
    RTCDevice dev = device();
    std::vector<int> sides;
    for (auto& a : scene.attributes) sides.push_back(a.sides);
    attributesSides_ = &sides;
    scene_ = rtcNewScene(dev);
    rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
    for (const auto& m : scene.meshes) meshes_.push_back(&m);
    // Object masters: one committed scene each, instanced below.
    masterGeomToMesh_.resize(scene.masters.size());
    for (size_t mi = 0; mi < scene.masters.size(); ++mi) {
        RTCScene ms = rtcNewScene(dev);
        rtcSetSceneFlags(ms, RTC_SCENE_FLAG_ROBUST);
        for (uint32_t meshIndex : scene.masters[mi].meshes) {
            unsigned id = attachMesh(ms, scene.meshes[meshIndex]);
            if (masterGeomToMesh_[mi].size() <= id) masterGeomToMesh_[mi].resize(id + 1);
            masterGeomToMesh_[mi][id] = meshIndex;
        }
        rtcCommitScene(ms);
        masterScenes_.push_back(ms);
    }
    std::vector<uint64_t> frameKeys;
    for (size_t i = 0; i < scene.meshes.size(); ++i) {
        const scene::Mesh& m = scene.meshes[i];
        if (m.master >= 0) continue;
        uint64_t key = 0;
        RTCScene ms = nullptr;
        // Small meshes rebuild in no time: not worth an instance (which also turns
        // off coherent traversal for the frame, see contextFlags).
        // Trimmed meshes are not kept: their hit filter points into this frame's mesh.
        if (cache && m.triangleCount() >= kCachedMeshMinTriangles && !m.trim) {
            key = meshKey(m, sides[m.attributes] == 1);
            frameKeys.push_back(key);
            ms = cache->find(key);
        }
        if (!ms && (!key || !cache->seenBefore(key))) {
            unsigned id = attachMesh(scene_, m);
            if (topGeomToMesh_.size() <= id) topGeomToMesh_.resize(id + 1);
            topGeomToMesh_[id] = uint32_t(i);
            continue;
        }
        // Unchanged since the last frame: its own BVH, kept, instanced as is.
        if (!ms) {
            ms = rtcNewScene(dev);
            rtcSetSceneFlags(ms, RTC_SCENE_FLAG_ROBUST);
            rtcSetSceneBuildQuality(ms, RTC_BUILD_QUALITY_HIGH);
            attachMesh(ms, m);
            triangles_ -= m.triangleCount();  // counted once, below
            rtcCommitScene(ms);
            cache->insert(key, ms, m.triangleCount());
        }
        triangles_ += m.triangleCount();
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(g, ms);
        rtcSetGeometryMask(g, (m.cameraVisible ? kCameraRays : 0u) | (m.castsShadows ? kShadowRays : 0u));
        rtcCommitGeometry(g);
        const unsigned id = rtcAttachGeometry(scene_, g);
        rtcReleaseGeometry(g);
        rtcReleaseScene(ms);  // the instance holds it now (and the cache)
        if (cachedMesh_.size() <= id) cachedMesh_.resize(id + 1, -1);
        cachedMesh_[id] = int32_t(i);
        if (topGeomToMesh_.size() <= id) topGeomToMesh_.resize(id + 1);
    }
    for (size_t i = 0; i < scene.instances.size(); ++i) {
        const scene::Instance& in = scene.instances[i];
        if (scene.masters[in.master].meshes.empty()) continue;
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(g, masterScenes_[in.master]);
        // A row-vector matrix laid out row by row is the column-major form of its
        // column-vector transpose, which is what Embree reads.
        float xfm[16];
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) xfm[r * 4 + c] = float(in.objectToWorld[r][c]);
        rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, xfm);
        rtcCommitGeometry(g);
        unsigned id = rtcAttachGeometry(scene_, g);
        rtcReleaseGeometry(g);
        if (topGeomToInstance_.size() <= id) topGeomToInstance_.resize(id + 1);
        if (cachedMesh_.size() <= id) cachedMesh_.resize(id + 1, -1);
        topGeomToInstance_[id] = uint32_t(instances_.size());
        instances_.push_back({in.master, in.objectToWorld, in.objectToWorld.inverse()});
        if (topGeomToMesh_.size() <= id) topGeomToMesh_.resize(id + 1);
    }
    if (cache) cache->endFrame(std::move(frameKeys));
    rtcCommitScene(scene_);
    attributesSides_ = nullptr;
    checkDevice();
}

EmbreeScene::~EmbreeScene() {
    if (scene_) rtcReleaseScene(scene_);
    for (RTCScene s : masterScenes_) rtcReleaseScene(s);
}

namespace {
// One column of the packet at `base` (m of its 16 rays): a full packet's as it
// is; a partial one's last ray repeated in the idle lanes.
void loadColumn(float dst[16], const float* src, size_t base, size_t m) {
    if (m == 16) return void(std::memcpy(dst, src + base, 16 * sizeof(float)));
    for (size_t k = 0; k < 16; ++k) dst[k] = src[base + std::min(k, m - 1)];
}
// Origins, directions and the valid lanes of the packet at `base`.
void loadRays(RTCRay16& r, int valid[16], size_t base, size_t m, const float* ox, const float* oy, const float* oz,
              const float* dx, const float* dy, const float* dz) {
    loadColumn(r.org_x, ox, base, m), loadColumn(r.org_y, oy, base, m), loadColumn(r.org_z, oz, base, m);
    loadColumn(r.dir_x, dx, base, m), loadColumn(r.dir_y, dy, base, m), loadColumn(r.dir_z, dz, base, m);
    for (size_t k = 0; k < 16; ++k) valid[k] = k < m ? -1 : 0;
}
}  // namespace

void EmbreeScene::occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                           const float* dy, const float* dz, const float* tnear, const float* tfar,
                           float* visible, unsigned mask) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = contextFlags();
    alignas(64) RTCRay16 rays;
    alignas(64) int valid[16];
    for (size_t base = 0; base < n; base += 16) {
        size_t m = std::min<size_t>(16, n - base);
        for (size_t k = 0; k < 16; ++k) rays.time[k] = 0, rays.mask[k] = mask, rays.id[k] = unsigned(k), rays.flags[k] = 0;
        loadRays(rays, valid, base, m, ox, oy, oz, dx, dy, dz);
        loadColumn(rays.tnear, tnear, base, m), loadColumn(rays.tfar, tfar, base, m);
        rtcOccluded16(valid, scene_, &ctx, &rays);
        for (size_t k = 0; k < m; ++k) visible[base + k] = rays.tfar[k] == -INFINITY ? 0.f : 1.f;
    }
}

V3f EmbreeScene::frontNormal(const RTCHit& h) const {
    // Embree's Ng for world-space meshes (the same (p1-p0)x(p2-p0) as RenderMan's),
    // from the vertices for instances.
    const unsigned inst = h.instID[0];
    const scene::Mesh& m = mesh(inst, h.geomID);
    V3f ng;
    if (const M44d* toWorld = instanceTransform(inst)) {
        const uint32_t* idx = &m.indices[3 * size_t(h.primID)];
        const V3f &p0 = m.P[idx[0]], &p1 = m.P[idx[1]], &p2 = m.P[idx[2]];
        ng = xformNormal(*instanceInverse(inst), (p1 - p0).cross(p2 - p0));
        if (toWorld->determinant() < 0) ng = -ng;
    } else {
        ng = V3f(h.Ng_x, h.Ng_y, h.Ng_z);
    }
    return m.flipNormals ? -ng : ng;
}

void EmbreeScene::intersect(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                            const float* dy, const float* dz, float tnear, float tfar, RTCHit* hits,
                            float* tHit, unsigned mask, bool coherent, const float* tfarEach) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = coherent ? contextFlags() : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    for (size_t base = 0; base < n; base += 16) {
        const size_t m = std::min<size_t>(16, n - base);
        loadRays(rh.ray, valid, base, m, ox, oy, oz, dx, dy, dz);
        if (tfarEach)
            loadColumn(rh.ray.tfar, tfarEach, base, m);
        else
            std::fill_n(rh.ray.tfar, 16, tfar);
        for (size_t k = 0; k < 16; ++k) {
            rh.ray.tnear[k] = tnear;
            rh.ray.time[k] = 0, rh.ray.mask[k] = mask, rh.ray.id[k] = unsigned(k), rh.ray.flags[k] = 0;
            rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, scene_, &ctx, &rh);
        for (size_t k = 0; k < m; ++k) {
            RTCHit& h = hits[base + k];
            h.geomID = rh.hit.geomID[k];
            if (h.geomID == RTC_INVALID_GEOMETRY_ID) continue;
            h.primID = rh.hit.primID[k];
            h.instID[0] = rh.hit.instID[0][k];
            h.u = rh.hit.u[k], h.v = rh.hit.v[k];
            h.Ng_x = rh.hit.Ng_x[k], h.Ng_y = rh.hit.Ng_y[k], h.Ng_z = rh.hit.Ng_z[k];
            tHit[base + k] = rh.ray.tfar[k];
        }
    }
}

}  // namespace inkray::accel

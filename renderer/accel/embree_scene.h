// The one owner of the Embree (rtc*) lifecycle: device, error callback, scene
// construction from a SceneDesc, and the geomID -> mesh tables used at hits.
#pragma once
#include <embree3/rtcore.h>

#include <memory>
#include <mutex>
#include <vector>

#include "scene/scene_desc.h"

namespace inkray::accel {

// The process-wide Embree device; errors raise InkrayError.
RTCDevice device();
// Limits the threads Embree builds BVHs with (0 = all); call before the first scene.
void setDeviceThreads(int threads);

// Geometry masks: which rays see a mesh (Attribute "visibility").
constexpr unsigned kCameraRays = 1u, kShadowRays = 2u;

// BVHs kept from one frame to the next (animation batches, live re-renders). A
// world-space mesh seen unchanged in two frames running (same hash of points,
// triangles and ray masks) gets its own committed Embree scene, kept here and
// instanced by every later frame, so only the top-level BVH is built for it. Meshes
// that change every frame, and small ones (under 4096 triangles), stay in the
// frame's own BVH (no instancing cost). Holds
// at most `maxTriangles` triangles (least recently used go first). Thread-safe.
class GeometryCache {
public:
    explicit GeometryCache(size_t maxTriangles = 20'000'000) : maxTriangles_(maxTriangles) {}
    ~GeometryCache();
    GeometryCache(const GeometryCache&) = delete;
    GeometryCache& operator=(const GeometryCache&) = delete;
    size_t hits() const { return hits_; }
    size_t misses() const { return misses_; }

private:
    friend class EmbreeScene;
    struct Entry {
        uint64_t key;
        RTCScene scene;
        size_t triangles;
    };
    // The committed scene for the key (retained for the caller), or null.
    RTCScene find(uint64_t key);
    void insert(uint64_t key, RTCScene scene, size_t triangles);
    // Whether the previous frame had this mesh; then the frame's keys replace the set.
    bool seenBefore(uint64_t key);
    void endFrame(std::vector<uint64_t> keys);
    std::vector<uint64_t> previous_;  // sorted
    std::mutex mutex_;
    std::vector<Entry> entries_;  // most recently used last
    size_t triangles_ = 0, maxTriangles_;
    size_t hits_ = 0, misses_ = 0;
};

struct HitFilter;

class EmbreeScene {
public:
    // With `cache`, world-space meshes are instanced from cached per-mesh BVHs.
    explicit EmbreeScene(const scene::SceneDesc& scene, GeometryCache* cache = nullptr);
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    RTCScene handle() const { return scene_; }

    // The mesh hit by (instID, geomID) from a ray hit; instID is RTC_INVALID_GEOMETRY_ID
    // for world-space meshes.
    const scene::Mesh& mesh(unsigned instID, unsigned geomID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID) return *meshes_[topGeomToMesh_[geomID]];
        if (instID < cachedMesh_.size() && cachedMesh_[instID] >= 0) return *meshes_[size_t(cachedMesh_[instID])];
        const Inst& in = instances_[topGeomToInstance_[instID]];
        return *meshes_[masterGeomToMesh_[in.master][geomID]];
    }
    // Instance transform (object -> world) or nullptr.
    const M44d* instanceTransform(unsigned instID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID || isCached(instID)) return nullptr;
        return &instances_[topGeomToInstance_[instID]].toWorld;
    }
    const M44d* instanceInverse(unsigned instID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID || isCached(instID)) return nullptr;
        return &instances_[topGeomToInstance_[instID]].toInstance;
    }

    // Occlusion queries for n rays (origin, direction, tfar each), 16 at a time.
    // visible[i] is set to 1 when nothing blocks ray i, 0 otherwise.
    void occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                  const float* dy, const float* dz, const float* tnear, const float* tfar,
                  float* visible, unsigned mask = kShadowRays) const;

    // Closest hits for n rays (origin, direction; one tnear and tfar for all, or
    // tfarEach[i] per ray when given), 16 at a time: hits[i] and tHit[i] (the hit
    // distance); hits[i].geomID is RTC_INVALID_GEOMETRY_ID where ray i hits nothing.
    // `coherent`: camera-ray packets (contextFlags()); false for scattered rays.
    void intersect(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                   const float* dy, const float* dz, float tnear, float tfar, RTCHit* hits, float* tHit,
                   unsigned mask = kCameraRays, bool coherent = true, const float* tfarEach = nullptr) const;
    // World-space geometric normal of a hit, facing the side RenderMan calls the
    // front (Orientation and Sides applied), not normalized.
    V3f frontNormal(const RTCHit& h) const;

    size_t triangleCount() const { return triangles_; }

    // Coherent traversal for packets, except with instances: Embree 3.13.5 can loop
    // forever in rtcOccluded16 on instanced scenes with the coherent flag (seen on
    // tests/render/instancing).
    RTCIntersectContextFlags contextFlags() const {
        return instances_.empty() && cachedMesh_.empty() ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                         : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    }

private:
    struct Inst {
        uint32_t master;
        M44d toWorld, toInstance;
    };
    unsigned attachMesh(RTCScene target, const scene::Mesh& m);
    // Top-level ids of instances of cached per-mesh scenes -> mesh index (-1: not one).
    bool isCached(unsigned instID) const { return instID < cachedMesh_.size() && cachedMesh_[instID] >= 0; }
    std::vector<int32_t> cachedMesh_;
    RTCScene scene_ = nullptr;
    std::vector<RTCScene> masterScenes_;
    std::vector<const scene::Mesh*> meshes_;
    std::vector<uint32_t> topGeomToMesh_;
    std::vector<uint32_t> topGeomToInstance_;
    std::vector<std::vector<uint32_t>> masterGeomToMesh_;
    std::vector<Inst> instances_;
    size_t triangles_ = 0;
    const std::vector<int>* attributesSides_ = nullptr;  // during construction only
    std::vector<std::unique_ptr<HitFilter>> filters_;     // the meshes' filter data (user pointers)
};

}  // namespace inkray::accel

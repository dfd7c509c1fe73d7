// The one owner of the Embree (rtc*) lifecycle: device, error callback, scene
// construction from a SceneDesc, and the geomID -> mesh tables used at hits.
#pragma once
#include <embree3/rtcore.h>

#include <memory>
#include <vector>

#include "scene/scene_desc.h"

namespace inkray::accel {

// The process-wide Embree device; errors raise InkrayError.
RTCDevice device();
// Limits the threads Embree builds BVHs with (0 = all); call before the first scene.
void setDeviceThreads(int threads);

// Geometry masks: which rays see a mesh (Attribute "visibility").
constexpr unsigned kCameraRays = 1u, kShadowRays = 2u;

class EmbreeScene {
public:
    explicit EmbreeScene(const scene::SceneDesc& scene);
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    RTCScene handle() const { return scene_; }

    // The mesh hit by (instID, geomID) from a ray hit; instID is RTC_INVALID_GEOMETRY_ID
    // for world-space meshes.
    const scene::Mesh& mesh(unsigned instID, unsigned geomID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID) return *meshes_[topGeomToMesh_[geomID]];
        const Inst& in = instances_[topGeomToInstance_[instID]];
        return *meshes_[masterGeomToMesh_[in.master][geomID]];
    }
    // Instance transform (object -> world) or nullptr.
    const M44d* instanceTransform(unsigned instID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID) return nullptr;
        return &instances_[topGeomToInstance_[instID]].toWorld;
    }
    const M44d* instanceInverse(unsigned instID) const {
        if (instID == RTC_INVALID_GEOMETRY_ID) return nullptr;
        return &instances_[topGeomToInstance_[instID]].toInstance;
    }

    // Occlusion queries for n rays (origin, direction, tfar each), 16 at a time.
    // visible[i] is set to 1 when nothing blocks ray i, 0 otherwise.
    void occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                  const float* dy, const float* dz, const float* tnear, const float* tfar,
                  float* visible, unsigned mask = kShadowRays) const;

    size_t triangleCount() const { return triangles_; }

    // Coherent traversal for packets, except with instances: Embree 3.13.5 can loop
    // forever in rtcOccluded16 on instanced scenes with the coherent flag (seen on
    // tests/render/instancing).
    RTCIntersectContextFlags contextFlags() const {
        return instances_.empty() ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    }

private:
    struct Inst {
        uint32_t master;
        M44d toWorld, toInstance;
    };
    unsigned attachMesh(RTCScene target, const scene::Mesh& m);
    RTCScene scene_ = nullptr;
    std::vector<RTCScene> masterScenes_;
    std::vector<const scene::Mesh*> meshes_;
    std::vector<uint32_t> topGeomToMesh_;
    std::vector<uint32_t> topGeomToInstance_;
    std::vector<std::vector<uint32_t>> masterGeomToMesh_;
    std::vector<Inst> instances_;
    size_t triangles_ = 0;
    const std::vector<int>* attributesSides_ = nullptr;  // during construction only
};

}  // namespace inkray::accel

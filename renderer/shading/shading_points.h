// The seam between the renderer and the shading stage: a batch of hit points in
// structure-of-arrays form goes in, Ci, Oi and named AOV values come out. The
// shading-language VM (a later stage) implements the same interface as the
// built-in default surface does now.
#pragma once
#include <algorithm>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "scene/scene_desc.h"

namespace inkray::shading {

struct Vec3Array {
    std::vector<float> x, y, z;
    void resize(size_t n) {
        x.resize(n);
        y.resize(n);
        z.resize(n);
    }
    size_t size() const { return x.size(); }
    V3f get(size_t i) const { return V3f(x[i], y[i], z[i]); }
    void set(size_t i, const V3f& v) { x[i] = v.x, y[i] = v.y, z[i] = v.z; }
};

// Where a hit point came from, for interpolating primitive variables on demand.
struct SurfaceRef {
    const scene::Mesh* mesh = nullptr;
    uint32_t triangle = 0;
    float b1 = 0, b2 = 0;            // barycentric weights of vertices 1 and 2
    const M44d* instance = nullptr;         // instance -> world, or null
    const M44d* instanceInverse = nullptr;  // world -> instance, or null
};

struct ShadingBatch {
    size_t count = 0;
    Vec3Array P, N, Ng, I;        // world space; N, Ng unit length; I = P - eye
    Vec3Array dPdu, dPdv;         // surface derivatives
    Vec3Array dPdx, dPdy;         // change of P across one pixel (ray differentials)
    Vec3Array Cs, Os;             // primvar or attribute colour and opacity
    std::vector<float> u, v, s, t;
    std::vector<float> depth;     // camera-space z
    std::vector<uint32_t> objectId;
    std::vector<uint32_t> attributes;  // index into SceneDesc::attributes (shader binding)
    std::vector<SurfaceRef> where;
    std::vector<uint32_t> sampleKey;   // hash of (seed, frame, pixel, sample), for random()

    void resize(size_t n);
    // Interpolates primitive variable `name` at every point into `out` (count x
    // components floats). Returns the components, or 0 when no point has it (then
    // `out` is untouched). Point-like primvars come out in world space.
    int primvar(const std::string& name, std::vector<float>& out, std::vector<uint8_t>* present = nullptr) const;
    // P moved onto the smooth surface the vertex normals describe (Hanika, "Hacking
    // the Shadow Terminator", Ray Tracing Gems II): shadow rays leaving from there
    // miss the flat facets near the terminator. World space. `towards` is the side
    // the ray leaves from: the normals are flipped to face it first.
    V3f shadowOrigin(size_t i, const V3f& towards) const;
};

struct ShadingOutputs {
    Vec3Array Ci, Oi;
    // Named AOVs written by shaders: name -> count x components floats.
    struct Aov {
        int components = 1;
        std::vector<float> data;
    };
    std::map<std::string, Aov> aovs;
    void resize(size_t n) {
        Ci.resize(n);
        Oi.resize(n);
    }
};

// Batched shadow-ray queries, answered by the Embree scene.
class Tracer {
public:
    virtual ~Tracer() = default;
    // visible[i]: 1 where nothing blocks ray i, 0 behind an opaque surface, and the
    // product of (1 - opacity) of the surfaces crossed where they are partly
    // transparent (shaded for their Oi, `depth` bounces from the camera).
    virtual void occluded(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                          const float* dy, const float* dz, const float* tnear, const float* tfar,
                          float* visible, int depth) const = 0;
    // As occluded(), counting only hits on the given sides of surfaces (kFrontSide,
    // kBackSide; the front is where N points): the rays go on through the others.
    static constexpr int kFrontSide = 1, kBackSide = 2;
    virtual void occludedSides(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                               const float* dy, const float* dz, const float* tnear, const float* tfar, int sides,
                               float* visible) const {
        (void)sides;
        occluded(n, ox, oy, oz, dx, dy, dz, tnear, tfar, visible, 0);
    }
    // The colour seen along each ray (shaded at the first hit within tfar[i], or
    // anywhere when tfar is null, `depth` bounces from the camera), or the background
    // where it escapes: 3 floats per ray in rgb. alpha (optional) receives the
    // coverage: 0 where the ray escaped.
    virtual void trace(size_t n, const float* ox, const float* oy, const float* oz, const float* dx, const float* dy,
                       const float* dz, const float* tfar, int depth, float* rgb, float* alpha) const {
        (void)ox, (void)oy, (void)oz, (void)dx, (void)dy, (void)dz, (void)tfar, (void)depth;
        std::fill(rgb, rgb + 3 * n, 0.f);
        if (alpha) std::fill(alpha, alpha + n, 0.f);
    }
    // The first surface each ray meets within tfar[i] (anywhere when null), unshaded:
    // its distance in t[i] (infinite where the ray escapes) and, when ng is given, its
    // unit geometric normal facing RenderMan's front (3 floats per ray). gather() uses it.
    virtual void firstHits(size_t n, const float* ox, const float* oy, const float* oz, const float* dx,
                           const float* dy, const float* dz, const float* tfar, float* t, float* ng) const {
        (void)ox, (void)oy, (void)oz, (void)dx, (void)dy, (void)dz, (void)tfar;
        std::fill(t, t + n, INFINITY);
        if (ng) std::fill(ng, ng + 3 * n, 0.f);
    }
};

struct ShadingContext {
    const scene::SceneDesc* scene = nullptr;
    const Tracer* tracer = nullptr;
    int rayDepth = 0;  // 0 for camera rays; trace() adds one per bounce
};

// Which globals a shading stage reads; the renderer fills only those (plus what the
// AOVs need), as a compiled shader's globals-used mask allows.
enum GlobalsUsed : uint32_t {
    kUseP = 1u << 0,
    kUseN = 1u << 1,
    kUseNg = 1u << 2,
    kUseI = 1u << 3,
    kUseDPduv = 1u << 4,   // dPdu, dPdv
    kUseDPdxy = 1u << 5,   // ray differentials
    kUseUV = 1u << 6,
    kUseST = 1u << 7,
    kUseCs = 1u << 8,
    kUseOs = 1u << 9,
    kUseDepth = 1u << 10,
    kUseObjectId = 1u << 11,
    kUseAll = 0xffffffffu,
};

class ShadingStage {
public:
    virtual ~ShadingStage() = default;
    virtual uint32_t globalsUsed() const { return kUseAll; }
    // Whether the surface bound to attribute set `attributes` computes its opacity
    // (sets Oi to other than Os), so shadow rays must shade it to know how much
    // light it lets through.
    virtual bool computesOpacity(uint32_t attributes) const {
        (void)attributes;
        return false;
    }
    // Fills out.Ci / out.Oi for all batch points (and any AOVs the shaders write).
    virtual void shade(const ShadingContext& ctx, const ShadingBatch& batch, ShadingOutputs& out) = 0;
};

}  // namespace inkray::shading

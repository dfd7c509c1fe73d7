// The shading-language VM: runs a verified bytecode module over a batch of up to
// kWidth points at once. Registers are structure-of-arrays (one float per point per
// component; uniform registers hold one value for the batch); every opcode loops
// over the batch, so the loops vectorize; varying control flow runs under run-flag
// masks. The VM knows only the bytecode header (bytecode.h), never the compiler.
#pragma once
#include <chrono>
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <unordered_set>
#include <string>
#include <vector>

#include "bytecode.h"
#include "scene/scene_desc.h"
#include "shading/shading_points.h"

namespace inkray::output {
class OiioBackend;
}

namespace inkray::vm {

constexpr int kWidth = 256;  // points per VM run
// Instructions one run may execute before it is stopped as stuck (docs/sl_language.md).
constexpr uint64_t kStepBudget = 20'000'000;
// The longest string a shader may make (concat, format).
constexpr size_t kMaxString = 1 << 20;

// A module ready to run: the register layout and the constants in place.
struct Program {
    slo::Module module;
    std::string path;  // where it came from, for messages
    struct Slot {
        uint32_t offset = 0;  // uniform: into the uniform file; varying: plane rows of kWidth floats
        uint32_t comps = 1;
        uint8_t planes = 1;   // 3 with derivatives (value, x neighbour, y neighbour)
        bool varying = false;
        bool isString = false;
    };
    std::vector<Slot> slots;
    uint32_t uniformFloats = 0, varyingRows = 0, stringSlots = 0;
    std::vector<float> uniformInit;
    std::vector<std::string> stringInit;
    // Varying rows zeroed at the start of a run: every register but temporaries,
    // which are always written before they are read.
    std::vector<std::pair<uint32_t, uint32_t>> clearRows;  // (first row, rows)
    std::array<int, size_t(slo::Global::Count)> global{};
    bool ambientLight = false;  // a light shader without illuminate or solar
    bool hasDerivs = false;
    bool usesObjectSpace = false;
    // This program specialized for bindings (specialize.h), by the branches they
    // decide (instances that decide the same ones share a program) and by the bound
    // values that led there; an empty entry: this program.
    struct Specializations {
        std::mutex mutex;
        std::map<std::vector<std::pair<uint32_t, uint8_t>>, std::shared_ptr<const Program>> byDecisions;
        std::map<std::vector<uint32_t>, std::shared_ptr<const Program>> byBinding;
        std::optional<std::vector<uint8_t>> deciding;  // per parameter: can its value decide a branch
        size_t walks = 0;                              // bindings walked (not found in byBinding)
    };
    std::shared_ptr<Specializations> specializations = std::make_shared<Specializations>();

    // Verifies (again) and lays out; throws slo::BytecodeError.
    static std::shared_ptr<const Program> create(slo::Module m, std::string path);
    int param(const std::string& name) const;  // index into module.params, or -1
};

// A shader bound to an object or light: its parameter values from RIB, converted
// (points to world space, per RISpec).
struct ShaderInstance {
    std::shared_ptr<const Program> program;
    struct Bound {
        int param = -1;
        std::vector<float> floats;
        std::vector<std::string> strings;
    };
    std::vector<Bound> bound;
    M44d shaderToWorld;
    std::string name;
    SourceLoc loc;
    // Set when a run had to be stopped (step budget): later runs skip it.
    mutable std::atomic<bool> stopped{false};
};

// A light as the VM sees it: a shader instance, or (no shader found) the built-in
// model of one of the standard lights.
struct LightInstance {
    const scene::Light* desc = nullptr;
    std::shared_ptr<const ShaderInstance> shader;  // null: built-in
    std::string category;                          // the __category parameter
};

// What the renderer provides a run: scene-wide services.
// Shader printf output of one render (SlScene makes one per render): at most
// `budget` lines, each distinct line once. Without one the VM uses a process-wide log.
struct PrintLog {
    std::mutex mutex;
    int budget = 256;
    std::unordered_set<uint64_t> printed;  // hashes of up to 4096 lines printed
};

struct Services {
    const scene::SceneDesc* scene = nullptr;
    std::shared_ptr<PrintLog> printLog;
    const shading::Tracer* tracer = nullptr;
    std::vector<LightInstance> lights;  // by scene light index
    // The texture lookups' backend, opened on first use (output/oiio_backend.h);
    // null when there is none (then lookups give 0 and a warning).
    output::OiioBackend* (*textures)() = nullptr;
    std::function<std::string(const Services&, const std::string& name)> resolveTexture;
    std::vector<std::string> texturePath;
    M44d worldToCamera, cameraToScreen, screenToRaster;
    M44d cameraToWorld;  // the inverse of worldToCamera
    V3f eye{0, 0, 0};    // the camera position, world space (the global E)
    float nearClip = 1e-4f, farClip = 1e30f;
    uint64_t seed = 0;
    int frame = 0;
    uint64_t stepBudget = kStepBudget;
    // Option "limits" "float frameseconds": runs past it stop (checked every 64k steps).
    std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
    float frameSeconds = 0;
    int rayDepth = 0, maxRayDepth = 2;  // trace() returns black beyond the maximum
    // Reports a shader problem once per message (warnings) or as an error (exit 1).
    std::function<void(const std::string&)> warn, error;
};

// One group of points shaded together: same shader binding and spaces.
struct Group {
    const shading::ShadingBatch* batch = nullptr;
    const uint32_t* points = nullptr;  // batch indices
    int n = 0;
    uint32_t attributes = 0;
    M44d shaderToWorld, objectToWorld;
    const std::vector<uint32_t>* lights = nullptr;  // scene light indices for this object
    const uint32_t* sampleKeys = nullptr;            // per batch point: (pixel, sample) hash for random()
    // Primitive variables that override parameters of the same name (Pref, ...):
    // batch-indexed values, and the values at the neighbouring pixels.
    struct PrimvarValue {
        int param = -1;
        int comps = 0;
        const float* data = nullptr;
        const uint8_t* present = nullptr;
        const float* dx = nullptr;
        const float* dy = nullptr;
    };
    std::vector<PrimvarValue> primvars;
};

// Thrown when a run must stop (step budget); the message names shader, file, line.
struct RunError {
    std::string message;
};

struct Frame;

// One per thread: scratch registers reused across runs.
class Machine {
public:
    Machine();
    ~Machine();
    // Runs a surface (or displacement) shader over the group; Ci, Oi and output
    // parameters are read back with the accessors below.
    void runSurface(const Services& sv, const ShaderInstance& shader, const Group& g);
    // After runSurface: the value of symbol `global` or of output parameter `name`.
    void readColor(slo::Global g, float* out3) const;  // 3 x n floats, planar
    bool readGlobal(slo::Global g, std::vector<float>& out) const;
    int readOutput(const std::string& name, std::vector<float>& out) const;  // comps, n x comps interleaved
    bool sawNaN() const { return sawNaN_; }
    uint64_t steps() const { return steps_; }

private:
    friend struct Exec;
    std::vector<std::unique_ptr<Frame>> frames_;
    std::vector<float> spread_;  // uniform operands spread over a run's lanes (Exec::lanes)
    size_t depth_ = 0;
    Frame* surface_ = nullptr;
    bool sawNaN_ = false;
    uint64_t steps_ = 0, nextClockCheck_ = 0;
    Frame& push(const Program& p, int n);
    void pop();
};

}  // namespace inkray::vm

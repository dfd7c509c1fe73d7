// Shading-language shaders in the renderer: finds each shader the scene names on
// the "shader" search path (a .slo, or a .sl compiled on the fly and cached by
// content hash), binds RIB parameter values, and runs the VM over each batch,
// grouped by binding. Points without a shader get the built-in default surface.
#pragma once
#include <algorithm>
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "shading/default_surface.h"
#include "shading/shading_points.h"
#include "shading/vm/vm.h"

namespace inkray::shading {

// Compiled shaders that outlive one render, owned by a render Session: programs
// by the content hash of their preprocessed source (animation frames and
// re-renders do not recompile; at most kMaxPrograms, oldest out), for live
// sessions the last version of each .sl file that compiled, and the texture files
// renders looked up (for watchers). Thread-safe.
class ShaderMemory {
public:
    static constexpr size_t kMaxPrograms = 256;
    std::shared_ptr<const vm::Program> compiled(uint64_t key);
    void remember(uint64_t key, std::shared_ptr<const vm::Program> p);
    // Live sessions (render --watch): a .sl that fails to compile keeps running its
    // last version that compiled; the error is still reported.
    void setKeepLastGood(bool on) { keepLastGood_ = on; }
    bool keepLastGood() const { return keepLastGood_; }
    void rememberGood(const std::string& file, std::shared_ptr<const vm::Program> p);
    std::shared_ptr<const vm::Program> lastGood(const std::string& file);
    void textureUsed(const std::string& file);
    std::vector<std::string> texturesUsed() const;

private:
    mutable std::mutex mutex_;
    std::map<uint64_t, std::shared_ptr<const vm::Program>> compiled_;
    std::vector<uint64_t> order_;  // compiled_'s keys, oldest first
    std::atomic<bool> keepLastGood_{false};
    std::map<std::string, std::shared_ptr<const vm::Program>> lastGood_;
    std::set<std::string> textures_;
};

// Finds and compiles shaders by name for one render; shared by all its threads
// (thread-safe). Compiled programs come from and go to `memory`.
class ShaderLibrary {
public:
    // `roots`: the folders shaders and their includes may be read from (empty: any).
    ShaderLibrary(std::vector<std::string> searchPath, ShaderMemory& memory, Diagnostics& diagnostics,
                  int optimize = 2, std::vector<std::string> roots = {});
    // The program for `name`, or null (with a message in `why`). Compiling a .sl
    // prints its diagnostics; a compile error counts as a render error.
    std::shared_ptr<const vm::Program> find(const std::string& name, std::string& why);
    const std::vector<std::string>& searchPath() const { return path_; }
    // Every file looked at or read (candidates, sources, #includes), for watchers.
    std::vector<std::string> filesRead() const;

private:
    std::vector<std::string> path_;
    std::vector<std::string> roots_;
    ShaderMemory& memory_;
    Diagnostics& diag_;
    int optimize_;
    mutable std::mutex mutex_;
    std::set<std::string> files_;
    std::map<std::string, std::shared_ptr<const vm::Program>> byName_;
    std::map<std::string, std::string> failures_;
};

// Everything shared by the per-thread stages of one render.
struct SlScene {
    // Compiled shaders come from `memory`, messages go to `diagnostics` (both the
    // render session's; they must outlive the SlScene).
    SlScene(const scene::SceneDesc& scene, const M44d& worldToCamera, ShaderMemory& memory, Diagnostics& diagnostics);
    ~SlScene();
    const scene::SceneDesc& scene;
    ShaderMemory& memory;
    Diagnostics& diagnostics;
    std::unique_ptr<ShaderLibrary> library;
    std::vector<std::shared_ptr<const vm::ShaderInstance>> surfaces;  // by attributes index (null: default)
    std::vector<std::shared_ptr<const vm::ShaderInstance>> displacements;  // by attributes index (null: none)
    vm::Services services;
    uint32_t globalsUsed = 0;
    bool anyShader = false;
    std::set<std::string> primvarNames;  // every primitive variable in the scene
    // Texture names as resolved (the file, or "" when refused), once per render.
    std::mutex textureMutex;
    std::map<std::string, std::string> textureFiles;
    // Problems reported once per shader.
    std::mutex reportMutex;
    std::map<std::string, bool> reported;
    // `message` as a warning or error (with `loc` when given), after `before` (lines
    // already formatted, such as compiler diagnostics); once per key.
    void reportOnce(const std::string& key, const std::string& message, bool isError, const SourceLoc* loc = nullptr,
                    const std::string& before = "");
};

class SlShading : public ShadingStage {
public:
    explicit SlShading(std::shared_ptr<SlScene> shared) : shared_(std::move(shared)) {}
    uint32_t globalsUsed() const override { return shared_->globalsUsed | fallback_.globalsUsed(); }
    bool computesOpacity(uint32_t attributes) const override;
    void shade(const ShadingContext& ctx, const ShadingBatch& batch, ShadingOutputs& out) override;
    // Points per VM run (tests run them one at a time to compare with whole batches).
    void setRunWidth(int w) { runWidth_ = std::max(1, std::min(w, vm::kWidth)); }

private:
    void runGroup(const vm::Services& sv, const vm::ShaderInstance& inst, const ShadingBatch& b, size_t start, size_t end,
                  ShadingOutputs* out, ShadingBatch* displaced);
    std::shared_ptr<SlScene> shared_;
    vm::Machine machine_;
    DefaultSurface fallback_;
    ShadingBatch sub_;
    ShadingOutputs subOut_;
    ShadingBatch disp_;  // the batch after displacement
    std::vector<uint32_t> order_, fallbackIdx_;
    std::vector<size_t> groupStarts_;
    std::vector<uint64_t> sortKeys_;
    std::vector<const void*> slots_;
    struct PrimvarData {
        int comps = 0;
        std::vector<float> data;
        std::vector<uint8_t> present;
    };
    std::map<std::string, PrimvarData> primvarCache_;  // per shade() call
    std::vector<float> tmp_;
    int runWidth_ = vm::kWidth;
};

// A refresh of OIIO's shared texture cache for files changed on disk since it read
// them, so edited textures are read again (OIIO's texture system is process-wide;
// ShaderMemory::texturesUsed says which files a session's renders looked up).
void refreshTextures();

// Binds RIB parameters to a program's parameters (RISpec types; points, vectors and
// normals from shader space to world). Mismatches are warned about and skipped.
std::shared_ptr<vm::ShaderInstance> bindShader(std::shared_ptr<const vm::Program> program, const scene::ShaderRef& ref,
                                               Diagnostics& diagnostics);

}  // namespace inkray::shading

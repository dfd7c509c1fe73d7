#include "shading/sl_shading.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "inkray/slc/compiler.h"
#include "output/oiio_backend.h"
#include "shading/vm/specialize.h"
#include "util/confinement.h"
#include "util/diagnostics.h"
#include "util/hash.h"
#include "util/files.h"

namespace fs = std::filesystem;

namespace inkray::shading {

namespace {

uint64_t fnv1a(const std::string& s) {
    Fnv1a h;
    h.text(s);
    return h.h;
}

// Compiles once per content (the preprocessed text), through the session's memory.
std::shared_ptr<const vm::Program> compileSource(ShaderMemory& memory, const std::string& path,
                                                 const std::vector<std::string>& includeDirs,
                                                 const std::vector<std::string>& includeRoots, int optimize,
                                                 std::string& why, std::vector<std::string>* filesRead) {
    slc::Options options;
    options.includeDirs = includeDirs;
    options.includeRoots = includeRoots;
    options.optimize = optimize;
    const slc::Preprocessed source = slc::preprocessFile(path, options);
    if (filesRead) *filesRead = source.files();
    const uint64_t h = fnv1a(source.key());
    if (source.ok())
        if (auto p = memory.compiled(h)) return p;
    slc::Result out = slc::compile(source);
    if (!out.ok) {
        why = out.report;
        return nullptr;
    }
    try {
        auto prog = vm::Program::create(std::move(out.shaders.front()), path);
        memory.remember(h, prog);
        return prog;
    } catch (const slo::BytecodeError& e) {
        why = SourceLoc::inFile(path).diagnostic("error", e.what());
        return nullptr;
    }
}

std::shared_ptr<const vm::Program> loadSlo(const std::string& path, std::string& why) {
    if (const std::string bad = whyNotARegularFile(path); !bad.empty()) {
        why = SourceLoc::inFile(path).diagnostic("error", "cannot read: " + bad);
        return nullptr;
    }
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    try {
        return vm::Program::create(slo::deserialize(ss.str()), path);
    } catch (const slo::BytecodeError& e) {
        why = SourceLoc::inFile(path).diagnostic("error", e.what());
        return nullptr;
    }
}

}  // namespace

std::shared_ptr<const vm::Program> ShaderMemory::compiled(uint64_t key) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = compiled_.find(key);
    return it == compiled_.end() ? nullptr : it->second;
}

void ShaderMemory::remember(uint64_t key, std::shared_ptr<const vm::Program> p) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!compiled_.emplace(key, std::move(p)).second) return;
    order_.push_back(key);
    if (order_.size() > kMaxPrograms) {
        compiled_.erase(order_.front());
        order_.erase(order_.begin());
    }
}

void ShaderMemory::rememberGood(const std::string& file, std::shared_ptr<const vm::Program> p) {
    if (!keepLastGood_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    lastGood_[file] = std::move(p);
}

std::shared_ptr<const vm::Program> ShaderMemory::lastGood(const std::string& file) {
    if (!keepLastGood_) return nullptr;
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = lastGood_.find(file);
    return it == lastGood_.end() ? nullptr : it->second;
}

void ShaderMemory::textureUsed(const std::string& file) {
    std::lock_guard<std::mutex> lock(mutex_);
    textures_.insert(file);
}

std::vector<std::string> ShaderMemory::texturesUsed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::vector<std::string>(textures_.begin(), textures_.end());
}

ShaderLibrary::ShaderLibrary(std::vector<std::string> searchPath, ShaderMemory& memory, Diagnostics& diagnostics,
                             int optimize, std::vector<std::string> roots)
    : path_(std::move(searchPath)), roots_(std::move(roots)), memory_(memory), diag_(diagnostics), optimize_(optimize) {}

std::vector<std::string> ShaderLibrary::filesRead() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::vector<std::string>(files_.begin(), files_.end());
}

std::shared_ptr<const vm::Program> ShaderLibrary::find(const std::string& name, std::string& why) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = byName_.find(name); it != byName_.end()) return it->second;
    if (auto it = failures_.find(name); it != failures_.end()) {
        why = it->second;
        return nullptr;
    }
    std::shared_ptr<const vm::Program> prog;
    why.clear();
    std::vector<std::string> candidates;
    const fs::path np(name);
    if (np.has_extension() && (np.extension() == ".sl" || np.extension() == ".slo")) {
        if (np.is_absolute()) candidates.push_back(name);
        for (const std::string& dir : path_) candidates.push_back((fs::path(dir) / np).string());
    } else {
        // A compiled .slo beside its source is used only when it is newer.
        for (const std::string& dir : path_) {
            candidates.push_back((fs::path(dir) / (name + ".slo")).string());
            candidates.push_back((fs::path(dir) / (name + ".sl")).string());
        }
    }
    for (size_t i = 0; i < candidates.size() && !prog && why.empty(); ++i) {
        const std::string& c = candidates[i];
        std::error_code ec;
        if (!roots_.empty()) {
            PathRoots roots;
            roots.dirs = roots_;
            if (!roots.contains(c)) {
                if (fs::exists(c, ec))
                    why = "outside the folders this scene may read (its own folder, the shader library and "
                          "--allow-path folders); " + std::string(kRootsAdvice);
                continue;
            }
        }
        if (!fs::is_regular_file(c, ec)) continue;
        if (fs::path(c).extension() == ".slo") {
            const std::string src = fs::path(c).replace_extension(".sl").string();
            if (fs::is_regular_file(src, ec) && fs::last_write_time(src, ec) > fs::last_write_time(c, ec)) continue;
            prog = loadSlo(c, why);
        } else {
            // #include looks in the search path folders and their include/ subfolders.
            std::vector<std::string> inc;
            for (const std::string& d : path_) {
                inc.push_back(d);
                if (fs::is_directory(fs::path(d) / "include", ec)) inc.push_back((fs::path(d) / "include").string());
            }
            std::vector<std::string> read;
            std::vector<std::string> incRoots = roots_;
            if (!incRoots.empty()) incRoots.insert(incRoots.end(), inc.begin(), inc.end());
            prog = compileSource(memory_, c, inc, incRoots, optimize_, why, &read);
            files_.insert(read.begin(), read.end());
            if (prog) {
                memory_.rememberGood(c, prog);
            } else if (auto good = memory_.lastGood(c)) {
                // Live sessions: the error is shown, the last version that compiled runs.
                diag_.formatted(why + "\n" + c + ": note: using the last version that compiled", true);
                prog = std::move(good);
                why.clear();
            }
        }
        files_.insert(c);
    }
    if (!prog && why.empty()) why = "not found on the shader search path";
    if (prog) byName_[name] = prog;
    else failures_[name] = why;
    return prog;
}

// ---------------------------------------------------------------------------
// Parameter binding

std::shared_ptr<vm::ShaderInstance> bindShader(std::shared_ptr<const vm::Program> program, const scene::ShaderRef& ref,
                                               Diagnostics& diag) {
    auto inst = std::make_shared<vm::ShaderInstance>();
    inst->program = program;
    inst->shaderToWorld = ref.shaderToWorld;
    inst->name = ref.name;
    inst->loc = ref.loc;
    const slo::Module& m = program->module;
    const M44d toWorldInvT = ref.shaderToWorld.inverse();
    for (const rib::Param& p : ref.params.params) {
        const int pi = program->param(p.name);
        const std::string what = "shader \"" + ref.name + "\": parameter \"" + p.name + "\"";
        if (pi < 0) {
            diag.warning(p.loc, what + " is not a parameter of the shader; ignored");
            continue;
        }
        const slo::Symbol& s = m.symbols[m.params[size_t(pi)].symbol];
        vm::ShaderInstance::Bound b;
        b.param = pi;
        using rib::ParamType;
        const ParamType t = p.decl.type;
        bool ok;
        switch (s.type) {
            case slo::Type::Float: ok = t == ParamType::Float || t == ParamType::Integer; break;
            case slo::Type::String: ok = t == ParamType::String; break;
            case slo::Type::Color: ok = t == ParamType::Color; break;
            case slo::Type::Point:
            case slo::Type::Vector:
            case slo::Type::Normal: ok = t == ParamType::Point || t == ParamType::Vector || t == ParamType::Normal || t == ParamType::HPoint; break;
            case slo::Type::Matrix: ok = t == ParamType::Matrix; break;
            default: ok = false;
        }
        if (!ok) {
            diag.warning(p.loc, what + " is declared " + p.decl.str() + " in RIB but " + slo::typeName(s.type) + " in the shader; ignored");
            continue;
        }
        if (s.type == slo::Type::String) {
            b.strings = p.strings;
            if (int(b.strings.size()) != s.elements()) {
                diag.warning(p.loc, what + " has " + std::to_string(b.strings.size()) + " values, the shader expects " + std::to_string(s.elements()));
                continue;
            }
            inst->bound.push_back(std::move(b));
            continue;
        }
        std::vector<float> v = p.isIntType() ? std::vector<float>(p.ints.begin(), p.ints.end()) : p.floats;
        if (t == ParamType::HPoint) {
            std::vector<float> q;
            for (size_t i = 0; i + 3 < v.size(); i += 4) {
                const float w = v[i + 3] != 0 ? v[i + 3] : 1;
                q.insert(q.end(), {v[i] / w, v[i + 1] / w, v[i + 2] / w});
            }
            v = q;
        }
        if (int(v.size()) != s.comps()) {
            diag.warning(p.loc, what + " has " + std::to_string(v.size()) + " numbers, the shader expects " + std::to_string(s.comps()));
            continue;
        }
        // RISpec: point-like parameters are given in the space current at the
        // binding (shader space) and used in "current" (world) space.
        for (int e = 0; e < s.elements(); ++e) {
            float* x = v.data() + size_t(e) * size_t(slo::typeComps(s.type));
            if (s.type == slo::Type::Point || s.type == slo::Type::Vector || s.type == slo::Type::Normal) {
                const V3f in(x[0], x[1], x[2]);
                const ParamType declared = t == ParamType::HPoint ? ParamType::Point : t;
                V3f o = declared == ParamType::Point    ? xformPoint(ref.shaderToWorld, in)
                        : declared == ParamType::Vector ? xformVector(ref.shaderToWorld, in)
                                                        : xformNormal(toWorldInvT, in);
                x[0] = o.x, x[1] = o.y, x[2] = o.z;
            } else if (s.type == slo::Type::Matrix) {
                M44d mm;
                for (int k = 0; k < 16; ++k) (&mm[0][0])[k] = x[k];
                mm = mm * ref.shaderToWorld;
                for (int k = 0; k < 16; ++k) x[k] = float((&mm[0][0])[k]);
            }
        }
        b.floats = std::move(v);
        inst->bound.push_back(std::move(b));
    }
    inst->program = vm::specialize(program, inst->bound);
    return inst;
}

// ---------------------------------------------------------------------------
// The shared scene state

namespace {
std::string resolveTexture(ShaderMemory& memory, const vm::Services& sv, const std::string& name,
                           const std::function<void(const std::string&)>& refuse) {
    std::string found = name;
    if (!name.empty() && !fs::path(name).is_absolute())
        for (const std::string& d : sv.texturePath) {
            const fs::path p = fs::path(d) / name;
            std::error_code ec;
            if (fs::is_regular_file(p, ec)) {
                found = p.string();
                break;
            }
        }
    // A texture outside what the scene may read is never opened (docs/cli.md).
    if (!found.empty() && sv.scene && !sv.scene->options.readRoots.empty()) {
        PathRoots roots;
        roots.dirs = sv.scene->options.readRoots;
        if (!roots.contains(found)) {
            refuse(name);
            return "";
        }
    }
    if (!found.empty()) {
        memory.textureUsed(found);
    }
    return found;
}

uint32_t usesFor(const vm::Program& p) {
    using slo::Global;
    uint32_t u = kUseP | kUseNg | kUseN;  // lights and shadow rays need them
    const uint32_t g = p.module.globalsUsed;
    auto has = [&](Global x) { return (g & slo::globalBit(x)) != 0; };
    if (has(Global::I)) u |= kUseI;
    if (has(Global::dPdu) || has(Global::dPdv) || has(Global::du) || has(Global::dv)) u |= kUseDPduv | kUseDPdxy;
    if (has(Global::u) || has(Global::v)) u |= kUseUV;
    if (has(Global::s) || has(Global::t)) u |= kUseST;
    if (has(Global::Cs)) u |= kUseCs;
    if (has(Global::Os) || has(Global::Oi)) u |= kUseOs;
    if (p.hasDerivs) u |= kUseDPdxy | kUseDPduv | kUseUV | kUseST | kUseI;
    return u;
}
}  // namespace

// Whether a shader sets Oi to anything but Os (RSL's usual `Oi = Os`): then its
// points must be shaded to know how much light passes them.
static bool writesComputedOpacity(const vm::Program& p) {
    const int oi = p.global[size_t(slo::Global::Oi)], os = p.global[size_t(slo::Global::Os)];
    if (oi < 0) return false;
    for (const slo::Instr& in : p.module.code) {
        const char* sig = slo::opInfo(in.op).signature;
        if (!in.nargs || (sig[0] != 'w' && sig[0] != 'm')) continue;
        const uint32_t* a = p.module.operands(in);
        if (int(a[0]) != oi) continue;
        if (in.op == slo::Op::Mov && in.nargs == 2 && int(a[1]) == os) continue;
        return true;
    }
    return false;
}

bool SlShading::computesOpacity(uint32_t attributes) const {
    const auto& surfaces = shared_->surfaces;
    if (attributes >= surfaces.size() || !surfaces[attributes]) return false;
    return writesComputedOpacity(*surfaces[attributes]->program);
}

void SlScene::reportOnce(const std::string& key, const std::string& message, bool isError, const SourceLoc* loc,
                         const std::string& before) {
    {
        std::lock_guard<std::mutex> lock(reportMutex);
        if (!reported.emplace(key, true).second) return;
    }
    if (!before.empty()) diagnostics.formatted(before, isError);
    if (isError) {
        if (loc) diagnostics.error(*loc, message);
        else diagnostics.error(message);
    } else {
        if (loc) diagnostics.warning(*loc, message);
        else diagnostics.warning(message);
    }
}

SlScene::SlScene(const scene::SceneDesc& s, const M44d& worldToCamera, ShaderMemory& mem, Diagnostics& diag)
    : scene(s), memory(mem), diagnostics(diag) {
    std::vector<std::string> path = s.options.shaderPath;
    if (path.empty() && !s.options.sceneFile.empty()) path.push_back(fs::path(s.options.sceneFile).parent_path().string());
    if (const char* env = std::getenv("INKRAY_SHADERPATH"))
        for (const std::string& d : splitPathList(env)) path.push_back(d);
#ifdef INKRAY_SHADER_DIR
    path.push_back(INKRAY_SHADER_DIR);
#endif
    for (auto& d : path)
        if (d.empty()) d = ".";
    // The library reads inside the scene's read roots and the folders of its own
    // search path (the user's $INKRAY_SHADERPATH and the shipped library among them).
    std::vector<std::string> roots;
    if (!s.options.readRoots.empty()) {
        roots = s.options.readRoots;
        for (const std::string& d : path) roots.push_back(canonicalPath(d));
    }
    library = std::make_unique<ShaderLibrary>(path, memory, diagnostics, s.options.shaderOptimize, std::move(roots));

    services.scene = &s;
    services.printLog = std::make_shared<vm::PrintLog>();  // this render's printf budget
    services.warn = [&diag](const std::string& m) { diag.warning(m); };
    services.error = [&diag](const std::string& m) { diag.error(m); };
    services.worldToCamera = worldToCamera;
    services.cameraToWorld = worldToCamera.inverse();
    services.eye = xformPoint(services.cameraToWorld, V3f(0, 0, 0));
    services.seed = s.options.seed;
    services.frame = s.options.frame;
    services.nearClip = s.camera.nearClip;
    services.farClip = s.camera.farClip;
    services.texturePath = s.options.texturePath;
    if (!s.options.sceneFile.empty()) services.texturePath.push_back(fs::path(s.options.sceneFile).parent_path().string());
    // Each name is looked up (folders searched, the path checked against the roots)
    // once per render: texture() calls this for every run of points.
    services.resolveTexture = [this, &mem](const vm::Services& sv, const std::string& name) {
        {
            std::lock_guard<std::mutex> lock(textureMutex);
            if (auto it = textureFiles.find(name); it != textureFiles.end()) return it->second;
        }
        const std::string found = resolveTexture(mem, sv, name, [this](const std::string& n) {
            reportOnce("outside:" + n,
                       "texture '" + n + "' is outside the folders this scene may read (its own folder, the shader "
                       "library and --allow-path folders), not read; " + std::string(kRootsAdvice),
                       false, nullptr);
        });
        std::lock_guard<std::mutex> lock(textureMutex);
        return textureFiles.emplace(name, found).first->second;
    };
    // Screen and raster spaces (RISpec 3.2 section 4.1.1).
    {
        float sw[4];
        scene::effectiveScreenWindow(s.options, s.camera, sw);
        M44d proj;
        if (s.camera.projection == scene::ProjectionType::Perspective) {
            const double t = std::tan(double(s.camera.fov) * M_PI / 360.0);
            const double n = s.camera.nearClip;
            const double f = std::isfinite(s.camera.farClip) ? double(s.camera.farClip) : 1e30;
            proj = M44d(1 / t, 0, 0, 0, 0, 1 / t, 0, 0, 0, 0, f / (f - n), 1, 0, 0, -f * n / (f - n), 0);
        }
        services.cameraToScreen = proj;
        M44d toRaster;
        const double sx = double(s.options.xres) / double(sw[1] - sw[0]), sy = double(s.options.yres) / double(sw[3] - sw[2]);
        toRaster = M44d(sx, 0, 0, 0, 0, -sy, 0, 0, 0, 0, 1, 0, -sw[0] * sx, sw[3] * sy, 0, 1);
        services.screenToRaster = toRaster;
    }
    // Textures through OIIO's process-wide texture system, opened on the first lookup.
    services.textures = [] { return output::oiioBackendOrNull(); };

    globalsUsed = 0;
    for (const scene::Mesh& mesh : s.meshes)
        for (const scene::Primvar& pv : mesh.primvars) primvarNames.insert(pv.name);
    surfaces.resize(s.attributes.size());
    displacements.resize(s.attributes.size());
    auto resolve = [&](const scene::ShaderRef& ref, slo::ShaderKind kind, const char* request, const char* fallback)
        -> std::shared_ptr<const vm::ShaderInstance> {
        if (ref.empty() || ref.name == "defaultsurface" || ref.name == "null") return nullptr;
        std::string why;
        auto prog = library->find(ref.name, why);
        if (!prog) {
            const bool compileError = why.find(": error:") != std::string::npos;
            if (compileError)
                reportOnce(std::string(request) + ":" + ref.name,
                           std::string(request) + " \"" + ref.name + "\" did not compile; " + fallback, true, &ref.loc, why);
            else
                reportOnce(std::string(request) + ":" + ref.name, std::string(request) + " \"" + ref.name + "\": " + why + "; " + fallback,
                           false, &ref.loc);
            return nullptr;
        }
        if (prog->module.kind != kind) {
            reportOnce(std::string("kind:") + request + ref.name,
                       std::string(request) + " \"" + ref.name + "\" is a " + slo::shaderKindName(prog->module.kind) + " shader; " + fallback,
                       false, &ref.loc);
            return nullptr;
        }
        anyShader = true;
        auto inst = bindShader(prog, ref, diagnostics);
        globalsUsed |= usesFor(*inst->program);
        return inst;
    };
    for (size_t ai = 0; ai < s.attributes.size(); ++ai) {
        surfaces[ai] = resolve(s.attributes[ai].surface, slo::ShaderKind::Surface, "Surface", "using the default surface");
        displacements[ai] = resolve(s.attributes[ai].displacement, slo::ShaderKind::Displacement, "Displacement", "not displaced");
        if (displacements[ai]) globalsUsed |= kUseDPdxy | kUseDPduv;
        const scene::ShaderRef& atm = s.attributes[ai].atmosphere;
        if (!atm.empty() && atm.name != "null")
            reportOnce("atmosphere:" + atm.name, "Atmosphere \"" + atm.name + "\": volume shaders do not run; ignored", false,
                       &atm.loc);
    }
    services.lights.resize(s.lights.size());
    for (size_t li = 0; li < s.lights.size(); ++li) {
        const scene::Light& L = s.lights[li];
        vm::LightInstance& inst = services.lights[li];
        inst.desc = &L;
        std::string why;
        auto prog = library->find(L.shader, why);
        if (prog && prog->module.kind == slo::ShaderKind::Light) {
            scene::ShaderRef ref;
            ref.name = L.shader;
            ref.params = L.params;
            ref.shaderToWorld = L.shaderToWorld;
            ref.loc = L.loc;
            auto bound = bindShader(prog, ref, diagnostics);
            // Attribute "light" "shadows" "on" (or shadowname "raytrace") turns on
            // ray-traced shadows in the standard lights' shadowname parameter.
            const int sn = prog->param("shadowname");
            if (L.shadows && sn >= 0 && prog->module.symbols[prog->module.params[size_t(sn)].symbol].type == slo::Type::String) {
                bool given = false;
                for (auto& b : bound->bound) given |= b.param == sn && !b.strings.empty() && !b.strings[0].empty();
                if (!given) {
                    vm::ShaderInstance::Bound b;
                    b.param = sn;
                    b.strings = {"raytrace"};
                    bound->bound.push_back(b);
                    bound->program = vm::specialize(prog, bound->bound);
                }
            }
            inst.shader = bound;
            inst.category = L.params.getString("__category", "");
            anyShader = true;
        } else if (L.type == scene::LightType::Point && L.shader != "pointlight") {
            const bool compileError = why.find(": error:") != std::string::npos;
            if (compileError)
                reportOnce("light:" + L.shader, "LightSource \"" + L.shader + "\" did not compile; treated as a pointlight", true, &L.loc, why);
            else
                reportOnce("light:" + L.shader, "LightSource \"" + L.shader + "\": " + why + "; treated as a pointlight", false, &L.loc);
        }
    }
}

SlScene::~SlScene() = default;

// ---------------------------------------------------------------------------
// Shading a batch

// Runs one shader over points order_[start, end) of `b` in VM-sized runs. Surfaces
// write Ci, Oi and output parameters into `out`; displacements write P and N
// into `displaced`.
void SlShading::runGroup(const vm::Services& sv, const vm::ShaderInstance& inst, const ShadingBatch& b, size_t start,
                         size_t end, ShadingOutputs* out, ShadingBatch* displaced) {
    SlScene& S = *shared_;
    const size_t n = b.count;
    const vm::Program& prog = *inst.program;
    const uint32_t first = order_[start];
    vm::Group g;
    g.batch = &b;
    g.attributes = b.attributes[first];
    g.lights = &S.scene.attributes[g.attributes].lights;
    g.sampleKeys = b.sampleKey.empty() ? nullptr : b.sampleKey.data();
    const SurfaceRef& w = b.where[first];
    g.shaderToWorld = w.instance ? inst.shaderToWorld * *w.instance : inst.shaderToWorld;
    g.objectToWorld = w.mesh->objectToWorld;
    if (w.instance) g.objectToWorld = g.objectToWorld * *w.instance;
    // Primitive variables named like varying parameters override them.
    for (size_t pi = 0; pi < prog.module.params.size(); ++pi) {
        const slo::Symbol& s = prog.module.symbols[prog.module.params[pi].symbol];
        if (s.type == slo::Type::String || s.output || !S.primvarNames.count(s.name)) continue;
        auto it = primvarCache_.find(s.name);
        if (it == primvarCache_.end()) {
            PrimvarData& d = primvarCache_[s.name];
            d.comps = b.primvar(s.name, d.data, &d.present);
            it = primvarCache_.find(s.name);
        }
        const PrimvarData& d = it->second;
        if (!d.comps) continue;
        if (!s.varying) {
            S.reportOnce("uniformpv:" + inst.name + ":" + s.name,
                         "shader \"" + inst.name + "\": primitive variable \"" + s.name +
                             "\" overrides a uniform parameter; declare the parameter varying to use it",
                         false);
            continue;
        }
        if (d.comps != s.comps()) continue;
        vm::Group::PrimvarValue v;
        v.param = int(pi);
        v.comps = d.comps;
        v.data = d.data.data();
        v.present = d.present.data();
        g.primvars.push_back(v);
    }
    for (size_t c0 = start; c0 < end; c0 += size_t(runWidth_)) {
        const size_t c1 = std::min(end, c0 + size_t(runWidth_));
        g.points = order_.data() + c0;
        g.n = int(c1 - c0);
        try {
            if (inst.stopped) throw vm::RunError{};
            machine_.runSurface(sv, inst, g);
        } catch (const vm::RunError& e) {
            // Once stopped, a shader is not run again in this render.
            if (!inst.stopped.exchange(true))
                S.reportOnce("run:" + inst.name, e.message + (out ? "; using the default surface there" : "; not displaced there"), true);
            if (out) fallbackIdx_.insert(fallbackIdx_.end(), g.points, g.points + g.n);
            continue;
        }
        if (displaced) {
            for (slo::Global gl : {slo::Global::P, slo::Global::N}) {
                if (!machine_.readGlobal(gl, tmp_)) continue;
                Vec3Array& dst = gl == slo::Global::P ? displaced->P : displaced->N;
                for (int i = 0; i < g.n; ++i) {
                    V3f v(tmp_[size_t(i)], tmp_[size_t(g.n) + size_t(i)], tmp_[2 * size_t(g.n) + size_t(i)]);
                    if (!finite(v)) continue;
                    if (gl == slo::Global::N) v = normalizedOr(v, displaced->N.get(g.points[i]));
                    dst.set(g.points[i], v);
                    if (gl == slo::Global::P) {
                        const V3f eye = b.P.get(g.points[i]) - b.I.get(g.points[i]);
                        displaced->I.set(g.points[i], v - eye);
                    }
                }
            }
            continue;
        }
        if (machine_.sawNaN())
            S.reportOnce("nan:" + inst.name, "shader \"" + inst.name + "\" produced NaN in Ci; those samples are black", false);
        // Ci and Oi back into the batch order.
        for (slo::Global gl : {slo::Global::Ci, slo::Global::Oi}) {
            Vec3Array& dst = gl == slo::Global::Ci ? out->Ci : out->Oi;
            if (!machine_.readGlobal(gl, tmp_)) {
                for (int i = 0; i < g.n; ++i) {
                    const uint32_t bi = g.points[i];
                    if (gl == slo::Global::Ci) dst.set(bi, V3f(0, 0, 0));
                    else dst.set(bi, b.Os.get(bi));
                }
                continue;
            }
            const size_t stride = tmp_.size() / 3;
            for (int i = 0; i < g.n; ++i) {
                const uint32_t bi = g.points[i];
                V3f v(tmp_[size_t(i)], tmp_[stride + size_t(i)], tmp_[2 * stride + size_t(i)]);
                for (int c = 0; c < 3; ++c)
                    if (std::isnan(v[c])) v[c] = 0;
                dst.set(bi, v);
            }
        }
        // Output parameters feed AOVs of the same name.
        for (const slo::Param& prm : prog.module.params) {
            const slo::Symbol& s = prog.module.symbols[prm.symbol];
            if (!s.output || s.type == slo::Type::String) continue;
            const int comps = machine_.readOutput(s.name, tmp_);
            if (!comps) continue;
            ShadingOutputs::Aov& aov = out->aovs[s.name];
            if (aov.data.size() != n * size_t(comps)) aov.components = comps, aov.data.assign(n * size_t(comps), 0.f);
            for (int i = 0; i < g.n; ++i)
                for (int c = 0; c < comps; ++c)
                    aov.data[size_t(g.points[i]) * size_t(comps) + size_t(c)] = tmp_[size_t(i) * size_t(comps) + size_t(c)];
        }
    }
}

void SlShading::shade(const ShadingContext& ctx, const ShadingBatch& b0, ShadingOutputs& out) {
    SlScene& S = *shared_;
    const size_t n = b0.count;
    out.resize(n);
    // Points with a default surface: all of them is the common case of old scenes.
    bool anySl = false, anyDisp = false;
    for (size_t i = 0; i < n; ++i) {
        anySl |= S.surfaces[b0.attributes[i]] != nullptr;
        anyDisp |= S.displacements[b0.attributes[i]] != nullptr;
    }
    if (!anySl && !anyDisp) {
        fallback_.shade(ctx, b0, out);
        return;
    }
    vm::Services sv = S.services;
    sv.tracer = ctx.tracer;
    sv.rayDepth = ctx.rayDepth;
    sv.maxRayDepth = S.scene.options.traceMaxDepth;
    primvarCache_.clear();
    // Groups: same attributes (shader binding), same instance, and the same mesh when
    // a shader uses "object" space, so that every space is uniform over a run.
    // Each point gets a key: attributes, then the instance and mesh numbered in order
    // of first appearance in the batch (deterministic), then its index.
    sortKeys_.resize(n);
    slots_.clear();
    auto slotOf = [&](const void* p) {
        for (size_t k = 0; k < slots_.size(); ++k)
            if (slots_[k] == p) return uint64_t(k);
        slots_.push_back(p);
        return uint64_t(slots_.size() - 1);
    };
    const void* lastInst = nullptr;
    const void* lastMesh = nullptr;
    uint64_t lastInstSlot = slotOf(nullptr), lastMeshSlot = lastInstSlot;
    for (size_t i = 0; i < n; ++i) {
        const uint32_t a = b0.attributes[i];
        const bool obj = (S.surfaces[a] && S.surfaces[a]->program->usesObjectSpace) ||
                         (S.displacements[a] && S.displacements[a]->program->usesObjectSpace);
        const void* inst = b0.where[i].instance;
        const void* mesh = obj ? b0.where[i].mesh : nullptr;
        if (inst != lastInst) lastInst = inst, lastInstSlot = slotOf(inst);
        if (mesh != lastMesh) lastMesh = mesh, lastMeshSlot = slotOf(mesh);
        const uint64_t group = (uint64_t(a) << 24) | (std::min<uint64_t>(lastInstSlot, 4095) << 12) | std::min<uint64_t>(lastMeshSlot, 4095);
        sortKeys_[i] = (group << 20) | i;  // batches stay far below 2^20 points
    }
    if (!std::is_sorted(sortKeys_.begin(), sortKeys_.end())) std::sort(sortKeys_.begin(), sortKeys_.end());
    order_.resize(n);
    groupStarts_.clear();
    for (size_t k = 0; k < n; ++k) {
        order_[k] = uint32_t(sortKeys_[k] & 0xfffff);
        if (k == 0 || (sortKeys_[k] >> 20) != (sortKeys_[k - 1] >> 20)) groupStarts_.push_back(k);
    }
    groupStarts_.push_back(n);

    // Displacement first: it moves P (for shading only: the tracer keeps the
    // geometry) and changes N; surfaces then shade the displaced points.
    const ShadingBatch* B = &b0;
    if (anyDisp) {
        disp_ = b0;
        for (size_t gi = 0; gi + 1 < groupStarts_.size(); ++gi) {
            const size_t start = groupStarts_[gi], end = groupStarts_[gi + 1];
            const auto& inst = S.displacements[b0.attributes[order_[start]]];
            if (!inst) continue;
            runGroup(sv, *inst, b0, start, end, nullptr, &disp_);
        }
        B = &disp_;
    }
    const ShadingBatch& b = *B;
    fallbackIdx_.clear();
    for (size_t gi = 0; gi + 1 < groupStarts_.size(); ++gi) {
        const size_t start = groupStarts_[gi], end = groupStarts_[gi + 1];
        const auto& inst = S.surfaces[b.attributes[order_[start]]];
        if (!inst) {
            fallbackIdx_.insert(fallbackIdx_.end(), order_.begin() + long(start), order_.begin() + long(end));
            continue;
        }
        runGroup(sv, *inst, b, start, end, &out, nullptr);
    }
    if (fallbackIdx_.empty()) return;
    // The rest: the default surface on a compact copy.
    const size_t m = fallbackIdx_.size();
    sub_.resize(m);
    for (size_t k = 0; k < m; ++k) {
        const uint32_t i = fallbackIdx_[k];
        const ShadingBatch& b = anyDisp ? disp_ : b0;
        for (auto [dst, src] : {std::pair<Vec3Array*, const Vec3Array*>{&sub_.P, &b.P}, {&sub_.N, &b.N}, {&sub_.Ng, &b.Ng}, {&sub_.I, &b.I},
                                {&sub_.dPdu, &b.dPdu}, {&sub_.dPdv, &b.dPdv}, {&sub_.dPdx, &b.dPdx}, {&sub_.dPdy, &b.dPdy},
                                {&sub_.Cs, &b.Cs}, {&sub_.Os, &b.Os}})
            dst->set(k, src->get(i));
        sub_.u[k] = b.u[i], sub_.v[k] = b.v[i], sub_.s[k] = b.s[i], sub_.t[k] = b.t[i];
        sub_.depth[k] = b.depth[i], sub_.objectId[k] = b.objectId[i], sub_.attributes[k] = b.attributes[i];
        sub_.where[k] = b.where[i];
    }
    subOut_.aovs.clear();
    fallback_.shade(ctx, sub_, subOut_);
    for (size_t k = 0; k < m; ++k) {
        out.Ci.set(fallbackIdx_[k], subOut_.Ci.get(k));
        out.Oi.set(fallbackIdx_[k], subOut_.Oi.get(k));
    }
}

void refreshTextures() {
    // Only files whose modification time changed since they were opened (and
    // nothing to do if no texture was ever read).
    if (output::oiioBackendLoaded()) output::oiioBackend().refreshTextures();
}

}  // namespace inkray::shading

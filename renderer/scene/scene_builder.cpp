#include "scene/scene_builder.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "scene/blobby.h"
#include "scene/mesh_io.h"
#include "scene/nurbs.h"
#include "scene/subdiv.h"
#include "scene/tessellate.h"
#include "util/confinement.h"
#include "util/diagnostics.h"

namespace inkray::scene {

namespace fs = std::filesystem;
using rib::Param;
using rib::ParamList;

namespace {

M44d fromRib(const rib::Matrix16& m) {
    M44d r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r[i][j] = m[size_t(i * 4 + j)];
    return r;
}

std::string dirOf(const std::string& file) {
    if (file.empty() || file == "<stdin>" || file[0] == '<') return fs::current_path().string();
    fs::path p = fs::absolute(fs::path(file)).parent_path();
    return p.string();
}

std::string canonical(const std::string& p) { return canonicalPath(p); }

}  // namespace

SceneBuilder::SceneBuilder(FrameSink sink, BuilderOptions options)
    : sink_(std::move(sink)), options_(std::move(options)), diag_(options_.diagnostics ? *options_.diagnostics : ownDiag_) {
    stack_.emplace_back();
    // The command line's folders, the project's shader library and the folders of
    // $INKRAY_SHADERPATH (the user's own setting) may be read; the scene's folder
    // is added when the scene is known. Outputs go below the current folder or
    // into an allowed one.
    for (auto& r : options_.extraRoots) addRoot(roots_, r), addRoot(writeRoots_, r);
    // $INKRAY_ALLOW_PATH: the same as --allow-path for every folder it lists.
    if (const char* env = std::getenv("INKRAY_ALLOW_PATH"))
        for (const std::string& d : splitPathList(env)) addRoot(roots_, d), addRoot(writeRoots_, d);
#ifdef INKRAY_SHADER_DIR
    addRoot(roots_, INKRAY_SHADER_DIR);
#endif
    if (const char* env = std::getenv("INKRAY_SHADERPATH"))
        for (const std::string& d : splitPathList(env)) addRoot(roots_, d);
    std::error_code ec;
    addRoot(writeRoots_, fs::current_path(ec).string());
}

void SceneBuilder::addRoot(std::vector<std::string>& list, const std::string& dir) {
    const std::string c = canonical(dir);
    if (std::find(list.begin(), list.end(), c) == list.end()) list.push_back(c);
}

bool SceneBuilder::readable(const std::string& canon) const {
    return std::any_of(roots_.begin(), roots_.end(), [&](const std::string& r) { return isUnderRoot(canon, r); });
}

void SceneBuilder::parseFile(const std::string& path) {
    std::string shown = path == "-" ? "<stdin>" : path;
    topDir_ = path == "-" ? fs::current_path().string() : dirOf(path);
    addRoot(roots_, topDir_);
    scene_.options.sceneFile = shown;
    if (path != "-") includeStack_.push_back(canonical(fs::absolute(path).string())), inputFiles_.insert(includeStack_.back());
    rib::Parser parser(*this, decls_);
    parser.setDiagnostics(&diag_);
    parser.setFrameControl(options_.frames);
    parser.parseFile(path);
}

void SceneBuilder::parseString(const std::string& text, const std::string& name) {
    topDir_ = fs::current_path().string();
    addRoot(roots_, topDir_);
    scene_.options.sceneFile = name;
    rib::Parser parser(*this, decls_);
    parser.setDiagnostics(&diag_);
    parser.setFrameControl(options_.frames);
    parser.parseString(text, name);
}

bool SceneBuilder::skipMotionSample(const Loc&) {
    if (motionDepth_ == 0) return false;
    return motionSample_++ > 0;  // only the first sample of a motion block is used
}

void SceneBuilder::requireWorld(const Loc& loc, const char* request) {
    if (!inWorld_) sceneError(loc, std::string(request) + " outside WorldBegin/WorldEnd");
}

// ---------------------------------------------------------------- options

std::vector<std::string> SceneBuilder::searchPath(const std::string& kind) const {
    auto it = searchPaths_.find(kind);
    return it == searchPaths_.end() ? std::vector<std::string>() : splitPathList(it->second);
}

void SceneBuilder::option(const Loc& loc, const std::string& name, const ParamList& p) {
    Options& o = scene_.options;
    if (name == "searchpath") {
        for (const Param& q : p.params) {
            if (!q.isStringType() || q.strings.empty()) continue;
            // Entries are separated by ':'; relative ones are relative to this file,
            // '&' is the previous value and '@' the default (empty).
            std::string joined;
            std::string baseDir = dirOf(loc.fileName());
            std::string value = q.strings[0];
            size_t start = 0;
            while (start <= value.size()) {
                size_t e = value.find(':', start);
                if (e == std::string::npos) e = value.size();
                std::string entry = value.substr(start, e - start);
                start = e + 1;
                if (entry.empty() || entry == "@") continue;
                if (entry == "&") {
                    auto prev = searchPaths_.find(q.name);
                    if (prev != searchPaths_.end() && !prev->second.empty())
                        joined += (joined.empty() ? "" : ":") + prev->second;
                    continue;
                }
                fs::path ep(entry);
                if (ep.is_relative()) ep = fs::path(baseDir) / ep;
                std::string c = canonical(ep.string());
                // A scene's search path may only point inside what it may read: it
                // cannot make a folder readable (docs/cli.md).
                if (!readable(c)) {
                    diag_.warning(q.loc, "Option \"searchpath\" \"" + q.name + "\": '" + entry +
                                             "' is outside the folders this scene may read (its own folder, the "
                                             "shader library and --allow-path folders), ignored; " +
                                             kRootsAdvice);
                    continue;
                }
                joined += (joined.empty() ? "" : ":") + c;
            }
            searchPaths_[q.name] = joined;
            if (q.name == "shader") o.shaderPath = searchPath("shader");
            if (q.name == "texture") o.texturePath = searchPath("texture");
        }
        return;
    }
    if (name == "inkray" || name == "render" || name == "limits") {
        // A number, or an error at the parameter when it was given none (an inline
        // "string tessellation" has no numbers to read).
        auto number = [&](const char* n, int& v) {
            const Param* q = p.find(n);
            if (!q) return false;
            if (q->ints.empty() && q->floats.empty())
                sceneError(q->loc, "Option \"" + name + "\" \"" + n + "\" needs a number");
            v = p.getInt(n, v);
            return true;
        };
        int n = 0;
        if (number("seed", n)) o.seed = uint64_t(n);
        if (number("tessellation", n = o.tessellation)) o.tessellation = std::clamp(n, 0, 4096);
        if (number("maxtessellation", n = o.maxTessellation)) o.maxTessellation = std::clamp(n, 8, 4096);
        if (number("shaderoptimize", n = 0)) o.shaderOptimize = n > 0 ? 2 : 0;
        if (number("subdivlevel", n = o.subdivLevel)) o.subdivLevel = std::clamp(n, 1, 6);
        if (const Param* q = p.find("ribmegabytes"); q && number("ribmegabytes", n = 0)) {
            if (n < 1 || n > (1 << 20))
                sceneError(q->loc, "Option \"" + name + "\" \"ribmegabytes\": " + std::to_string(n) +
                                       " is out of range [1, 1048576]");
            maxRibBytes_ = uint64_t(n) << 20;
        }
        if (const Param* q = p.find("frameseconds")) {
            const float secs = p.getFloat("frameseconds", -1);
            if (!(secs >= 0 && secs <= 1e7f)) {
                char buf[32];
                std::snprintf(buf, sizeof buf, "%g", double(secs));
                sceneError(q->loc, "Option \"" + name + "\" \"frameseconds\": " + buf +
                                       " is out of range [0, 1e7] (0: no limit)");
            }
            o.frameSeconds = secs;
        }
        if (const Param* q = p.find("megatriangles"); q && number("megatriangles", n = 0)) {
            if (n < 1 || n > 100000)
                sceneError(q->loc, "Option \"" + name + "\" \"megatriangles\": " + std::to_string(n) +
                                       " is out of range [1, 100000]");
            maxTriangles_ = uint64_t(n) * 1000000;
        }
        if (const Param* q = p.find("background"); q && q->floats.size() >= 3)
            o.background = V3f(q->floats[0], q->floats[1], q->floats[2]);
        return;
    }
    if (name == "penink") {
        PeninkOptions& pk = o.penink;
        auto num = [&](const char* n, float& v) { v = p.getFloat(n, v); };
        float composite = pk.composite ? 1 : 0;
        num("composite", composite);
        pk.composite = composite != 0;
        num("facingthreshold", pk.facingThreshold);
        num("depththreshold", pk.depthThreshold);
        num("objectthreshold", pk.objectThreshold);
        num("outlinewidth", pk.outlineWidth);
        num("outlinesoftness", pk.outlineSoftness);
        num("outlinestrength", pk.outlineStrength);
        num("papergrain", pk.paperGrain);
        // The crease angle and the hatching shaders' level of detail: a bad value is an
        // error, not a silent clamp.
        auto setting = [&](const char* n, float& v, float lo, float hi) {
            const Param* q = p.find(n);
            if (!q) return;
            float x = v;
            num(n, x);
            if (!(x >= lo && x <= hi)) {
                char buf[96];
                std::snprintf(buf, sizeof buf, "\": %g is out of range [%g, %g]", double(x), double(lo), double(hi));
                sceneError(q->loc, std::string("Option \"penink\" \"") + n + buf);
            }
            v = x;
        };
        setting("creaseangle", pk.creaseAngle, 0, 180);
        setting("autolod", pk.autoLod, 0, 1);
        setting("pixelspacing", pk.pixelSpacing, 1, 1000);
        setting("minwidth", pk.minWidth, 0, 100);
        setting("maxwidth", pk.maxWidth, 0.1f, 100);
        setting("maxcoverage", pk.maxCoverage, 0, 1);
        setting("filterscale", pk.filterScale, 0.01f, 16);
        pk.outlineWidth = std::clamp(pk.outlineWidth, 0.f, 64.f);
        pk.outlineSoftness = std::clamp(pk.outlineSoftness, 0.f, 16.f);
        pk.paperColor = p.getVec3("papercolor", pk.paperColor);
        pk.penColor = p.getVec3("pencolor", pk.penColor);
        pk.paperTexture = p.getString("papertexture", pk.paperTexture);
        if (!pk.paperTexture.empty() && fs::path(pk.paperTexture).is_relative())
            pk.paperTexture = (fs::path(dirOf(loc.fileName())) / pk.paperTexture).string();
        if (!pk.paperTexture.empty() && !readable(canonical(pk.paperTexture))) {
            diag_.warning(loc, "Option \"penink\" \"papertexture\": '" + p.getString("papertexture", "") +
                                   "' is outside the folders this scene may read, plain paper; " + kRootsAdvice);
            pk.paperTexture.clear();
        }
        return;
    }
    if (name == "strokes") {
        StrokeOptions& so = o.strokes;
        so.background = p.getVec3("background", so.background);
        if (const Param* q = p.find("composite")) {
            const std::string c = q->strings.empty() ? "" : q->strings[0];
            if (c == "over") so.composite = StrokeComposite::Over;
            else if (c == "multiply") so.composite = StrokeComposite::Multiply;
            else if (c == "replace") so.composite = StrokeComposite::Replace;
            else sceneError(q->loc, "Option \"strokes\" \"composite\": expected \"over\", \"multiply\" or \"replace\"");
        }
        const std::string cache = p.getString("cache", so.cacheDir);
        PathRoots writable;
        writable.dirs = writeRoots_;
        if (const std::string why = cache.empty() ? "" : whyWriteRefused(cache, writable); !why.empty())
            diag_.warning(loc, "Option \"strokes\" \"cache\": '" + cache + "' " + why +
                                   ", so the default cache folder is used; " + kRootsAdvice);
        else
            so.cacheDir = cache;
        return;
    }
    if (name == "trace") {
        if (p.find("maxdepth")) o.traceMaxDepth = std::clamp(p.getInt("maxdepth", 2), 0, 16);
        return;
    }
    if (name == "statistics" || name == "hider" || name == "bucket" || name == "user" ||
        name == "shadow" || name == "texture")
        return;  // accepted; nothing to set (docs/rib.md)
    diag_.warning(loc, "Option \"" + name + "\" is not known; ignored");
}

void SceneBuilder::frameBegin(const Loc&, int frame) {
    // RISpec: a frame saves the options and the graphics state (the camera
    // transformation of one frame must not carry into the next).
    frameSaved_.push_back({scene_.options, scene_.camera});
    frameStackDepth_.push_back(stack_.size());
    framePendingLights_.push_back(pendingLights_.size());
    stack_.push_back(gs());
    scene_.options.frame = frame;
    scene_.options.numbered = true;
    frameOpen_ = true;
}

void SceneBuilder::frameEnd(const Loc&) {
    if (!frameSaved_.empty()) {
        scene_.options = frameSaved_.back().first;
        scene_.camera = frameSaved_.back().second;
        frameSaved_.pop_back();
    }
    if (!frameStackDepth_.empty()) {
        // Whatever the frame left open is closed with it.
        if (stack_.size() > frameStackDepth_.back()) stack_.resize(frameStackDepth_.back());
        frameStackDepth_.pop_back();
    }
    if (!framePendingLights_.empty()) {
        // Lights declared before the world of this frame end with it.
        pendingLights_.resize(std::min(pendingLights_.size(), framePendingLights_.back()));
        framePendingLights_.pop_back();
    }
    frameOpen_ = !frameSaved_.empty();
}

void SceneBuilder::format(const Loc& loc, int x, int y, float a) {
    // RenderMan reads a negative resolution or pixel aspect ratio as "the default"
    // (public scenes write Format 380 380 -1): 640 x 480 and square pixels.
    if (a == 0 || !std::isfinite(a)) sceneError(loc, "Format: pixel aspect ratio must be positive (negative for the default, 1)");
    if (x < 0 || y < 0 || a < 0) {
        std::string what;
        if (x < 0) x = 640, what += "x resolution 640";
        if (y < 0) y = 480, what += std::string(what.empty() ? "" : ", ") + "y resolution 480";
        if (a < 0) a = 1, what += std::string(what.empty() ? "" : ", ") + "pixel aspect ratio 1";
        diag_.warning(loc, "Format: a negative value means the default: " + what);
    }
    scene_.options.xres = x;
    scene_.options.yres = y;
    scene_.options.pixelAspect = a;
}
void SceneBuilder::frameAspectRatio(const Loc& loc, float a) {
    if (!(a > 0)) sceneError(loc, "FrameAspectRatio: must be positive");
    scene_.options.frameAspect = a;
}
void SceneBuilder::screenWindow(const Loc& loc, float l, float r, float b, float t) {
    if (l == r || b == t) sceneError(loc, "ScreenWindow: the window is empty");
    Camera& c = scene_.camera;
    c.screenWindowSet = true;
    c.screenWindow[0] = l, c.screenWindow[1] = r, c.screenWindow[2] = b, c.screenWindow[3] = t;
}
void SceneBuilder::cropWindow(const Loc& loc, float x0, float x1, float y0, float y1) {
    x0 = std::clamp(x0, 0.f, 1.f), x1 = std::clamp(x1, 0.f, 1.f);
    y0 = std::clamp(y0, 0.f, 1.f), y1 = std::clamp(y1, 0.f, 1.f);
    if (!(x0 < x1) || !(y0 < y1)) sceneError(loc, "CropWindow: the window is empty");
    float* c = scene_.options.crop;
    c[0] = x0, c[1] = x1, c[2] = y0, c[3] = y1;
}
void SceneBuilder::clipping(const Loc& loc, float n, float f) {
    if (!(n > 0) || !(f > n)) sceneError(loc, "Clipping: need 0 < near < far");
    scene_.camera.nearClip = n;
    scene_.camera.farClip = f;
}
void SceneBuilder::projection(const Loc& loc, const std::string& name, const ParamList& p) {
    Camera& c = scene_.camera;
    if (name == "perspective") {
        c.projection = ProjectionType::Perspective;
        c.fov = p.getFloat("fov", 90);
        if (!(c.fov > 0 && c.fov < 180)) sceneError(loc, "Projection: fov must be between 0 and 180 degrees");
    } else if (name == "orthographic") {
        c.projection = ProjectionType::Orthographic;
    } else {
        sceneError(loc, "Projection: unknown projection '" + name + "' (perspective, orthographic)");
    }
    // The RenderMan spec resets the current transformation after Projection.
    gs().ctm.makeIdentity();
}
void SceneBuilder::pixelSamples(const Loc& loc, float x, float y) {
    if (!(x >= 1 && y >= 1 && x <= 64 && y <= 64)) sceneError(loc, "PixelSamples: need 1 to 64 samples in x and y");
    scene_.options.xsamples = std::floor(x);
    scene_.options.ysamples = std::floor(y);
}
void SceneBuilder::pixelVariance(const Loc& loc, float variance) {
    if (!(variance >= 0) || !std::isfinite(variance))
        sceneError(loc, "PixelVariance: the variance must be a number >= 0 (0: no adaptive sampling)");
    scene_.options.pixelVariance = variance;
}
void SceneBuilder::pixelFilter(const Loc& loc, const std::string& name, float x, float y) {
    static const char* known[] = {"box", "triangle", "gaussian", "catmull-rom", "mitchell", "sinc"};
    bool ok = false;
    for (const char* k : known) ok |= name == k;
    if (!ok) sceneError(loc, "PixelFilter: unknown filter '" + name + "' (box, triangle, gaussian, catmull-rom, mitchell, sinc)");
    if (!(x > 0 && y > 0 && x <= 16 && y <= 16)) sceneError(loc, "PixelFilter: widths must be in (0, 16]");
    scene_.options.filter = name;
    scene_.options.filterWidth[0] = x;
    scene_.options.filterWidth[1] = y;
}
void SceneBuilder::exposure(const Loc& loc, float gain, float gamma) {
    if (!(gamma > 0)) sceneError(loc, "Exposure: gamma must be positive");
    scene_.options.gain = gain;
    scene_.options.gamma = gamma;
}
void SceneBuilder::quantize(const Loc&, const std::string&, int, int, int, float) {
    // Accepted: 8-bit outputs are quantized after the OCIO display transform (docs/rib.md).
}
void SceneBuilder::display(const Loc& loc, const std::string& name, const std::string& type, const std::string& mode,
                           const ParamList& p) {
    Display d{name, type, mode, p, loc};
    if (!name.empty() && name[0] == '+') {
        d.name = name.substr(1);
    } else {
        scene_.options.displays.clear();  // a Display without '+' replaces the list
    }
    if (d.name.empty()) sceneError(loc, "Display: empty file name");
    scene_.options.displays.push_back(d);
}
void SceneBuilder::displayChannel(const Loc& loc, const std::string& channel, const ParamList& p) {
    std::string n;
    auto d = rib::parseDeclaration(channel, &n);
    if (!d || n.empty()) sceneError(loc, "DisplayChannel: malformed channel declaration \"" + channel + "\"");
    scene_.options.channels.push_back({n, *d, p, loc});
}
void SceneBuilder::hider(const Loc& loc, const std::string& type, const ParamList& p) {
    if (type != "hidden" && type != "raytrace")
        diag_.warning(loc, "Hider \"" + type + "\": inkray always ray traces; treated as \"raytrace\"");
    // An empty value leaves the default (-1: jitter unless one sample).
    if (const float j = p.getFloat("jitter", NAN); !std::isnan(j)) scene_.options.jitter = j != 0 ? 1 : 0;
    if (const float m = p.getFloat("minsamples", NAN); !std::isnan(m)) {
        if (!(m >= 1 && m <= 4096 && m == std::floor(m)))
            sceneError(loc, "Hider: \"minsamples\" must be a whole number from 1 to 4096");
        scene_.options.minSamples = int(m);
    }
    if (const float k = p.getFloat("footprintsamples", NAN); !std::isnan(k)) {
        if (!(k >= 0 && k <= 16 && k == std::floor(k)))
            sceneError(loc, "Hider: \"footprintsamples\" must be a whole number from 0 to 16");
        scene_.options.footprintSamples = int(k);
    }
    if (const float t = p.getFloat("footprintdepth", NAN); !std::isnan(t)) {
        if (!(t > 0 && std::isfinite(t))) sceneError(loc, "Hider: \"footprintdepth\" must be a positive number");
        scene_.options.footprintDepth = t;
    }
    if (const float e = p.getFloat("samplesshade", NAN); !std::isnan(e)) {
        if (e != 0 && e != 1) sceneError(loc, "Hider: \"samplesshade\" must be 0 or 1");
        scene_.options.everySampleShaded = e == 1;
    }
}
void SceneBuilder::shadingRate(const Loc&, float rate) {
    mutAttrs().shadingRate = rate;
    mutAttrs().shadingRateGiven = true;
}
void SceneBuilder::depthOfField(const Loc& loc, float fstop, float, float) {
    if (std::isfinite(fstop)) diag_.warning(loc, "DepthOfField: depth of field is not rendered; pinhole camera used");
}
void SceneBuilder::imager(const Loc& loc, const std::string& name, const ParamList& p) {
    if (name == "background") {
        // The standard background imager: its colour fills where nothing is hit.
        const Param* q = p.find("background");
        if (!q) q = p.find("color");
        if (q && q->floats.size() >= 3) scene_.options.background = V3f(q->floats[0], q->floats[1], q->floats[2]);
        else if (q) diag_.warning(q->loc, "Imager \"background\": the colour needs three values; ignored");
        return;
    }
    if (name != "null" && !name.empty()) diag_.warning(loc, "Imager \"" + name + "\": imager shaders do not run; ignored");
}
void SceneBuilder::matte(const Loc& loc, bool on) {
    if (on) diag_.warning(loc, "Matte: matte objects are not supported yet; rendered as ordinary surfaces");
}

// ---------------------------------------------------------------- world and attributes

void SceneBuilder::worldBegin(const Loc& loc) {
    if (inWorld_) sceneError(loc, "WorldBegin inside a world block");
    inWorld_ = true;
    worldSeen_ = true;
    scene_.camera.worldToCamera = gs().ctm;
    scene_.coordinateSystems["camera"] = gs().ctm.inverse();
    scene_.coordinateSystems["world"] = M44d();
    gs().ctm.makeIdentity();
    const M44d cameraToWorld = scene_.camera.worldToCamera.inverse();
    for (const PendingLight& l : pendingLights_) addLight(l.loc, l.name, l.handle, l.params, l.toCamera * cameraToWorld);
}

void SceneBuilder::resetFrameState() {
    Options o = scene_.options;
    Camera c = scene_.camera;
    scene_ = SceneDesc();
    scene_.options = o;
    scene_.camera = c;
    frameTriangles_ = 0;
    lightHandles_.clear();
    objectHandles_.clear();
    objectIds_.clear();
    storedVersion_ = 0;
    mutAttrs().lights.clear();
}

void SceneBuilder::worldEnd(const Loc& loc) {
    if (!inWorld_) sceneError(loc, "WorldEnd without WorldBegin");
    inWorld_ = false;
    ++framesEmitted_;
    SceneDesc frame = scene_;
    frame.inputFiles.assign(inputFiles_.begin(), inputFiles_.end());
    frame.options.readRoots = roots_;
    frame.options.writeRoots = writeRoots_;
    resetFrameState();
    gs().ctm = frame.camera.worldToCamera;
    sink_(std::move(frame));
}

void SceneBuilder::abandonFrame(const Loc& loc) {
    motionDepth_ = 0, motionSample_ = 0;
    currentMaster_ = -1;
    if (inWorld_) {
        inWorld_ = false;
        Camera camera = scene_.camera;
        resetFrameState();
        gs().ctm = camera.worldToCamera;
    }
    // Also leaves open object definitions and motion blocks behind.
    frameEnd(loc);
}

void SceneBuilder::endOfInput(const Loc& loc) {
    if (!worldSeen_) diag_.warning(loc, "the scene has no WorldBegin/WorldEnd block; nothing is rendered");
}

void SceneBuilder::attributeBegin(const Loc&) { stack_.push_back(gs()); }
void SceneBuilder::attributeEnd(const Loc& loc) {
    if (stack_.size() <= 1) sceneError(loc, "AttributeEnd without matching AttributeBegin");
    stack_.pop_back();
}
void SceneBuilder::transformBegin(const Loc&) { stack_.push_back(gs()); }
void SceneBuilder::transformEnd(const Loc& loc) {
    if (stack_.size() <= 1) sceneError(loc, "TransformEnd without matching TransformBegin");
    GState top = stack_.back();
    stack_.pop_back();
    // TransformEnd restores only the transformation; attributes set inside persist.
    M44d restored = gs().ctm;
    gs() = top;
    gs().ctm = restored;
}

namespace {

// Attribute "strokes": each parameter takes one value (every layer) or one per
// layer; "int layers" sets the count, else the longest parameter does.
// Parameters that hold one curve for all the layers, not a value per layer.
bool wholeAttributeParam(const std::string& name) {
    return name == "axis" || name == "controlpoints" || name == "controlnormals" || name == "roi" ||
           name == "roicurve" || name == "widthbefore" || name == "widthafter" || name == "spacingbefore" ||
           name == "spacingafter" || name == "silhouettebefore" || name == "silhouetteafter" || name == "fluidthresholds";
}

void strokeAttribute(const SourceLoc& loc, const ParamList& p, std::vector<StrokeLayer>& layers, const M44d& ctm) {
    auto perValue = [](const Param& q) {
        using T = rib::ParamType;
        if (wholeAttributeParam(q.name)) return size_t(1);
        const T t = q.decl.type;
        return t == T::Color || t == T::Point || t == T::Vector || t == T::Normal ? q.floats.size() / 3 : q.valueCount();
    };
    size_t n = layers.empty() ? 1 : layers.size();
    bool counted = false;
    if (const Param* q = p.find("layers")) {
        const double v = p.getFloat("layers", -1);
        if (!(v >= 0 && v <= 16) || v != std::floor(v))
            sceneError(q->loc, "Attribute \"strokes\" \"layers\": must be a whole number from 0 to 16");
        n = size_t(v);
        counted = true;
    }
    if (!counted)
        for (const Param& q : p.params) n = std::max(n, perValue(q));
    if (n > 16) sceneError(loc, "Attribute \"strokes\": at most 16 layers");
    if (n == 0) {
        layers.clear();
        return;
    }
    if (layers.empty()) layers.resize(1);
    while (layers.size() < n) layers.push_back(layers.back());
    layers.resize(n);
    const std::string where = "Attribute \"strokes\" \"";
    for (const Param& q : p.params) {
        if (q.name == "layers") continue;
        const size_t k = perValue(q);
        if (k != 1 && k != n)
            sceneError(q.loc, where + q.name + "\": " + std::to_string(k) + " values for " + std::to_string(n) +
                                  " layers (give 1 or " + std::to_string(n) + ")");
        auto number = [&](size_t i, float lo, float hi) {
            const size_t j = k == 1 ? 0 : i;
            if (q.isStringType()) sceneError(q.loc, where + q.name + "\": expected a number, not a string");
            const float v = q.ints.empty() ? q.floats[j] : float(q.ints[j]);
            if (!(v >= lo && v <= hi)) {
                char buf[160];
                std::snprintf(buf, sizeof buf, "\": %g is out of range [%g, %g]", double(v), double(lo), double(hi));
                sceneError(q.loc, where + q.name + buf);
            }
            return v;
        };
        // A layer's vector (a direction: not zero, finite).
        auto direction = [&](size_t i) {
            using T = rib::ParamType;
            if (q.decl.type != T::Vector && q.decl.type != T::Normal && q.decl.type != T::Point)
                sceneError(q.loc, where + q.name + "\": expected a vector (\"vector " + q.name + "\")");
            const size_t j = k == 1 ? 0 : i;
            const V3f v(q.floats[3 * j], q.floats[3 * j + 1], q.floats[3 * j + 2]);
            if (!(v.length2() > 0) || !finite(v))
                sceneError(q.loc, where + q.name + "\": the zero vector has no direction");
            return v;
        };
        auto text = [&](size_t i) -> const std::string& {
            if (!q.isStringType()) sceneError(q.loc, where + q.name + "\": expected a string");
            return q.strings[k == 1 ? 0 : i];
        };
        for (size_t i = 0; i < n; ++i) {
            StrokeLayer& L = layers[i];
            const std::string& nm = q.name;
            if (nm == "lines") {
                const std::string& kind = text(i);
                if (kind == "streamlines") L.lines = StrokeLines::Streamlines;
                else if (kind == "contours") L.lines = StrokeLines::Contours;
                else if (kind == "sections") L.lines = StrokeLines::Sections;
                else if (kind == "contouring") L.lines = StrokeLines::Contouring;
                else if (kind == "curves") L.lines = StrokeLines::Curves;
                else sceneError(q.loc, where + "lines\": unknown kind '" + kind + "' (known: streamlines contours sections contouring curves)");
            } else if (nm == "planes") {
                const std::string& kind = text(i);
                if (kind == "parallel") L.planes = SectionPlanes::Parallel;
                else if (kind == "axis") L.planes = SectionPlanes::Axis;
                else if (kind == "spline") L.planes = SectionPlanes::Spline;
                else if (kind == "skeleton") L.planes = SectionPlanes::Skeleton;
                else sceneError(q.loc, where + "planes\": unknown placement '" + kind + "' (known: parallel axis spline skeleton)");
            } else if (nm == "controlpoints" || nm == "controlnormals") {
                using T = rib::ParamType;
                const bool points = nm == "controlpoints";
                if (points ? q.decl.type != T::Point : (q.decl.type != T::Vector && q.decl.type != T::Normal))
                    sceneError(q.loc, where + nm + "\": expected " + (points ? "points" : "vectors"));
                std::vector<V3f>& out = points ? L.controlPoints : L.controlNormals;
                out.clear();
                for (size_t a = 0; a + 2 < q.floats.size(); a += 3) {
                    const V3f v(q.floats[a], q.floats[a + 1], q.floats[a + 2]);
                    if (!finite(v) || (!points && !(v.length2() > 0)))
                        sceneError(q.loc, where + nm + "\": " + (points ? "a point is not a finite number"
                                                                         : "a zero or non-finite normal"));
                    out.push_back(points ? xformPoint(ctm, v) : normalizedOr(xformNormal(ctm.inverse(), v), v));
                }
            } else if (nm == "between") {
                L.between = int(number(i, 0, 1000));
            } else if (nm == "normal") {
                L.planeNormal = direction(i).normalized();
                L.normalInWorld = false;
            } else if (nm == "normalspace") {
                const std::string& space = text(i);
                if (space == "object") {
                    L.normalInWorld = false;
                } else if (space == "world") {
                    L.normalInWorld = true;
                } else if (space == "shader" || space == "current") {
                    // The space current at this attribute, fixed in the world from now on.
                    L.planeNormal = normalizedOr(xformNormal(ctm.inverse(), L.planeNormal), L.planeNormal);
                    L.normalInWorld = true;
                } else {
                    sceneError(q.loc, where + "normalspace\": unknown space '" + space + "' (known: object world shader)");
                }
            } else if (nm == "axis") {
                using T = rib::ParamType;
                if (q.decl.type != T::Point) sceneError(q.loc, where + "axis\": expected points (\"point axis\")");
                if (q.floats.size() < 6)
                    sceneError(q.loc, where + "axis\": an axis curve needs at least 2 points, got " +
                                          std::to_string(q.floats.size() / 3));
                L.axis.clear();
                for (size_t a = 0; a + 2 < q.floats.size(); a += 3)
                    L.axis.push_back(xformPoint(ctm, V3f(q.floats[a], q.floats[a + 1], q.floats[a + 2])));
                for (size_t a = 0; a < L.axis.size(); ++a)
                    if (!finite(L.axis[a])) sceneError(q.loc, where + "axis\": a point is not a finite number");
                float length = 0;
                for (size_t a = 1; a < L.axis.size(); ++a) length += (L.axis[a] - L.axis[a - 1]).length();
                if (!(length > 0)) sceneError(q.loc, where + "axis\": the curve has no length");
            } else if (nm == "axissmoothing") {
                L.axisSmoothing = int(number(i, 0, 8));
            } else if (nm == "keepnear") {
                L.keepNear = number(i, 0, 1000);
            } else if (nm == "minbranch") {
                L.minBranch = number(i, 0, 1);
            } else if (nm == "roi") {
                if (q.isStringType() || q.floats.size() % 2 != 0 || q.floats.empty())
                    sceneError(q.loc, where + "roi\": expected pairs of numbers (start and end along the axis, 0..1)");
                auto& rois = L.contouring.rois;
                rois.clear();
                for (size_t a = 0; a + 1 < q.floats.size(); a += 2) {
                    const float lo = q.floats[a], hi = q.floats[a + 1];
                    char buf[200];
                    if (!(lo >= 0 && hi <= 1 && lo < hi)) {
                        std::snprintf(buf, sizeof buf, "\": [%g, %g] is not a range inside the axis (0 <= start < end <= 1)",
                                      double(lo), double(hi));
                        sceneError(q.loc, where + "roi" + buf);
                    }
                    if (!rois.empty() && lo < rois.back().second) {
                        std::snprintf(buf, sizeof buf, "\": [%g, %g] overlaps the one before (give them in order, apart)",
                                      double(lo), double(hi));
                        sceneError(q.loc, where + "roi" + buf);
                    }
                    rois.push_back({lo, hi});
                }
            } else if (nm == "roicurve") {
                if (q.decl.type != rib::ParamType::Point) sceneError(q.loc, where + "roicurve\": expected points (\"point roicurve\")");
                if (q.floats.size() < 9)
                    sceneError(q.loc, where + "roicurve\": a closed curve needs at least 3 points, got " +
                                          std::to_string(q.floats.size() / 3));
                L.contouring.roiCurve.clear();
                for (size_t a = 0; a + 2 < q.floats.size(); a += 3) {
                    const V3f v(q.floats[a], q.floats[a + 1], q.floats[a + 2]);
                    if (!finite(v)) sceneError(q.loc, where + "roicurve\": a point is not a finite number");
                    L.contouring.roiCurve.push_back(xformPoint(ctm, v));
                }
            } else if (nm == "widthbefore" || nm == "widthafter" || nm == "spacingbefore" || nm == "spacingafter" ||
                       nm == "silhouettebefore" || nm == "silhouetteafter") {
                if (q.isStringType() || q.floats.size() % 2 != 0 || q.floats.size() < 4)
                    sceneError(q.loc, where + nm + "\": expected a function curve: 2 or more (x, y) pairs");
                for (size_t a = 0; a + 1 < q.floats.size(); a += 2) {
                    const float x = q.floats[a], y = q.floats[a + 1];
                    if (!(x >= 0 && x <= 1) || !(y >= 0 && y < 1e6f))
                        sceneError(q.loc, where + nm + "\": x must be in [0, 1] and y a number >= 0");
                    if (a > 0 && !(x > q.floats[a - 2]))
                        sceneError(q.loc, where + nm + "\": the function curve is not monotone in its parameter "
                                                       "(each x must be larger than the one before)");
                }
                ContouringRules& c = L.contouring;
                std::vector<float>& out = nm == "widthbefore"     ? c.widthBefore
                                          : nm == "widthafter"    ? c.widthAfter
                                          : nm == "spacingbefore" ? c.spacingBefore
                                          : nm == "spacingafter"  ? c.spacingAfter
                                          : nm == "silhouettebefore" ? c.silhouetteBefore
                                                                     : c.silhouetteAfter;
                out.assign(q.floats.begin(), q.floats.end());
            } else if (nm == "roiscale") {
                L.contouring.scale = number(i, 1, 100);
            } else if (nm == "horizonwidth") {
                L.contouring.horizonWidth = number(i, 0, 100);
            } else if (nm == "horizonspacing") {
                L.contouring.horizonSpacing = number(i, 0.1f, 100);
            } else if (nm == "silhouette") {
                L.contouring.silhouette = number(i, 0, 100);
            } else if (nm == "jitter") {
                L.contouring.jitter = number(i, 0, 0.5f);
            } else if (nm == "tone") {
                L.toneSource = text(i);
            } else if (nm == "halo") {
                L.halo = number(i, 0, 100);
            } else if (nm == "silhouettes") L.silhouettes = number(i, 0, 1) != 0;
            else if (nm == "creases") L.creases = number(i, 0, 1) != 0;
            else if (nm == "borders") L.borders = number(i, 0, 1) != 0;
            else if (nm == "creaseangle") L.creaseAngle = number(i, 0, 180);
            else if (nm == "field") {
                L.field = text(i);
                if (L.field != "curvature" && L.field != "fluid")
                    sceneError(q.loc, where + "field\": unknown field '" + L.field + "' (known: curvature fluid)");
            } else if (nm == "g") {
                L.gravity = xformVector(ctm, direction(i));
            } else if (nm == "sphh") {
                L.sphH = number(i, -1e30f, 1e30f);
                if (!(L.sphH > 0)) sceneError(q.loc, where + "sphh\": the smoothing length must be > 0");
            } else if (nm == "sphsteps") {
                L.sphSteps = int(number(i, 1, 1000));
            } else if (nm == "fluidthresholds") {
                if (q.isStringType() || q.floats.size() != 2)
                    sceneError(q.loc, where + "fluidthresholds\": expected two numbers, theta1 (highlights) and theta2 (shadows)");
                const float t1 = q.floats[0], t2 = q.floats[1];
                if (!(t1 >= -1 && t1 <= 1 && t2 >= -1 && t2 <= 1))
                    sceneError(q.loc, where + "fluidthresholds\": each must be in [-1, 1]");
                if (t1 < t2)
                    sceneError(q.loc, where + "fluidthresholds\": theta1 (highlights) must not be below theta2 (shadows)");
                L.fluidHighlight = t1, L.fluidShadow = t2;
            } else if (nm == "rotation") L.rotation = number(i, -3600, 3600);
            else if (nm == "spacing") L.spacing = number(i, 0, 1e6f);
            else if (nm == "pixelspacing") L.pixelSpacing = number(i, 0.5f, 1000);
            else if (nm == "step") L.step = number(i, 0.01f, 2);
            else if (nm == "minlength") L.minLength = number(i, 0, 1e4f);
            else if (nm == "color") {
                if (q.decl.type != rib::ParamType::Color) sceneError(q.loc, where + "color\": expected a color");
                const size_t j = k == 1 ? 0 : i;
                L.color = V3f(q.floats[3 * j], q.floats[3 * j + 1], q.floats[3 * j + 2]);
            } else if (nm == "width") {
                L.width = text(i), L.widthLoc = q.loc, L.shader.clear();
                // A width of one's own draws solid lines unless a density is given too.
                if (L.density == StrokeLayer::kToneDensity) L.density = "1";
            }
            else if (nm == "density") L.density = text(i), L.densityLoc = q.loc, L.shader.clear();
            else if (nm == "shader") {
                // An empty name (one layer of several without a shader) keeps the formulas.
                L.shader = text(i);
                if (!L.shader.empty()) L.widthLoc = q.loc;
            }
            else if (nm == "dotspacing") L.dotSpacing = number(i, 0, 1000);
            else if (nm == "taper") L.taper = number(i, 0, 1);
            else if (nm == "tiplength") L.tipLength = number(i, 0, 100);
            else if (nm == "minpiece") L.minPiece = number(i, 0, 1000);
            else if (nm == "silhouettefade") L.silhouetteFade = number(i, 0, 1);
            else if (nm == "smoothing") L.smoothing = number(i, 0, 1000);
            else if (nm == "homogeneity") L.homogeneity = number(i, -1, 1);
            else if (nm == "anisotropy") L.anisotropy = number(i, 0, 1);
            else if (nm == "twosided") L.twoSided = number(i, 0, 1) != 0;
            else if (nm == "tipapproach") L.tipApproach = number(i, 0.25f, 1);
            else
                sceneError(q.loc, where + nm + "\": unknown (known: layers lines silhouettes creases borders creaseangle "
                                               "field rotation spacing pixelspacing step "
                                               "minlength color width density shader dotspacing taper tiplength minpiece "
                                               "silhouettefade "
                                               "smoothing homogeneity anisotropy tipapproach twosided "
                                               "planes normal normalspace axis axissmoothing keepnear minbranch tone halo controlpoints controlnormals "
                                               "between roi roicurve roiscale horizonwidth horizonspacing silhouette jitter g sphh sphsteps fluidthresholds "
                                               "widthbefore widthafter spacingbefore spacingafter silhouettebefore "
                                               "silhouetteafter)");
        }
    }
    for (StrokeLayer& L : layers) {
        L.loc = loc;
        // (The axis may come in a later request, a sketch file read with ReadArchive:
        // a layer still without one is reported when the frame renders.)
        if (L.lines == StrokeLines::Contouring && p.find("axis") && L.axis.size() < 3)
            sceneError(loc, "Attribute \"strokes\": lines \"contouring\" need an axis curve of at least 3 points "
                            "(\"point axis\" [...]), got " + std::to_string(L.axis.size()));
        if (L.lines == StrokeLines::Sections && L.planes == SectionPlanes::Axis && L.axis.size() < 2)
            sceneError(loc, "Attribute \"strokes\": planes \"axis\" need an axis curve (\"point axis\" [...])");
        if (L.lines == StrokeLines::Sections && L.planes == SectionPlanes::Spline &&
            (L.controlPoints.size() < 2 || L.controlPoints.size() != L.controlNormals.size()))
            sceneError(loc, "Attribute \"strokes\": planes \"spline\" need 2 or more control planes: as many "
                            "\"point controlpoints\" as \"vector controlnormals\" (got " +
                                std::to_string(L.controlPoints.size()) + " and " + std::to_string(L.controlNormals.size()) + ")");
    }
    // Section layers half-tone the frame (their default formulas read `tone`) and
    // draw by priority with halos.
    for (StrokeLayer& L : layers) {
        if (L.lines == StrokeLines::Sections && !p.find("halo")) L.halo = 1;
    }
    // Fluid layers without their own formulas draw the paper's tone levels.
    for (StrokeLayer& L : layers)
        if (L.field == "fluid" && L.lines == StrokeLines::Streamlines && L.widthLoc.line == 0 && L.shader.empty() &&
            L.width == StrokeLayer::kToneWidth) {
            L.width = StrokeLayer::fluidWidth(L.rotation == 0 ? L.fluidHighlight : L.fluidShadow);
            L.density = "1";
        }
    // Contouring layers draw the rules' widths, smooth their axis by the paper's
    // three passes, and keep plain drawing order.
    for (StrokeLayer& L : layers)
        if (L.lines == StrokeLines::Contouring) {
            if (L.widthLoc.line == 0 && L.shader.empty() && L.width == StrokeLayer::kToneWidth)
                L.width = StrokeLayer::kContouringWidth, L.density = StrokeLayer::kContouringDensity;
            if (!p.find("axissmoothing")) L.axisSmoothing = 3;
            if (!p.find("taper")) L.taper = 0;  // the rules' widths, not thinned by neighbours
        }
    for (StrokeLayer& L : layers)
        if (L.lines == StrokeLines::Sections && L.widthLoc.line == 0 && L.shader.empty()) {
            if (L.width == StrokeLayer::kToneWidth) L.width = StrokeLayer::kSectionWidth;
            if (L.density == StrokeLayer::kToneDensity) L.density = StrokeLayer::kSectionDensity;
        }
    // Curves drawn as ink keep their own width (the "rule" symbol: the curve's width
    // in pixels), blunt, untapered, not faded at silhouettes.
    for (StrokeLayer& L : layers)
        if (L.lines == StrokeLines::Curves) {
            if (L.widthLoc.line == 0 && L.shader.empty() && L.width == StrokeLayer::kToneWidth)
                L.width = StrokeLayer::kContouringWidth, L.density = "1";
            if (!p.find("tiplength")) L.tipLength = 0;
            if (!p.find("taper")) L.taper = 0;
            if (!p.find("silhouettefade")) L.silhouetteFade = 0;
        }
    // An outline reads heavier than the hatching under it: contour layers default to
    // a 1.5-pixel pen, without tapered tips.
    for (StrokeLayer& L : layers)
        if (L.lines == StrokeLines::Contours) {
            if (L.widthLoc.line == 0 && L.shader.empty() && L.width == StrokeLayer::kToneWidth)
                L.width = "1.5", L.density = "1";
            if (!p.find("tiplength")) L.tipLength = 0;  // outlines meet at corners, blunt
        }
}

}  // namespace

void SceneBuilder::attribute(const Loc& loc, const std::string& name, const ParamList& p) {
    Attributes& a = mutAttrs();
    if (name == "strokes") {
        strokeAttribute(loc, p, a.strokes, gs().ctm);
        return;
    }
    for (const Param& q : p.params) {
        std::string key = name + ":" + q.name;
        if (name == "identifier" && q.name == "name" && !q.strings.empty()) a.identifier = q.strings[0];
        if (name == "sides" && !q.ints.empty()) a.sides = q.ints[0];
        a.extra[key] = q;
    }
    if (name == "visibility") {
        for (const Param& q : p.params) {
            static const char* rays[] = {"camera", "transmission", "diffuse", "specular", "photon", "indirect", "trace"};
            bool ok = false;
            for (const char* r : rays) ok |= q.name == r;
            if (!ok) diag_.warning(q.loc, "Attribute \"visibility\": unknown ray type '" + q.name + "'; ignored");
        }
    }
    static const char* known[] = {"identifier", "user", "light", "visibility", "displacementbound", "trace",
                                  "dice", "shade", "stitch", "sides", "grouping", "strokes", "inkray", "render", "trimcurve"};
    bool ok = false;
    for (const char* k : known) ok |= name == k;
    if (!ok) diag_.warning(loc, "Attribute \"" + name + "\" is not known; stored for shaders only");
}

void SceneBuilder::color(const Loc&, const V3f& c) { mutAttrs().color = c; }
void SceneBuilder::opacity(const Loc&, const V3f& c) { mutAttrs().opacity = c; }
void SceneBuilder::sides(const Loc&, int s) { mutAttrs().sides = s; }
void SceneBuilder::orientation(const Loc&, const std::string& o) {
    gs().orient = o == "outside" ? Orient::Outside : o == "inside" ? Orient::Inside : o == "lh" ? Orient::LH : Orient::RH;
}
void SceneBuilder::reverseOrientation(const Loc&) {
    Orient& o = gs().orient;
    o = o == Orient::Outside ? Orient::Inside : o == Orient::Inside ? Orient::Outside : o == Orient::LH ? Orient::RH : Orient::LH;
}

static ShaderRef makeShader(const Loc& loc, const std::string& name, const ParamList& p, const M44d& ctm) {
    ShaderRef s;
    s.name = name;
    s.params = p;
    s.shaderToWorld = ctm;
    s.loc = loc;
    return s;
}
void SceneBuilder::surface(const Loc& loc, const std::string& name, const ParamList& p) {
    mutAttrs().surface = makeShader(loc, name, p, gs().ctm);
}
void SceneBuilder::displacement(const Loc& loc, const std::string& name, const ParamList& p) {
    mutAttrs().displacement = makeShader(loc, name, p, gs().ctm);
}
void SceneBuilder::atmosphere(const Loc& loc, const std::string& name, const ParamList& p) {
    mutAttrs().atmosphere = makeShader(loc, name, p, gs().ctm);
}

void SceneBuilder::lightSource(const Loc& loc, const std::string& name, const rib::Handle& h, const ParamList& p) {
    if (!inWorld_) {
        // Before WorldBegin (a light fixed to the camera, as prman and Aqsis allow):
        // its space is known relative to the camera now, relative to the world only
        // at WorldBegin, which turns it on for the whole world.
        pendingLights_.push_back({loc, name, h, p, gs().ctm});
        return;
    }
    addLight(loc, name, h, p, gs().ctm);
}

void SceneBuilder::addLight(const Loc& loc, const std::string& name, const rib::Handle& h, const ParamList& p,
                            const M44d& m) {
    Light L;
    L.shader = name;
    L.loc = loc;
    L.params = p;
    L.shaderToWorld = m;
    float intensity = p.getFloat("intensity", 1);
    V3f lc = p.getVec3("lightcolor", V3f(1, 1, 1));
    L.color = lc * intensity;
    V3f from = p.getVec3("from", V3f(0, 0, 0)), to = p.getVec3("to", V3f(0, 0, 1));
    L.from = xformPoint(m, from);
    L.to = xformPoint(m, to);
    if (name == "distantlight") L.type = LightType::Distant;
    else if (name == "pointlight") L.type = LightType::Point;
    else if (name == "spotlight") L.type = LightType::Spot;
    else if (name == "ambientlight") L.type = LightType::Ambient;
    else L.type = LightType::Point;  // a shader found at render time replaces it
    L.coneAngle = p.getFloat("coneangle", radians(30));
    L.coneDeltaAngle = p.getFloat("conedeltaangle", radians(5));
    L.beamDistribution = p.getFloat("beamdistribution", 2);
    std::string shadowName = p.getString("shadowname", "");
    auto sh = mutAttrs().extra.find("light:shadows");
    bool attrShadows = sh != mutAttrs().extra.end() && !sh->second.strings.empty() && sh->second.strings[0] == "on";
    L.shadows = shadowName == "raytrace" || attrShadows;
    if (!shadowName.empty() && shadowName != "raytrace")
        diag_.warning(loc, "LightSource: shadow map \"" + shadowName + "\" is not supported; using ray-traced shadows");
    if (!shadowName.empty()) L.shadows = true;
    uint32_t index = uint32_t(scene_.lights.size());
    scene_.lights.push_back(L);
    lightHandles_[h.key()] = index;
    mutAttrs().lights.push_back(index);
}

void SceneBuilder::illuminate(const Loc& loc, const rib::Handle& h, bool on) {
    auto it = lightHandles_.find(h.key());
    if (it == lightHandles_.end()) {
        diag_.warning(loc, "Illuminate: no light with handle " + h.display() + "; ignored");
        return;
    }
    auto& ls = mutAttrs().lights;
    auto pos = std::find(ls.begin(), ls.end(), it->second);
    if (on && pos == ls.end()) ls.push_back(it->second);
    if (!on && pos != ls.end()) ls.erase(pos);
}

// ---------------------------------------------------------------- transformations

void SceneBuilder::applyTransform(const Loc& loc, const M44d& m) {
    if (skipMotionSample(loc)) return;
    gs().ctm = m * gs().ctm;
}
void SceneBuilder::identity(const Loc& loc) {
    if (skipMotionSample(loc)) return;
    gs().ctm.makeIdentity();
}
void SceneBuilder::transform(const Loc& loc, const rib::Matrix16& m) {
    if (skipMotionSample(loc)) return;
    // Inside the world block a Transform is relative to world space (docs/rib.md).
    gs().ctm = fromRib(m);
}
void SceneBuilder::concatTransform(const Loc& loc, const rib::Matrix16& m) { applyTransform(loc, fromRib(m)); }
void SceneBuilder::translate(const Loc& loc, float x, float y, float z) {
    M44d m;
    m.setTranslation(V3d(x, y, z));
    applyTransform(loc, m);
}
void SceneBuilder::rotate(const Loc& loc, float angle, float x, float y, float z) {
    V3d a(x, y, z);
    if (a.length() == 0) {
        diag_.warning(loc, "Rotate: zero axis; ignored");
        return;
    }
    a.normalize();
    double t = angle * M_PI / 180, c = std::cos(t), s = std::sin(t), C = 1 - c;
    // Row-vector form of the right-handed rotation formula: Rotate 90 0 0 1 maps +x to +y.
    M44d m(a.x * a.x * C + c, a.x * a.y * C + a.z * s, a.x * a.z * C - a.y * s, 0,
           a.y * a.x * C - a.z * s, a.y * a.y * C + c, a.y * a.z * C + a.x * s, 0,
           a.z * a.x * C + a.y * s, a.z * a.y * C - a.x * s, a.z * a.z * C + c, 0, 0, 0, 0, 1);
    applyTransform(loc, m);
}
void SceneBuilder::scale(const Loc& loc, float x, float y, float z) {
    M44d m;
    m.setScale(V3d(x, y, z));
    applyTransform(loc, m);
}
void SceneBuilder::skew(const Loc& loc, float angle, float x1, float y1, float z1, float x2, float y2, float z2) {
    V3d d1(x1, y1, z1), d2(x2, y2, z2);
    if (d1.length() == 0 || d2.length() == 0) {
        diag_.warning(loc, "Skew: zero vector; ignored");
        return;
    }
    d1.normalize();
    d2.normalize();
    double cosA = std::clamp(d1.dot(d2), -1.0, 1.0);
    V3d perp = d2 - d1 * cosA;
    if (perp.length() < 1e-9) {
        diag_.warning(loc, "Skew: parallel vectors; ignored");
        return;
    }
    perp.normalize();
    double a1 = std::acos(cosA), a2 = a1 - angle * M_PI / 180;
    if (a2 <= 1e-6 || a2 >= M_PI - 1e-6) {
        diag_.warning(loc, "Skew: angle out of range for these vectors; ignored");
        return;
    }
    // Shear along d1 by the component along perp, so that d2 ends at angle a2 from d1.
    double f = std::cos(a2) / std::sin(a2) - std::cos(a1) / std::sin(a1);
    M44d m;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m[i][j] += f * perp[i] * d1[j];
    applyTransform(loc, m);
}
void SceneBuilder::coordinateSystem(const Loc&, const std::string& name) {
    scene_.coordinateSystems[name] = gs().ctm;
}
void SceneBuilder::coordSysTransform(const Loc& loc, const std::string& name) {
    if (name == "object") return;
    if (name == "shader" && !mutAttrs().surface.empty()) {
        gs().ctm = mutAttrs().surface.shaderToWorld;
        return;
    }
    auto it = scene_.coordinateSystems.find(name);
    if (it == scene_.coordinateSystems.end()) {
        diag_.warning(loc, "CoordSysTransform: unknown space \"" + name + "\"; ignored");
        return;
    }
    gs().ctm = it->second;
}

// ---------------------------------------------------------------- geometry

void SceneBuilder::addMesh(Mesh&& mesh) {
    for (const Diagnostic& d : mesh.warnings) diag_.report(d);
    mesh.warnings.clear();
    if (mesh.indices.empty()) return;
    // The frame's triangle budget (instances of an object count once).
    frameTriangles_ += mesh.triangleCount();
    if (frameTriangles_ > maxTriangles_)
        sceneError(mesh.loc, "the frame's geometry passes " + std::to_string(maxTriangles_ / 1000000) +
                                 " million triangles (Option \"limits\" \"int megatriangles\" raises it)");
    const GState& g = gs();
    // Attributes are stored once per distinct state seen at a primitive: a state
    // keeps its version number until something changes it.
    if (g.attrsVersion != storedVersion_ || scene_.attributes.empty()) {
        scene_.attributes.push_back(g.attrs);
        storedVersion_ = g.attrsVersion;
    }
    mesh.attributes = uint32_t(scene_.attributes.size() - 1);
    // Identifier: named primitives share an id; unnamed ones get their own.
    std::string name = g.attrs.identifier;
    if (name.empty()) name = mesh.kind + "@" + mesh.loc.str();
    auto it = objectIds_.find(g.attrs.identifier);
    if (!g.attrs.identifier.empty() && it != objectIds_.end()) {
        mesh.objectId = it->second;
    } else {
        scene_.objectNames.push_back(name);
        mesh.objectId = uint32_t(scene_.objectNames.size());
        if (!g.attrs.identifier.empty()) objectIds_[g.attrs.identifier] = mesh.objectId;
    }
    // Stroke layers trace lines in object space, from exactly these values every
    // frame (a round trip through the world would change their bits, and the lines
    // with them).
    if (!g.attrs.strokes.empty()) mesh.objectP = mesh.P, mesh.objectN = mesh.N;
    // To world (or master) space. Point, vector and normal primvars transform too.
    const M44d& m = g.ctm;
    mesh.objectToWorld = m;
    M44d inv = m.inverse();
    bool identity = m == M44d();
    if (!identity) {
        for (V3f& p : mesh.P) p = xformPoint(m, p);
        for (V3f& n : mesh.N) n = xformNormal(inv, n).normalized();
        for (V3f& d : mesh.dPdu) d = xformVector(m, d);
        for (V3f& d : mesh.dPdv) d = xformVector(m, d);
        for (Primvar& pv : mesh.primvars) {
            if (pv.components != 3) continue;
            for (size_t i = 0; i + 2 < pv.data.size(); i += 3) {
                V3f v(pv.data[i], pv.data[i + 1], pv.data[i + 2]);
                if (pv.type == rib::ParamType::Point) v = xformPoint(m, v);
                else if (pv.type == rib::ParamType::Vector) v = xformVector(m, v);
                else if (pv.type == rib::ParamType::Normal) v = xformNormal(inv, v);
                else continue;
                pv.data[i] = v.x, pv.data[i + 1] = v.y, pv.data[i + 2] = v.z;
            }
        }
    }
    // Orientation: geometric normals follow the vertex order transformed to world
    // space; a mirroring transform flips them, which "outside" undoes.
    M44d toCamera = inWorld_ ? m * scene_.camera.worldToCamera : m;
    bool rightHanded = toCamera.determinant() < 0;  // camera space is left-handed
    bool mirrored = m.determinant() < 0;
    bool flip = mirrored;
    switch (g.orient) {
        case Orient::Outside: break;
        case Orient::Inside: flip = !flip; break;
        case Orient::LH: flip ^= rightHanded; break;
        case Orient::RH: flip ^= !rightHanded; break;
    }
    mesh.flipNormals = flip;
    // Visibility to camera and shadow rays (prman's "visibility" attributes; the older
    // "string transmission" ["transparent"] means no shadow).
    auto flag = [&](const char* key, bool def) {
        auto it = g.attrs.extra.find(key);
        if (it == g.attrs.extra.end()) return def;
        const rib::Param& p = it->second;
        if (!p.ints.empty()) return p.ints[0] != 0;
        if (!p.floats.empty()) return p.floats[0] != 0;
        if (!p.strings.empty()) return p.strings[0] != "transparent" && p.strings[0] != "off";
        return def;
    };
    mesh.cameraVisible = flag("visibility:camera", true);
    // Curves drawn by a "curves" stroke layer are ink on the page, not ribbons in the
    // frame (they still cast shadows).
    if (!mesh.curveLines.empty()) {
        bool inked = false;
        for (const StrokeLayer& L : g.attrs.strokes) inked |= L.lines == StrokeLines::Curves;
        if (inked) mesh.cameraVisible = false;
        else mesh.curveLines.clear();
    }
    mesh.castsShadows = flag("visibility:transmission", true);
    if (flip && mesh.derivedNormals)
        for (V3f& n : mesh.N) n = -n;
    mesh.master = currentMaster_;
    if (currentMaster_ >= 0) scene_.masters[size_t(currentMaster_)].meshes.push_back(uint32_t(scene_.meshes.size()));
    scene_.meshes.push_back(std::move(mesh));
}

int SceneBuilder::segmentsFor(const V3f& center, float radius) const {
    const Options& o = scene_.options;
    // A forced count (Option "inkray" "tessellation") is kept but for what the
    // screen cannot show: at most two segments per pixel of the circumference.
    const double rpx = radiusInPixels(center, radius);
    if (o.tessellation > 0)
        return std::isfinite(rpx) ? std::clamp(int(std::ceil(4 * M_PI * rpx)), 8, o.tessellation) : o.tessellation;
    // Inside an object definition the placement is not known yet.
    if (currentMaster_ >= 0 || !std::isfinite(radius)) return std::min(128, o.maxTessellation);
    if (rpx < 0) return 8;                              // wholly behind the camera
    if (!std::isfinite(rpx)) return o.maxTessellation;  // around the camera
    // Chord error r (1 - cos(pi / n)) ~ r pi^2 / (2 n^2) within the tolerance.
    const double tolerance = 0.05 * std::max(0.01, double(gs().attrs.shadingRate));
    const int n = int(std::ceil(M_PI * std::sqrt(std::max(rpx, 0.0) / (2 * tolerance))));
    return std::clamp(n, 8, o.maxTessellation);
}

double SceneBuilder::radiusInPixels(const V3f& center, float radius) const {
    const Options& o = scene_.options;
    if (currentMaster_ >= 0 || !std::isfinite(radius)) return INFINITY;
    const M44d toCamera = gs().ctm * scene_.camera.worldToCamera;
    double scale = 0;
    for (int r = 0; r < 3; ++r)
        scale = std::max(scale, V3d(toCamera[r][0], toCamera[r][1], toCamera[r][2]).length());
    const V3f c = xformPoint(toCamera, center);
    const double R = double(radius) * scale;
    float screen[4];
    effectiveScreenWindow(o, scene_.camera, screen);
    double unitsAcross = double(screen[1] - screen[0]);
    double pixelsPerUnit;
    if (scene_.camera.projection == ProjectionType::Perspective) {
        const double nearest = double(c.z) - R;
        if (double(c.z) + R < 0) return -1;        // wholly behind the camera
        if (nearest < 1e-3 * R) return INFINITY;  // around the camera
        unitsAcross *= std::tan(double(scene_.camera.fov) * M_PI / 360);
        pixelsPerUnit = o.xres / (unitsAcross * nearest);
    } else {
        pixelsPerUnit = o.xres / unitsAcross;
    }
    const double rpx = R * pixelsPerUnit;
    return std::isfinite(rpx) ? rpx : INFINITY;
}

void SceneBuilder::quadric(const Loc& loc, const char* request, const QuadricArgs& q, const ParamList& p) {
    requireWorld(loc, request);
    if (skipMotionSample(loc)) return;
    // A bounding sphere in object space, for the size on screen.
    V3f center(0, 0, 0);
    float radius = std::fabs(q.radius);
    auto hyp = [](float a, float b) { return std::sqrt(a * a + b * b); };
    switch (q.kind) {
        case Quadric::Sphere: break;
        case Quadric::Cylinder:
        case Quadric::Paraboloid:
            center.z = 0.5f * (q.zmin + q.zmax);
            radius = hyp(q.radius, 0.5f * (q.zmax - q.zmin));
            break;
        case Quadric::Cone:
            center.z = 0.5f * q.height;
            radius = hyp(q.radius, 0.5f * q.height);
            break;
        case Quadric::Disk: center.z = q.height; break;
        case Quadric::Torus: radius = std::fabs(q.majorRadius) + std::fabs(q.minorRadius); break;
        case Quadric::Hyperboloid: radius = std::max(q.point1.length(), q.point2.length()); break;
    }
    addMesh(tessellateQuadric(loc, request, q, segmentsFor(center, radius), p));
}

// The bounding sphere of a patch mesh's control points.
static void controlBound(const ParamList& p, V3f& center, float& radius) {
    Box3f box;
    if (const Param* Pw = p.find("Pw"); Pw && Pw->decl.valuesPerItem() == 4) {
        // Homogeneous: the points are (x, y, z) / w.
        for (size_t i = 0; i + 3 < Pw->floats.size(); i += 4)
            if (Pw->floats[i + 3] > 0)
                box.extendBy(V3f(Pw->floats[i], Pw->floats[i + 1], Pw->floats[i + 2]) / Pw->floats[i + 3]);
    } else if (const Param* P = p.find("P")) {
        for (size_t i = 0; i + 2 < P->floats.size(); i += 3) box.extendBy(V3f(P->floats[i], P->floats[i + 1], P->floats[i + 2]));
    }
    center = box.isEmpty() ? V3f(0, 0, 0) : box.center();
    radius = box.isEmpty() ? 0.f : 0.5f * box.size().length();
}

void SceneBuilder::sphere(const Loc& loc, float r, float z0, float z1, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Sphere, q.radius = r, q.zmin = z0, q.zmax = z1, q.thetamax = tm;
    quadric(loc, "Sphere", q, p);
}
void SceneBuilder::cylinder(const Loc& loc, float r, float z0, float z1, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Cylinder, q.radius = r, q.zmin = z0, q.zmax = z1, q.thetamax = tm;
    quadric(loc, "Cylinder", q, p);
}
void SceneBuilder::cone(const Loc& loc, float h, float r, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Cone, q.height = h, q.radius = r, q.thetamax = tm;
    quadric(loc, "Cone", q, p);
}
void SceneBuilder::disk(const Loc& loc, float h, float r, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Disk, q.height = h, q.radius = r, q.thetamax = tm;
    quadric(loc, "Disk", q, p);
}
void SceneBuilder::torus(const Loc& loc, float R, float r, float p0, float p1, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Torus, q.majorRadius = R, q.minorRadius = r, q.phimin = p0, q.phimax = p1, q.thetamax = tm;
    quadric(loc, "Torus", q, p);
}
void SceneBuilder::paraboloid(const Loc& loc, float r, float z0, float z1, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Paraboloid, q.radius = r, q.zmin = z0, q.zmax = z1, q.thetamax = tm;
    quadric(loc, "Paraboloid", q, p);
}
void SceneBuilder::hyperboloid(const Loc& loc, const V3f& a, const V3f& b, float tm, const ParamList& p) {
    QuadricArgs q;
    q.kind = Quadric::Hyperboloid, q.point1 = a, q.point2 = b, q.thetamax = tm;
    quadric(loc, "Hyperboloid", q, p);
}

void SceneBuilder::polygon(const Loc& loc, int n, const ParamList& p) {
    requireWorld(loc, "Polygon");
    if (skipMotionSample(loc)) return;
    std::vector<int> verts(size_t(std::max(n, 0)));
    for (int i = 0; i < n; ++i) verts[size_t(i)] = i;
    addMesh(buildPolygonMesh(loc, "Polygon", {1}, {n}, verts, p));
}
void SceneBuilder::generalPolygon(const Loc& loc, const std::vector<int>& nv, const ParamList& p) {
    requireWorld(loc, "GeneralPolygon");
    if (skipMotionSample(loc)) return;
    size_t total = 0;
    for (int n : nv) total += size_t(std::max(n, 0));
    const Param* P = p.find("P");
    if (P && total > P->floats.size() / 3)
        sceneError(loc, "GeneralPolygon: the loops need " + std::to_string(total) + " points, \"P\" has " +
                            std::to_string(P->floats.size() / 3));
    std::vector<int> verts(total);
    for (size_t i = 0; i < total; ++i) verts[i] = int(i);
    addMesh(buildPolygonMesh(loc, "GeneralPolygon", {int(nv.size())}, nv, verts, p));
}
ViewInObject SceneBuilder::viewInObject() const {
    // Masters are placed later: their own space stands in for the world's.
    const M44d toCamera = (currentMaster_ >= 0 ? M44d() : gs().ctm) * scene_.camera.worldToCamera;
    const M44d fromCamera = toCamera.inverse();
    ViewInObject v;
    v.perspective = scene_.camera.projection == ProjectionType::Perspective;
    v.eye = xformPoint(fromCamera, V3f(0, 0, 0));
    const V3f ahead = xformPoint(fromCamera, V3f(0, 0, 1)) - v.eye;
    v.dir = ahead.length() > 0 ? ahead.normalized() : V3f(0, 0, 1);
    return v;
}

void SceneBuilder::curves(const Loc& loc, const std::string& type, const std::vector<int>& n, const std::string& wrap,
                          const ParamList& p) {
    requireWorld(loc, "Curves");
    if (skipMotionSample(loc)) return;
    addMesh(tessellateCurves(loc, type, n, wrap, basisFromRib(gs().vbasis, gs().vstep), viewInObject(), 8, p));
}

void SceneBuilder::points(const Loc& loc, int, const ParamList& p) {
    requireWorld(loc, "Points");
    if (skipMotionSample(loc)) return;
    // Sides for a rim whose chords stay within about a pixel: 6 for a dot, at most 48.
    auto sidesFor = [&](const V3f& centre, float radius) {
        const double rpx = radiusInPixels(centre, radius);
        return std::isfinite(rpx) && rpx > 0 ? std::clamp(int(std::ceil(M_PI * std::sqrt(rpx * 2))), 6, 48) : 12;
    };
    addMesh(tessellatePoints(loc, viewInObject(), sidesFor, p));
}

void SceneBuilder::blobby(const Loc& loc, int nleaf, const std::vector<int>& code, const std::vector<float>& floats,
                          const std::vector<std::string>& strings, const ParamList& p) {
    requireWorld(loc, "Blobby");
    if (skipMotionSample(loc)) return;
    std::vector<std::string> warnings;
    const BlobbyProgram prog = BlobbyProgram::decode(loc, nleaf, code, floats, strings, warnings);
    for (const std::string& w : warnings) diag_.warning(loc, w);
    // Grid cells about four pixels wide on screen (8 to 160 along the longest side:
    // at most 4M field values), the normals from the field, so shading stays smooth.
    V3f lo, hi;
    int cells = 32;
    if (prog.bound(lo, hi)) {
        const double rpx = radiusInPixels((lo + hi) * 0.5f, (hi - lo).length() * 0.5f);
        if (std::isfinite(rpx) && rpx > 0) cells = std::clamp(int(std::ceil(rpx / 2)), 8, 160);
    }
    addMesh(polygonizeBlobby(loc, prog, cells, p));
}

void SceneBuilder::pointsPolygons(const Loc& loc, const std::vector<int>& n, const std::vector<int>& v,
                                  const ParamList& p) {
    requireWorld(loc, "PointsPolygons");
    if (skipMotionSample(loc)) return;
    std::vector<int> ones(n.size(), 1);
    addMesh(buildPolygonMesh(loc, "PointsPolygons", ones, n, v, p));
}
void SceneBuilder::pointsGeneralPolygons(const Loc& loc, const std::vector<int>& l, const std::vector<int>& n,
                                         const std::vector<int>& v, const ParamList& p) {
    requireWorld(loc, "PointsGeneralPolygons");
    if (skipMotionSample(loc)) return;
    addMesh(buildPolygonMesh(loc, "PointsGeneralPolygons", l, n, v, p));
}
void SceneBuilder::basis(const Loc&, const rib::Basis& u, int us, const rib::Basis& v, int vs) {
    gs().ubasis = u, gs().ustep = us, gs().vbasis = v, gs().vstep = vs;
}
void SceneBuilder::patch(const Loc& loc, const std::string& type, const ParamList& p) {
    requireWorld(loc, "Patch");
    if (skipMotionSample(loc)) return;
    int n = type == "bicubic" ? 4 : 2;
    V3f center;
    float radius;
    controlBound(p, center, radius);
    addMesh(tessellatePatchMesh(loc, "Patch", type, n, false, n, false, basisFromRib(gs().ubasis, gs().ustep),
                                basisFromRib(gs().vbasis, gs().vstep), segmentsFor(center, radius), p));
}
void SceneBuilder::patchMesh(const Loc& loc, const std::string& type, int nu, const std::string& uw, int nv,
                             const std::string& vw, const ParamList& p) {
    requireWorld(loc, "PatchMesh");
    if (skipMotionSample(loc)) return;
    auto wrap = [&](const std::string& w) {
        if (w != "periodic" && w != "nonperiodic")
            sceneError(loc, "PatchMesh: wrap mode must be \"periodic\" or \"nonperiodic\", got \"" + w + "\"");
        return w == "periodic";
    };
    bool up = wrap(uw), vp = wrap(vw);
    V3f center;
    float radius;
    controlBound(p, center, radius);
    // Segments per patch: the mesh's share of the turn.
    int perPatch = std::max(8, segmentsFor(center, radius) / std::max(1, std::max(nu, nv) / 3) * 4);
    addMesh(tessellatePatchMesh(loc, "PatchMesh", type, nu, up, nv, vp, basisFromRib(gs().ubasis, gs().ustep),
                                basisFromRib(gs().vbasis, gs().vstep), perPatch, p));
}
void SceneBuilder::nuPatch(const Loc& loc, const rib::NuPatchArgs& a, const ParamList& p) {
    requireWorld(loc, "NuPatch");
    if (skipMotionSample(loc)) return;
    V3f center;
    float radius;
    controlBound(p, center, radius);
    // Attribute "trimcurve" "string sense": "inside" (the default) keeps what the
    // loops enclose, "outside" what they cut out.
    std::shared_ptr<const TrimRegion> trim = gs().trim;
    if (trim) {
        auto it = gs().attrs.extra.find("trimcurve:sense");
        const bool keepInside =
            it == gs().attrs.extra.end() || it->second.strings.empty() || it->second.strings[0] != "outside";
        if (keepInside != trim->keepInside()) trim = std::make_shared<const TrimRegion>(trim->loops(), keepInside);
    }
    // A patch spans about half a turn of its bounding sphere.
    addMesh(tessellateNuPatch(loc, a, std::max(8, segmentsFor(center, radius) / 2), trim, p));
}
void SceneBuilder::trimCurve(const Loc& loc, const rib::TrimCurveArgs& a) {
    // An attribute: replaces the loops of the current attribute block.
    gs().trim = a.ncurves.empty() ? nullptr : buildTrimRegion(loc, a, true);
}
void SceneBuilder::subdivisionMesh(const Loc& loc, const std::string& scheme, const std::vector<int>& nv,
                                   const std::vector<int>& v, const std::vector<std::string>& tags,
                                   const std::vector<int>& nargs, const std::vector<int>& intargs,
                                   const std::vector<float>& floatargs, const ParamList& p) {
    requireWorld(loc, "SubdivisionMesh");
    if (skipMotionSample(loc)) return;
    addMesh(subdivideMesh(loc, scheme, nv, v, tags, nargs, intargs, floatargs, p, scene_.options.subdivLevel));
}
void SceneBuilder::geometry(const Loc& loc, const std::string& type, const ParamList& p) {
    requireWorld(loc, "Geometry");
    if (skipMotionSample(loc)) return;
    if (type != "mesh") {
        diag_.warning(loc, "Geometry \"" + type + "\" is not known; skipped");
        return;
    }
    std::string file = p.getString("filename", "");
    if (file.empty()) sceneError(loc, "Geometry \"mesh\": requires a \"string filename\" parameter");
    std::string path = resolve(loc, "Geometry \"mesh\"", file, "archive");
    inputFiles_.insert(path);
    Mesh m;
    try {
        m = options_.meshes ? options_.meshes->load(path, file) : loadMeshFile(path, file);
    } catch (const InkrayError& e) {
        if (e.hasLoc() && e.loc().line > 0) throw;
        throw InkrayError(e.code(), loc, "Geometry \"mesh\": " + std::string(e.what()));
    }
    m.loc = loc;
    addMesh(std::move(m));
}

// ---------------------------------------------------------------- instancing

void SceneBuilder::objectBegin(const Loc& loc, const rib::Handle& h) {
    requireWorld(loc, "ObjectBegin");
    if (currentMaster_ >= 0) sceneError(loc, "ObjectBegin: object definitions cannot nest");
    stack_.push_back(gs());
    gs().ctm.makeIdentity();  // masters are defined in their own space
    ObjectMaster om;
    om.name = h.display();
    currentMaster_ = int(scene_.masters.size());
    scene_.masters.push_back(om);
    objectHandles_[h.key()] = uint32_t(currentMaster_);
}
void SceneBuilder::objectEnd(const Loc& loc) {
    if (currentMaster_ < 0) sceneError(loc, "ObjectEnd without ObjectBegin");
    currentMaster_ = -1;
    stack_.pop_back();
}
void SceneBuilder::objectInstance(const Loc& loc, const rib::Handle& h) {
    requireWorld(loc, "ObjectInstance");
    auto it = objectHandles_.find(h.key());
    if (it == objectHandles_.end()) sceneError(loc, "ObjectInstance: no object with handle " + h.display());
    if (currentMaster_ >= 0) sceneError(loc, "ObjectInstance inside an object definition is not supported");
    scene_.instances.push_back({it->second, gs().ctm, loc});
}

// ---------------------------------------------------------------- archives and procedurals

std::string SceneBuilder::resolve(const Loc& loc, const std::string& request, const std::string& name,
                                  const std::string& pathKind) {
    std::vector<std::string> candidates;
    if (fs::path(name).is_absolute()) {
        candidates.push_back(name);
    } else {
        candidates.push_back((fs::path(dirOf(loc.fileName())) / name).string());
        for (const std::string& dir : searchPath(pathKind)) candidates.push_back((fs::path(dir) / name).string());
    }
    for (const std::string& c : candidates) {
        std::error_code ec;
        if (!fs::exists(c, ec)) continue;  // (a name only: nothing is opened)
        std::string canon = canonical(c);
        if (!readable(canon))
            sceneError(loc, request + ": '" + name + "' is outside the folders this scene may read (its own folder, "
                                "the shader library and --allow-path folders); " + kRootsAdvice);
        return canon;
    }
    throw InkrayError(kExitIO, loc, request + ": cannot find '" + name + "'");
}

void SceneBuilder::includeFile(const Loc& loc, const std::string& path) {
    if (std::find(includeStack_.begin(), includeStack_.end(), path) != includeStack_.end()) {
        std::string chain;
        for (auto& s : includeStack_) chain += fs::path(s).filename().string() + " -> ";
        sceneError(loc, "ReadArchive: '" + fs::path(path).filename().string() + "' includes itself (" + chain +
                            fs::path(path).filename().string() + ")");
    }
    if (includeStack_.size() > 64) sceneError(loc, "ReadArchive: archives nest deeper than 64 levels");
    includeStack_.push_back(path);
    inputFiles_.insert(path);
    // Popped on the way out even when a request fails (a batch goes on after it).
    struct Pop {
        std::vector<std::string>& s;
        ~Pop() { s.pop_back(); }
    } pop{includeStack_};
    rib::Parser parser(*this, decls_);
    parser.setDiagnostics(&diag_);
    parser.setFrameControl(options_.frames);
    parser.setTopLevel(false);
    parser.setMaxInputBytes(maxRibBytes_);
    parser.parseFile(path);
}

// Archives are read as RIB, and their lines may be quoted in messages: only files
// named as RIB are (a scene could otherwise show any file of its folder).
static void requireRibName(const Loc& loc, const std::string& request, const std::string& name) {
    if (!isRibFileName(name))
        sceneError(loc, request + ": '" + name + "' is not named as a RIB file (.rib, .rib.gz, .ribz)");
}

void SceneBuilder::readArchive(const Loc& loc, const std::string& name) {
    requireRibName(loc, "ReadArchive", name);
    includeFile(loc, resolve(loc, "ReadArchive", name, "archive"));
}

void SceneBuilder::procedural(const Loc& loc, const std::string& type, const std::vector<std::string>& args,
                              const std::array<float, 6>&) {
    if (type == "DelayedReadArchive") {
        if (args.empty()) sceneError(loc, "Procedural \"DelayedReadArchive\": needs a file name");
        requireRibName(loc, "Procedural \"DelayedReadArchive\"", args[0]);
        // Read at once: the ray tracer needs the whole scene before the first ray.
        includeFile(loc, resolve(loc, "Procedural \"DelayedReadArchive\"", args[0], "archive"));
        return;
    }
    if (type == "RunProgram") {
        if (!options_.allowRunProgram)
            sceneError(loc, "Procedural \"RunProgram\" is refused; run with --allow-procedurals to allow programs");
        runProgram(loc, args);
        return;
    }
    if (type == "DynamicLoad")
        sceneError(loc, "Procedural \"DynamicLoad\" is refused: inkray has no C API for procedural DSOs");
    sceneError(loc, "Procedural: unknown type '" + type + "'");
}

void SceneBuilder::runProgram(const Loc& loc, const std::vector<std::string>& args) {
    if (args.empty()) sceneError(loc, "Procedural \"RunProgram\": needs a program");
    std::string prog = args[0];
    if (prog.find('/') != std::string::npos) prog = resolve(loc, "Procedural \"RunProgram\"", prog, "procedural");
    int toChild[2], fromChild[2];
    if (pipe(toChild) || pipe(fromChild)) ioError("pipe failed");
    pid_t pid = fork();
    if (pid < 0) ioError("fork failed");
    if (pid == 0) {
        dup2(toChild[0], 0);
        dup2(fromChild[1], 1);
        close(toChild[1]);
        close(fromChild[0]);
        std::vector<char*> argv;
        std::vector<std::string> words;
        // The program string may carry its own arguments ("prog -x").
        size_t s = 0;
        while (s < prog.size()) {
            size_t e = prog.find(' ', s);
            if (e == std::string::npos) e = prog.size();
            if (e > s) words.push_back(prog.substr(s, e - s));
            s = e + 1;
        }
        for (auto& w : words) argv.push_back(w.data());
        argv.push_back(nullptr);
        execvp(argv[0], argv.data());
        _exit(127);
    }
    close(toChild[0]);
    close(fromChild[1]);
    // One request: "detail data\n"; the reply is RIB ended by byte 0377.
    std::string request = "1000000 " + (args.size() > 1 ? args[1] : std::string()) + "\n";
    // A program that exits without reading its request must not kill us with SIGPIPE.
    struct sigaction ignore {}, previous {};
    ignore.sa_handler = SIG_IGN;
    sigaction(SIGPIPE, &ignore, &previous);
    bool requestSent = write(toChild[1], request.data(), request.size()) == ssize_t(request.size());
    sigaction(SIGPIPE, &previous, nullptr);
    close(toChild[1]);
    std::string reply;
    char buf[4096];
    bool timedOut = false;
    for (;;) {
        // Never hang on a program that stops talking: give up after 5 minutes of silence.
        pollfd pfd{fromChild[0], POLLIN, 0};
        if (poll(&pfd, 1, 300000) <= 0) {
            timedOut = true;
            break;
        }
        ssize_t n = read(fromChild[0], buf, sizeof buf);
        if (n <= 0) break;
        reply.append(buf, size_t(n));
        if (reply.find('\377') != std::string::npos) break;
        if (reply.size() > (256u << 20)) break;
    }
    close(fromChild[0]);
    if (timedOut) kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    if (timedOut) sceneError(loc, "Procedural \"RunProgram\": '" + prog + "' sent nothing for 300 s; stopped");
    if (!requestSent && reply.empty()) sceneError(loc, "Procedural \"RunProgram\": '" + prog + "' did not read its request");
    size_t end = reply.find('\377');
    if (end != std::string::npos) reply.resize(end);
    if (!WIFEXITED(status) || (WEXITSTATUS(status) != 0 && reply.empty()))
        sceneError(loc, "Procedural \"RunProgram\": '" + prog + "' failed");
    rib::Parser parser(*this, decls_);
    parser.setDiagnostics(&diag_);
    parser.setFrameControl(options_.frames);
    parser.setTopLevel(false);
    parser.parseString(reply, "<RunProgram " + fs::path(prog).filename().string() + ">");
}

void SceneBuilder::motionBegin(const Loc& loc, const std::vector<float>&) {
    if (motionDepth_ > 0) sceneError(loc, "MotionBegin inside a motion block");
    ++motionDepth_;
    motionSample_ = 0;
}
void SceneBuilder::motionEnd(const Loc& loc) {
    if (motionDepth_ == 0) sceneError(loc, "MotionEnd without MotionBegin");
    --motionDepth_;
}

}  // namespace inkray::scene

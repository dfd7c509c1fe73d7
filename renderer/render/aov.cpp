#include "render/aov.h"

#include "util/confinement.h"

#include <algorithm>

#include "util/diagnostics.h"

namespace inkray::render {

namespace {

std::vector<std::string> layerChannels(const std::string& layer, int components) {
    static const char* rgba[] = {"R", "G", "B", "A"};
    if (components == 1) return {layer};
    std::vector<std::string> out;
    for (int i = 0; i < components; ++i)
        out.push_back(layer + "." + (i < 4 ? rgba[i] : std::to_string(i)));
    return out;
}

struct Builtin {
    const char* name;
    AovSource source;
    int components;
    PixelCombine combine;
    output::ChannelFormat format;
};

const Builtin kBuiltins[] = {
    {"Ci", AovSource::Ci, 3, PixelCombine::Filter, output::ChannelFormat::Half},
    {"Oi", AovSource::Oi, 3, PixelCombine::Filter, output::ChannelFormat::Half},
    {"a", AovSource::Alpha, 1, PixelCombine::Filter, output::ChannelFormat::Half},
    {"z", AovSource::Z, 1, PixelCombine::Min, output::ChannelFormat::Float},
    {"P", AovSource::P, 3, PixelCombine::Nearest, output::ChannelFormat::Float},
    {"N", AovSource::N, 3, PixelCombine::Filter, output::ChannelFormat::Float},
    {"Ng", AovSource::Ng, 3, PixelCombine::Filter, output::ChannelFormat::Float},
    {"st", AovSource::St, 2, PixelCombine::Filter, output::ChannelFormat::Float},
    {"s", AovSource::S, 1, PixelCombine::Filter, output::ChannelFormat::Float},
    {"t", AovSource::T, 1, PixelCombine::Filter, output::ChannelFormat::Float},
    {"u", AovSource::U, 1, PixelCombine::Filter, output::ChannelFormat::Float},
    {"v", AovSource::V, 1, PixelCombine::Filter, output::ChannelFormat::Float},
    {"id", AovSource::ObjectId, 1, PixelCombine::Nearest, output::ChannelFormat::Float},
    {"Cs", AovSource::Cs, 3, PixelCombine::Filter, output::ChannelFormat::Half},
    {"Os", AovSource::Os, 3, PixelCombine::Filter, output::ChannelFormat::Half},
    {"dPdu", AovSource::DPdu, 3, PixelCombine::Filter, output::ChannelFormat::Float},
    {"dPdv", AovSource::DPdv, 3, PixelCombine::Filter, output::ChannelFormat::Float},
};

// Splits "rgbaz" / "rgba,N" / "Ci" into variable names.
std::vector<std::string> modeVariables(const std::string& mode) {
    std::vector<std::string> out;
    size_t start = 0;
    while (start <= mode.size()) {
        size_t e = mode.find(',', start);
        if (e == std::string::npos) e = mode.size();
        std::string m = mode.substr(start, e - start);
        start = e + 1;
        m.erase(0, m.find_first_not_of(' '));
        m.erase(m.find_last_not_of(' ') + 1);
        if (m.empty()) continue;
        if (m == "rgb") out.insert(out.end(), {"Ci"});
        else if (m == "rgba") out.insert(out.end(), {"Ci", "a"});
        else if (m == "rgbz") out.insert(out.end(), {"Ci", "z"});
        else if (m == "rgbaz") out.insert(out.end(), {"Ci", "a", "z"});
        else if (m == "az") out.insert(out.end(), {"a", "z"});
        else if (m == "A") out.push_back("a");
        else if (m == "Z" || m == "depth") out.push_back("z");
        else if (m == "__objectid" || m == "objectid") out.push_back("id");
        else out.push_back(m);
    }
    return out;
}

// A file name without an extension takes the one of its display type, as prman's
// drivers do ("tiff" -> .tif); the framebuffer drivers write an EXR instead.
std::string withExtension(const std::string& path, const std::string& type, const SourceLoc& loc,
                          std::vector<Diagnostic>& warnings) {
    size_t slash = path.find_last_of('/');
    size_t dot = path.find_last_of('.');
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) return path;
    static const std::pair<const char*, const char*> ext[] = {
        {"openexr", ".exr"}, {"exr", ".exr"}, {"file", ".exr"}, {"tiff", ".tif"}, {"tif", ".tif"},
        {"png", ".png"}, {"jpeg", ".jpg"}, {"jpg", ".jpg"}, {"null", ".exr"}};
    for (auto& [t, e] : ext)
        if (type == t) return path + e;
    if (type == "framebuffer" || type == "it" || type == "x11")
        warnings.push_back({loc, "Display \"" + type + "\": no framebuffer here; writing " + path + ".exr"});
    else
        warnings.push_back({loc, "Display: unknown type \"" + type + "\"; writing " + path + ".exr"});
    return path + ".exr";
}

}  // namespace

void refuseOutputsOutsideRoots(const scene::SceneDesc& frame, const AovTable& table, bool mainFromCommandLine) {
    if (frame.options.writeRoots.empty()) return;  // a scene built in code
    PathRoots writable;
    writable.dirs = frame.options.writeRoots;
    for (const OutputFile& file : table.files) {
        if (file.type == "null" || (file.isMain && mainFromCommandLine)) continue;
        if (file.displays.empty() || file.displays[0] >= frame.options.displays.size()) continue;
        if (const std::string why = whyWriteRefused(file.path, writable); !why.empty())
            throw InkrayError(kExitInvalidScene, frame.options.displays[file.displays[0]].loc,
                              "Display: '" + file.path + "' " + why + "; " + kRootsAdvice);
    }
}

AovTable buildAovTable(const scene::SceneDesc& scene, const std::string& mainOverride) {
    AovTable table;
    std::vector<scene::Display> displays = scene.options.displays;
    if (displays.empty()) displays.push_back({"inkray.exr", "file", "rgba", {}, {}});
    auto findAov = [&](const std::string& name, const SourceLoc& loc) -> int {
        for (size_t i = 0; i < table.aovs.size(); ++i)
            if (table.aovs[i].name == name) return int(i);
        AovSpec spec;
        spec.name = name;
        bool found = false;
        for (const Builtin& b : kBuiltins)
            if (name == b.name) {
                spec.source = b.source, spec.components = b.components, spec.combine = b.combine, spec.format = b.format;
                found = true;
            }
        if (!found) {
            // A declared channel (DisplayChannel "color edge"), else a primvar, else undeclared.
            const scene::DisplayChannelDecl* decl = nullptr;
            for (auto& c : scene.options.channels)
                if (c.name == name) decl = &c;
            const scene::Primvar* pv = nullptr;
            for (auto& m : scene.meshes)
                if ((pv = m.findPrimvar(name))) break;
            if (decl) {
                spec.components = decl->decl.valuesPerItem();
                spec.source = pv ? AovSource::Primvar : AovSource::ShaderAov;
                if (decl->decl.type == rib::ParamType::String || decl->decl.type == rib::ParamType::Matrix)
                    sceneError(decl->loc, "DisplayChannel: \"" + name + "\" must be a float, color, point, vector or normal");
            } else if (pv) {
                spec.components = pv->components;
                spec.source = AovSource::Primvar;
            } else {
                spec.components = 3;
                spec.source = AovSource::ShaderAov;
                table.warnings.push_back({loc, "Display: \"" + name +
                                                   "\" is neither a built-in variable nor declared with DisplayChannel; assuming a color"});
            }
            std::string filter = decl ? decl->params.getString("filter", "") : "";
            if (filter == "min" || filter == "zmin") spec.combine = PixelCombine::Min;
            else if (filter == "nearest" || filter == "zmax" || filter == "closest") spec.combine = PixelCombine::Nearest;
            spec.format = (decl && decl->decl.type == rib::ParamType::Color) || (!decl && spec.components == 3)
                              ? output::ChannelFormat::Half
                              : output::ChannelFormat::Float;
        }
        spec.offset = table.totalComponents;
        table.totalComponents += spec.components;
        table.aovs.push_back(spec);
        return int(table.aovs.size() - 1);
    };
    // The pen-and-ink pass reads the beauty, the edge buffer and the ink coverage.
    if (scene.options.penink.composite) {
        const SourceLoc none;
        for (const char* n : {"Ci", "a", "N"}) findAov(n, none);
        for (const auto& [name, comps] : {std::pair<const char*, int>{"edge", 3}, {"ink", 1}}) {
            bool declared = false;
            for (auto& c : scene.options.channels) declared |= c.name == name;
            if (declared) {
                findAov(name, none);
                continue;
            }
            AovSpec spec;  // written by the shaders as output varying parameters
            spec.name = name, spec.source = AovSource::ShaderAov, spec.components = comps;
            spec.format = comps == 3 ? output::ChannelFormat::Half : output::ChannelFormat::Float;
            spec.offset = table.totalComponents;
            table.totalComponents += comps;
            table.aovs.push_back(spec);
        }
    }
    for (size_t di = 0; di < displays.size(); ++di) {
        const scene::Display& d = displays[di];
        // -o renames the first Display's file, and with it every "+" Display that
        // writes into that same file.
        std::string path = !mainOverride.empty() && d.name == displays[0].name ? mainOverride : d.name;
        path = withExtension(path, d.type, d.loc, table.warnings);
        OutputFile* file = nullptr;
        for (auto& f : table.files)
            if (f.path == path) file = &f;
        if (!file) {
            table.files.push_back(OutputFile{path, d.type, {}, di == 0, {}});
            file = &table.files.back();
        }
        file->displays.push_back(di);
        for (const std::string& var : modeVariables(d.mode)) {
            int a = findAov(var, d.loc);
            if (std::find(file->aovs.begin(), file->aovs.end(), a) == file->aovs.end()) file->aovs.push_back(a);
        }
        if (file->aovs.empty()) sceneError(d.loc, "Display: empty mode \"" + d.mode + "\"");
    }
    // Channel names: the primary colour is R G B (A, Z); other variables are
    // layers "name.R" ..., single floats keep their name.
    for (AovSpec& a : table.aovs) {
        if (a.name == "Ci") a.channelNames = {"R", "G", "B"};
        else if (a.name == "a") a.channelNames = {"A"};
        else if (a.name == "z") a.channelNames = {"Z"};
        else a.channelNames = layerChannels(a.name, a.components);
    }
    return table;
}

}  // namespace inkray::render

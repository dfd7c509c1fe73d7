// Output variables: what each Display asks for ("rgba", "z", "N", an AOV name),
// how it is computed at a sample, how samples are combined into a pixel, and
// which channels it becomes in the file.
#pragma once
#include <string>
#include <vector>

#include "output/image.h"
#include "scene/scene_desc.h"

namespace inkray::render {

enum class AovSource {
    Ci, Alpha, Oi, Z, P, N, Ng, St, S, T, U, V, ObjectId, Cs, Os, DPdu, DPdv,
    Primvar,    // a primitive variable by name
    ShaderAov,  // an output variable a shader writes (ShadingOutputs::aovs)
};

enum class PixelCombine {
    Filter,   // weighted by the pixel filter
    Min,      // smallest value among the pixel's own samples (depth)
    Nearest,  // value of the sample nearest the pixel centre (ids)
};

struct AovSpec {
    std::string name;  // "Ci", "a", "z", "N", "edge", ...
    AovSource source = AovSource::Ci;
    int components = 3;
    PixelCombine combine = PixelCombine::Filter;
    output::ChannelFormat format = output::ChannelFormat::Half;
    std::vector<std::string> channelNames;
    int offset = 0;  // first float of this AOV in a sample's value vector
};

struct OutputFile {
    std::string path;
    std::string type;          // Display type
    std::vector<int> aovs;     // indices into the AOV table, in channel order
    bool isMain = false;       // the first Display (the one -o renames)
    std::vector<size_t> displays;  // which Display requests feed this file
};

struct AovTable {
    std::vector<AovSpec> aovs;
    std::vector<OutputFile> files;
    int totalComponents = 0;
    // What building the table found to warn about (a Display type with no
    // framebuffer here, an undeclared channel): the renderer reports them.
    std::vector<Diagnostic> warnings;
};

// Builds the table from the scene's Display and DisplayChannel requests. Throws
// sceneError for a mode it cannot satisfy. `mainOverride` replaces the first
// Display's file name (`-o`). With no Display, writes "inkray.exr" rgba.
// A scene's own Display names may write only below the current folder or into
// an allowed folder (docs/cli.md, "What a scene can touch"); the first Display is
// the user's when -o renamed it. Throws (exit 3) at the Display request.
void refuseOutputsOutsideRoots(const scene::SceneDesc& frame, const AovTable& table, bool mainFromCommandLine);

AovTable buildAovTable(const scene::SceneDesc& scene, const std::string& mainOverride);

}  // namespace inkray::render

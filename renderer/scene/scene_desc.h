// The scene description: plain data, built from RIB by the SceneBuilder and read by
// the Embree scene builder and the renderer. No Embree, no OIIO, no behaviour.
#pragma once
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "rib/params.h"
#include "scene/trim.h"
#include "util/diagnostics.h"
#include "util/math.h"
#include "inkray/source_loc.h"

namespace inkray::scene {

// How a primitive variable is stored after triangulation.
enum class PrimvarStorage {
    Constant,   // one item
    Triangle,   // one item per triangle (RenderMan "uniform": per face)
    Vertex,     // one item per vertex, interpolated ("vertex" and "varying")
    Corner,     // three items per triangle ("facevarying")
};

struct Primvar {
    std::string name;
    rib::ParamType type = rib::ParamType::Float;
    int components = 1;  // floats per item
    PrimvarStorage storage = PrimvarStorage::Vertex;
    std::vector<float> data;
};

// A bound shader: name, parameter values, and the "shader" space at the binding.
struct ShaderRef {
    std::string name;
    rib::ParamList params;
    M44d shaderToWorld;
    SourceLoc loc;
    bool empty() const { return name.empty(); }
};

// One layer of object-space streamline hatching: Attribute "strokes" (docs/strokes.md).
// What a stroke layer draws: evenly spaced streamlines of a direction field, or
// the mesh's feature lines (silhouettes, creases, borders).
enum class StrokeLines { Streamlines, Contours, Sections, Contouring, Curves };
// How a section layer's planes are placed (docs/sections.md).
enum class SectionPlanes { Parallel, Axis, Spline, Skeleton };

// Perspective contouring (lines "contouring"; docs/contouring.md): sections along
// an axis curve whose width and spacing follow the emphasis rules around regions
// of interest, and a silhouette that thins towards their horizons.
struct ContouringRules {
    // ROIs as [start, end] fractions of the axis's arc length, sorted, apart.
    std::vector<std::pair<float, float>> rois;
    std::vector<V3f> roiCurve;   // a closed curve (world space) projected onto the surface: one more ROI, and its highlight
    float scale = 1.5f;          // s of value = s - d, in ROI half-lengths
    float horizonWidth = 3;      // line width at a ROI's horizon, pixels
    float horizonSpacing = 2.5f; // spacing at a horizon, x the layer's spacing
    float silhouette = 1.5f;     // silhouette width at a ROI's border, pixels (0: no silhouette)
    float jitter = 0.05f;        // random width variation of each contour line (+-, fraction)
    // Function curves outside the ROIs: (x, y) pairs, x from 0 (the ROI's border)
    // to 1 (the axis's end, or halfway to the next ROI), y multiplying the value at
    // the border. Empty: constant.
    std::vector<float> widthBefore, widthAfter, spacingBefore, spacingAfter, silhouetteBefore, silhouetteAfter;
};

struct StrokeLayer {
    StrokeLines lines = StrokeLines::Streamlines;  // "string lines"
    // Contour layers: which feature lines, and the dihedral angle of a crease.
    bool silhouettes = true, creases = true, borders = true;
    float creaseAngle = 30;           // degrees
    std::string field = "curvature";  // the direction field's source: "curvature" or "fluid" (docs/fluid.md)
    V3f gravity{0, -9.81f, 0};        // field "fluid": world space, sets the drawing direction
    float sphH = 0;                   // field "fluid": smoothing length h, object units (0: from the particles)
    int sphSteps = 2;                 // field "fluid": solver steps
    float fluidHighlight = 0.4f;      // field "fluid": theta1, fluid_d above it has no lines
    float fluidShadow = 0.05f;        // field "fluid": theta2, fluid_d below it cross-hatches (rotated layers)
    float rotation = 0;               // degrees, about the normal
    float spacing = 0;                // object units (0: from pixelSpacing)
    float pixelSpacing = 6;           // target screen pixels, when spacing is 0
    float step = 0.25f;               // integration step, x spacing
    float minLength = 3;              // x spacing
    V3f color{0, 0, 0};
    // The default formulas lay down the tone 1 - light (at most 0.9) as lines of
    // width tone x spacing, widened where the lines are further apart than the
    // spacing (`gap`, up to 1.5 times: a lone line does not swell into a blob; the
    // taper thins them where they are closer), never thinner
    // than a 1-pixel pen: below that the line breaks into dots of that pen.
    static constexpr const char* kToneWidth = "max(min(1 - light, 0.9) * spacing * clamp(gap, 1, 1.5), 1)";
    static constexpr const char* kToneDensity = "min(min(1 - light, 0.9) * spacing * clamp(gap, 1, 1.5), 1)";
    // Section layers half-tone the shaded frame instead (Deussen et al.): `tone`
    // is its darkness under the line.
    static constexpr const char* kSectionWidth = "max(min(tone, 0.9) * spacing * clamp(gap, 1, 1.5), 1)";
    static constexpr const char* kSectionDensity = "min(min(tone, 0.9) * spacing * clamp(gap, 1, 1.5), 1)";
    // Fluid layers (field "fluid", docs/fluid.md): the paper's tone levels by
    // fluid_d: nothing above theta1, lines of thickness 2 - d below it; a layer turned
    // (rotation, the cross field) only below theta2. Filled in by the builder.
    static std::string fluidWidth(float threshold) {
        return "(1 - step(" + std::to_string(threshold) + ", fluid_d)) * (2 - fluid_d) * 0.8";
    }
    // Contouring layers draw the emphasis rules' width (`rule`, pixels).
    static constexpr const char* kContouringWidth = "rule";
    static constexpr const char* kContouringDensity = "1";
    std::string width = kToneWidth;   // formula (pixels), or empty with `shader`
    std::string density = kToneDensity;  // formula, 0..1
    std::string shader;               // a stroke shader with output width / density
    SourceLoc widthLoc, densityLoc;   // where the formulas were written
    float dotSpacing = 1;             // minimum dot distance, pixels; closer is drawn solid
    float taper = 1;                  // 0..1: how much nearby lines thin a line
    float tipLength = 1;              // lines thin to a point over this length at their ends, x spacing
    float minPiece = 4;               // visible pieces shorter than this (pixels) are dropped; 0 keeps all
    float silhouetteFade = 0.2f;      // streamlines thin to nothing as |N.V| falls below this; 0: off
    float smoothing = 1;              // field smoothing strength (higher: smoother)
    float homogeneity = 0.8f;         // field: neighbourhood agreement kept
    float anisotropy = 0.2f;          // field: curvature anisotropy kept
    float tipApproach = 1;            // how near a line may come to another's tip, x stop distance
    bool twoSided = false;            // draw lines on back faces too
    // Section layers (lines "sections"): parallel planes with `planeNormal` (in the
    // object's space, or the world's when normalInWorld), or planes perpendicular
    // to the `axis` curve (world space) at uniform arc length.
    SectionPlanes planes = SectionPlanes::Parallel;
    V3f planeNormal{0, 0, 1};
    bool normalInWorld = false;
    std::vector<V3f> axis;
    int axisSmoothing = 0;            // Chaikin reverse-subdivision passes on the axis
    // Planes "spline": control planes (points and normals, world space) and how many
    // planes are interpolated between each two.
    std::vector<V3f> controlPoints, controlNormals;
    int between = 8;
    float keepNear = 2;               // axis planes: chains within this x the nearest one's distance
    float minBranch = 0.1f;           // planes "skeleton": shorter leaf branches (x the object's size) pruned
    ContouringRules contouring;       // lines "contouring"
    std::string toneSource = "Ci";    // the frame output the `tone` symbol reads
    float halo = 0;                   // pixels of paper around the lines drawn after the first quarter (sections: 1)
    SourceLoc loc;                    // the Attribute (for problems found when the lines are made)
};

struct Attributes {
    V3f color{1, 1, 1};
    V3f opacity{1, 1, 1};
    int sides = 2;
    ShaderRef surface;
    ShaderRef displacement;
    ShaderRef atmosphere;
    std::vector<uint32_t> lights;  // indices into SceneDesc::lights that illuminate
    std::string identifier;        // Attribute "identifier" "name"
    float shadingRate = 1;
    // ShadingRate was given: with more than one sample per pixel, samples of a pixel
    // on this surface share shading in cells of about ShadingRate pixels (REYES's
    // micropolygons; docs/rib.md "ShadingRate"). Otherwise every sample is shaded.
    bool shadingRateGiven = false;
    // Every other Attribute "group" "name" value, by "group:name" (user, visibility, ...).
    std::map<std::string, rib::Param> extra;
    std::vector<StrokeLayer> strokes;  // Attribute "strokes": empty = no streamlines
};

// A triangle mesh; every RIB primitive becomes one (quadrics and patches are
// tessellated, subdivision surfaces refined by OpenSubdiv).
struct Mesh {
    std::string kind;  // the request that made it, for messages ("Sphere", "PointsPolygons")
    SourceLoc loc;
    // Problems found while making it (a NaN point, an unknown subdivision tag): the
    // scene builder reports them when it adds the mesh, and clears them.
    std::vector<Diagnostic> warnings;
    std::vector<V3f> P;
    std::vector<uint32_t> indices;  // 3 per triangle
    std::vector<V3f> N;             // per vertex, optional; empty means faceted (Ng)
    bool derivedNormals = false;    // N computed from the surface (follows Orientation)
    std::vector<V2f> uv;            // per vertex surface parameters, optional
    std::vector<V3f> dPdu, dPdv;    // per vertex, optional
    std::vector<Primvar> primvars;
    bool flipNormals = false;  // Orientation says the geometric normal points inward
    bool cameraVisible = true;  // Attribute "visibility" "int camera" [1]
    bool castsShadows = true;   // Attribute "visibility" "int transmission" [1]
    uint32_t attributes = 0;   // index into SceneDesc::attributes
    uint32_t objectId = 0;     // 1-based object identifier (0 is background)
    int master = -1;           // >= 0: part of object master `master`, in its space
    M44d objectToWorld;        // "object" space of the request (master space for masters)
    std::vector<V3f> objectP, objectN;  // P and N before the transform (meshes with stroke layers only)
    // Curves primitives: each curve's centre line as sampled for its ribbon (object
    // space), with the ribbon triangle at each sample and the width there (object
    // units), for stroke layers of kind "curves" (explicit ink lines).
    struct CurveLine {
        std::vector<V3f> points;
        std::vector<uint32_t> triangles;
        std::vector<float> widths;
    };
    std::vector<CurveLine> curveLines;
    // NuPatch trim curves (null: untrimmed): hits on the triangles flagged in
    // trimTested (one byte per triangle) are kept or dropped by their uv.
    std::shared_ptr<const TrimRegion> trim;
    std::vector<uint8_t> trimTested;

    size_t triangleCount() const { return indices.size() / 3; }
    const Primvar* findPrimvar(const std::string& name) const {
        for (auto& p : primvars)
            if (p.name == name) return &p;
        return nullptr;
    }
};

enum class LightType { Ambient, Distant, Point, Spot };

struct Light {
    std::string shader;  // "distantlight", "pointlight", "spotlight", "ambientlight"
    LightType type = LightType::Distant;
    SourceLoc loc;
    V3f color{1, 1, 1};  // lightcolor * intensity
    V3f from{0, 0, 0}, to{0, 0, 1};  // world space
    float coneAngle = 0.5236f, coneDeltaAngle = 0.0873f, beamDistribution = 2;
    bool shadows = false;  // "shadowname" "raytrace" or Attribute "light" "shadows" "on"
    M44d shaderToWorld;    // the light shader's "shader" space
    rib::ParamList params;
};

struct ObjectMaster {
    std::string name;
    std::vector<uint32_t> meshes;  // indices into SceneDesc::meshes
};

struct Instance {
    uint32_t master = 0;
    M44d objectToWorld;
    SourceLoc loc;
};

enum class ProjectionType { Perspective, Orthographic };

struct Camera {
    ProjectionType projection = ProjectionType::Orthographic;  // RI default
    float fov = 90;
    M44d worldToCamera;  // camera space: left-handed, +z forward, +y up
    bool screenWindowSet = false;
    float screenWindow[4] = {-1, 1, -1, 1};
    float nearClip = 1e-4f;
    float farClip = std::numeric_limits<float>::infinity();
};

struct Display {
    std::string name;  // file name
    std::string type;  // "file", "exr", "openexr", "png", "tiff", ...
    std::string mode;  // "rgb", "rgba", "z", an AOV name, or a comma list
    rib::ParamList params;
    SourceLoc loc;
};

struct DisplayChannelDecl {
    std::string name;
    rib::ParamDecl decl;
    rib::ParamList params;
    SourceLoc loc;
};

// Option "penink": the renderer's own outline and paper pass (docs/penink.md).
struct PeninkOptions {
    bool composite = false;          // "int composite"
    float facingThreshold = 0.25f;   // edge buffer R (facing ratio) gradient per pixel
    float depthThreshold = 0.05f;    // edge buffer G (depth) gradient per pixel
    float objectThreshold = 0.02f;   // edge buffer B (object) difference
    float creaseAngle = 30;          // degrees: an edge where the shading normal turns more between neighbours; 0 or 180: off
    float outlineWidth = 1.5f;       // pixels
    float outlineSoftness = 0.5f;    // Gaussian sigma in pixels; 0: hard
    float outlineStrength = 1;
    V3f paperColor{1, 1, 1};
    V3f penColor{0, 0, 0};
    std::string paperTexture;        // an image stretched over the frame
    float paperGrain = 0;            // 0..1: a procedural grain
    // Level-of-detail settings of the hatching shaders (shaders/include/inkray/hatching.h),
    // read by them as option("penink:<name>"); negative: not set (the shader's default).
    float autoLod = -1;              // "autolod": 1 lines keep their size on screen, 0 fixed in shader space
    float pixelSpacing = -1;         // "pixelspacing": line spacing on screen, pixels
    float minWidth = -1;             // "minwidth": thinnest line, pixels
    float maxWidth = -1;             // "maxwidth": widest line, pixels
    float maxCoverage = -1;          // "maxcoverage": darkest tone, 0..1
    float filterScale = -1;          // "filterscale": line filter width, in pixel footprints
};

// Option "strokes": how the stroke layers meet the frame.
enum class StrokeComposite { Over, Multiply, Replace };
struct StrokeOptions {
    V3f background{1, 1, 1};  // the paper of SVG/PDF output and of "replace"
    StrokeComposite composite = StrokeComposite::Over;
    std::string cacheDir;     // "string cache": where lines are cached ("" = default, "off")
};

struct Options {
    int xres = 640, yres = 480;
    float pixelAspect = 1;
    float frameAspect = -1;  // <= 0: xres*pixelAspect/yres
    float crop[4] = {0, 1, 0, 1};
    float xsamples = 2, ysamples = 2;  // RI default
    std::string filter = "gaussian";
    float filterWidth[2] = {2, 2};
    float gain = 1, gamma = 1;
    std::vector<Display> displays;
    std::vector<DisplayChannelDecl> channels;
    uint64_t seed = 0;
    int frame = 0;
    bool numbered = false;  // inside FrameBegin n ... FrameEnd (a frame of a batch)
    // Quadric and patch segments around a full turn: 0 picks them from the size on
    // screen (chords within 0.05 pixel x ShadingRate), else this fixed number.
    int tessellation = 0;
    int maxTessellation = 512;
    float frameSeconds = 0;  // Option "limits" "float frameseconds": a frame's wall-clock limit (0: none)
    int subdivLevel = 3;
    V3f background{0, 0, 0};
    std::string sceneFile;
    // Option "searchpath": folders for shaders and textures.
    std::vector<std::string> shaderPath, texturePath;
    // What the scene may read and write (util/confinement.h): canonical folders.
    // Empty read roots: no confinement (scenes built in code, tests).
    std::vector<std::string> readRoots, writeRoots;
    int shaderOptimize = 2;
    int traceMaxDepth = 2;
    // Hider "hidden" "int jitter": -1 (default) jitters the samples unless there is
    // one per pixel (then the pixel centre is sampled); 0 never, 1 always.
    int jitter = -1;
    // PixelVariance: above 0, adaptive sampling (docs/rib.md): a pixel takes
    // minSamples samples (Hider "hidden" "int minsamples"; 0: the square root of
    // PixelSamples x PixelSamples, at least 4), then doubles them
    // until the estimated variance of its value is at most this, or it has
    // PixelSamples x PixelSamples. 0 (the default): every pixel takes them all.
    float pixelVariance = 0;
    int minSamples = 0;
    // One sample per pixel: a pixel whose surface's depth changes by more than
    // footprintDepth of itself to a neighbouring pixel's (a plane towards the horizon,
    // a grazing view) takes footprintSamples x footprintSamples more, jittered over
    // the pixel (Hider "hidden" "int footprintsamples" [6] "float footprintdepth"
    // [0.02]; 0 or 1 samples: off). The filter built from a sample's derivatives
    // cannot be the pixel's average where the footprint is that far from linear.
    int footprintSamples = 6;
    float footprintDepth = 0.02f;
    // Hider "hidden" "int samplesshade" [1]: every sample shaded, whatever ShadingRate
    // says (0, the default: an explicit ShadingRate shares shading within a pixel).
    bool everySampleShaded = false;
    PeninkOptions penink;
    StrokeOptions strokes;
};

// The screen window in effect: ScreenWindow if given, else RenderMan's default
// from the frame aspect ratio ([-a, a] x [-1, 1] for a >= 1).
inline void effectiveScreenWindow(const Options& o, const Camera& c, float out[4]) {
    if (c.screenWindowSet) {
        for (int i = 0; i < 4; ++i) out[i] = c.screenWindow[i];
        return;
    }
    float aspect = o.frameAspect > 0 ? o.frameAspect : float(o.xres) * o.pixelAspect / float(o.yres);
    if (aspect >= 1) out[0] = -aspect, out[1] = aspect, out[2] = -1, out[3] = 1;
    else out[0] = -1, out[1] = 1, out[2] = -1 / aspect, out[3] = 1 / aspect;
}

struct SceneDesc {
    // Files this frame was built from: the RIB, its archives, mesh files (for
    // watchers; shaders are listed by the shader library).
    std::vector<std::string> inputFiles;
    Options options;
    Camera camera;
    std::vector<Attributes> attributes;
    std::vector<Mesh> meshes;
    std::vector<Light> lights;
    std::vector<ObjectMaster> masters;
    std::vector<Instance> instances;
    std::map<std::string, M44d> coordinateSystems;  // space -> world
    std::vector<std::string> objectNames;           // objectId - 1 -> identifier name

    size_t triangleCount() const {
        size_t n = 0;
        for (auto& m : meshes) n += m.triangleCount();
        return n;
    }
};

}  // namespace inkray::scene

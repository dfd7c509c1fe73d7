// The scene builder: a RibTarget that keeps the RenderMan graphics state stack and
// produces one plain SceneDesc per frame (at WorldEnd), handed to a FrameSink.
#pragma once
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "rib/parser.h"
#include "rib/rib_target.h"
#include "scene/mesh_io.h"
#include "scene/scene_desc.h"
#include "scene/tessellate.h"

namespace inkray::scene {

struct BuilderOptions {
    bool allowRunProgram = false;  // Procedural "RunProgram" runs a program: off unless asked
    std::vector<std::string> extraRoots;  // --allow-path: more folders the scene may read and write
    rib::FrameControl* frames = nullptr;  // batches: frame selection and per-frame failures
    MeshFileCache* meshes = nullptr;      // mesh files kept across frames (a Session's); null: read each time
    Diagnostics* diagnostics = nullptr;   // where warnings go; null: a reporter of the builder's own (stderr)
};

using Loc = SourceLoc;
using FrameSink = std::function<void(SceneDesc&& frame)>;

class SceneBuilder : public rib::RibTarget {
public:
    SceneBuilder(FrameSink sink, BuilderOptions options = {});

    // Parses a top-level RIB file ("-" for stdin) and everything it includes.
    void parseFile(const std::string& path);
    void parseString(const std::string& text, const std::string& name);

    int framesEmitted() const { return framesEmitted_; }

    // --- RibTarget
    void version(const Loc&, float) override {}
    void declare(const Loc&, const std::string&, const std::string&) override {}
    void option(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void attribute(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void frameBegin(const Loc&, int frame) override;
    void frameEnd(const Loc&) override;
    void worldBegin(const Loc&) override;
    void worldEnd(const Loc&) override;
    void attributeBegin(const Loc&) override;
    void attributeEnd(const Loc&) override;
    void transformBegin(const Loc&) override;
    void transformEnd(const Loc&) override;
    void format(const Loc&, int x, int y, float a) override;
    void frameAspectRatio(const Loc&, float a) override;
    void screenWindow(const Loc&, float l, float r, float b, float t) override;
    void cropWindow(const Loc&, float x0, float x1, float y0, float y1) override;
    void clipping(const Loc&, float n, float f) override;
    void projection(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void pixelSamples(const Loc&, float x, float y) override;
    void pixelFilter(const Loc&, const std::string& name, float x, float y) override;
    void exposure(const Loc&, float gain, float gamma) override;
    void quantize(const Loc&, const std::string&, int, int, int, float) override;
    void display(const Loc&, const std::string& name, const std::string& type, const std::string& mode,
                 const rib::ParamList& p) override;
    void displayChannel(const Loc&, const std::string& channel, const rib::ParamList& p) override;
    void hider(const Loc&, const std::string& type, const rib::ParamList& p) override;
    void shadingRate(const Loc&, float rate) override;
    // Accepted without effect (docs/rib.md): inkray ray traces every pixel sample.
    void shadingInterpolation(const Loc&, const std::string&) override {}
    void pixelVariance(const Loc& loc, float variance) override;
    void shutter(const Loc&, float, float) override {}
    void depthOfField(const Loc& loc, float fstop, float, float) override;
    void camera(const Loc&, const std::string&, const rib::ParamList&) override {}
    void imager(const Loc& loc, const std::string& name, const rib::ParamList&) override;
    void matte(const Loc& loc, bool on) override;
    void bound(const Loc&, const std::array<float, 6>&) override {}
    void geometricApproximation(const Loc&, const std::string&, float) override {}
    void identity(const Loc&) override;
    void transform(const Loc&, const rib::Matrix16& m) override;
    void concatTransform(const Loc&, const rib::Matrix16& m) override;
    void translate(const Loc&, float x, float y, float z) override;
    void rotate(const Loc&, float a, float x, float y, float z) override;
    void scale(const Loc&, float x, float y, float z) override;
    void skew(const Loc&, float a, float x1, float y1, float z1, float x2, float y2, float z2) override;
    void coordinateSystem(const Loc&, const std::string& name) override;
    void coordSysTransform(const Loc&, const std::string& name) override;
    void color(const Loc&, const V3f& c) override;
    void opacity(const Loc&, const V3f& c) override;
    void sides(const Loc&, int s) override;
    void orientation(const Loc&, const std::string& o) override;
    void reverseOrientation(const Loc&) override;
    void surface(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void displacement(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void atmosphere(const Loc&, const std::string& name, const rib::ParamList& p) override;
    void lightSource(const Loc&, const std::string& name, const rib::Handle& h, const rib::ParamList& p) override;
    void addLight(const Loc&, const std::string& name, const rib::Handle& h, const rib::ParamList& p, const M44d& toWorld);
    void illuminate(const Loc&, const rib::Handle& h, bool on) override;
    void sphere(const Loc&, float r, float z0, float z1, float tm, const rib::ParamList& p) override;
    void cylinder(const Loc&, float r, float z0, float z1, float tm, const rib::ParamList& p) override;
    void cone(const Loc&, float h, float r, float tm, const rib::ParamList& p) override;
    void disk(const Loc&, float h, float r, float tm, const rib::ParamList& p) override;
    void torus(const Loc&, float R, float r, float p0, float p1, float tm, const rib::ParamList& p) override;
    void paraboloid(const Loc&, float r, float z0, float z1, float tm, const rib::ParamList& p) override;
    void hyperboloid(const Loc&, const V3f& a, const V3f& b, float tm, const rib::ParamList& p) override;
    void polygon(const Loc&, int n, const rib::ParamList& p) override;
    void generalPolygon(const Loc&, const std::vector<int>& n, const rib::ParamList& p) override;
    void curves(const Loc& loc, const std::string& type, const std::vector<int>& nvertices, const std::string& wrap,
                const rib::ParamList& params) override;
    void points(const Loc& loc, int npoints, const rib::ParamList& params) override;
    void blobby(const Loc& loc, int nleaf, const std::vector<int>& code, const std::vector<float>& floats,
                const std::vector<std::string>& strings, const rib::ParamList& params) override;
    void pointsPolygons(const Loc&, const std::vector<int>& n, const std::vector<int>& v,
                        const rib::ParamList& p) override;
    void pointsGeneralPolygons(const Loc&, const std::vector<int>& l, const std::vector<int>& n,
                               const std::vector<int>& v, const rib::ParamList& p) override;
    void basis(const Loc&, const rib::Basis& u, int us, const rib::Basis& v, int vs) override;
    void patch(const Loc&, const std::string& type, const rib::ParamList& p) override;
    void patchMesh(const Loc&, const std::string& type, int nu, const std::string& uw, int nv,
                   const std::string& vw, const rib::ParamList& p) override;
    void nuPatch(const Loc&, const rib::NuPatchArgs& a, const rib::ParamList& p) override;
    void trimCurve(const Loc&, const rib::TrimCurveArgs& a) override;
    void subdivisionMesh(const Loc&, const std::string& scheme, const std::vector<int>& nv,
                         const std::vector<int>& v, const std::vector<std::string>& tags,
                         const std::vector<int>& nargs, const std::vector<int>& intargs,
                         const std::vector<float>& floatargs, const rib::ParamList& p) override;
    void geometry(const Loc&, const std::string& type, const rib::ParamList& p) override;
    void objectBegin(const Loc&, const rib::Handle& h) override;
    void objectEnd(const Loc&) override;
    void objectInstance(const Loc&, const rib::Handle& h) override;
    void readArchive(const Loc&, const std::string& name) override;
    void procedural(const Loc&, const std::string& type, const std::vector<std::string>& args,
                    const std::array<float, 6>& bound) override;
    void motionBegin(const Loc&, const std::vector<float>& times) override;
    void motionEnd(const Loc&) override;
    void endOfInput(const Loc&) override;
    void abandonFrame(const Loc&) override;

private:
    uint64_t maxRibBytes_ = rib::kDefaultMaxRibBytes;
    // Option "limits" "int megatriangles": the triangles one frame may hold (about
    // 150 bytes each, with its BVH).
    uint64_t maxTriangles_ = 64'000'000, frameTriangles_ = 0;  // Option "limits" "int ribmegabytes": archives read after it
    Diagnostics ownDiag_;  // when the options give none
    enum class Orient { Outside, Inside, LH, RH };
    struct GState {
        M44d ctm;  // object -> world inside the world block, object -> camera before it
        Attributes attrs;
        uint64_t attrsVersion = 0;  // changes whenever attrs may have changed
        Orient orient = Orient::Outside;
        rib::Basis ubasis, vbasis;
        int ustep = 3, vstep = 3;
        std::shared_ptr<const TrimRegion> trim;  // TrimCurve: cuts the NuPatches that follow
    };
    GState& gs() { return stack_.back(); }
    const GState& gs() const { return stack_.back(); }
    // The attributes, for changing: gives the state a new version number.
    Attributes& mutAttrs() {
        gs().attrsVersion = ++versionCounter_;
        return gs().attrs;
    }
    bool skipMotionSample(const Loc& loc);
    void applyTransform(const Loc& loc, const M44d& m);  // CTM = m * CTM
    void addMesh(Mesh&& mesh);
    void quadric(const Loc& loc, const char* request, const QuadricArgs& q, const rib::ParamList& p);
    // Segments per full turn for a primitive bounded by (center, radius) in object space.
    // A sphere about `center` of `radius` (object space) on screen: its radius in
    // pixels; infinite around the camera or where the placement is unknown, negative
    // wholly behind the camera.
    // The camera in the current object space (for Curves and Points).
    ViewInObject viewInObject() const;
    double radiusInPixels(const V3f& center, float radius) const;
    int segmentsFor(const V3f& center, float radius) const;
    std::string resolve(const Loc& loc, const std::string& request, const std::string& name,
                        const std::string& pathKind);
    std::vector<std::string> searchPath(const std::string& kind) const;
    void includeFile(const Loc& loc, const std::string& path);
    void runProgram(const Loc& loc, const std::vector<std::string>& args);
    void requireWorld(const Loc& loc, const char* request);
    void resetFrameState();

    FrameSink sink_;
    BuilderOptions options_;
    Diagnostics& diag_;  // options_.diagnostics or ownDiag_
    rib::DeclarationTable decls_;
    SceneDesc scene_;
    // Options saved at FrameBegin and restored at FrameEnd.
    std::vector<std::pair<Options, Camera>> frameSaved_;
    std::vector<GState> stack_;
    bool inWorld_ = false;
    int motionDepth_ = 0, motionSample_ = 0;
    int currentMaster_ = -1;
    std::map<std::string, uint32_t> lightHandles_;   // handle key -> light index
    // Lights declared before WorldBegin, in camera space; added at WorldBegin.
    struct PendingLight {
        SourceLoc loc;
        std::string name;
        rib::Handle handle;
        rib::ParamList params;
        M44d toCamera;
    };
    std::vector<PendingLight> pendingLights_;
    std::vector<size_t> framePendingLights_;  // pendingLights_.size() at each open FrameBegin
    std::map<std::string, uint32_t> objectHandles_;  // handle key -> master index
    std::map<std::string, uint32_t> objectIds_;      // identifier name -> id
    std::map<std::string, std::string> searchPaths_;
    std::vector<size_t> frameStackDepth_;  // graphics-state depth at each open FrameBegin  // "shader"/"archive"/"texture"/"procedural"
    std::set<std::string> inputFiles_;               // every file read so far
    std::vector<std::string> includeStack_;           // canonical paths being read, for cycles
    std::vector<std::string> roots_;                  // folders inputs may come from (canonical)
    std::vector<std::string> writeRoots_;             // folders outputs may go to (canonical)
    void addRoot(std::vector<std::string>& list, const std::string& dir);
    bool readable(const std::string& canon) const;
    std::string topDir_;
    std::set<std::string> warnedShaders_;
    uint64_t versionCounter_ = 0, storedVersion_ = 0;
    int framesEmitted_ = 0;
    bool frameOpen_ = false;
    bool worldSeen_ = false;
};

}  // namespace inkray::scene

#include "scene/subdiv.h"

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <algorithm>
#include <map>
#include <memory>

#include "scene/tessellate.h"
#include "util/diagnostics.h"

namespace inkray::scene {

namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

namespace {

// A view of item i of a strided float buffer, in the shape PrimvarRefiner wants.
struct Item {
    float* data;
    int n;
    void Clear() {
        for (int i = 0; i < n; ++i) data[i] = 0;
    }
    void AddWithWeight(const Item& src, float w) {
        for (int i = 0; i < n; ++i) data[i] += w * src.data[i];
    }
};
struct Buffer {
    float* base;
    int n;
    Item operator[](int i) const { return Item{base + size_t(i) * size_t(n), n}; }
};

}  // namespace

Mesh subdivideMesh(const SourceLoc& loc, const std::string& scheme, const std::vector<int>& nverts,
                   const std::vector<int>& verts, const std::vector<std::string>& tags, const std::vector<int>& nargs,
                   const std::vector<int>& intargs, const std::vector<float>& floatargs, const rib::ParamList& params,
                   int level) {
    const std::string req = "SubdivisionMesh";
    if (scheme != "catmull-clark") sceneError(loc, req + ": unsupported scheme '" + scheme + "' (catmull-clark)");
    // Validate the topology with the polygon rules (counts, indices, primvar sizes).
    std::vector<int> ones(nverts.size(), 1);
    Mesh cage = buildPolygonMesh(loc, req, ones, nverts, verts, params);
    const rib::Param* P = params.find("P");
    int nP = int(P->floats.size() / 3);

    std::vector<int> creasePairs, corners, holes;
    std::vector<float> creaseW, cornerW;
    Sdc::Options sdcOptions;
    sdcOptions.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_NONE);
    sdcOptions.SetFVarLinearInterpolation(Sdc::Options::FVAR_LINEAR_CORNERS_ONLY);
    if (nargs.size() != 2 * tags.size())
        sceneError(loc, req + ": " + std::to_string(tags.size()) + " tags need " + std::to_string(2 * tags.size()) +
                            " argument counts, got " + std::to_string(nargs.size()));
    size_t ii = 0, fi = 0;
    for (size_t t = 0; t < tags.size(); ++t) {
        int ni = nargs[2 * t], nf = nargs[2 * t + 1];
        if (ni < 0 || nf < 0 || ii + size_t(ni) > intargs.size() || fi + size_t(nf) > floatargs.size())
            sceneError(loc, req + ": tag '" + tags[t] + "' asks for more arguments than given");
        const int* ia = intargs.data() + ii;
        const float* fa = floatargs.data() + fi;
        auto vertexOk = [&](int v) {
            if (v < 0 || v >= nP)
                sceneError(loc, req + ": tag '" + tags[t] + "' names vertex " + std::to_string(v) + ", out of range");
        };
        if (tags[t] == "crease") {
            if (ni < 2 || nf < 1) sceneError(loc, req + ": crease needs at least 2 vertices and a sharpness");
            for (int k = 0; k + 1 < ni; ++k) {
                vertexOk(ia[k]);
                vertexOk(ia[k + 1]);
                creasePairs.push_back(ia[k]);
                creasePairs.push_back(ia[k + 1]);
                creaseW.push_back(fa[nf == 1 ? 0 : std::min(k, nf - 1)]);
            }
        } else if (tags[t] == "corner") {
            if (nf < 1) sceneError(loc, req + ": corner needs a sharpness");
            for (int k = 0; k < ni; ++k) {
                vertexOk(ia[k]);
                corners.push_back(ia[k]);
                cornerW.push_back(fa[nf == 1 ? 0 : std::min(k, nf - 1)]);
            }
        } else if (tags[t] == "hole") {
            for (int k = 0; k < ni; ++k) {
                if (ia[k] < 0 || size_t(ia[k]) >= nverts.size())
                    sceneError(loc, req + ": hole names face " + std::to_string(ia[k]) + ", out of range");
                holes.push_back(ia[k]);
            }
        } else if (tags[t] == "interpolateboundary") {
            int mode = ni > 0 ? ia[0] : 1;
            sdcOptions.SetVtxBoundaryInterpolation(mode == 2 ? Sdc::Options::VTX_BOUNDARY_EDGE_ONLY
                                                             : Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER);
        } else if (tags[t] == "facevaryinginterpolateboundary") {
            // RenderMan 0..3 -> OpenSubdiv's face-varying linear interpolation modes.
            static const Sdc::Options::FVarLinearInterpolation modes[] = {
                Sdc::Options::FVAR_LINEAR_NONE, Sdc::Options::FVAR_LINEAR_CORNERS_ONLY,
                Sdc::Options::FVAR_LINEAR_CORNERS_PLUS1, Sdc::Options::FVAR_LINEAR_BOUNDARIES};
            int mode = ni > 0 ? std::clamp(ia[0], 0, 3) : 1;
            sdcOptions.SetFVarLinearInterpolation(modes[mode]);
        } else if (tags[t] == "facevaryingpropagatecorners") {
            // Accepted: OpenSubdiv's corner rules already apply.
        } else {
            cage.warnings.push_back({loc, req + ": unknown tag '" + tags[t] + "'; ignored"});
        }
        ii += size_t(ni);
        fi += size_t(nf);
    }

    // Face-varying primvars become OpenSubdiv face-varying channels; equal values at
    // a vertex are welded so the data stays continuous where it is continuous.
    struct FVar {
        const rib::Param* param;
        int n;
        std::vector<int> indices;   // per face corner
        std::vector<float> values;  // per welded value, n floats each
    };
    std::vector<FVar> fvars;
    for (const rib::Param& p : params.params) {
        if (p.decl.cls != rib::ParamClass::FaceVarying && p.decl.cls != rib::ParamClass::FaceVertex) continue;
        if (p.isStringType() || p.decl.type == rib::ParamType::Matrix) continue;
        FVar fv{&p, p.decl.valuesPerItem(), {}, {}};
        std::vector<float> raw = p.ints.empty() ? p.floats : std::vector<float>(p.ints.begin(), p.ints.end());
        std::map<std::pair<int, std::vector<float>>, int> welded;  // (vertex, value) -> index
        for (size_t c = 0; c < verts.size(); ++c) {
            std::vector<float> v(raw.begin() + long(c) * fv.n, raw.begin() + long(c + 1) * fv.n);
            auto key = std::make_pair(verts[c], v);
            auto it = welded.find(key);
            if (it == welded.end()) {
                it = welded.emplace(key, int(fv.values.size()) / fv.n).first;
                fv.values.insert(fv.values.end(), v.begin(), v.end());
            }
            fv.indices.push_back(it->second);
        }
        fvars.push_back(std::move(fv));
    }
    std::vector<Far::TopologyDescriptor::FVarChannel> fvarChannels(fvars.size());
    for (size_t k = 0; k < fvars.size(); ++k) {
        fvarChannels[k].numValues = int(fvars[k].values.size()) / fvars[k].n;
        fvarChannels[k].valueIndices = fvars[k].indices.data();
    }

    Far::TopologyDescriptor desc;
    desc.numFVarChannels = int(fvarChannels.size());
    desc.fvarChannels = fvarChannels.data();
    desc.numVertices = nP;
    desc.numFaces = int(nverts.size());
    desc.numVertsPerFace = nverts.data();
    desc.vertIndicesPerFace = verts.data();
    desc.numCreases = int(creaseW.size());
    desc.creaseVertexIndexPairs = creasePairs.data();
    desc.creaseWeights = creaseW.data();
    desc.numCorners = int(cornerW.size());
    desc.cornerVertexIndices = corners.data();
    desc.cornerWeights = cornerW.data();
    desc.numHoles = int(holes.size());
    desc.holeIndices = holes.data();
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    std::unique_ptr<Far::TopologyRefiner> refiner(
        Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, sdcOptions)));
    if (!refiner) sceneError(loc, req + ": OpenSubdiv rejected the topology (non-manifold?)");
    level = std::max(1, std::min(level, 6));
    Far::TopologyRefiner::UniformOptions uniform(level);
    uniform.fullTopologyInLastLevel = true;  // PrimvarRefiner::Limit needs it
    refiner->RefineUniform(uniform);
    Far::PrimvarRefiner primvarRefiner(*refiner);

    // Refine every interpolated channel: P, then each vertex/varying/uniform primvar.
    struct Channel {
        const rib::Param* param;
        int n;
        std::vector<float> data;  // all levels, level 0 first
    };
    std::vector<Channel> channels;
    channels.push_back({P, 3, P->floats});
    for (const rib::Param& p : params.params) {
        if (p.name == "P" || p.isStringType() || p.decl.type == rib::ParamType::Matrix) continue;
        if (p.decl.cls == rib::ParamClass::FaceVarying || p.decl.cls == rib::ParamClass::FaceVertex) continue;
        if (p.decl.cls == rib::ParamClass::Constant) continue;
        std::vector<float> raw = p.ints.empty() ? p.floats : std::vector<float>(p.ints.begin(), p.ints.end());
        channels.push_back({&p, p.decl.valuesPerItem(), raw});
    }
    std::vector<size_t> levelStartV{0}, levelStartF{0};
    for (int l = 0; l <= level; ++l) {
        levelStartV.push_back(levelStartV.back() + size_t(refiner->GetLevel(l).GetNumVertices()));
        levelStartF.push_back(levelStartF.back() + size_t(refiner->GetLevel(l).GetNumFaces()));
    }
    for (Channel& c : channels) {
        bool uniform = c.param->decl.cls == rib::ParamClass::Uniform;
        const auto& starts = uniform ? levelStartF : levelStartV;
        c.data.resize(starts.back() * size_t(c.n));
        for (int l = 1; l <= level; ++l) {
            Buffer src{c.data.data() + starts[size_t(l - 1)] * size_t(c.n), c.n};
            Buffer dst{c.data.data() + starts[size_t(l)] * size_t(c.n), c.n};
            if (uniform) primvarRefiner.InterpolateFaceUniform(l, src, dst);
            else if (c.param->decl.cls == rib::ParamClass::Varying) primvarRefiner.InterpolateVarying(l, src, dst);
            else primvarRefiner.Interpolate(l, src, dst);
        }
    }
    const Far::TopologyLevel& last = refiner->GetLevel(level);
    const int nv = last.GetNumVertices();
    // Limit positions and tangents for P.
    std::vector<float> limitP(size_t(nv) * 3), du(size_t(nv) * 3), dv(size_t(nv) * 3);
    {
        Buffer src{channels[0].data.data() + levelStartV[size_t(level)] * 3, 3};
        Buffer dp{limitP.data(), 3}, d1{du.data(), 3}, d2{dv.data(), 3};
        primvarRefiner.Limit(src, dp, d1, d2);
    }
    Mesh mesh;
    mesh.kind = req;
    mesh.loc = loc;
    mesh.P.resize(size_t(nv));
    mesh.N.resize(size_t(nv));
    mesh.dPdu.resize(size_t(nv));
    mesh.dPdv.resize(size_t(nv));
    mesh.derivedNormals = true;
    for (int i = 0; i < nv; ++i) {
        size_t k = size_t(i) * 3;
        mesh.P[size_t(i)] = V3f(limitP[k], limitP[k + 1], limitP[k + 2]);
        V3f a(du[k], du[k + 1], du[k + 2]), b(dv[k], dv[k + 1], dv[k + 2]);
        mesh.dPdu[size_t(i)] = a;
        mesh.dPdv[size_t(i)] = b;
        V3f n = a.cross(b);
        mesh.N[size_t(i)] = n.length() > 0 ? n.normalized() : V3f(0, 0, 0);
    }
    std::vector<uint32_t> triFace;
    for (int f = 0; f < last.GetNumFaces(); ++f) {
        if (last.IsFaceHole(f)) continue;
        auto fv = last.GetFaceVertices(f);
        for (int k = 1; k + 1 < fv.size(); ++k) {
            mesh.indices.insert(mesh.indices.end(), {uint32_t(fv[0]), uint32_t(fv[k]), uint32_t(fv[k + 1])});
            triFace.push_back(uint32_t(f));
        }
    }
    // Zero-length limit normals (rare, at extraordinary creases): fall back to faces.
    std::vector<V3f> faceN(size_t(nv), V3f(0, 0, 0));
    for (size_t t = 0; t < mesh.indices.size(); t += 3) {
        V3f a = mesh.P[mesh.indices[t]], b = mesh.P[mesh.indices[t + 1]], c = mesh.P[mesh.indices[t + 2]];
        V3f n = (b - a).cross(c - a);
        for (int k = 0; k < 3; ++k) faceN[mesh.indices[t + size_t(k)]] += n;
    }
    for (int i = 0; i < nv; ++i)
        if (mesh.N[size_t(i)].length2() == 0) mesh.N[size_t(i)] = faceN[size_t(i)].normalized();
    for (size_t ci = 1; ci < channels.size(); ++ci) {
        const Channel& c = channels[ci];
        Primvar pv;
        pv.name = c.param->name;
        pv.type = c.param->decl.type;
        pv.components = c.n;
        if (c.param->decl.cls == rib::ParamClass::Uniform) {
            pv.storage = PrimvarStorage::Triangle;
            const float* base = c.data.data() + levelStartF[size_t(level)] * size_t(c.n);
            for (uint32_t f : triFace) pv.data.insert(pv.data.end(), base + f * size_t(c.n), base + (f + 1) * size_t(c.n));
        } else {
            pv.storage = PrimvarStorage::Vertex;
            const float* base = c.data.data() + levelStartV[size_t(level)] * size_t(c.n);
            pv.data.assign(base, base + size_t(nv) * size_t(c.n));
        }
        if (pv.name == "N") continue;  // the limit normal wins
        mesh.primvars.push_back(std::move(pv));
    }
    for (size_t ch = 0; ch < fvars.size(); ++ch) {
        const FVar& fv = fvars[ch];
        // Refine the channel level by level, then read each triangle corner's value.
        std::vector<size_t> start{0};
        for (int l = 0; l <= level; ++l)
            start.push_back(start.back() + size_t(refiner->GetLevel(l).GetNumFVarValues(int(ch))));
        std::vector<float> data(start.back() * size_t(fv.n));
        std::copy(fv.values.begin(), fv.values.end(), data.begin());
        for (int l = 1; l <= level; ++l) {
            Buffer src{data.data() + start[size_t(l - 1)] * size_t(fv.n), fv.n};
            Buffer dst{data.data() + start[size_t(l)] * size_t(fv.n), fv.n};
            primvarRefiner.InterpolateFaceVarying(l, src, dst, int(ch));
        }
        const float* base = data.data() + start[size_t(level)] * size_t(fv.n);
        Primvar pv;
        pv.name = fv.param->name;
        pv.type = fv.param->decl.type;
        pv.components = fv.n;
        pv.storage = PrimvarStorage::Corner;
        for (int f = 0; f < last.GetNumFaces(); ++f) {
            if (last.IsFaceHole(f)) continue;
            auto fvv = last.GetFaceFVarValues(f, int(ch));
            for (int k = 1; k + 1 < fvv.size(); ++k)
                for (int corner : {0, k, k + 1})
                    pv.data.insert(pv.data.end(), base + size_t(fvv[corner]) * size_t(fv.n),
                                   base + size_t(fvv[corner] + 1) * size_t(fv.n));
        }
        mesh.primvars.push_back(std::move(pv));
    }
    for (const Primvar& pv : cage.primvars)
        if (pv.storage == PrimvarStorage::Constant) mesh.primvars.push_back(pv);
    mesh.warnings = std::move(cage.warnings);
    return mesh;
}

}  // namespace inkray::scene

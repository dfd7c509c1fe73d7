#include "scene/blobby.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "scene/tessellate.h"
#include "util/diagnostics.h"

namespace inkray::scene {

using Kind = BlobbyProgram::Kind;

namespace {

// The soft-object falloff of every primitive field: 1 at the centre, 0 from unit
// distance on, smooth at both (Wyvill's (1 - r^2)^3).
float falloff(float r2) {
    if (!(r2 < 1)) return 0;
    const float s = 1 - r2;
    return s * s * s;
}

M44f matrixAt(const std::vector<float>& f, size_t i) {
    M44f m;
    for (int k = 0; k < 16; ++k) m[k / 4][k % 4] = f[i + size_t(k)];
    return m;
}

// The box of the unit-space box [-1, 1]^3 (or a segment's capsule) taken into
// object space by `m`.
void boundOf(const M44f& m, const V3f& lo, const V3f& hi, V3f& outLo, V3f& outHi) {
    outLo = V3f(INFINITY), outHi = V3f(-INFINITY);
    for (int c = 0; c < 8; ++c) {
        const V3f p((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z);
        V3f q;
        m.multVecMatrix(p, q);
        for (int k = 0; k < 3; ++k) outLo[k] = std::min(outLo[k], q[k]), outHi[k] = std::max(outHi[k], q[k]);
    }
}

float segmentDistance2(const V3f& p, const V3f& a, const V3f& b) {
    const V3f ab = b - a;
    const float l2 = ab.length2();
    const float t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.f, 1.f) : 0.f;
    return (a + ab * t - p).length2();
}

float leafValue(const BlobbyProgram::Instr& in, const V3f& p) {
    switch (in.kind) {
        case Kind::Constant: return in.constant;
        case Kind::Ellipsoid: {
            V3f q;
            in.toUnit.multVecMatrix(p, q);
            return falloff(q.length2());
        }
        case Kind::Segment: {
            V3f q;
            in.toUnit.multVecMatrix(p, q);
            return falloff(segmentDistance2(q, in.a, in.b) / (in.radius * in.radius));
        }
        default: return 0;  // a repelling plane needs a depth map: no field
    }
}

float combine(const BlobbyProgram::Instr& in, const std::vector<float>& v) {
    const std::vector<int>& o = in.operands;
    switch (in.kind) {
        case Kind::Add: {
            float s = 0;
            for (int i : o) s += v[size_t(i)];
            return s;
        }
        case Kind::Multiply: {
            float s = 1;
            for (int i : o) s *= v[size_t(i)];
            return s;
        }
        case Kind::Max: {
            float s = -INFINITY;
            for (int i : o) s = std::max(s, v[size_t(i)]);
            return o.empty() ? 0 : s;
        }
        case Kind::Min: {
            float s = INFINITY;
            for (int i : o) s = std::min(s, v[size_t(i)]);
            return o.empty() ? 0 : s;
        }
        case Kind::Subtract: return v[size_t(o[0])] - v[size_t(o[1])];
        case Kind::Divide: {
            const float d = v[size_t(o[1])];
            return d != 0 ? v[size_t(o[0])] / d : 0;
        }
        case Kind::Negate: return -v[size_t(o[0])];
        case Kind::Identity: return v[size_t(o[0])];
        default: return 0;
    }
}

bool isLeaf(Kind k) { return k == Kind::Constant || k == Kind::Ellipsoid || k == Kind::Segment || k == Kind::Plane; }

}  // namespace

BlobbyProgram BlobbyProgram::decode(const SourceLoc& loc, int nleaf, const std::vector<int>& code,
                                    const std::vector<float>& floats, const std::vector<std::string>& strings,
                                    std::vector<std::string>& warnings) {
    BlobbyProgram prog;
    size_t pc = 0;
    std::vector<size_t> airLeaves;  // opcode 9000, which some files count in nleaf and some do not
    auto need = [&](size_t n, const char* what) {
        if (pc + n > code.size())
            sceneError(loc, std::string("Blobby: the code array ends inside ") + what + " (at entry " +
                                std::to_string(pc) + ")");
    };
    auto floatsAt = [&](int index, size_t count, const char* what) {
        if (index < 0 || size_t(index) + count > floats.size())
            sceneError(loc, std::string("Blobby: ") + what + " reads floats " + std::to_string(index) + ".." +
                                std::to_string(int64_t(index) + int64_t(count) - 1) + ", but there are " +
                                std::to_string(floats.size()));
        return size_t(index);
    };
    auto operand = [&](int i) {
        const int self = int(prog.code.size());
        if (i < 0 || i >= self)
            sceneError(loc, "Blobby: instruction " + std::to_string(self) + " uses the value of instruction " +
                                std::to_string(i) + "; an operator may only combine earlier instructions");
        return i;
    };
    while (pc < code.size()) {
        const int op = code[pc++];
        Instr in;
        switch (op) {
            case 1000: {
                need(1, "a constant");
                in.kind = Kind::Constant;
                in.constant = floats[floatsAt(code[pc++], 1, "a constant")];
                break;
            }
            case 1001: {
                need(1, "an ellipsoid");
                in.kind = Kind::Ellipsoid;
                const M44f m = matrixAt(floats, floatsAt(code[pc++], 16, "an ellipsoid's matrix"));
                if (!(std::fabs(m.determinant()) > 1e-30f)) sceneError(loc, "Blobby: an ellipsoid's matrix is singular");
                in.toUnit = m.inverse();
                boundOf(m, V3f(-1), V3f(1), in.lo, in.hi);
                break;
            }
            case 1002: {
                need(1, "a segment");
                in.kind = Kind::Segment;
                const size_t f = floatsAt(code[pc++], 23, "a segment (2 end points, a radius, a matrix)");
                in.a = V3f(floats[f], floats[f + 1], floats[f + 2]);
                in.b = V3f(floats[f + 3], floats[f + 4], floats[f + 5]);
                in.radius = floats[f + 6];
                if (!(in.radius > 0)) sceneError(loc, "Blobby: a segment's radius must be positive");
                const M44f m = matrixAt(floats, f + 7);
                if (!(std::fabs(m.determinant()) > 1e-30f)) sceneError(loc, "Blobby: a segment's matrix is singular");
                in.toUnit = m.inverse();
                V3f lo, hi;
                for (int k = 0; k < 3; ++k)
                    lo[k] = std::min(in.a[k], in.b[k]) - in.radius, hi[k] = std::max(in.a[k], in.b[k]) + in.radius;
                boundOf(m, lo, hi, in.lo, in.hi);
                break;
            }
            case 1003: {
                need(2, "a repelling plane");
                in.kind = Kind::Plane;
                const int s = code[pc++];
                floatsAt(code[pc++], 4, "a repelling plane");
                if (s < 0 || size_t(s) >= strings.size())
                    sceneError(loc, "Blobby: a repelling plane names string " + std::to_string(s) + ", but there are " +
                                        std::to_string(strings.size()));
                warnings.push_back("Blobby: repelling planes (depth map '" + strings[size_t(s)] +
                                   "') are not supported; that leaf has no field");
                break;
            }
            case 9000: {  // Air's field plug-in: a count, then its operands
                need(1, "opcode 9000");
                in.kind = Kind::Plane;
                const int n = code[pc++];
                if (n < 0 || size_t(n) > code.size() - pc)
                    sceneError(loc, "Blobby: opcode 9000 at entry " + std::to_string(pc - 2) + " has " +
                                        std::to_string(n) + " operands, more than the code array holds");
                pc += size_t(n);
                airLeaves.push_back(prog.code.size());
                warnings.push_back("Blobby: opcode 9000 (a field plug-in of the Air renderer) is not supported; that "
                                   "leaf has no field");
                break;
            }
            case 0: case 1: case 2: case 3: {
                need(1, "an operator's count");
                in.kind = op == 0 ? Kind::Add : op == 1 ? Kind::Multiply : op == 2 ? Kind::Max : Kind::Min;
                const int n = code[pc++];
                if (n < 0 || size_t(n) > code.size() - pc)
                    sceneError(loc, "Blobby: an operator at entry " + std::to_string(pc - 2) + " combines " +
                                        std::to_string(n) + " values, more than the code array holds");
                for (int k = 0; k < n; ++k) in.operands.push_back(operand(code[pc++]));
                break;
            }
            case 4: case 5: {
                need(2, "an operator");
                in.kind = op == 4 ? Kind::Divide : Kind::Subtract;
                in.operands.push_back(operand(code[pc++]));
                in.operands.push_back(operand(code[pc++]));
                break;
            }
            case 6: case 7: {
                need(1, "an operator");
                in.kind = op == 6 ? Kind::Negate : Kind::Identity;
                in.operands.push_back(operand(code[pc++]));
                break;
            }
            default:
                sceneError(loc, "Blobby: unknown opcode " + std::to_string(op) + " at entry " + std::to_string(pc - 1) +
                                    " (leaves 1000-1003, operators 0-7)");
        }
        if (isLeaf(in.kind)) in.leaf = prog.leaves++;
        prog.code.push_back(std::move(in));
    }
    if (prog.code.empty()) sceneError(loc, "Blobby: the code array is empty");
    if (prog.leaves != nleaf && prog.leaves - int(airLeaves.size()) == nleaf) {
        // nleaf leaves out the 9000 leaves: they take no primitive variables.
        prog.leaves = 0;
        for (size_t i = 0; i < prog.code.size(); ++i)
            if (prog.code[i].leaf >= 0)
                prog.code[i].leaf = std::find(airLeaves.begin(), airLeaves.end(), i) != airLeaves.end() ? -1 : prog.leaves++;
    }
    if (prog.leaves != nleaf)
        sceneError(loc, "Blobby: nleaf is " + std::to_string(nleaf) + ", but the code has " +
                            std::to_string(prog.leaves) + " leaves");
    return prog;
}

bool BlobbyProgram::bound(V3f& lo, V3f& hi) const {
    // Every ellipsoid's and segment's support (constants alone bound nothing).
    lo = V3f(INFINITY), hi = V3f(-INFINITY);
    for (const auto& in : code)
        if (in.kind == Kind::Ellipsoid || in.kind == Kind::Segment)
            for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], in.lo[k]), hi[k] = std::max(hi[k], in.hi[k]);
    return lo.x <= hi.x;
}

float BlobbyProgram::field(const V3f& p) const {
    std::vector<float> v(code.size(), 0.f);
    for (size_t i = 0; i < code.size(); ++i) v[i] = isLeaf(code[i].kind) ? leafValue(code[i], p) : combine(code[i], v);
    return v.back();
}

namespace {

// Evaluates the program over a grid fast: each point computes only the leaves
// whose bound holds it (the others are zero), found through bins.
class FieldGrid {
public:
    FieldGrid(const BlobbyProgram& prog, const V3f& lo, float cell, int nx, int ny, int nz)
        : prog_(prog), lo_(lo), cell_(cell), n_{nx, ny, nz} {
        for (size_t i = 0; i < prog.code.size(); ++i) {
            const auto& in = prog.code[i];
            if (in.kind == Kind::Ellipsoid || in.kind == Kind::Segment) spatial_.push_back(int(i));
            else if (isLeaf(in.kind)) everywhere_.push_back(int(i));
        }
        // Bins of about 4 x 4 x 4 cells.
        for (int k = 0; k < 3; ++k) bins_[k] = std::max(1, (n_[k] + 3) / 4);
        binList_.assign(size_t(bins_[0]) * size_t(bins_[1]) * size_t(bins_[2]), {});
        for (int i : spatial_) {
            const auto& in = prog.code[size_t(i)];
            int b0[3], b1[3];
            bool empty = false;
            for (int k = 0; k < 3; ++k) {
                b0[k] = std::max(0, int(std::floor((in.lo[k] - lo_[k]) / (cell_ * 4))));
                b1[k] = std::min(bins_[k] - 1, int(std::floor((in.hi[k] - lo_[k]) / (cell_ * 4))));
                empty |= b0[k] > b1[k];
            }
            if (empty) continue;
            for (int z = b0[2]; z <= b1[2]; ++z)
                for (int y = b0[1]; y <= b1[1]; ++y)
                    for (int x = b0[0]; x <= b1[0]; ++x) binList_[binIndex(x, y, z)].push_back(i);
        }
        // Every value starts at zero; the leaves that are everywhere once.
        base_.assign(prog.code.size(), 0.f);
        for (int i : everywhere_) base_[size_t(i)] = leafValue(prog.code[size_t(i)], V3f(0));
        // An add of leaves that nothing else uses (a big blob's usual program) is
        // summed from the leaves found at the point, not over all its operands.
        std::vector<int> uses(prog.code.size(), 0);
        for (const auto& in : prog.code)
            for (int o : in.operands) ++uses[size_t(o)];
        sumOf_.assign(prog.code.size(), -1);
        flat_.assign(prog.code.size(), 0);
        for (size_t i = 0; i < prog.code.size(); ++i) {
            const auto& in = prog.code[i];
            if (in.kind != Kind::Add) continue;
            bool ok = true;
            for (int o : in.operands) ok &= isLeaf(prog.code[size_t(o)].kind) && uses[size_t(o)] == 1;
            if (!ok) continue;
            flat_[i] = 1;
            for (int o : in.operands) sumOf_[size_t(o)] = int(i), base_[i] += base_[size_t(o)];
        }
        for (size_t i = 0; i < prog.code.size(); ++i)
            if (!isLeaf(prog.code[i].kind) && !flat_[i]) operators_.push_back(int(i));
    }

    // Per caller: every instruction's value at the last point, and which entries
    // that point set (put back to the base values at the next).
    struct Scratch {
        std::vector<float> v;
        std::vector<int> touched;
    };
    // The field at a point; `s.v` holds every instruction's value after.
    float at(const V3f& p, Scratch& s) const {
        std::vector<float>& v = s.v;
        if (v.size() != base_.size()) v = base_, s.touched.clear();
        for (int t : s.touched) v[size_t(t)] = base_[size_t(t)];
        s.touched.clear();
        int b[3];
        for (int k = 0; k < 3; ++k) b[k] = std::clamp(int(std::floor((p[k] - lo_[k]) / (cell_ * 4))), 0, bins_[k] - 1);
        for (int i : binList_[binIndex(b[0], b[1], b[2])]) {
            const float f = leafValue(prog_.code[size_t(i)], p);
            v[size_t(i)] = f;
            s.touched.push_back(i);
            if (sumOf_[size_t(i)] >= 0) v[size_t(sumOf_[size_t(i)])] += f, s.touched.push_back(sumOf_[size_t(i)]);
        }
        for (int i : operators_) v[size_t(i)] = combine(prog_.code[size_t(i)], v);
        return v.back();
    }

private:
    size_t binIndex(int x, int y, int z) const {
        return (size_t(z) * size_t(bins_[1]) + size_t(y)) * size_t(bins_[0]) + size_t(x);
    }
    const BlobbyProgram& prog_;
    V3f lo_;
    float cell_;
    int n_[3], bins_[3];
    std::vector<int> spatial_, everywhere_;
    std::vector<std::vector<int>> binList_;
    std::vector<float> base_;
    std::vector<int> sumOf_;     // per leaf: the flat add it belongs to, or -1
    std::vector<uint8_t> flat_;  // per instruction: an add summed from the leaves
    std::vector<int> operators_; // the other operators, in order
};

}  // namespace

Mesh polygonizeBlobby(const SourceLoc& loc, const BlobbyProgram& prog, int cells, const rib::ParamList& params) {
    V3f lo, hi;
    Mesh empty;
    empty.kind = "Blobby";
    empty.loc = loc;
    if (!prog.bound(lo, hi)) return empty;
    const V3f size = hi - lo;
    const float longest = std::max({size.x, size.y, size.z});
    if (!(longest > 0) || !std::isfinite(longest)) return empty;
    cells = std::clamp(cells, 4, 512);
    const float cell = longest / float(cells);
    // One cell of margin, so the surface closes inside the grid.
    lo -= V3f(cell);
    int n[3];
    for (int k = 0; k < 3; ++k) n[k] = int(std::ceil(size[k] / cell)) + 2;
    FieldGrid grid(prog, lo, cell, n[0], n[1], n[2]);
    const size_t nx = size_t(n[0]) + 1, ny = size_t(n[1]) + 1, nz = size_t(n[2]) + 1;
    std::vector<float> value(nx * ny * nz);
    FieldGrid::Scratch scratch;
    auto pointOf = [&](size_t x, size_t y, size_t z) {
        return lo + V3f(float(x), float(y), float(z)) * cell;
    };
    // Slices in parallel: each value depends on its point only (the same bits on
    // any thread count).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nz), [&](const tbb::blocked_range<size_t>& r) {
        FieldGrid::Scratch local;
        for (size_t z = r.begin(); z < r.end(); ++z)
            for (size_t y = 0; y < ny; ++y)
                for (size_t x = 0; x < nx; ++x)
                    value[(z * ny + y) * nx + x] = grid.at(pointOf(x, y, z), local) - kBlobbyThreshold;
    });

    // Marching tetrahedra: each cube split into the six tetrahedra around its main
    // diagonal (the same split in every cube, so neighbours share their faces'
    // diagonals and the mesh is closed); a vertex per grid edge the surface crosses.
    std::vector<V3f> P;
    std::vector<int> tris;
    std::unordered_map<uint64_t, int> edgeVertex;
    auto gridIndex = [&](size_t x, size_t y, size_t z) { return (z * ny + y) * nx + x; };
    auto vertexOn = [&](size_t a, size_t b, const V3f& pa, const V3f& pb) {
        const uint64_t key = a < b ? (uint64_t(a) << 32) | b : (uint64_t(b) << 32) | a;
        auto it = edgeVertex.find(key);
        if (it != edgeVertex.end()) return it->second;
        const float fa = value[a], fb = value[b];
        const float t = std::clamp(fa / (fa - fb), 0.f, 1.f);
        P.push_back(pa + (pb - pa) * t);
        edgeVertex.emplace(key, int(P.size() - 1));
        return int(P.size() - 1);
    };
    static const int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (size_t z = 0; z + 1 < nz; ++z)
        for (size_t y = 0; y + 1 < ny; ++y)
            for (size_t x = 0; x + 1 < nx; ++x) {
                // Skip cubes all on one side.
                bool in = false, out = false;
                for (int c = 0; c < 8; ++c) {
                    const float f = value[gridIndex(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1))];
                    (f > 0 ? in : out) = true;
                }
                if (!in || !out) continue;
                for (const auto& perm : kPerm) {
                    size_t c[3] = {x, y, z}, id[4];
                    V3f p[4];
                    for (int k = 0; k < 4; ++k) {
                        if (k > 0) ++c[perm[k - 1]];
                        id[k] = gridIndex(c[0], c[1], c[2]);
                        p[k] = pointOf(c[0], c[1], c[2]);
                    }
                    int inside[4], outside[4], ni = 0, no = 0;
                    for (int k = 0; k < 4; ++k) (value[id[k]] > 0 ? inside[ni++] : outside[no++]) = k;
                    if (ni == 0 || no == 0) continue;
                    auto v = [&](int a, int b) { return vertexOn(id[a], id[b], p[a], p[b]); };
                    if (ni == 1 || no == 1) {
                        const int apex = ni == 1 ? inside[0] : outside[0];
                        const int* others = ni == 1 ? outside : inside;
                        tris.insert(tris.end(), {v(apex, others[0]), v(apex, others[1]), v(apex, others[2])});
                    } else {  // two and two: a quad
                        const int a = v(inside[0], outside[0]), b = v(inside[0], outside[1]);
                        const int cc = v(inside[1], outside[1]), d = v(inside[1], outside[0]);
                        tris.insert(tris.end(), {a, b, cc, a, cc, d});
                    }
                }
            }
    if (tris.empty()) return empty;

    // Normals from the field's gradient (central differences a tenth of a cell
    // apart); each triangle turned to face along them (out of the blob).
    const float h = cell * 0.1f;
    std::vector<V3f> N(P.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, P.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        FieldGrid::Scratch local;
        for (size_t i = r.begin(); i < r.end(); ++i) {
            V3f g;
            for (int k = 0; k < 3; ++k) {
                V3f a = P[i], b = P[i];
                a[k] += h, b[k] -= h;
                g[k] = grid.at(a, local) - grid.at(b, local);
            }
            N[i] = normalizedOr(-g, V3f(0, 0, 1));
        }
    });
    for (size_t t = 0; t + 2 < tris.size(); t += 3) {
        const V3f& a = P[size_t(tris[t])];
        const V3f n = (P[size_t(tris[t + 1])] - a).cross(P[size_t(tris[t + 2])] - a);
        const V3f avg = N[size_t(tris[t])] + N[size_t(tris[t + 1])] + N[size_t(tris[t + 2])];
        if (n.dot(avg) < 0) std::swap(tris[t + 1], tris[t + 2]);
    }

    // P and N, and the primitive variables: per-leaf ("vertex", "varying") values
    // blended by each leaf's share of the field at the vertex.
    rib::ParamList out;
    rib::Param pp;
    pp.name = "P";
    pp.decl = *rib::parseDeclaration("vertex point", nullptr);
    for (const V3f& p : P) pp.floats.insert(pp.floats.end(), {p.x, p.y, p.z});
    out.params.push_back(std::move(pp));
    rib::Param np;
    np.name = "N";
    np.decl = *rib::parseDeclaration("vertex normal", nullptr);
    for (const V3f& v : N) np.floats.insert(np.floats.end(), {v.x, v.y, v.z});
    out.params.push_back(std::move(np));
    std::vector<int> leafInstr;
    for (size_t i = 0; i < prog.code.size(); ++i)
        if (prog.code[i].leaf >= 0) leafInstr.push_back(int(i));
    std::vector<std::vector<float>> weights;  // per vertex, per leaf
    for (const rib::Param& q : params.params) {
        if (q.name == "P" || q.name == "N" || q.name == "Pw") continue;
        const auto cls = q.decl.cls;
        if (cls == rib::ParamClass::Constant || cls == rib::ParamClass::Uniform) {
            rib::Param c = q;
            c.decl.cls = rib::ParamClass::Constant;
            out.params.push_back(std::move(c));
            continue;
        }
        if (cls != rib::ParamClass::Vertex && cls != rib::ParamClass::Varying)
            sceneError(q.loc, "Blobby: \"" + q.name + "\" must be constant, uniform, varying or vertex (one value per leaf)");
        const size_t per = size_t(q.decl.valuesPerItem());
        if (q.isStringType() || q.floats.size() != per * size_t(prog.leaves))
            sceneError(q.loc, "Blobby: \"" + q.name + "\" needs " + std::to_string(per * size_t(prog.leaves)) +
                                  " values (one per leaf), got " + std::to_string(q.floats.size()));
        if (weights.empty()) {
            weights.resize(P.size());
            for (size_t i = 0; i < P.size(); ++i) {
                grid.at(P[i], scratch);
                auto& w = weights[i];
                w.resize(size_t(prog.leaves));
                float sum = 0;
                for (size_t l = 0; l < leafInstr.size(); ++l) sum += w[l] = std::max(0.f, scratch.v[size_t(leafInstr[l])]);
                for (float& x : w) x = sum > 0 ? x / sum : 1.f / float(prog.leaves);
            }
        }
        rib::Param b = q;
        b.decl.cls = rib::ParamClass::Vertex;
        b.floats.assign(P.size() * per, 0.f);
        for (size_t i = 0; i < P.size(); ++i)
            for (size_t l = 0; l < size_t(prog.leaves); ++l)
                for (size_t c = 0; c < per; ++c) b.floats[i * per + c] += weights[i][l] * q.floats[l * per + c];
        out.params.push_back(std::move(b));
    }
    std::vector<int> ones(tris.size() / 3, 1), threes(tris.size() / 3, 3);
    Mesh m = buildPolygonMesh(loc, "Blobby", ones, threes, tris, out);
    m.kind = "Blobby";
    return m;
}

}  // namespace inkray::scene

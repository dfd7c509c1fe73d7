// The VM's interpreter state, shared by its files: run masks, frames, operand
// access and Exec (one run of one program), whose member functions are the opcode
// handlers. vm.cpp holds the dispatch, which the opcode table generates; each op
// family's handlers are in ops_<family>.cpp, as opcodes.h names them. Internal to
// renderer/shading/vm.
#pragma once
#include <memory>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include "scalar_ops.h"
#include "shading/vm/vm.h"

namespace inkray::vm {

using slo::Global;
using slo::Instr;
using slo::Op;
using slo::SymKind;
using slo::Type;

// ---------------------------------------------------------------------------
// Masks and frames

struct Mask {
    int n = 0;       // lanes in the run
    int count = 0;   // active lanes
    bool all = false;
    uint16_t idx[kWidth];
    uint8_t on[kWidth];

    void setAll(int lanes) {
        n = count = lanes;
        all = true;
        for (int i = 0; i < lanes; ++i) on[i] = 1, idx[i] = uint16_t(i);
    }
    void clear(int lanes) {
        n = lanes;
        std::memset(on, 0, sizeof on);
    }
    void finish() {
        count = 0;
        for (int i = 0; i < n; ++i)
            if (on[i]) idx[count++] = uint16_t(i);
        all = count == n;
    }
};

template <class F>
inline void each(const Mask& m, F&& f) {
    if (m.all) {
        for (int i = 0; i < m.n; ++i) f(i);
    } else {
        for (int k = 0; k < m.count; ++k) f(int(m.idx[k]));
    }
}

struct LightResult {
    bool valid = false;
    int pSym = -1;
    float P[3][kWidth];
    float L[3][kWidth], Cl[3][kWidth], Ol[3][kWidth];
    uint8_t lit[kWidth], done[kWidth];
    std::map<std::string, std::pair<int, std::vector<float>>> outputs;  // lightsource() values
};

struct Frame {
    const Program* prog = nullptr;
    int n = 0;
    std::vector<float> uni, var;
    std::vector<std::string> str;
    // Light frames: which lanes an illuminate/solar body lit, and from where.
    uint8_t lit[kWidth];
    float from[3][kWidth];
    float Lset[3][kWidth];  // L as illuminate/solar set it (the shader may not name L)
    bool solar[kWidth];
    // Surface frames: the lights evaluated this run, and the current light.
    std::vector<LightResult> lights;
    int currentLight = -1;
    float Psurf[3][kWidth];  // the shaded points, for lights (the shader may not name P)
    float uvx[4][kWidth];     // du/dx, du/dy, dv/dx, dv/dy: how u and v change across a pixel
    uint32_t randomCounter = 0;
};

// ---------------------------------------------------------------------------
// Operand access

struct In {
    const float* p;
    uint32_t cs;     // step between components
    uint32_t vs;     // 1 varying, 0 uniform
    uint32_t comps;
    float operator()(uint32_t c, int i) const { return p[(comps == 1 ? 0 : c) * cs + uint32_t(i) * vs]; }
};
struct Out {
    float* p;
    uint32_t cs;
    float& operator()(uint32_t c, int i) const { return p[c * cs + uint32_t(i)]; }
};

inline void fill(const Mask& m, float* __restrict d, float v) {
    each(m, [&](int i) { d[i] = v; });
}

template <class F>
void loop1(const Mask& m, float* __restrict d, const float* __restrict a, bool va, F f) {
    if (!va) return fill(m, d, f(a[0]));
    each(m, [&](int i) { d[i] = f(a[i]); });
}

template <class F>
void loop2(const Mask& m, float* __restrict d, const float* __restrict a, bool va, const float* __restrict b, bool vb, F f) {
    if (va && vb) each(m, [&](int i) { d[i] = f(a[i], b[i]); });
    else if (va) {
        const float y = b[0];
        each(m, [&](int i) { d[i] = f(a[i], y); });
    } else if (vb) {
        const float x = a[0];
        each(m, [&](int i) { d[i] = f(x, b[i]); });
    } else {
        fill(m, d, f(a[0], b[0]));
    }
}

template <int VA, int VB, int VC, class F>
void loop3t(const Mask& m, float* __restrict d, const float* __restrict a, const float* __restrict b,
            const float* __restrict c, F f) {
    each(m, [&](int i) { d[i] = f(a[i * VA], b[i * VB], c[i * VC]); });
}

template <class F>
void loop3(const Mask& m, float* d, const float* a, bool va, const float* b, bool vb, const float* c, bool vc, F f) {
    switch ((va ? 4 : 0) | (vb ? 2 : 0) | (vc ? 1 : 0)) {
        case 0: return fill(m, d, f(a[0], b[0], c[0]));
        case 1: return loop3t<0, 0, 1>(m, d, a, b, c, f);
        case 2: return loop3t<0, 1, 0>(m, d, a, b, c, f);
        case 3: return loop3t<0, 1, 1>(m, d, a, b, c, f);
        case 4: return loop3t<1, 0, 0>(m, d, a, b, c, f);
        case 5: return loop3t<1, 0, 1>(m, d, a, b, c, f);
        case 6: return loop3t<1, 1, 0>(m, d, a, b, c, f);
        default: return loop3t<1, 1, 1>(m, d, a, b, c, f);
    }
}


inline float dot3(const float a[3], const float b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
using slo::scalar::toInt;

// Operand accessors for per-lane kernels, kernel(A, D, i): A(k, c, i) is component c
// of operand k at lane i (a float operand gives its value for every component),
// D(c, i) the destination's.
// Operands a per-lane kernel (Exec::lanes) reads, the destination's slot 0 included.
constexpr int kKernelArgs = 8;
// A uniform operand of a dense kernel is spread over the lanes: at most 3 components.
constexpr int kSpreadComps = 3;

struct StridedArgs {  // any rates, under a mask
    In op[kKernelArgs];
    float operator()(int k, uint32_t c, int i) const { return op[k](c, i); }
};
struct DenseArgs {  // every operand varying, the whole run: contiguous rows that vectorize
    const float* p[kKernelArgs];
    uint32_t cs[kKernelArgs];  // kWidth, or 0 for a float
    float operator()(int k, uint32_t c, int i) const { return p[k][c * cs[k] + uint32_t(i)]; }
};
struct DenseOut {
    float* p;
    float& operator()(uint32_t c, int i) const { return p[c * kWidth + uint32_t(i)]; }
};

// The handlers' first parameter: the opcode, as a type, so a template handler can
// choose its kernel at compile time; other handlers take it as a plain Op.
template <Op op>
using OpConst = std::integral_constant<Op, op>;

// ---------------------------------------------------------------------------
// One run of one program.

struct Exec {
    Machine& M;
    const Services& sv;
    const Group& g;
    Frame& f;
    const Program& p;
    const slo::Module& m;
    const ShaderInstance& inst;
    Frame* surfaceFrame = nullptr;  // light runs: the surface asking
    Mask uniMask;

    Exec(Machine& mach, const Services& s, const Group& grp, Frame& fr, const ShaderInstance& si)
        : M(mach), sv(s), g(grp), f(fr), p(*fr.prog), m(fr.prog->module), inst(si) {
        uniMask.setAll(1);
    }

    // ---- registers
    const Program::Slot& slot(uint32_t sym) const { return p.slots[sym]; }
    float* ptr(uint32_t sym, uint32_t c = 0, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        if (s.varying) return f.var.data() + (size_t(s.offset) + size_t(plane < s.planes ? plane : 0) * s.comps + c) * kWidth;
        return f.uni.data() + s.offset + c;
    }
    In in(uint32_t sym, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        return In{ptr(sym, 0, plane), s.varying ? uint32_t(kWidth) : 1u, s.varying ? 1u : 0u, s.comps};
    }
    Out out(uint32_t sym, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        return Out{ptr(sym, 0, plane), s.varying ? uint32_t(kWidth) : 1u};
    }
    std::string& str(uint32_t sym, uint32_t e = 0) { return f.str[p.slots[sym].offset + e]; }
    const Mask& maskFor(uint32_t dest, const Mask& mk) const { return p.slots[dest].varying ? mk : uniMask; }
    // Lane i's batch index.
    uint32_t point(int i) const { return g.points[i]; }

    // Adds to the run's step budget (an instruction is 1; costly opcodes add their
    // work: per ray, per lookup) and stops the run past it or past the deadline.
    void charge(const Instr& in, uint64_t steps);
    void charge(uint64_t steps) {
        if (current_) charge(*current_, steps);
    }
    const Instr* current_ = nullptr;  // the instruction running (for charges deep in helpers)
    [[noreturn]] void stop(const Instr& in, const std::string& why) {
        const std::string file = in.file < m.files.size() ? m.files[in.file] : p.path;
        throw RunError{"shader \"" + m.name + "\" (" + file + ":" + std::to_string(in.line) + "): " + why};
    }

    // Planes a pure custom opcode computes: all of its destination's.
    int planesOf(uint32_t dest) const { return slot(dest).planes; }
    // After an opcode that computes only plane 0: the neighbours equal it (no
    // derivative through lighting, texture lookups, ...).
    void flatPlanes(uint32_t dest, const Mask& mk) {
        const Program::Slot& d = slot(dest);
        if (d.planes == 1) return;
        for (int pl = 1; pl < 3; ++pl)
            for (uint32_t c = 0; c < d.comps; ++c) {
                const float* s = ptr(dest, c, 0);
                float* o = ptr(dest, c, pl);
                each(mk, [&](int i) { o[i] = s[i]; });
            }
    }

    // Runs body(pl, D, A) for each plane of the destination: D is its plane pl and
    // A(k) operand k's.
    template <class F>
    void forPlanes(const Instr& in, F&& body) {
        const uint32_t* a = m.operands(in);
        for (int pl = 0; pl < planesOf(a[0]); ++pl)
            body(pl, out(a[0], pl), [this, a, pl](int k) { return this->in(a[k], pl); });
    }

    // Runs a per-lane kernel, kernel(A, D, i), on plane `pl` of instruction `in` for
    // the lanes of `mm` (the destination's mask). When the run is whole, the
    // destination is a varying register and operands 1.. are plain registers,
    // through contiguous rows (loops that vectorize; a uniform operand is first
    // spread over the run's lanes, the same value in each); else through strided
    // accessors. Operands whose bit is set in `perRun` are read by the caller once
    // per run, not by the kernel (a uniform matrix), and may be uniform.
    template <class K>
    void lanes(const Instr& in, const Mask& mm, int pl, K&& kernel, uint32_t perRun = 0) {
        const uint32_t* a = m.operands(in);
        bool dense = mm.all && slot(a[0]).varying && in.nargs <= kKernelArgs;
        for (int k = 1; k < in.nargs && dense; ++k) {
            const Program::Slot& s = slot(a[k]);
            dense = ((perRun >> k) & 1) || (!s.isString && !m.symbols[a[k]].arrayLen && (s.varying || s.comps <= kSpreadComps));
        }
        if (dense) {
            DenseArgs A;
            for (int k = 1; k < in.nargs; ++k) {
                const Program::Slot& s = slot(a[k]);
                A.p[k] = ptr(a[k], 0, pl);
                A.cs[k] = s.comps == 1 ? 0u : uint32_t(kWidth);
                if (s.varying || ((perRun >> k) & 1)) continue;
                float* row = M.spread_.data() + size_t(k) * kSpreadComps * kWidth;
                for (uint32_t c = 0; c < s.comps; ++c) {
                    const float v = A.p[k][c];
                    std::fill(row + c * kWidth, row + c * kWidth + mm.n, v);
                }
                A.p[k] = row;
            }
            const DenseOut D{ptr(a[0], 0, pl)};
            // Lanes are independent and every kernel reads its lane's operands before
            // it writes: a destination that is also an operand (N = normalize(N)) is
            // the same row, never a shifted one, so the loop may be vectorized as is.
#if !defined(__clang__)  // (the clang builds are the fuzzers')
#pragma GCC ivdep
#endif
            for (int i = 0; i < mm.n; ++i) kernel(A, D, i);
            return;
        }
        StridedArgs A;
        for (int k = 1; k < in.nargs && k < kKernelArgs; ++k) A.op[k] = this->in(a[k], pl);
        const Out D = out(a[0], pl);
        each(mm, [&](int i) { kernel(A, D, i); });
    }

    void run(uint32_t begin, uint32_t end, const Mask& mk);
    // One instruction: the handler the opcode table names (generated in vm.cpp).
    void dispatch(const Instr& in, uint32_t pc, const Mask& mk);
    [[noreturn]] void wrongHandler(const Instr& in);

    // ---- the handlers, by op family (opcodes.h names one per opcode)
    // control flow (vm.cpp)
    void nop(Op, const Instr&, uint32_t, const Mask&) {}
    void branch(Op, const Instr& in, uint32_t pc, const Mask& mk);
    void loop(Op, const Instr& in, uint32_t pc, const Mask& mk);
    // arithmetic (ops_arith.cpp; the templates below)
    void move(Op, const Instr& in, uint32_t pc, const Mask& mk);
    template <Op op>
    void elementwise(OpConst<op>, const Instr& in, uint32_t pc, const Mask& mk);
    template <Op op>
    void compare(OpConst<op>, const Instr& in, uint32_t pc, const Mask& mk);
    void equality(Op op, const Instr& in, const Mask& mk);
    void select(const Instr& in, const Mask& mk);
    void filterstep(Op, const Instr& in, uint32_t pc, const Mask& mk);
    // geometry (ops_geometry.cpp)
    void geometry(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void derivative(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void depth(Op, const Instr& in, uint32_t pc, const Mask& mk);
    // components, arrays, matrices and transforms (ops_matrix.cpp)
    void components(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void matrix(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void transform(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    // colour (ops_colour.cpp)
    void colour(Op, const Instr& in, uint32_t pc, const Mask& mk);
    // noise, random numbers, splines (ops_noise.cpp)
    void noise(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void random(Op, const Instr& in, uint32_t pc, const Mask& mk);
    void spline(Op, const Instr& in, uint32_t pc, const Mask& mk);
    // texture lookups (ops_texture.cpp)
    void texture(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    // strings, printf, attribute and message queries (ops_messages.cpp)
    void strings(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void print(Op, const Instr& in, uint32_t pc, const Mask& mk);
    void message(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    std::string format(const Instr& in, int firstArg, int lane);
    // lights, illuminance loops, shading models, rays (ops_lights.cpp)
    void lighting(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void specularBrdf(Op, const Instr& in, uint32_t pc, const Mask& mk);
    void rays(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    void traceColours(const Instr& in, const In& P, const In& R, Out D, const Mask& mk);
    void illuminance(Op, const Instr& in, uint32_t pc, const Mask& mk);
    void lightBody(Op, const Instr& in, uint32_t pc, const Mask& mk);
    LightResult& light(uint32_t li, const In& P, const Mask& mk);
    In surfaceP() { return In{f.Psurf[0], uint32_t(kWidth), 1u, 3u}; }
    void nativeLight(const scene::Light& L, LightResult& r, const Mask& mk);
    // occlusion() and indirectdiffuse() (ops_occlusion.cpp)
    void hemisphere(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    // gather loops: each Gather traces one ray per lane, GatherOutput reads its values.
    void gather(Op op, const Instr& in, uint32_t pc, const Mask& mk);
    struct GatherRays {
        uint8_t hit[kWidth];
        float length[kWidth];
        float origin[3][kWidth], dir[3][kWidth], P[3][kWidth], Ng[3][kWidth], Ci[3][kWidth], Oi[3][kWidth];
    };
    std::unique_ptr<GatherRays> gatherRays;  // the last Gather's rays (made on first use)
    void occlusion(const Mask& mk, const float* const ox[3], const float* const target[3], const bool* toInfinity,
                   bool fromSurface, float* visible);
};

// Fills a light frame's globals and parameters and runs it for the lanes of `mk`.
void bindParams(Exec& x, const ShaderInstance& si, const Mask& all);

// ---- the arithmetic templates (their kernels are slo::scalar's)

template <Op op>
void Exec::elementwise(OpConst<op>, const Instr& in, uint32_t, const Mask& mk) {
    using K = slo::scalar::Kernel<op>;
    static_assert(K::arity >= 1 && K::arity <= 3);
    const uint32_t* a = m.operands(in);
    const Program::Slot& d = slot(a[0]);
    const Mask& mm = maskFor(a[0], mk);
    auto src = [&](int k, uint32_t c, int pl) {
        const Program::Slot& s = slot(a[k]);
        return std::make_pair(ptr(a[k], s.comps == 1 ? 0 : c, pl), s.varying);
    };
    for (int pl = 0; pl < d.planes; ++pl)
        for (uint32_t c = 0; c < d.comps; ++c) {
            float* o = ptr(a[0], c, pl);
            const auto [x, vx] = src(1, c, pl);
            if constexpr (K::arity == 1) {
                loop1(mm, o, x, vx, [](float p) { return K::apply(p); });
            } else if constexpr (K::arity == 2) {
                const auto [y, vy] = src(2, c, pl);
                loop2(mm, o, x, vx, y, vy, [](float p, float q) { return K::apply(p, q); });
            } else {
                const auto [y, vy] = src(2, c, pl);
                const auto [z, vz] = src(3, c, pl);
                loop3(mm, o, x, vx, y, vy, z, vz, [](float p, float q, float r) { return K::apply(p, q, r); });
            }
        }
}

// Lt, Le, Gt, Ge, And, Or, Not: float kernels on component 0. Select, Eq and Ne
// (triples and strings too) have their own.
template <Op op>
void Exec::compare(OpConst<op>, const Instr& in, uint32_t, const Mask& mk) {
    if constexpr (op == Op::Select) {
        select(in, mk);
    } else if constexpr (op == Op::Eq || op == Op::Ne) {
        equality(op, in, mk);
    } else {
        using K = slo::scalar::Kernel<op>;
        static_assert(K::arity == 1 || K::arity == 2);
        const uint32_t d = m.operands(in)[0];
        const Mask& mm = maskFor(d, mk);
        for (int pl = 0; pl < planesOf(d); ++pl)
            lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                if constexpr (K::arity == 1) D(0, i) = K::apply(A(1, 0, i));
                else D(0, i) = K::apply(A(1, 0, i), A(2, 0, i));
            });
    }
}

}  // namespace inkray::vm

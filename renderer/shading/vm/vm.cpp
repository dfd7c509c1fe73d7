// The VM interpreter: programs, frames, masked structured control flow and the
// dispatch, which the opcode table generates. The opcodes' handlers are in
// ops_<family>.cpp (exec.h lists them). See vm.h and docs/bytecode.md.
#include "shading/vm/vm.h"

#include <algorithm>
#include <cstring>

#include "shading/vm/exec.h"

#if !defined(INKRAY_VM_COMPUTED_GOTO) || !defined(__GNUC__)
#undef INKRAY_VM_COMPUTED_GOTO
#define INKRAY_VM_COMPUTED_GOTO 0
#endif

namespace inkray::vm {

// ---------------------------------------------------------------------------
// Programs

std::shared_ptr<const Program> Program::create(slo::Module m, std::string path) {
    slo::verify(m);
    auto p = std::make_shared<Program>();
    p->path = std::move(path);
    p->global.fill(-1);
    p->slots.resize(m.symbols.size());
    for (size_t i = 0; i < m.symbols.size(); ++i) {
        const slo::Symbol& s = m.symbols[i];
        Slot& sl = p->slots[i];
        sl.comps = uint32_t(s.comps());
        sl.varying = s.varying;
        sl.planes = s.derivs ? 3 : 1;
        p->hasDerivs |= s.derivs;
        if (s.type == Type::String) {
            sl.isString = true;
            sl.offset = p->stringSlots;
            p->stringSlots += uint32_t(s.elements());
            p->stringInit.resize(p->stringSlots);
            if (s.kind == SymKind::Const)
                for (int e = 0; e < s.elements(); ++e) {
                    p->stringInit[sl.offset + uint32_t(e)] = m.strings[s.data + uint32_t(e)];
                    if (m.strings[s.data + uint32_t(e)] == "object") p->usesObjectSpace = true;
                }
            continue;
        }
        if (s.varying) {
            sl.offset = p->varyingRows;
            p->varyingRows += sl.comps * sl.planes;
            if (s.kind != SymKind::Temp) {
                if (!p->clearRows.empty() && p->clearRows.back().first + p->clearRows.back().second == sl.offset)
                    p->clearRows.back().second += sl.comps * sl.planes;
                else
                    p->clearRows.push_back({sl.offset, sl.comps * sl.planes});
            }
        } else {
            sl.offset = p->uniformFloats;
            p->uniformFloats += sl.comps;
            p->uniformInit.resize(p->uniformFloats, 0.f);
            if (s.kind == SymKind::Const)
                std::copy_n(m.constants.begin() + s.data, sl.comps, p->uniformInit.begin() + sl.offset);
        }
        if (s.kind == SymKind::Global) p->global[s.data] = int(i);
    }
    if (m.kind == slo::ShaderKind::Light) {
        p->ambientLight = true;
        for (const Instr& in : m.code)
            if (in.op == Op::Illuminate || in.op == Op::Solar) p->ambientLight = false;
    }
    p->module = std::move(m);
    return p;
}

int Program::param(const std::string& name) const {
    for (size_t i = 0; i < module.params.size(); ++i)
        if (module.symbols[module.params[i].symbol].name == name) return int(i);
    return -1;
}


Machine::Machine() : spread_(size_t(kKernelArgs) * kSpreadComps * kWidth) {}
Machine::~Machine() = default;

Frame& Machine::push(const Program& p, int n) {
    if (depth_ == frames_.size()) frames_.push_back(std::make_unique<Frame>());
    Frame& f = *frames_[depth_++];
    f.prog = &p;
    f.n = n;
    f.uni = p.uniformInit;
    f.var.resize(size_t(p.varyingRows) * kWidth);
    for (const auto& [row, rows] : p.clearRows)
        for (uint32_t r = 0; r < rows; ++r) std::fill_n(f.var.data() + size_t(row + r) * kWidth, n, 0.f);
    f.str = p.stringInit;
    f.currentLight = -1;
    f.randomCounter = 0;
    std::memset(f.lit, 0, sizeof f.lit);
    return f;
}

void Machine::pop() { --depth_; }

// ---------------------------------------------------------------------------
// Dispatch and control flow

// Every opcode goes to the handler its table row names; a row naming a handler
// Exec does not have fails to compile here.
void Exec::dispatch(const Instr& in, uint32_t pc, const Mask& mk) {
    switch (in.op) {
#define INKRAY_VM_DISPATCH(name, sig, shape, flags, handler, doc) \
    case Op::name: return handler(OpConst<Op::name>{}, in, pc, mk);
        INKRAY_SLO_OPCODES(INKRAY_VM_DISPATCH)
#undef INKRAY_VM_DISPATCH
        case Op::Count: break;
    }
    wrongHandler(in);
}

void Exec::wrongHandler(const Instr& in) {
    stop(in, std::string("opcode ") + slo::opInfo(in.op).name + " reached handler " + slo::opInfo(in.op).handler +
                 ", which does not implement it");
}

void Exec::charge(const Instr& in, uint64_t steps) {
    M.steps_ += steps;
    if (M.steps_ > sv.stepBudget)
        stop(in, "stopped after " + std::to_string(sv.stepBudget) + " steps (an endless loop?)");
    if (M.steps_ >= M.nextClockCheck_) {
        M.nextClockCheck_ = M.steps_ + 65536;
        if (std::chrono::steady_clock::now() > sv.deadline) {
            char secs[32];
            std::snprintf(secs, sizeof secs, "%g", double(sv.frameSeconds));
            stop(in, std::string("stopped at the frame's time limit of ") + secs +
                         " s (Option \"limits\" \"float frameseconds\")");
        }
    }
}

// Straight-line code runs instruction after instruction; a control opcode runs
// its whole region (recursively), and its last operand is where it ends.
// INKRAY_VM_COMPUTED_GOTO (GCC and Clang) threads the code: each opcode's body
// ends in a jump through the label table to the next one's, so every opcode has
// its own indirect branch to predict. The default is the switch: a batch runs
// about 240 points per instruction, and the two measure the same.
#if INKRAY_VM_COMPUTED_GOTO
void Exec::run(uint32_t begin, uint32_t end, const Mask& mk) {
    static void* const labels[] = {
#define INKRAY_VM_LABEL(name, sig, shape, flags, handler, doc) &&op_##name,
        INKRAY_SLO_OPCODES(INKRAY_VM_LABEL)
#undef INKRAY_VM_LABEL
    };
    uint32_t pc = begin;
    const Instr* in = nullptr;
#define INKRAY_VM_NEXT()                                                                             \
    do {                                                                                             \
        if (pc >= end) return;                                                                       \
        in = &m.code[pc];                                                                            \
        current_ = in;                                                                               \
        charge(*in, 1);                                                                              \
        if (size_t(in->op) >= sizeof labels / sizeof labels[0]) return wrongHandler(*in);            \
        goto* labels[size_t(in->op)];                                                                \
    } while (0)
    INKRAY_VM_NEXT();
#define INKRAY_VM_BODY(name, sig, shape, flags, handler, doc)                                        \
    op_##name:                                                                                       \
    handler(OpConst<Op::name>{}, *in, pc, mk);                                                       \
    pc = slo::hasFlag(Op::name, slo::kControl) ? m.operands(*in)[in->nargs - 1] : pc + 1;            \
    INKRAY_VM_NEXT();
    INKRAY_SLO_OPCODES(INKRAY_VM_BODY)
#undef INKRAY_VM_BODY
#undef INKRAY_VM_NEXT
}
#else
void Exec::run(uint32_t begin, uint32_t end, const Mask& mk) {
    uint32_t pc = begin;
    while (pc < end) {
        const Instr& in = m.code[pc];
        current_ = &in;
        charge(in, 1);
        dispatch(in, pc, mk);
        pc = slo::hasFlag(in.op, slo::kControl) ? m.operands(in)[in.nargs - 1] : pc + 1;
    }
}
#endif

void Exec::branch(Op, const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const Program::Slot& c = slot(a[0]);
    if (!c.varying) {
        if (*ptr(a[0]) != 0) run(pc + 1, a[1], mk);
        else run(a[1], a[2], mk);
        return;
    }
    const float* cv = ptr(a[0]);
    Mask t, e;
    t.clear(mk.n);
    e.clear(mk.n);
    each(mk, [&](int i) { (cv[i] != 0 ? t.on[i] : e.on[i]) = 1; });
    t.finish(), e.finish();
    if (t.count && a[1] > pc + 1) run(pc + 1, a[1], t);
    if (e.count && a[2] > a[1]) run(a[1], a[2], e);
}

void Exec::loop(Op, const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    Mask lm = mk;
    for (;;) {
        run(pc + 1, a[1], lm);
        if (!slot(a[0]).varying) {
            if (*ptr(a[0]) == 0) break;
        } else {
            // Lanes whose condition fails leave the loop for good.
            const float* cv = ptr(a[0]);
            Mask next;
            next.clear(lm.n);
            each(lm, [&](int i) { next.on[i] = cv[i] != 0; });
            next.finish();
            if (!next.count) break;
            lm = next;
        }
        run(a[1], a[2], lm);
        run(a[2], a[3], lm);
    }
}

// ---------------------------------------------------------------------------
// Runs

void bindParams(Exec& x, const ShaderInstance& si, const Mask& mk) {
    const slo::Module& m = x.m;
    for (size_t pi = 0; pi < m.params.size(); ++pi) {
        const slo::Param& prm = m.params[pi];
        const ShaderInstance::Bound* b = nullptr;
        for (const auto& bb : si.bound)
            if (bb.param == int(pi)) b = &bb;
        const Group::PrimvarValue* pv = nullptr;
        for (const auto& v : x.g.primvars)
            if (v.param == int(pi)) pv = &v;
        const slo::Symbol& s = m.symbols[prm.symbol];
        if (pv && x.slot(prm.symbol).varying && uint32_t(pv->comps) == x.slot(prm.symbol).comps) {
            // Defaults first (for points whose mesh lacks the primvar), then the values.
            if (b) {
                const Program::Slot& sl = x.slot(prm.symbol);
                for (int pl = 0; pl < sl.planes; ++pl) {
                    Out o = x.out(prm.symbol, pl);
                    each(mk, [&](int i) {
                        for (uint32_t c = 0; c < sl.comps && c < b->floats.size(); ++c) o(c, i) = b->floats[c];
                    });
                }
            } else {
                x.run(prm.initBegin, prm.initEnd, mk);
            }
            const Program::Slot& sl = x.slot(prm.symbol);
            for (int pl = 0; pl < sl.planes; ++pl) {
                const float* src = pl == 0 ? pv->data : pl == 1 ? pv->dx : pv->dy;
                if (!src) src = pv->data;
                Out o = x.out(prm.symbol, pl);
                each(mk, [&](int i) {
                    const uint32_t bi = x.point(i);
                    if (pv->present && !pv->present[bi]) return;
                    for (uint32_t c = 0; c < sl.comps; ++c) o(c, i) = src[size_t(bi) * sl.comps + c];
                });
            }
            continue;
        }
        if (!b) {
            x.run(prm.initBegin, prm.initEnd, mk);
            continue;
        }
        if (s.type == Type::String) {
            for (int e = 0; e < s.elements() && size_t(e) < b->strings.size(); ++e) x.str(prm.symbol, uint32_t(e)) = b->strings[size_t(e)];
            continue;
        }
        const Program::Slot& sl = x.slot(prm.symbol);
        for (int pl = 0; pl < sl.planes; ++pl) {
            Out o = x.out(prm.symbol, pl);
            const Mask& mm = x.maskFor(prm.symbol, mk);
            each(mm, [&](int i) {
                for (uint32_t c = 0; c < sl.comps && c < b->floats.size(); ++c) o(c, i) = b->floats[c];
            });
        }
    }
}

void Machine::runSurface(const Services& sv, const ShaderInstance& shader, const Group& g) {
    steps_ = 0;
    nextClockCheck_ = 0;
    sawNaN_ = false;
    depth_ = 0;
    const Program& p = *shader.program;
    Frame& f = push(p, g.n);
    f.lights.clear();
    surface_ = &f;
    Exec x(*this, sv, g, f, shader);
    Mask all;
    all.setAll(g.n);
    const shading::ShadingBatch& b = *g.batch;
    // The run's points are usually a contiguous range of the batch: then the
    // globals are copied row to row (loops that vectorize), else gathered.
    bool contiguous = g.n > 0;
    for (int i = 1; i < g.n && contiguous; ++i) contiguous = g.points[i] == g.points[0] + uint32_t(i);
    const uint32_t base = g.n > 0 ? g.points[0] : 0;
    auto forPoints = [&](auto&& body) {
        if (contiguous) {
            for (int i = 0; i < g.n; ++i) body(i, base + uint32_t(i));
        } else {
            for (int i = 0; i < g.n; ++i) body(i, g.points[i]);
        }
    };
    // Globals, with neighbour planes where the shader takes derivatives.
    auto setV3 = [&](Global gl, const shading::Vec3Array& src, const shading::Vec3Array* delta) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        for (int pl = 0; pl < sl.planes; ++pl) {
            float* __restrict ox = x.ptr(uint32_t(s), 0, pl);
            float* __restrict oy = x.ptr(uint32_t(s), 1, pl);
            float* __restrict oz = x.ptr(uint32_t(s), 2, pl);
            const float *sx = src.x.data(), *sy = src.y.data(), *sz = src.z.data();
            if (pl == 0 || !delta) {
                // + 0 as before: a -0 component reads as +0 (atan2 and the like tell them apart).
                forPoints([&](int i, uint32_t bi) { ox[i] = sx[bi] + 0.f, oy[i] = sy[bi] + 0.f, oz[i] = sz[bi] + 0.f; });
            } else {
                const shading::Vec3Array& dd = pl == 1 ? b.dPdx : b.dPdy;
                const float *dx = dd.x.data(), *dy = dd.y.data(), *dz = dd.z.data();
                forPoints([&](int i, uint32_t bi) {
                    ox[i] = sx[bi] + dx[bi], oy[i] = sy[bi] + dy[bi], oz[i] = sz[bi] + dz[bi];
                });
            }
        }
    };
    setV3(Global::P, b.P, &b.dPdx);
    forPoints([&](int i, uint32_t bi) {
        f.Psurf[0][i] = b.P.x[bi], f.Psurf[1][i] = b.P.y[bi], f.Psurf[2][i] = b.P.z[bi];
    });
    setV3(Global::I, b.I, &b.dPdx);
    setV3(Global::N, b.N, nullptr);
    setV3(Global::Ng, b.Ng, nullptr);
    setV3(Global::dPdu, b.dPdu, nullptr);
    setV3(Global::dPdv, b.dPdv, nullptr);
    setV3(Global::Cs, b.Cs, nullptr);
    setV3(Global::Os, b.Os, nullptr);
    // How u and v change across the pixel: dPdx and dPdy projected onto (dPdu, dPdv)
    // in the least-squares sense (for shaders that take derivatives).
    for (int i = 0; i < (p.hasDerivs ? g.n : 0); ++i) {
        const uint32_t bi = g.points[i];
        const V3f du = b.dPdu.get(bi), dv = b.dPdv.get(bi);
        const float uu = du.dot(du), uv = du.dot(dv), vv = dv.dot(dv);
        const float det = uu * vv - uv * uv;
        for (int k = 0; k < 2; ++k) {
            const V3f dp = k == 0 ? b.dPdx.get(bi) : b.dPdy.get(bi);
            float da = 0, dc = 0;
            if (det > 0) {
                const float pu = dp.dot(du), pv = dp.dot(dv);
                da = (pu * vv - pv * uv) / det, dc = (pv * uu - pu * uv) / det;
            }
            f.uvx[k][i] = da;      // du/dx, du/dy
            f.uvx[2 + k][i] = dc;  // dv/dx, dv/dy
        }
    }
    // u, v, s, t at the neighbouring pixels.
    auto setF = [&](Global gl, const std::vector<float>& src, int which) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        for (int pl = 0; pl < sl.planes; ++pl) {
            float* __restrict o = x.ptr(uint32_t(s), 0, pl);
            const float* sv = src.data();
            if (pl == 0) {
                forPoints([&](int i, uint32_t bi) { o[i] = sv[bi]; });
            } else {
                const float* d = f.uvx[(which == 0 ? 0 : 2) + (pl - 1)];
                forPoints([&](int i, uint32_t bi) { o[i] = sv[bi] + d[i]; });
            }
        }
    };
    setF(Global::u, b.u, 0);
    setF(Global::v, b.v, 1);
    setF(Global::s, b.s, 0);
    setF(Global::t, b.t, 1);
    auto setScalar = [&](Global gl, float v) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        if (!sl.varying) {
            *x.ptr(uint32_t(s)) = v;
            return;
        }
        for (int pl = 0; pl < sl.planes; ++pl) std::fill_n(x.ptr(uint32_t(s), 0, pl), g.n, v);
    };
    setScalar(Global::ncomps, 3);
    setScalar(Global::time, 0);
    for (Global du : {Global::du, Global::dv}) {
        const int s = p.global[size_t(du)];
        if (s < 0) continue;
        float* o = x.ptr(uint32_t(s));
        for (int i = 0; i < g.n; ++i) {
            const uint32_t bi = g.points[i];
            const V3f d = du == Global::du ? b.dPdu.get(bi) : b.dPdv.get(bi);
            const float l = d.length();
            o[i] = l > 0 ? (b.dPdx.get(bi).length() + b.dPdy.get(bi).length()) * 0.5f / l : 0.f;
        }
    }
    if (p.global[size_t(Global::E)] >= 0) {
        float* e = x.ptr(uint32_t(p.global[size_t(Global::E)]));
        e[0] = sv.eye.x, e[1] = sv.eye.y, e[2] = sv.eye.z;
    }
    if (p.global[size_t(Global::Oi)] >= 0) {
        // Oi starts as Os (opaque unless the shader says otherwise).
        Out o = x.out(uint32_t(p.global[size_t(Global::Oi)]));
        forPoints([&](int i, uint32_t bi) { o(0, i) = b.Os.x[bi], o(1, i) = b.Os.y[bi], o(2, i) = b.Os.z[bi]; });
    }
    bindParams(x, shader, all);
    x.run(p.module.mainBegin, p.module.mainEnd, all);
    const int ci = p.global[size_t(Global::Ci)];
    if (ci >= 0)
        for (uint32_t c = 0; c < 3; ++c) {
            const float* v = x.ptr(uint32_t(ci), c);
            bool nan = false;
            for (int i = 0; i < g.n; ++i) nan |= v[i] != v[i];
            sawNaN_ |= nan;
        }
}

bool Machine::readGlobal(slo::Global gl, std::vector<float>& outv) const {
    const Frame& f = *surface_;
    const int s = f.prog->global[size_t(gl)];
    if (s < 0) return false;
    const Program::Slot& sl = f.prog->slots[size_t(s)];
    outv.resize(size_t(sl.comps) * size_t(f.n));
    for (uint32_t c = 0; c < sl.comps; ++c)
        for (int i = 0; i < f.n; ++i)
            outv[size_t(c) * size_t(f.n) + size_t(i)] =
                sl.varying ? f.var[(size_t(sl.offset) + c) * kWidth + size_t(i)] : f.uni[sl.offset + c];
    return true;
}

void Machine::readColor(slo::Global gl, float* out3) const {
    std::vector<float> v;
    if (!readGlobal(gl, v)) return;
    std::copy(v.begin(), v.end(), out3);
}

int Machine::readOutput(const std::string& name, std::vector<float>& outv) const {
    const Frame& f = *surface_;
    const int pi = f.prog->param(name);
    if (pi < 0) return 0;
    const uint32_t sym = f.prog->module.params[size_t(pi)].symbol;
    const Program::Slot& sl = f.prog->slots[sym];
    if (sl.isString) return 0;
    outv.resize(size_t(sl.comps) * size_t(f.n));
    for (int i = 0; i < f.n; ++i)
        for (uint32_t c = 0; c < sl.comps; ++c)
            outv[size_t(i) * sl.comps + c] = sl.varying ? f.var[(size_t(sl.offset) + c) * kWidth + size_t(i)] : f.uni[sl.offset + c];
    return int(sl.comps);
}

}  // namespace inkray::vm

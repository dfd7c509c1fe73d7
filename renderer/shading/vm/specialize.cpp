#include "shading/vm/specialize.h"

#include <cstring>
#include <optional>

#include "scalar_ops.h"
#include "transform.h"

namespace inkray::vm {

using slo::Instr;
using slo::Op;
using slo::Role;
using slo::SymKind;
using slo::Type;

namespace {

// Walks the code once in order, knowing the values of uniform float registers that
// follow from constants and bound parameters alone. Only exactly rounded opcodes are
// evaluated (slo::scalar's kernels, the VM's own bits), so a decided branch is the
// one the VM would take. Loops and light loops forget what their bodies write, on
// the way in and out; the two sides of an undecided If keep what both agree on.
class BranchWalker {
public:
    explicit BranchWalker(const slo::Module& m) : m_(m), known_(m.symbols.size()) {}

    void bind(const std::vector<ShaderInstance::Bound>& bound) {
        for (size_t pi = 0; pi < m_.params.size(); ++pi) {
            const slo::Param& prm = m_.params[pi];
            const slo::Symbol& s = m_.symbols[prm.symbol];
            const ShaderInstance::Bound* b = nullptr;
            for (const auto& bb : bound)
                if (bb.param == int(pi)) b = &bb;
            // As bindParams runs them: a bound value, else the default's code. Varying
            // parameters may take a primitive variable's values, so are never known.
            if (!b) {
                walk(prm.initBegin, prm.initEnd);
                continue;
            }
            if (trackable(prm.symbol) && b->floats.size() == size_t(s.comps())) known_[prm.symbol] = b->floats;
            else known_[prm.symbol].reset();
        }
    }

    void walk(uint32_t begin, uint32_t end) {
        for (uint32_t pc = begin; pc < end;) {
            const Instr& in = m_.code[pc];
            const uint32_t* a = m_.operands(in);
            if (in.op == Op::If) {
                const uint32_t elseAt = a[1], endAt = a[2];
                if (const auto* c = value(a[0])) {
                    const bool then = (*c)[0] != 0;
                    decided.push_back({pc, uint8_t(then)});
                    if (then) walk(pc + 1, elseAt);
                    else walk(elseAt, endAt);
                } else {
                    auto entry = known_;
                    walk(pc + 1, elseAt);
                    auto afterThen = std::move(known_);
                    known_ = std::move(entry);
                    walk(elseAt, endAt);
                    for (size_t s = 0; s < known_.size(); ++s)
                        if (known_[s] && !(afterThen[s] && same(*known_[s], *afterThen[s]))) known_[s].reset();
                }
                pc = endAt;
                continue;
            }
            if (hasFlag(in.op, slo::kControl)) {  // Loop, Illuminance, Illuminate, Solar
                const uint32_t endAt = a[in.nargs - 1];
                forgetWrites(pc, endAt);
                walk(pc + 1, endAt);
                forgetWrites(pc, endAt);
                pc = endAt;
                continue;
            }
            evaluate(in);
            ++pc;
        }
    }

    std::vector<std::pair<uint32_t, uint8_t>> decided;

private:
    const slo::Module& m_;
    std::vector<std::optional<std::vector<float>>> known_;
    std::vector<float> scratch_;

    static bool same(const std::vector<float>& x, const std::vector<float>& y) {
        return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) == 0;
    }
    // Uniform floats and triples that registers hold (not strings, matrices, arrays).
    bool trackable(uint32_t s) const {
        const slo::Symbol& y = m_.symbols[s];
        return !y.varying && !y.arrayLen && (y.type == Type::Float || slo::isTriple(y.type));
    }
    const std::vector<float>* value(uint32_t s) {
        const slo::Symbol& y = m_.symbols[s];
        if (y.kind == SymKind::Const && trackable(s)) {
            if (!known_[s]) known_[s] = std::vector<float>(m_.constants.begin() + y.data, m_.constants.begin() + y.data + y.comps());
            return &*known_[s];
        }
        return known_[s] ? &*known_[s] : nullptr;
    }
    void forgetWrites(uint32_t begin, uint32_t end) {
        for (uint32_t pc = begin; pc < end; ++pc) forgetWritten(m_.code[pc]);
    }
    void forgetWritten(const Instr& in) {
        for (int k = 0; k < in.nargs; ++k)
            if (slo::writes(slo::operandRole(in.op, k))) known_[m_.args[in.arg + uint32_t(k)]].reset();
    }
    void evaluate(const Instr& in) {
        const uint32_t* a = m_.operands(in);
        const bool elementwise = hasFlag(in.op, slo::kExact) && slo::scalar::arity(in.op) > 0;
        const bool equality = in.op == Op::Eq || in.op == Op::Ne;
        if (!(elementwise || equality) || in.nargs < 2 || !trackable(a[0])) return forgetWritten(in);
        std::vector<const std::vector<float>*> x;
        for (int k = 1; k < in.nargs; ++k) {
            const auto* v = trackable(a[k]) ? value(a[k]) : nullptr;
            if (!v) return forgetWritten(in);
            x.push_back(v);
        }
        auto comp = [](const std::vector<float>& v, size_t c) { return v.size() == 1 ? v[0] : v[c]; };
        std::vector<float> r;
        if (equality) {
            if (x.size() != 2) return forgetWritten(in);
            const size_t n = std::max(x[0]->size(), x[1]->size());
            bool eq = true;
            for (size_t c = 0; c < n; ++c) eq &= comp(*x[0], c) == comp(*x[1], c);
            r.assign(1, eq == (in.op == Op::Eq) ? 1.f : 0.f);
        } else {
            if (int(x.size()) != slo::scalar::arity(in.op)) return forgetWritten(in);
            const size_t n = size_t(m_.symbols[a[0]].comps());
            r.resize(n);
            float args[3];
            for (size_t c = 0; c < n; ++c) {
                for (size_t k = 0; k < x.size(); ++k) args[k] = comp(*x[k], c);
                slo::scalar::apply(in.op, args, r[c]);
            }
        }
        known_[a[0]] = std::move(r);
    }
};

// The registers of the specialized code `m` that carry neighbour planes: those its
// own derivatives ask for (slo::markDerivatives) and had them in the general code,
// then everything a kept one is computed from that had them too. Then every
// instruction left reads each operand with the planes it had in the general code:
// the same bits, even where an operation that the analysis does not look through
// (lights, filterstep) writes a register with planes.
void keepDerivatives(const slo::Module& general, slo::Module& m) {
    slo::markDerivatives(m);
    std::vector<bool> keep(m.symbols.size());
    for (size_t i = 0; i < m.symbols.size(); ++i) keep[i] = m.symbols[i].derivs && general.symbols[i].derivs;
    for (bool changed = true; changed;) {
        changed = false;
        for (const Instr& in : m.code) {
            bool writesKept = false;
            for (int k = 0; k < in.nargs; ++k)
                if (slo::writes(slo::operandRole(in.op, k)) && keep[m.args[in.arg + uint32_t(k)]]) writesKept = true;
            if (!writesKept) continue;
            for (int k = 0; k < in.nargs; ++k) {
                const uint32_t s = m.args[in.arg + uint32_t(k)];
                if (slo::operandRole(in.op, k) != Role::Jump && slo::reads(slo::operandRole(in.op, k)) && !keep[s] &&
                    general.symbols[s].derivs)
                    keep[s] = changed = true;
            }
        }
    }
    for (size_t i = 0; i < m.symbols.size(); ++i) m.symbols[i].derivs = keep[i];
}

}  // namespace

Specialization decideBranches(const Program& program, const std::vector<ShaderInstance::Bound>& bound) {
    BranchWalker w(program.module);
    w.bind(bound);
    w.walk(program.module.mainBegin, program.module.mainEnd);
    Specialization s;
    s.decided = std::move(w.decided);
    return s;
}

std::shared_ptr<const Program> specialize(const std::shared_ptr<const Program>& program,
                                          const std::vector<ShaderInstance::Bound>& bound) {
    Specialization s = decideBranches(*program, bound);
    if (s.decided.empty()) return program;
    std::lock_guard<std::mutex> lock(program->specializations->mutex);
    auto& slot = program->specializations->byDecisions[s.decided];
    if (slot) return slot;
    slo::Module m = program->module;
    auto drop = [&](uint32_t b, uint32_t e) {
        for (uint32_t pc = b; pc < e; ++pc) m.code[pc].op = Op::Nop, m.code[pc].nargs = 0;
    };
    // In walk order: an If is decided only on a side that is kept, so every decided
    // If is still there when its turn comes.
    for (const auto& [pc, then] : s.decided) {
        const uint32_t* a = m.operands(m.code[pc]);
        const uint32_t elseAt = a[1], endAt = a[2];
        m.code[pc].op = Op::Nop, m.code[pc].nargs = 0;
        if (then) drop(elseAt, endAt);
        else drop(pc + 1, elseAt);
    }
    slo::compactCode(m);
    keepDerivatives(program->module, m);  // the globals-used mask stays: every global symbol is kept
    auto specialized = Program::create(std::move(m), program->path);
    // A light whose only illuminate() or solar() is on a dropped side would turn
    // ambient; it keeps the general program.
    slot = specialized->ambientLight == program->ambientLight ? specialized : program;
    return slot;
}

}  // namespace inkray::vm

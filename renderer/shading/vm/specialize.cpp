#include "shading/vm/specialize.h"

#include <algorithm>
#include <cstring>

#include "scalar_ops.h"
#include "transform.h"

namespace inkray::vm {

using slo::Instr;
using slo::Op;
using slo::SymKind;
using slo::Type;

namespace {

// The value bound to parameter `pi`: the last one given, as bindParams takes it.
const ShaderInstance::Bound* boundTo(const std::vector<ShaderInstance::Bound>& bound, size_t pi) {
    const ShaderInstance::Bound* b = nullptr;
    for (const auto& bb : bound)
        if (bb.param == int(pi)) b = &bb;
    return b;
}

// Walks the code once in order, knowing the values of uniform float registers that
// follow from constants and bound parameters alone. Only exactly rounded opcodes are
// evaluated (slo::scalar's kernels, the VM's own bits), so a decided branch is the
// one the VM would take. Loops and light loops forget what their bodies write, on
// the way in and out; the two sides of an undecided If keep what both agree on.
class BranchWalker {
public:
    explicit BranchWalker(const slo::Module& m) : m_(m), offset_(m.symbols.size(), kUntracked) {
        uint32_t floats = 0;
        for (size_t i = 0; i < m.symbols.size(); ++i)
            if (trackable(uint32_t(i))) offset_[i] = floats, floats += uint32_t(m.symbols[i].comps());
        known_.assign(m.symbols.size(), 0);
        value_.assign(floats, 0.f);
        // Constants are known throughout (nothing writes them).
        for (size_t i = 0; i < m.symbols.size(); ++i) {
            const slo::Symbol& y = m.symbols[i];
            if (y.kind != SymKind::Const || offset_[i] == kUntracked) continue;
            std::copy_n(m.constants.begin() + y.data, y.comps(), value_.begin() + offset_[i]);
            known_[i] = 1;
        }
    }

    void bind(const std::vector<ShaderInstance::Bound>& bound) {
        for (size_t pi = 0; pi < m_.params.size(); ++pi) {
            const slo::Param& prm = m_.params[pi];
            const ShaderInstance::Bound* b = boundTo(bound, pi);
            // As bindParams runs them: a bound value, else the default's code. Varying
            // parameters may take a primitive variable's values, so are never known.
            if (!b) {
                walk(prm.initBegin, prm.initEnd);
                continue;
            }
            const uint32_t s = prm.symbol;
            known_[s] = offset_[s] != kUntracked && b->floats.size() == size_t(m_.symbols[s].comps());
            if (known_[s]) std::copy(b->floats.begin(), b->floats.end(), value_.begin() + offset_[s]);
        }
    }

    void walk(uint32_t begin, uint32_t end) {
        for (uint32_t pc = begin; pc < end;) {
            const Instr& in = m_.code[pc];
            const uint32_t* a = m_.operands(in);
            if (in.op == Op::If) {
                const uint32_t elseAt = a[1], endAt = a[2];
                if (known_[a[0]]) {
                    const bool then = value_[offset_[a[0]]] != 0;
                    decided.push_back({pc, uint8_t(then)});
                    if (then) walk(pc + 1, elseAt);
                    else walk(elseAt, endAt);
                } else {
                    const std::vector<uint8_t> entryKnown = known_;
                    const std::vector<float> entryValue = value_;
                    walk(pc + 1, elseAt);
                    std::vector<uint8_t> thenKnown = known_;
                    std::vector<float> thenValue = value_;
                    known_ = entryKnown, value_ = entryValue;
                    walk(elseAt, endAt);
                    for (size_t s = 0; s < known_.size(); ++s)
                        if (known_[s] && !(thenKnown[s] && sameValue(uint32_t(s), thenValue))) known_[s] = 0;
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
    static constexpr uint32_t kUntracked = ~0u;
    const slo::Module& m_;
    std::vector<uint32_t> offset_;  // into value_, for uniform floats and triples
    std::vector<uint8_t> known_;    // per symbol
    std::vector<float> value_;

    // Uniform floats and triples that registers hold (not strings, matrices, arrays).
    bool trackable(uint32_t s) const {
        const slo::Symbol& y = m_.symbols[s];
        return !y.varying && !y.arrayLen && (y.type == Type::Float || slo::isTriple(y.type));
    }
    bool sameValue(uint32_t s, const std::vector<float>& other) const {
        return std::memcmp(value_.data() + offset_[s], other.data() + offset_[s],
                           size_t(m_.symbols[s].comps()) * sizeof(float)) == 0;
    }
    void forgetWrites(uint32_t begin, uint32_t end) {
        for (uint32_t pc = begin; pc < end; ++pc) forgetWritten(m_.code[pc]);
    }
    void forgetWritten(const Instr& in) {
        for (int k = 0; k < in.nargs; ++k)
            if (slo::writes(slo::operandRole(in.op, k))) known_[m_.args[in.arg + uint32_t(k)]] = 0;
    }
    void evaluate(const Instr& in) {
        const uint32_t* a = m_.operands(in);
        const bool elementwise = hasFlag(in.op, slo::kExact) && slo::scalar::arity(in.op) > 0;
        const bool equality = in.op == Op::Eq || in.op == Op::Ne;
        const int nin = in.nargs - 1;
        if (!(elementwise || equality) || nin < 1 || nin > 3 || offset_[a[0]] == kUntracked) return forgetWritten(in);
        for (int k = 1; k <= nin; ++k)
            if (!known_[a[k]]) return forgetWritten(in);
        // Operand k's component c (a float serves every component).
        auto comp = [&](int k, int c) {
            return value_[offset_[a[k]] + uint32_t(m_.symbols[a[k]].comps() == 1 ? 0 : c)];
        };
        float r[3];
        int n = m_.symbols[a[0]].comps();
        if (equality) {
            if (nin != 2) return forgetWritten(in);
            const int w = std::max(m_.symbols[a[1]].comps(), m_.symbols[a[2]].comps());
            bool eq = true;
            for (int c = 0; c < w; ++c) eq &= comp(1, c) == comp(2, c);
            r[0] = eq == (in.op == Op::Eq) ? 1.f : 0.f;
            n = 1;
        } else {
            if (nin != slo::scalar::arity(in.op)) return forgetWritten(in);
            float args[3];
            for (int c = 0; c < n; ++c) {
                for (int k = 0; k < nin; ++k) args[k] = comp(k + 1, c);
                slo::scalar::apply(in.op, args, r[c]);
            }
        }
        std::copy_n(r, n, value_.begin() + offset_[a[0]]);
        known_[a[0]] = 1;
    }
};

// Adds to `marked` every register, `eligible` ones only, that an instruction
// writing a marked register reads, until nothing more is added (in any order of
// the code: a superset of what flows at run time).
template <class Eligible>
void markSources(const slo::Module& m, std::vector<uint8_t>& marked, Eligible eligible) {
    for (bool changed = true; changed;) {
        changed = false;
        for (const Instr& in : m.code) {
            bool writesMarked = false;
            for (int k = 0; k < in.nargs; ++k)
                if (slo::writes(slo::operandRole(in.op, k)) && marked[m.args[in.arg + uint32_t(k)]]) writesMarked = true;
            if (!writesMarked) continue;
            for (int k = 0; k < in.nargs; ++k) {
                const uint32_t s = m.args[in.arg + uint32_t(k)];
                if (slo::reads(slo::operandRole(in.op, k)) && !marked[s] && eligible(s)) marked[s] = changed = true;
            }
        }
    }
}

// The registers of the specialized code `m` that carry neighbour planes: those its
// own derivatives ask for (slo::markDerivatives) and had them in the general code,
// then everything a kept one is computed from that had them too. Then every
// instruction left reads each operand with the planes it had in the general code:
// the same bits, even where an operation that the analysis does not look through
// (lights, filterstep) writes a register with planes.
void keepDerivatives(const slo::Module& general, slo::Module& m) {
    slo::markDerivatives(m);
    std::vector<uint8_t> keep(m.symbols.size());
    for (size_t i = 0; i < m.symbols.size(); ++i) keep[i] = m.symbols[i].derivs && general.symbols[i].derivs;
    markSources(m, keep, [&](uint32_t s) { return general.symbols[s].derivs; });
    for (size_t i = 0; i < m.symbols.size(); ++i) m.symbols[i].derivs = keep[i];
}

// Per parameter, whether its value can reach a uniform If's condition: the
// registers every condition is computed from, through any instruction that writes
// them (a superset of what the walk can know), by the code's order or not.
std::vector<uint8_t> decidingParams(const slo::Module& m) {
    std::vector<uint8_t> feeds(m.symbols.size(), 0);
    for (const Instr& in : m.code)
        if (in.op == Op::If) feeds[m.operands(in)[0]] = 1;
    markSources(m, feeds, [](uint32_t) { return true; });
    std::vector<uint8_t> deciding(m.params.size(), 0);
    for (size_t pi = 0; pi < m.params.size(); ++pi) deciding[pi] = feeds[m.params[pi].symbol];
    return deciding;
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
    Program::Specializations& cache = *program->specializations;
    std::lock_guard<std::mutex> lock(cache.mutex);
    if (!cache.deciding) cache.deciding = decidingParams(program->module);
    // What the walk reads of the bindings: the bound floats (as bits) of the
    // parameters that can decide a branch. Scenes bind the same values to many
    // objects, and values that decide nothing (a colour, a frequency) often differ,
    // so the answer is kept by these.
    std::vector<uint32_t> key;
    for (size_t pi = 0; pi < program->module.params.size(); ++pi) {
        const ShaderInstance::Bound* b = (*cache.deciding)[pi] ? boundTo(bound, pi) : nullptr;
        if (!b) continue;
        key.push_back(uint32_t(pi)), key.push_back(uint32_t(b->floats.size()));
        for (float f : b->floats) {
            uint32_t bits;
            std::memcpy(&bits, &f, sizeof bits);
            key.push_back(bits);
        }
    }
    // (The caches hold no pointer to `program` itself, which owns them: an empty
    // entry stands for it.)
    if (auto hit = cache.byBinding.find(key); hit != cache.byBinding.end()) return hit->second ? hit->second : program;
    auto& known = cache.byBinding[key];
    ++cache.walks;
    Specialization s = decideBranches(*program, bound);
    if (s.decided.empty()) return program;
    if (auto hit = cache.byDecisions.find(s.decided); hit != cache.byDecisions.end())
        return (known = hit->second) ? known : program;
    auto& slot = cache.byDecisions[s.decided];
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
    if (specialized->ambientLight != program->ambientLight) return program;
    return known = slot = specialized;
}

}  // namespace inkray::vm

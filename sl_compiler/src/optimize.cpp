// After code generation: dead-code removal (-O2), compaction of code and symbols,
// the derivative analysis (which registers carry neighbour values), and the
// globals-used mask (code compaction and the derivatives shared with the renderer:
// bytecode/transform.h).
#include <algorithm>
#include <map>

#include "codegen_internal.h"
#include "transform.h"

namespace inkray::sl {

using namespace slo;

namespace {

// Operand k's role and whether it reads or writes a register (opcodes.h decodes
// the signature).
Role role(Op op, int k) { return operandRole(op, k); }
bool isJump(Op op, int k) { return operandRole(op, k) == Role::Jump; }

void removeDeadCode(Module& m) {
    std::vector<bool> dead(m.code.size(), false);
    for (bool changed = true; changed;) {
        changed = false;
        std::vector<int> readCount(m.symbols.size(), 0);
        for (size_t pc = 0; pc < m.code.size(); ++pc) {
            if (dead[pc]) continue;
            const Instr& in = m.code[pc];
            for (int k = 0; k < in.nargs; ++k)
                if (reads(role(in.op, k))) ++readCount[m.args[in.arg + uint32_t(k)]];
        }
        for (size_t pc = 0; pc < m.code.size(); ++pc) {
            if (dead[pc]) continue;
            const Instr& in = m.code[pc];
            const OpInfo& info = opInfo(in.op);
            if (in.op == Op::If) {
                const uint32_t* a = m.operands(in);
                if (a[1] == pc + 1 && a[2] == pc + 1) dead[pc] = changed = true;
                continue;
            }
            if (!(info.flags & kPure) || (info.flags & kControl)) continue;
            bool removable = true, anyWrite = false;
            for (int k = 0; k < in.nargs && removable; ++k) {
                if (!writes(role(in.op, k))) continue;
                anyWrite = true;
                const uint32_t s = m.args[in.arg + uint32_t(k)];
                const Symbol& sym = m.symbols[s];
                // Parameters keep their defaults: lights read them with surface().
                const bool internal = sym.kind == SymKind::Temp || sym.kind == SymKind::Local;
                int self = 0;
                for (int j = 0; j < in.nargs; ++j)
                    if (reads(role(in.op, j)) && m.args[in.arg + uint32_t(j)] == s) ++self;
                if (!internal || readCount[s] - self > 0) removable = false;
            }
            if (removable && anyWrite) dead[pc] = changed = true;
        }
        // An If whose bodies are all dead goes too: mark emptiness by remapping below.
        for (size_t pc = 0; pc < m.code.size(); ++pc) {
            if (dead[pc] || m.code[pc].op != Op::If) continue;
            const uint32_t* a = m.operands(m.code[pc]);
            bool empty = true;
            for (uint32_t k = uint32_t(pc) + 1; k < a[2] && empty; ++k) empty = dead[k];
            if (empty) {
                dead[pc] = true;
                changed = true;
            }
        }
    }
    for (size_t pc = 0; pc < m.code.size(); ++pc)
        if (dead[pc]) m.code[pc].op = Op::Nop, m.code[pc].nargs = 0;
}

void compactSymbols(Module& m) {
    std::vector<bool> used(m.symbols.size(), false);
    for (const Instr& in : m.code)
        for (int k = 0; k < in.nargs; ++k)
            if (!isJump(in.op, k)) used[m.args[in.arg + uint32_t(k)]] = true;
    for (const Param& p : m.params) used[p.symbol] = true;
    std::vector<uint32_t> remap(m.symbols.size(), 0);
    std::vector<Symbol> syms;
    std::vector<float> constants;
    std::vector<std::string> strings;
    for (size_t i = 0; i < m.symbols.size(); ++i) {
        if (!used[i]) continue;
        Symbol s = m.symbols[i];
        if (s.kind == SymKind::Const) {
            if (s.type == Type::String) {
                const uint32_t at = uint32_t(strings.size());
                for (int e = 0; e < s.elements(); ++e) strings.push_back(m.strings[s.data + uint32_t(e)]);
                s.data = at;
            } else {
                const uint32_t at = uint32_t(constants.size());
                for (int c = 0; c < s.comps(); ++c) constants.push_back(m.constants[s.data + uint32_t(c)]);
                s.data = at;
            }
        }
        remap[i] = uint32_t(syms.size());
        syms.push_back(s);
    }
    for (const Instr& in : m.code)
        for (int k = 0; k < in.nargs; ++k)
            if (!isJump(in.op, k)) m.args[in.arg + uint32_t(k)] = remap[m.args[in.arg + uint32_t(k)]];
    for (Param& p : m.params) p.symbol = remap[p.symbol];
    m.symbols = std::move(syms);
    m.constants = std::move(constants);
    m.strings = std::move(strings);
}

}  // namespace

void finish(Module& m, int optimize) {
    if (optimize) removeDeadCode(m);
    compactCode(m);
    compactSymbols(m);
    markDerivatives(m);
    m.globalsUsed = 0;
    for (const Symbol& s : m.symbols)
        if (s.kind == SymKind::Global) m.globalsUsed |= globalBit(Global(s.data));
}

}  // namespace inkray::sl

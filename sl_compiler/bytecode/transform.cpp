#include "transform.h"

namespace inkray::slo {

void compactCode(Module& m) {
    std::vector<uint32_t> newIndex(m.code.size() + 1);
    uint32_t count = 0;
    for (size_t pc = 0; pc < m.code.size(); ++pc) {
        newIndex[pc] = count;
        if (m.code[pc].op != Op::Nop) ++count;
    }
    newIndex[m.code.size()] = count;
    std::vector<Instr> code;
    std::vector<uint32_t> args;
    for (size_t pc = 0; pc < m.code.size(); ++pc) {
        Instr in = m.code[pc];
        if (in.op == Op::Nop) continue;
        const uint32_t first = uint32_t(args.size());
        for (int k = 0; k < in.nargs; ++k) {
            uint32_t a = m.args[in.arg + uint32_t(k)];
            if (operandRole(in.op, k) == Role::Jump) a = newIndex[a];
            args.push_back(a);
        }
        in.arg = first;
        code.push_back(in);
    }
    for (Param& p : m.params) p.initBegin = newIndex[p.initBegin], p.initEnd = newIndex[p.initEnd];
    m.mainBegin = newIndex[m.mainBegin];
    m.mainEnd = newIndex[m.mainEnd];
    m.code = std::move(code);
    m.args = std::move(args);
}

void markDerivatives(Module& m) {
    std::vector<bool> need(m.symbols.size(), false);
    for (const Instr& in : m.code) {
        const uint32_t* a = m.operands(in);
        switch (in.op) {
            case Op::Du: case Op::Dv: case Op::FilterWidth: case Op::Area: case Op::CalcNormal:
                need[a[1]] = true;
                break;
            case Op::Deriv: need[a[1]] = need[a[2]] = true; break;
            case Op::Texture: need[a[2]] = need[a[3]] = true; break;
            default: break;
        }
    }
    for (bool changed = true; changed;) {
        changed = false;
        for (const Instr& in : m.code) {
            const OpInfo& info = opInfo(in.op);
            if (!(info.flags & kPure) || (info.flags & (kControl | kNeedsPoints))) continue;
            bool writesNeeded = false;
            for (int k = 0; k < in.nargs; ++k)
                if (writes(operandRole(in.op, k)) && need[m.args[in.arg + uint32_t(k)]]) writesNeeded = true;
            if (!writesNeeded) continue;
            for (int k = 0; k < in.nargs; ++k) {
                const uint32_t s = m.args[in.arg + uint32_t(k)];
                if (reads(operandRole(in.op, k)) && !need[s]) need[s] = changed = true;
            }
        }
    }
    for (size_t i = 0; i < m.symbols.size(); ++i) {
        Symbol& s = m.symbols[i];
        s.derivs = need[i] && s.varying && s.kind != SymKind::Const && s.type != Type::String;
    }
}

}  // namespace inkray::slo

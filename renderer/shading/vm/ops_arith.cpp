// Arithmetic, comparison and selection opcodes. The per-component functions are
// slo::scalar's (shared with the constant folder); elementwise and compare, the
// templates over them, are in exec.h.
#include "shading/vm/exec.h"

namespace inkray::vm {

void Exec::move(Op, const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    if (slot(a[0]).isString) {
        for (int e = 0; e < m.symbols[a[0]].elements(); ++e) str(a[0], uint32_t(e)) = str(a[1], uint32_t(e));
        return;
    }
    elementwise(OpConst<Op::Mov>{}, in, pc, mk);
}

void Exec::select(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    if (slot(d).isString) {
        str(d) = *ptr(a[1]) != 0 ? str(a[2]) : str(a[3]);
        return;
    }
    const Mask& mm = maskFor(d, mk);
    const uint32_t comps = slot(d).comps;
    // (The component count a constant where it is 1 or 3: the lane loop vectorizes.)
    auto choose = [&](auto count) {
        for (int pl = 0; pl < planesOf(d); ++pl)
            lanes(in, mm, pl, [&](const auto& A, const auto& D, int i) {
                const bool c = A(1, 0, i) != 0;
                for (uint32_t k = 0; k < uint32_t(count); ++k) D(k, i) = c ? A(2, k, i) : A(3, k, i);
            });
    };
    if (comps == 1) return choose(std::integral_constant<uint32_t, 1>());
    if (comps == 3) return choose(std::integral_constant<uint32_t, 3>());
    choose(comps);
}

void Exec::equality(Op op, const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    const bool eqOp = op == Op::Eq;
    for (int pl = 0; pl < planesOf(d); ++pl) {
        const Out D = out(d, pl);
        if (slot(a[1]).isString) {
            const bool eq = str(a[1]) == str(a[2]);
            each(mm, [&](int i) { D(0, i) = eq == eqOp ? 1.f : 0.f; });
            continue;
        }
        const In x = this->in(a[1], pl), y = this->in(a[2], pl);
        const uint32_t n = std::max(slot(a[1]).comps, slot(a[2]).comps);
        each(mm, [&](int i) {
            bool eq = true;
            for (uint32_t k = 0; k < n; ++k) eq &= x(k, i) == y(k, i);
            D(0, i) = eq == eqOp ? 1.f : 0.f;
        });
    }
}

void Exec::filterstep(Op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t d = m.operands(in)[0];
    const Mask& mm = maskFor(d, mk);
    for (int pl = 0; pl < planesOf(d); ++pl)
        lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
            const float e = A(1, 0, i), x = A(2, 0, i), width = A(3, 0, i);
            D(0, i) = !(width > 0) ? (x < e ? 0.f : 1.f) : std::clamp((x - e) / width + 0.5f, 0.f, 1.f);
        });
}

}  // namespace inkray::vm

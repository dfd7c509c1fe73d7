// What the elementwise and comparison opcodes compute on one float: the one
// definition, used by the VM's loops (renderer/shading/vm/ops_arith.cpp) and by the
// compiler's constant folder, so a folded constant has the bits the VM would give.
//
// Kernel<op> exists for every row of the opcode table with shape Elem or the flag
// kExact (a static_assert at the end checks); `arity` is its operand count.
#pragma once
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>

#include "opcodes.h"

namespace inkray::slo::scalar {

template <Op op>
struct Kernel {
    static constexpr int arity = 0;  // no per-component function
};

#define INKRAY_SCALAR1(op, expr)                                      \
    template <>                                                        \
    struct Kernel<Op::op> {                                            \
        static constexpr int arity = 1;                                \
        static inline float apply(float a) { return (expr); }          \
    };
#define INKRAY_SCALAR2(op, expr)                                       \
    template <>                                                         \
    struct Kernel<Op::op> {                                             \
        static constexpr int arity = 2;                                 \
        static inline float apply(float a, float b) { return (expr); }  \
    };
#define INKRAY_SCALAR3(op, expr)                                                \
    template <>                                                                  \
    struct Kernel<Op::op> {                                                      \
        static constexpr int arity = 3;                                          \
        static inline float apply(float a, float b, float c) { return (expr); }  \
    };

inline float powDefined(float a, float b) {
    // pow of a negative base and a non-integer exponent is 0 (RSL leaves it undefined).
    if (a < 0 && b != std::floor(b)) return 0.f;
    return std::pow(a, b);
}
inline float smoothstep(float e0, float e1, float x) {
    if (x <= e0) return 0.f;
    if (x >= e1) return 1.f;
    const float t = (x - e0) / (e1 - e0);
    return t * t * (3 - 2 * t);
}

INKRAY_SCALAR1(Mov, a)
INKRAY_SCALAR1(Neg, -a)
INKRAY_SCALAR2(Add, a + b)
INKRAY_SCALAR2(Sub, a - b)
INKRAY_SCALAR2(Mul, a* b)
INKRAY_SCALAR2(Div, b == 0 ? 0.f : a / b)
INKRAY_SCALAR2(Mod, b == 0 ? 0.f : a - b * std::floor(a / b))
INKRAY_SCALAR2(Min, std::min(a, b))
INKRAY_SCALAR2(Max, std::max(a, b))
INKRAY_SCALAR2(Pow, powDefined(a, b))
INKRAY_SCALAR2(Atan2, std::atan2(a, b))
INKRAY_SCALAR2(LogBase, a > 0 && b > 0 && b != 1 ? std::log(a) / std::log(b) : 0.f)
INKRAY_SCALAR2(Step, b < a ? 0.f : 1.f)  // step(edge a, x b)
INKRAY_SCALAR3(Clamp, std::min(std::max(a, b), c))
INKRAY_SCALAR3(Mix, a*(1 - c) + b * c)
INKRAY_SCALAR3(Smoothstep, smoothstep(a, b, c))
INKRAY_SCALAR1(Sin, std::sin(a))
INKRAY_SCALAR1(Cos, std::cos(a))
INKRAY_SCALAR1(Tan, std::tan(a))
INKRAY_SCALAR1(Asin, std::asin(std::clamp(a, -1.f, 1.f)))
INKRAY_SCALAR1(Acos, std::acos(std::clamp(a, -1.f, 1.f)))
INKRAY_SCALAR1(Atan, std::atan(a))
INKRAY_SCALAR1(Exp, std::exp(a))
INKRAY_SCALAR1(Log, a > 0 ? std::log(a) : -FLT_MAX)
INKRAY_SCALAR1(Sqrt, a > 0 ? std::sqrt(a) : 0.f)
INKRAY_SCALAR1(InvSqrt, a > 0 ? 1.f / std::sqrt(a) : 0.f)
INKRAY_SCALAR1(Abs, std::fabs(a))
INKRAY_SCALAR1(Sign, a > 0 ? 1.f : (a < 0 ? -1.f : 0.f))
INKRAY_SCALAR1(Floor, std::floor(a))
INKRAY_SCALAR1(Ceil, std::ceil(a))
INKRAY_SCALAR1(Round, std::round(a))
INKRAY_SCALAR1(Radians, a*float(M_PI / 180.0))
INKRAY_SCALAR1(Degrees, a*float(180.0 / M_PI))
// Comparisons and logic: 1 or 0, on floats.
INKRAY_SCALAR2(Lt, a < b ? 1.f : 0.f)
INKRAY_SCALAR2(Le, a <= b ? 1.f : 0.f)
INKRAY_SCALAR2(Gt, a > b ? 1.f : 0.f)
INKRAY_SCALAR2(Ge, a >= b ? 1.f : 0.f)
INKRAY_SCALAR2(And, a != 0 && b != 0 ? 1.f : 0.f)
INKRAY_SCALAR2(Or, a != 0 || b != 0 ? 1.f : 0.f)
INKRAY_SCALAR1(Not, a == 0 ? 1.f : 0.f)

#undef INKRAY_SCALAR1
#undef INKRAY_SCALAR2
#undef INKRAY_SCALAR3

// Applies op's kernel to args[0..arity); false for an op without one.
template <Op op>
inline bool applyKernel(const float* args, float& out) {
    using K = Kernel<op>;
    if constexpr (K::arity == 1) out = K::apply(args[0]);
    else if constexpr (K::arity == 2) out = K::apply(args[0], args[1]);
    else if constexpr (K::arity == 3) out = K::apply(args[0], args[1], args[2]);
    else return false;
    return true;
}

// The same, chosen at run time (for the constant folder).
inline bool apply(Op op, const float* args, float& out) {
    switch (op) {
#define INKRAY_SCALAR_CASE(name, sig, shape, flags, handler, doc) \
    case Op::name: return applyKernel<Op::name>(args, out);
        INKRAY_SLO_OPCODES(INKRAY_SCALAR_CASE)
#undef INKRAY_SCALAR_CASE
        default: return false;
    }
}
inline int arity(Op op) {
    switch (op) {
#define INKRAY_SCALAR_ARITY(name, sig, shape, flags, handler, doc) \
    case Op::name: return Kernel<Op::name>::arity;
        INKRAY_SLO_OPCODES(INKRAY_SCALAR_ARITY)
#undef INKRAY_SCALAR_ARITY
        default: return 0;
    }
}

// Every Elem-shaped or exact opcode has a kernel.
#define INKRAY_SCALAR_CHECK(name, sig, shape, flags, handler, doc)                                       \
    static_assert((Shape::shape != Shape::Elem && !((flags)&kExact)) || Kernel<Op::name>::arity > 0, \
                  "opcode " #name " needs a scalar::Kernel");
INKRAY_SLO_OPCODES(INKRAY_SCALAR_CHECK)
#undef INKRAY_SCALAR_CHECK

// A float as an int, truncating and saturating (NaN gives 0): indices and periods.
inline int toInt(float x) {
    if (!(x > -2147483520.f)) return x != x ? 0 : INT32_MIN / 2;
    if (!(x < 2147483520.f)) return INT32_MAX / 2;
    return int(x);
}
// An index from a float operand, clamped to [0, n) (comp(), arrays, matrix entries).
inline int clampedIndex(float x, int n) { return std::clamp(toInt(x), 0, n - 1); }

}  // namespace inkray::slo::scalar

// The shading-language bytecode's opcode table: the one place every opcode is
// listed. The enum, the names, the verifier's operand checks, the disassembler and
// the VM's dispatch are all generated from it.
//
// Encoding (a .slo code section is a sequence of 32-bit little-endian words):
//
//    word 0                       word 1 .. nargs
//   +----------------+----------+-----------+-----------+-----
//   | nargs (16 bit) | op (16)  | operand 0 | operand 1 | ...
//   +----------------+----------+-----------+-----------+-----
//
// An operand is a symbol (register) index or, for `j` operands, an instruction
// index (a jump target, always forward, at most the code length). Registers have a
// type (float, colour/point/vector/normal triples, matrix, string; optionally an
// array) and a rate (uniform: one value per batch; varying: one per point).
//
// Operand signature letters: w = register written, m = register read and written,
// r = register read, s = string register read, j = jump target; a trailing '*' means
// any number of further `r` operands, '?' makes the letter before it optional.
//
// Control flow is structured, so the VM can run it over a batch with run-flag masks:
//   If c, else, end      [then: pc+1 .. else) [else: else .. end), each under its mask
//   Loop c, body, step, end
//                        repeat { run [pc+1 .. body) (the condition code, result in c);
//                        points with c == 0 leave; run [body .. step) then [step .. end) }
// break/continue/return are lowered by the compiler to flag registers and Ifs.
//
// Arithmetic on triples is per component; a float operand is used for all three
// components. Defined values instead of traps: x/0 = 0, mod(x,0) = 0, sqrt(x<0) = 0,
// log(x<=0) = -MAXFLOAT... see docs/bytecode.md; NaN results stay NaN (reported once).
#pragma once
#include <cstdint>

namespace inkray::slo {

// How the verifier checks operand types:
//   Elem:    every operand has the destination's component count or 1 (no strings)
//   Custom:  a per-opcode rule in the verifier
enum class Shape : uint8_t { None, Elem, Custom };

enum OpFlags : uint8_t {
    kPure = 1,        // no side effects: foldable, removable when the result is unused
    kControl = 2,     // structured control flow (jump operands)
    kNeedsPoints = 4, // reads the batch context (lights, tracer, derivatives)
};

// X(Name, operand signature, shape, flags, semantics)
#define INKRAY_SLO_OPCODES(X)                                                                        \
    X(Nop, "", None, kPure, "nothing")                                                               \
    X(Mov, "wr", Elem, kPure, "d = a (float to triple, uniform to varying)")                         \
    X(Neg, "wr", Elem, kPure, "d = -a")                                                              \
    X(Add, "wrr", Elem, kPure, "d = a + b")                                                          \
    X(Sub, "wrr", Elem, kPure, "d = a - b")                                                          \
    X(Mul, "wrr", Elem, kPure, "d = a * b (per component)")                                          \
    X(Div, "wrr", Elem, kPure, "d = a / b (x/0 = 0)")                                                \
    X(Mod, "wrr", Elem, kPure, "d = a - b*floor(a/b) (mod(x,0) = 0)")                                \
    X(Min, "wrr", Elem, kPure, "d = min(a, b)")                                                      \
    X(Max, "wrr", Elem, kPure, "d = max(a, b)")                                                      \
    X(Pow, "wrr", Elem, kPure, "d = pow(a, b) (pow(x<0, non-integer) = 0)")                          \
    X(Atan2, "wrr", Elem, kPure, "d = atan(a, b): the angle of (b, a)")                              \
    X(LogBase, "wrr", Elem, kPure, "d = log(a) / log(b)")                                            \
    X(Step, "wrr", Elem, kPure, "d = a <= b ? 1 : 0 (step(edge, x))")                                \
    X(Clamp, "wrrr", Elem, kPure, "d = min(max(a, lo), hi)")                                         \
    X(Mix, "wrrr", Elem, kPure, "d = a*(1-t) + b*t")                                                 \
    X(Smoothstep, "wrrr", Elem, kPure, "d = hermite of x between e0 and e1 (0 below, 1 above)")      \
    X(Filterstep, "wrrr", Custom, kPure | kNeedsPoints, "d = step(edge, x) box-filtered over width") \
    X(Sin, "wr", Elem, kPure, "d = sin(a)")                                                          \
    X(Cos, "wr", Elem, kPure, "d = cos(a)")                                                          \
    X(Tan, "wr", Elem, kPure, "d = tan(a)")                                                          \
    X(Asin, "wr", Elem, kPure, "d = asin(clamp(a,-1,1))")                                            \
    X(Acos, "wr", Elem, kPure, "d = acos(clamp(a,-1,1))")                                            \
    X(Atan, "wr", Elem, kPure, "d = atan(a)")                                                        \
    X(Exp, "wr", Elem, kPure, "d = e^a")                                                             \
    X(Log, "wr", Elem, kPure, "d = ln(a) (ln(x<=0) = -MAXFLOAT)")                                    \
    X(Sqrt, "wr", Elem, kPure, "d = sqrt(a) (sqrt(x<0) = 0)")                                        \
    X(InvSqrt, "wr", Elem, kPure, "d = 1/sqrt(a) (0 for a <= 0)")                                    \
    X(Abs, "wr", Elem, kPure, "d = |a|")                                                             \
    X(Sign, "wr", Elem, kPure, "d = -1, 0 or 1")                                                     \
    X(Floor, "wr", Elem, kPure, "d = floor(a)")                                                      \
    X(Ceil, "wr", Elem, kPure, "d = ceil(a)")                                                        \
    X(Round, "wr", Elem, kPure, "d = nearest integer, halves away from zero")                        \
    X(Radians, "wr", Elem, kPure, "d = a * pi/180")                                                  \
    X(Degrees, "wr", Elem, kPure, "d = a * 180/pi")                                                  \
    X(Select, "wrrr", Custom, kPure, "d = c != 0 ? a : b (c float)")                                 \
    X(Eq, "wrr", Custom, kPure, "d = a == b (every component; strings too)")                         \
    X(Ne, "wrr", Custom, kPure, "d = a != b (any component; strings too)")                           \
    X(Lt, "wrr", Custom, kPure, "d = a < b (floats)")                                                \
    X(Le, "wrr", Custom, kPure, "d = a <= b (floats)")                                               \
    X(Gt, "wrr", Custom, kPure, "d = a > b (floats)")                                                \
    X(Ge, "wrr", Custom, kPure, "d = a >= b (floats)")                                               \
    X(And, "wrr", Custom, kPure, "d = a != 0 && b != 0")                                             \
    X(Or, "wrr", Custom, kPure, "d = a != 0 || b != 0")                                              \
    X(Not, "wr", Custom, kPure, "d = a == 0")                                                        \
    X(Dot, "wrr", Custom, kPure, "d = a . b (triples)")                                              \
    X(Cross, "wrr", Custom, kPure, "d = a ^ b (triples)")                                            \
    X(Length, "wr", Custom, kPure, "d = |a|")                                                        \
    X(Normalize, "wr", Custom, kPure, "d = a/|a| (0 for a zero vector)")                             \
    X(Distance, "wrr", Custom, kPure, "d = |a - b|")                                                 \
    X(Faceforward, "wrrr", Custom, kPure, "d = N flipped to face -I: sign(-I.Nref) * N")             \
    X(Reflect, "wrr", Custom, kPure, "d = I - 2 (I.N) N")                                            \
    X(Refract, "wrrr", Custom, kPure, "d = refraction of I at N, eta; 0 on total internal reflection") \
    X(Fresnel, "wwwwrrr", Custom, kPure, "Kr, Kt, R, T = fresnel(I, N, eta)")                        \
    X(Comp, "wrr", Custom, kPure, "d = component b of triple a (index clamped)")                     \
    X(SetComp, "mrr", Custom, kPure, "component a of triple d = b")                                  \
    X(MComp, "wrrr", Custom, kPure, "d = matrix a[row b][column c]")                                 \
    X(MSetComp, "mrrr", Custom, kPure, "matrix d[row a][column b] = c")                              \
    X(MakeTriple, "wrrr", Custom, kPure, "d = (a, b, c)")                                            \
    X(MakeMatrix, "wr*", Custom, kPure, "d = 16 floats row-major, or one float times identity")      \
    X(MatMul, "wrr", Custom, kPure, "d = a * b (matrices; points multiply as rows, a then b)")        \
    X(MatInverse, "wr", Custom, kPure, "d = inverse(a) (0 if singular)")                             \
    X(Determinant, "wr", Custom, kPure, "d = det(a)")                                                \
    X(Translate, "wrr", Custom, kPure, "d = a then translation by vector b")                         \
    X(Rotate, "wrrr", Custom, kPure, "d = a then rotation by angle b (radians) about axis c")        \
    X(Scale, "wrr", Custom, kPure, "d = a then scale by b")                                          \
    X(SpaceMatrix, "wss", Custom, kPure, "d = matrix from space a to space b")        \
    X(XformPoint, "wrr", Custom, kPure, "d = point b transformed by matrix a")                       \
    X(XformVector, "wrr", Custom, kPure, "d = vector b transformed by matrix a")                     \
    X(XformNormal, "wrr", Custom, kPure, "d = normal b transformed by matrix a (inverse transpose)") \
    X(CTransform, "wssr", Custom, kPure, "d = colour c from colour space a to b")                    \
    X(ARef, "wrr", Custom, kPure, "d = array a[b] (index clamped)")                                  \
    X(ASet, "mrr", Custom, kPure, "array d[a] = b (index clamped)")                                  \
    X(Noise, "wrr?", Custom, kPure, "d = Perlin noise of a (and b) in [0,1]")                        \
    X(PNoise, "wrrr?r?", Custom, kPure, "d = periodic noise of a (and b), periods after them")         \
    X(CellNoise, "wrr?", Custom, kPure, "d = value constant on unit cells of a (and b)")             \
    X(Random, "w", Custom, kNeedsPoints, "d = random in [0,1) from (seed, frame, pixel, sample)")    \
    X(Spline, "wrr*", Custom, kPure, "d = Catmull-Rom spline through the values at t")               \
    X(Du, "wr", Custom, kPure | kNeedsPoints, "d = derivative of a along u")                         \
    X(Dv, "wr", Custom, kPure | kNeedsPoints, "d = derivative of a along v")                         \
    X(Deriv, "wrr", Custom, kPure | kNeedsPoints, "d = da/db")                                       \
    X(FilterWidth, "wr", Custom, kPure | kNeedsPoints, "d = |da/dx| + |da/dy| over one pixel")      \
    X(Area, "wr", Custom, kPure | kNeedsPoints, "d = |dP/dx x dP/dy| of point a")                    \
    X(CalcNormal, "wr", Custom, kPure | kNeedsPoints, "d = dP/du x dP/dv of point a")                \
    X(Depth, "wr", Custom, kPure | kNeedsPoints, "d = camera depth of point a, 0 at near, 1 at far") \
    X(Ambient, "w", Custom, kNeedsPoints, "d = sum of the ambient lights' Cl")                       \
    X(Diffuse, "wr", Custom, kNeedsPoints, "d = sum of Cl * max(0, N.L) over the lights")            \
    X(Specular, "wrrr", Custom, kNeedsPoints, "d = specular(N, V, roughness), RISpec's model")       \
    X(Phong, "wrrr", Custom, kNeedsPoints, "d = phong(N, V, size)")                                  \
    X(SpecularBrdf, "wrrrr", Custom, kPure, "d = specularbrdf(L, N, V, roughness)")                  \
    X(Trace, "wrr", Custom, kNeedsPoints, "d = colour seen along the ray from a in direction b")     \
    X(Transmission, "wrr", Custom, kNeedsPoints, "d = visibility between points a and b (0 or 1)")   \
    X(Shadow, "wsr*", Custom, kNeedsPoints, "d = 1 - transmission from b to the current light; then name, value pairs")       \
    X(Texture, "wsrr*", Custom, kNeedsPoints, "d = texture file a at (b, c), channels by d's size; then name, value pairs")   \
    X(Environment, "wsr*", Custom, kNeedsPoints, "d = environment map a in direction b; then name, value pairs")              \
    X(Concat, "ws*", Custom, kPure, "d = strings joined")                                            \
    X(Format, "ws*", Custom, kPure, "d = printf-style formatted string")                             \
    X(Printf, "s*", Custom, kNeedsPoints, "print (rate-limited)")                                    \
    X(Attribute, "wsw", Custom, kNeedsPoints, "d = 1 and value written if attribute a exists")       \
    X(Option, "wsw", Custom, kNeedsPoints, "d = 1 and value written if option a exists")             \
    X(RendererInfo, "wsw", Custom, kNeedsPoints, "d = 1 and value written if renderer datum exists") \
    X(LightSource, "wsw", Custom, kNeedsPoints, "d = 1 and the current light's output a (illuminance)") \
    X(SurfaceParam, "wsw", Custom, kNeedsPoints, "d = 1 and the surface shader's parameter a (lights)") \
    X(If, "rjj", Custom, kControl, "branch on c: then [pc+1, else), else [else, end)")               \
    X(Loop, "rjjj", Custom, kControl, "loop: condition [pc+1, body), body, step [step, end)")        \
    X(Illuminance, "srrrj", Custom, kControl | kNeedsPoints,                                         \
      "for each light of category a around P b, axis c, angle d: body [pc+1, end) with L, Cl, Ol")   \
    X(Illuminate, "rrrj", Custom, kControl | kNeedsPoints,                                           \
      "light from point a within axis b, angle c: body [pc+1, end) with L = Ps - a")                 \
    X(Solar, "rrj", Custom, kControl | kNeedsPoints, "distant light along axis a, angle b: body with L")

enum class Op : uint16_t {
#define INKRAY_SLO_ENUM(name, sig, shape, flags, doc) name,
    INKRAY_SLO_OPCODES(INKRAY_SLO_ENUM)
#undef INKRAY_SLO_ENUM
        Count
};

struct OpInfo {
    const char* name;
    const char* signature;
    Shape shape;
    uint8_t flags;
    const char* doc;
};

inline const OpInfo& opInfo(Op op) {
    static const OpInfo table[] = {
#define INKRAY_SLO_INFO(name, sig, shape, flags, doc) {#name, sig, Shape::shape, uint8_t(flags), doc},
        INKRAY_SLO_OPCODES(INKRAY_SLO_INFO)
#undef INKRAY_SLO_INFO
    };
    return table[size_t(op)];
}

constexpr size_t kOpCount = size_t(Op::Count);

}  // namespace inkray::slo

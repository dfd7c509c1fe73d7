// The shading-language bytecode's opcode table: the one list of opcodes. The enum,
// the names, the operand roles, the verifier's checks, the disassembler, the
// constant folder's choice of what to fold, the bytecode version and the VM's
// dispatch are all generated from it.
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
// Control flow is structured, so the VM can run it over a batch with run-flag masks.
// A control opcode's last operand is the end of its region; execution goes on there.
//   If c, else, end      [then: pc+1 .. else) [else: else .. end), each under its mask
//   Loop c, body, step, end
//                        repeat { run [pc+1 .. body) (the condition code, result in c);
//                        points with c == 0 leave; run [body .. step) then [step .. end) }
// break/continue/return are lowered by the compiler to flag registers and Ifs.
//
// Arithmetic on triples is per component; a float operand is used for all three
// components. Defined values instead of traps: x/0 = 0, mod(x,0) = 0, sqrt(x<0) = 0,
// log(x<=0) = -MAXFLOAT... (scalar_ops.h has them, for the VM and the constant
// folder alike; docs/bytecode.md lists them); NaN results stay NaN (reported once).
#pragma once
#include <cstddef>
#include <cstdint>

namespace inkray::slo {

// How the verifier checks operand types:
//   Elem:    every operand has the destination's component count or 1 (no strings);
//            the per-component function is scalar::Kernel<op> (scalar_ops.h)
//   Custom:  a per-opcode rule in the verifier
enum class Shape : uint8_t { None, Elem, Custom };

enum OpFlags : uint8_t {
    kPure = 1,           // no side effects: removable when the result is unused
    kControl = 2,        // structured control flow (jump operands; the last one ends the region)
    kNeedsPoints = 4,    // reads the batch context (lights, tracer, derivatives)
    kExact = 8,          // exactly rounded (IEEE or exact): the constant folder may fold it and
                         // get the VM's bits; it has a scalar::Kernel
    kUniformResult = 16, // its result may be uniform whatever its inputs' rates (random, string
                         // results, per-object queries)
};

// Spline's basis operand (a uniform float): RenderMan's cubic bases (RISpec 3.2
// section 5.1.1) with their steps, plus linear and constant, whose segments use
// the middle two values of each window of four, as Catmull-Rom's do.
enum class SplineBasis : uint8_t { CatmullRom, Bezier, BSpline, Hermite, Power, Linear, Constant, Count };

// X(Name, operand signature, shape, flags, VM handler, semantics). The handler is
// the Exec member function (renderer/shading/vm/ops_*.cpp) that runs the opcode:
// the VM's dispatch calls it by this name, so a row without one does not compile.
#define INKRAY_SLO_OPCODES(X)                                                                                          \
    X(Nop, "", None, kPure, nop, "nothing")                                                                            \
    X(Mov, "wr", Elem, kPure | kExact, move, "d = a (float to triple, uniform to varying)")                            \
    X(Neg, "wr", Elem, kPure | kExact, elementwise, "d = -a")                                                          \
    X(Add, "wrr", Elem, kPure | kExact, elementwise, "d = a + b")                                                      \
    X(Sub, "wrr", Elem, kPure | kExact, elementwise, "d = a - b")                                                      \
    X(Mul, "wrr", Elem, kPure | kExact, elementwise, "d = a * b (per component)")                                      \
    X(Div, "wrr", Elem, kPure | kExact, elementwise, "d = a / b (x/0 = 0)")                                            \
    X(Mod, "wrr", Elem, kPure, elementwise, "d = a - b*floor(a/b) (mod(x,0) = 0)")                                     \
    X(Min, "wrr", Elem, kPure | kExact, elementwise, "d = min(a, b)")                                                  \
    X(Max, "wrr", Elem, kPure | kExact, elementwise, "d = max(a, b)")                                                  \
    X(Pow, "wrr", Elem, kPure, elementwise, "d = pow(a, b) (pow(x<0, non-integer) = 0)")                               \
    X(Atan2, "wrr", Elem, kPure, elementwise, "d = atan(a, b): the angle of (b, a)")                                   \
    X(LogBase, "wrr", Elem, kPure, elementwise, "d = log(a) / log(b)")                                                 \
    X(Step, "wrr", Elem, kPure | kExact, elementwise, "d = a <= b ? 1 : 0 (step(edge, x))")                            \
    X(Clamp, "wrrr", Elem, kPure | kExact, elementwise, "d = min(max(a, lo), hi)")                                     \
    X(Mix, "wrrr", Elem, kPure, elementwise, "d = a*(1-t) + b*t")                                                      \
    X(Smoothstep, "wrrr", Elem, kPure, elementwise, "d = hermite of x between e0 and e1 (0 below, 1 above)")           \
    X(Filterstep, "wrrr", Custom, kPure | kNeedsPoints, filterstep, "d = step(edge, x) box-filtered over width")       \
    X(Sin, "wr", Elem, kPure, elementwise, "d = sin(a)")                                                               \
    X(Cos, "wr", Elem, kPure, elementwise, "d = cos(a)")                                                               \
    X(Tan, "wr", Elem, kPure, elementwise, "d = tan(a)")                                                               \
    X(Asin, "wr", Elem, kPure, elementwise, "d = asin(clamp(a,-1,1))")                                                 \
    X(Acos, "wr", Elem, kPure, elementwise, "d = acos(clamp(a,-1,1))")                                                 \
    X(Atan, "wr", Elem, kPure, elementwise, "d = atan(a)")                                                             \
    X(Exp, "wr", Elem, kPure, elementwise, "d = e^a")                                                                  \
    X(Log, "wr", Elem, kPure, elementwise, "d = ln(a) (ln(x<=0) = -MAXFLOAT)")                                         \
    X(Sqrt, "wr", Elem, kPure, elementwise, "d = sqrt(a) (sqrt(x<0) = 0)")                                             \
    X(InvSqrt, "wr", Elem, kPure, elementwise, "d = 1/sqrt(a) (0 for a <= 0)")                                         \
    X(Abs, "wr", Elem, kPure | kExact, elementwise, "d = |a|")                                                         \
    X(Sign, "wr", Elem, kPure | kExact, elementwise, "d = -1, 0 or 1")                                                 \
    X(Floor, "wr", Elem, kPure | kExact, elementwise, "d = floor(a)")                                                  \
    X(Ceil, "wr", Elem, kPure | kExact, elementwise, "d = ceil(a)")                                                    \
    X(Round, "wr", Elem, kPure, elementwise, "d = nearest integer, halves away from zero")                             \
    X(Radians, "wr", Elem, kPure | kExact, elementwise, "d = a * pi/180")                                              \
    X(Degrees, "wr", Elem, kPure | kExact, elementwise, "d = a * 180/pi")                                              \
    X(Select, "wrrr", Custom, kPure, compare, "d = c != 0 ? a : b (c float)")                                          \
    X(Eq, "wrr", Custom, kPure, compare, "d = a == b (every component; strings too)")                                  \
    X(Ne, "wrr", Custom, kPure, compare, "d = a != b (any component; strings too)")                                    \
    X(Lt, "wrr", Custom, kPure | kExact, compare, "d = a < b (floats)")                                                \
    X(Le, "wrr", Custom, kPure | kExact, compare, "d = a <= b (floats)")                                               \
    X(Gt, "wrr", Custom, kPure | kExact, compare, "d = a > b (floats)")                                                \
    X(Ge, "wrr", Custom, kPure | kExact, compare, "d = a >= b (floats)")                                               \
    X(And, "wrr", Custom, kPure | kExact, compare, "d = a != 0 && b != 0")                                             \
    X(Or, "wrr", Custom, kPure | kExact, compare, "d = a != 0 || b != 0")                                              \
    X(Not, "wr", Custom, kPure | kExact, compare, "d = a == 0")                                                        \
    X(Dot, "wrr", Custom, kPure, geometry, "d = a . b (triples)")                                                      \
    X(Cross, "wrr", Custom, kPure, geometry, "d = a ^ b (triples)")                                                    \
    X(Length, "wr", Custom, kPure, geometry, "d = |a|")                                                                \
    X(Normalize, "wr", Custom, kPure, geometry, "d = a/|a| (0 for a zero vector)")                                     \
    X(Distance, "wrr", Custom, kPure, geometry, "d = |a - b|")                                                         \
    X(Faceforward, "wrrr", Custom, kPure, geometry, "d = N flipped to face -I: sign(-I.Nref) * N")                     \
    X(Reflect, "wrr", Custom, kPure, geometry, "d = I - 2 (I.N) N")                                                    \
    X(Refract, "wrrr", Custom, kPure, geometry, "d = refraction of I at N, eta; 0 on total internal reflection")       \
    X(Fresnel, "wwwwrrr", Custom, kPure, geometry, "Kr, Kt, R, T = fresnel(I, N, eta)")                                \
    X(Comp, "wrr", Custom, kPure, components, "d = component b of triple a (index clamped)")                           \
    X(SetComp, "mrr", Custom, kPure, components, "component a of triple d = b")                                        \
    X(MComp, "wrrr", Custom, kPure, components, "d = matrix a[row b][column c]")                                       \
    X(MSetComp, "mrrr", Custom, kPure, components, "matrix d[row a][column b] = c")                                    \
    X(MakeTriple, "wrrr", Custom, kPure, components, "d = (a, b, c)")                                                  \
    X(MakeMatrix, "wr*", Custom, kPure, components, "d = 16 floats row-major, or one float times identity")            \
    X(MatMul, "wrr", Custom, kPure, matrix, "d = a * b (matrices; points multiply as rows, a then b)")                 \
    X(MatInverse, "wr", Custom, kPure, matrix, "d = inverse(a) (0 if singular)")                                       \
    X(Determinant, "wr", Custom, kPure, matrix, "d = det(a)")                                                          \
    X(Translate, "wrr", Custom, kPure, matrix, "d = a then translation by vector b")                                   \
    X(Rotate, "wrrr", Custom, kPure, matrix, "d = a then rotation by angle b (radians) about axis c")                  \
    X(Scale, "wrr", Custom, kPure, matrix, "d = a then scale by b")                                                    \
    X(SpaceMatrix, "wss", Custom, kPure | kUniformResult, matrix, "d = matrix from space a to space b")                \
    X(XformPoint, "wrr", Custom, kPure, transform, "d = point b transformed by matrix a")                              \
    X(XformVector, "wrr", Custom, kPure, transform, "d = vector b transformed by matrix a")                            \
    X(XformNormal, "wrr", Custom, kPure, transform, "d = normal b transformed by matrix a (inverse transpose)")        \
    X(CTransform, "wssr", Custom, kPure, colour, "d = colour c from colour space a to b")                              \
    X(ARef, "wrr", Custom, kPure, components, "d = array a[b] (index clamped)")                                        \
    X(ASet, "mrr", Custom, kPure, components, "array d[a] = b (index clamped)")                                        \
    X(Noise, "wrr?", Custom, kPure, noise, "d = Perlin noise of a (and b) in [0,1]")                                   \
    X(PNoise, "wrrr?r?", Custom, kPure, noise, "d = periodic noise of a (and b), periods after them")                  \
    X(CellNoise, "wrr?", Custom, kPure, noise, "d = value constant on unit cells of a (and b)")                        \
    X(Random, "w", Custom, kNeedsPoints | kUniformResult, random,                                                    \
      "d = random in [0,1) from (seed, frame, pixel, sample); uniform d: one per attribute block")              \
    X(Spline, "wrrr*", Custom, kPure, spline, "d = spline of basis b (SplineBasis) through the values at t")                         \
    X(Du, "wr", Custom, kPure | kNeedsPoints, derivative, "d = derivative of a along u")                               \
    X(Dv, "wr", Custom, kPure | kNeedsPoints, derivative, "d = derivative of a along v")                               \
    X(Deriv, "wrr", Custom, kPure | kNeedsPoints, derivative, "d = da/db")                                             \
    X(FilterWidth, "wr", Custom, kPure | kNeedsPoints, derivative, "d = |da/dx| + |da/dy| over one pixel")             \
    X(Area, "wr", Custom, kPure | kNeedsPoints, derivative, "d = |dP/dx x dP/dy| of point a")                          \
    X(CalcNormal, "wr", Custom, kPure | kNeedsPoints, derivative, "d = dP/du x dP/dv of point a")                      \
    X(Depth, "wr", Custom, kPure | kNeedsPoints, depth, "d = camera depth of point a, 0 at near, 1 at far")            \
    X(Ambient, "w", Custom, kNeedsPoints, lighting, "d = sum of the ambient lights' Cl")                               \
    X(Diffuse, "wr", Custom, kNeedsPoints, lighting, "d = sum of Cl * max(0, N.L) over the lights")                    \
    X(Specular, "wrrr", Custom, kNeedsPoints, lighting, "d = specular(N, V, roughness), RISpec's model")               \
    X(Phong, "wrrr", Custom, kNeedsPoints, lighting, "d = phong(N, V, size)")                                          \
    X(SpecularBrdf, "wrrrr", Custom, kPure, specularBrdf, "d = specularbrdf(L, N, V, roughness)")                      \
    X(Trace, "wrr", Custom, kNeedsPoints, rays, "d = colour seen along the ray from a in direction b")                 \
    X(Transmission, "wrr", Custom, kNeedsPoints, rays, "d = visibility between points a and b (0 or 1)")               \
    X(Shadow, "wsr*", Custom, kNeedsPoints, rays, "d = 1 - transmission from b to the current light; then name, value pairs") \
    X(Occlusion, "wrrr*", Custom, kNeedsPoints, hemisphere, "d = fraction of the cone about normal b seen from a that is blocked; c rays; then name, value pairs") \
    X(IndirectDiffuse, "wrrr*", Custom, kNeedsPoints, hemisphere, "d = mean colour seen over the cone about normal b from a; c rays; then name, value pairs") \
    X(Gather, "wsrrrrr*", Custom, kNeedsPoints, gather, "d = 1 where ray e (0, 1, ...) of the cone of half-angle d about direction c from point b hits; f = 1: shade the hits; category a; then name, value pairs") \
    X(GatherOutput, "sm", Custom, kNeedsPoints, gather, "m = the value named a (surface:Ci, ray:length, ...) of the last Gather's ray where it hit; unchanged elsewhere") \
    X(Texture, "wsrr*", Custom, kNeedsPoints, texture, "d = texture file a at (b, c), channels by d's size; then name, value pairs") \
    X(Environment, "wsr*", Custom, kNeedsPoints, texture, "d = environment map a in direction b; then name, value pairs") \
    X(Concat, "ws*", Custom, kPure | kUniformResult, strings, "d = strings joined")                                    \
    X(Format, "ws*", Custom, kPure | kUniformResult, strings, "d = printf-style formatted string")                     \
    X(Match, "wss", Custom, kPure | kUniformResult, strings, "d = 1 if regular expression a matches within b, else 0")  \
    X(Printf, "s*", Custom, kNeedsPoints, print, "print (rate-limited)")                                               \
    X(Attribute, "wsw", Custom, kNeedsPoints | kUniformResult, message, "d = 1 and value written if attribute a exists") \
    X(Option, "wsw", Custom, kNeedsPoints | kUniformResult, message, "d = 1 and value written if option a exists")     \
    X(RendererInfo, "wsw", Custom, kNeedsPoints | kUniformResult, message, "d = 1 and value written if renderer datum exists") \
    X(LightSource, "wsw", Custom, kNeedsPoints, message, "d = 1 and the current light's output a (illuminance)")       \
    X(SurfaceParam, "wsw", Custom, kNeedsPoints, message, "d = 1 and the surface shader's parameter a (lights)")       \
    X(If, "rjj", Custom, kControl, branch, "branch on c: then [pc+1, else), else [else, end)")                         \
    X(Loop, "rjjj", Custom, kControl, loop, "loop: condition [pc+1, body), body, step [step, end)")                    \
    X(Illuminance, "srrrj", Custom, kControl | kNeedsPoints, illuminance,                                              \
      "for each light of category a around P b, axis c, angle d: body [pc+1, end) with L, Cl, Ol")                     \
    X(Illuminate, "rrrj", Custom, kControl | kNeedsPoints, lightBody,                                                  \
      "light from point a within axis b, angle c: body [pc+1, end) with L = Ps - a")                                   \
    X(Solar, "rrj", Custom, kControl | kNeedsPoints, lightBody, "distant light along axis a, angle b: body with L")

enum class Op : uint16_t {
#define INKRAY_SLO_ENUM(name, sig, shape, flags, handler, doc) name,
    INKRAY_SLO_OPCODES(INKRAY_SLO_ENUM)
#undef INKRAY_SLO_ENUM
        Count
};

struct OpInfo {
    const char* name;
    const char* signature;
    Shape shape;
    uint8_t flags;
    const char* handler;
    const char* doc;
};

inline constexpr OpInfo kOpTable[] = {
#define INKRAY_SLO_INFO(name, sig, shape, flags, handler, doc) {#name, sig, Shape::shape, uint8_t(flags), #handler, doc},
    INKRAY_SLO_OPCODES(INKRAY_SLO_INFO)
#undef INKRAY_SLO_INFO
};

constexpr size_t kOpCount = size_t(Op::Count);
static_assert(sizeof kOpTable / sizeof kOpTable[0] == kOpCount);

constexpr const OpInfo& opInfo(Op op) { return kOpTable[size_t(op)]; }
constexpr bool hasFlag(Op op, uint8_t flag) { return (opInfo(op).flags & flag) != 0; }

// What an instruction does with operand k: the one decoding of the signature
// letters, for the verifier, the disassembler, the optimizer and the VM.
enum class Role : uint8_t { Write, ReadWrite, Read, String, Jump };

constexpr Role roleOfLetter(char c) {
    switch (c) {
        case 'w': return Role::Write;
        case 'm': return Role::ReadWrite;
        case 's': return Role::String;
        case 'j': return Role::Jump;
        default: return Role::Read;
    }
}

// Operand k's role: the k-th letter of the signature, skipping '?' and '*'; past the
// letters (a '*' tail) it is Read.
constexpr Role operandRole(Op op, int k) {
    int i = 0;
    for (const char* p = opInfo(op).signature; *p; ++p) {
        if (*p == '?' || *p == '*') continue;
        if (i++ == k) return roleOfLetter(*p);
    }
    return Role::Read;
}
constexpr bool reads(Role r) { return r == Role::Read || r == Role::ReadWrite || r == Role::String; }
constexpr bool writes(Role r) { return r == Role::Write || r == Role::ReadWrite; }

// How many operands an instruction may have: [minOperands, maxOperands], with
// maxOperands -1 for a '*' tail.
constexpr int minOperands(Op op) {
    int n = 0;
    for (const char* p = opInfo(op).signature; *p; ++p) n += *p == '?' ? -1 : *p == '*' ? 0 : 1;
    return n;
}
constexpr int maxOperands(Op op) {
    int n = 0;
    for (const char* p = opInfo(op).signature; *p; ++p) {
        if (*p == '*') return -1;
        if (*p != '?') ++n;
    }
    return n;
}

// A hash of everything in the table that gives a file its meaning (names, operand
// signatures, shapes, flags; not the handlers or the comments): part of the
// bytecode version, so a changed table can never load old files silently.
constexpr uint32_t fnv1a(uint32_t h, const char* s) {
    for (; *s; ++s) h = (h ^ uint8_t(*s)) * 16777619u;
    return (h ^ 0xffu) * 16777619u;  // a terminator, so "ab","c" differs from "a","bc"
}
constexpr uint32_t opcodeTableHash() {
    uint32_t h = 2166136261u;
    for (const OpInfo& o : kOpTable) {
        h = fnv1a(h, o.name);
        h = fnv1a(h, o.signature);
        h = (h ^ uint32_t(o.shape)) * 16777619u;
        h = (h ^ o.flags) * 16777619u;
    }
    return h;
}

}  // namespace inkray::slo

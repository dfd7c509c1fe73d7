// The compiled-shader format (.slo): the only thing the compiler and the renderer's
// VM share. A Module is what one shader compiles to; it is written and read in a
// versioned, checksummed binary form, and verified before any VM runs it.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "opcodes.h"

namespace inkray::slo {

constexpr char kMagic[8] = {'I', 'N', 'K', 'S', 'L', 'O', '\r', '\n'};
// Bump on a change to the file layout (bytecode.cpp's serialize/deserialize);
// changes to the opcode table and the globals list change the version by themselves.
constexpr uint32_t kEncodingRevision = 2;

enum class ShaderKind : uint8_t { Surface, Light, Displacement, Volume, Imager };
const char* shaderKindName(ShaderKind k);

enum class Type : uint8_t { Float, Color, Point, Vector, Normal, Matrix, String };
const char* typeName(Type t);
inline int typeComps(Type t) {
    switch (t) {
        case Type::Float: return 1;
        case Type::Matrix: return 16;
        case Type::String: return 1;
        default: return 3;
    }
}
inline bool isTriple(Type t) { return t == Type::Color || t == Type::Point || t == Type::Vector || t == Type::Normal; }

// The shader globals (RISpec 3.2 section 11.1), in a fixed order: a module's
// globals-used mask has bit i set when it reads or writes global i. Ns (Aqsis's and
// PRMan's) is, in a light shader, the normal of the surface point being lit.
#define INKRAY_SLO_GLOBALS(X)                                                                  \
    X(Cs, Color, 1) X(Os, Color, 1) X(P, Point, 1) X(dPdu, Vector, 1) X(dPdv, Vector, 1)        \
    X(N, Normal, 1) X(Ng, Normal, 1) X(u, Float, 1) X(v, Float, 1) X(du, Float, 1)            \
    X(dv, Float, 1) X(s, Float, 1) X(t, Float, 1) X(I, Vector, 1) X(E, Point, 0)              \
    X(L, Vector, 1) X(Cl, Color, 1) X(Ol, Color, 1) X(Ps, Point, 1) X(ncomps, Float, 0)       \
    X(time, Float, 0) X(Ci, Color, 1) X(Oi, Color, 1) X(Ns, Normal, 1)

enum class Global : uint8_t {
#define INKRAY_SLO_GLOBAL_ENUM(name, type, varying) name,
    INKRAY_SLO_GLOBALS(INKRAY_SLO_GLOBAL_ENUM)
#undef INKRAY_SLO_GLOBAL_ENUM
        Count
};
struct GlobalInfo {
    const char* name;
    Type type;
    bool varying;
};
const GlobalInfo& globalInfo(Global g);
constexpr uint32_t globalBit(Global g) { return 1u << uint32_t(g); }

// The bytecode version a file carries: the encoding revision, the opcode table and
// the globals list hashed together. Files of any other version are rejected as stale.
constexpr uint32_t bytecodeVersion() {
    uint32_t h = opcodeTableHash();
    h = (h ^ kEncodingRevision) * 16777619u;
#define INKRAY_SLO_GLOBAL_HASH(name, type, varying) \
    h = fnv1a(h, #name), h = (h ^ uint32_t(Type::type)) * 16777619u, h = (h ^ uint32_t(varying)) * 16777619u;
    INKRAY_SLO_GLOBALS(INKRAY_SLO_GLOBAL_HASH)
#undef INKRAY_SLO_GLOBAL_HASH
    return h;
}
constexpr uint32_t kBytecodeVersion = bytecodeVersion();
// As files and messages print it.
std::string versionText(uint32_t version);

enum class SymKind : uint8_t { Global, Param, Local, Temp, Const };
const char* symKindName(SymKind k);

// The most elements an array holds (Symbol::arrayLen is 16 bits).
inline constexpr uint32_t kMaxArrayLength = 65535;

struct Symbol {
    std::string name;
    Type type = Type::Float;
    uint16_t arrayLen = 0;  // 0: not an array
    bool varying = false;
    bool output = false;  // output parameter
    // Carries its values at the two neighbouring pixels too (the ray differentials'
    // x and y offsets), so derivatives are finite differences over one pixel.
    bool derivs = false;
    SymKind kind = SymKind::Temp;
    // Global: the Global id. Const: offset into Module::constants (floats) or
    // Module::strings (strings).
    uint32_t data = 0;
    int elements() const { return arrayLen ? arrayLen : 1; }
    int comps() const { return typeComps(type) * elements(); }  // floats per point
};

struct Instr {
    Op op = Op::Nop;
    uint32_t arg = 0;    // index of the first operand in Module::args
    uint16_t nargs = 0;
    uint16_t file = 0;   // index into Module::files
    uint32_t line = 0, column = 0;
};

struct Param {
    uint32_t symbol = 0;
    // The default's code: [initBegin, initEnd) runs when no value is bound.
    uint32_t initBegin = 0, initEnd = 0;
};

struct Module {
    ShaderKind kind = ShaderKind::Surface;
    std::string name;
    std::vector<std::string> files;  // source files, for the line table
    std::vector<Symbol> symbols;
    std::vector<float> constants;
    std::vector<std::string> strings;
    std::vector<Instr> code;
    std::vector<uint32_t> args;
    std::vector<Param> params;
    uint32_t mainBegin = 0, mainEnd = 0;
    uint32_t globalsUsed = 0;

    const uint32_t* operands(const Instr& in) const { return args.data() + in.arg; }
    const Symbol& sym(const Instr& in, int k) const { return symbols[args[in.arg + size_t(k)]]; }
    int findSymbol(const std::string& name) const;  // a parameter or global by name, or -1
};

// A .slo that cannot be used: wrong magic, other version, bad checksum, truncated,
// or failing the verifier. The message says which.
class BytecodeError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

std::string serialize(const Module& m);
// Parses and verifies; throws BytecodeError.
Module deserialize(const std::string& bytes);
// Checks operand indices, types, rates and jump targets; throws BytecodeError naming
// the instruction.
void verify(const Module& m);

// Text listing: header, symbols, parameters with their default code, code with
// source lines. `sourceLine(file, line)` may return the text of a source line, or "".
std::string disassemble(const Module& m,
                        std::string (*sourceLine)(const std::string& file, uint32_t line) = nullptr);
std::string instrText(const Module& m, const Instr& in);

}  // namespace inkray::slo

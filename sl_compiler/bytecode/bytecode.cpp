#include "bytecode.h"

#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <sstream>

namespace inkray::slo {

std::string versionText(uint32_t version) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%08x", version);
    return buf;
}

const char* shaderKindName(ShaderKind k) {
    switch (k) {
        case ShaderKind::Surface: return "surface";
        case ShaderKind::Light: return "light";
        case ShaderKind::Displacement: return "displacement";
        case ShaderKind::Volume: return "volume";
        case ShaderKind::Imager: return "imager";
    }
    return "?";
}

const char* typeName(Type t) {
    switch (t) {
        case Type::Float: return "float";
        case Type::Color: return "color";
        case Type::Point: return "point";
        case Type::Vector: return "vector";
        case Type::Normal: return "normal";
        case Type::Matrix: return "matrix";
        case Type::String: return "string";
    }
    return "?";
}

const char* symKindName(SymKind k) {
    switch (k) {
        case SymKind::Global: return "global";
        case SymKind::Param: return "param";
        case SymKind::Local: return "local";
        case SymKind::Temp: return "temp";
        case SymKind::Const: return "const";
    }
    return "?";
}

const GlobalInfo& globalInfo(Global g) {
    static const GlobalInfo table[] = {
#define INKRAY_SLO_GLOBAL_INFO(name, type, varying) {#name, Type::type, bool(varying)},
        INKRAY_SLO_GLOBALS(INKRAY_SLO_GLOBAL_INFO)
#undef INKRAY_SLO_GLOBAL_INFO
    };
    return table[size_t(g)];
}

int Module::findSymbol(const std::string& n) const {
    for (size_t i = 0; i < symbols.size(); ++i)
        if ((symbols[i].kind == SymKind::Param || symbols[i].kind == SymKind::Global) && symbols[i].name == n)
            return int(i);
    return -1;
}

// ---------------------------------------------------------------------------
// Binary form: magic, version, payload size, CRC-32 of the payload, payload.

namespace {

struct Writer {
    std::string out;
    void u8(uint8_t v) { out.push_back(char(v)); }
    void u32(uint32_t v) {
        for (int i = 0; i < 4; ++i) out.push_back(char((v >> (8 * i)) & 0xff));
    }
    void f32(float f) {
        uint32_t v;
        std::memcpy(&v, &f, 4);
        u32(v);
    }
    void str(const std::string& s) {
        u32(uint32_t(s.size()));
        out += s;
    }
};

struct Reader {
    const std::string& in;
    size_t pos = 0;
    explicit Reader(const std::string& s, size_t start) : in(s), pos(start) {}
    void need(size_t n) {
        if (in.size() - pos < n) throw BytecodeError("truncated file");
    }
    uint8_t u8() {
        need(1);
        return uint8_t(in[pos++]);
    }
    uint32_t u32() {
        need(4);
        uint32_t v = 0;
        for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(in[pos + size_t(i)])) << (8 * i);
        pos += 4;
        return v;
    }
    float f32() {
        uint32_t v = u32();
        float f;
        std::memcpy(&f, &v, 4);
        return f;
    }
    std::string str() {
        uint32_t n = u32();
        need(n);
        std::string s = in.substr(pos, n);
        pos += n;
        return s;
    }
    // A count of items of at least `minBytes` each that must fit in what is left.
    uint32_t count(size_t minBytes) {
        uint32_t n = u32();
        if (minBytes && n > (in.size() - pos) / minBytes) throw BytecodeError("truncated file");
        return n;
    }
};

}  // namespace

std::string serialize(const Module& m) {
    Writer w;
    w.u8(uint8_t(m.kind));
    w.str(m.name);
    w.u32(m.globalsUsed);
    w.u32(uint32_t(m.files.size()));
    for (auto& f : m.files) w.str(f);
    w.u32(uint32_t(m.symbols.size()));
    for (auto& s : m.symbols) {
        w.str(s.name);
        w.u8(uint8_t(s.type));
        w.u32(s.arrayLen);
        w.u8(uint8_t(s.varying | (s.output << 1) | (s.derivs << 2)));
        w.u8(uint8_t(s.kind));
        w.u32(s.data);
    }
    w.u32(uint32_t(m.constants.size()));
    for (float f : m.constants) w.f32(f);
    w.u32(uint32_t(m.strings.size()));
    for (auto& s : m.strings) w.str(s);
    w.u32(uint32_t(m.params.size()));
    for (auto& p : m.params) w.u32(p.symbol), w.u32(p.initBegin), w.u32(p.initEnd);
    w.u32(m.mainBegin);
    w.u32(m.mainEnd);
    // Code as the encoding diagram in opcodes.h says, then the line table.
    w.u32(uint32_t(m.code.size()));
    for (auto& in : m.code) {
        w.u32(uint32_t(in.op) | (uint32_t(in.nargs) << 16));
        for (uint32_t k = 0; k < in.nargs; ++k) w.u32(m.args[in.arg + k]);
    }
    for (auto& in : m.code) w.u32(in.file), w.u32(in.line), w.u32(in.column);

    Writer file;
    file.out.append(kMagic, 8);
    file.u32(kBytecodeVersion);
    file.u32(uint32_t(w.out.size()));
    file.u32(uint32_t(crc32(0, reinterpret_cast<const Bytef*>(w.out.data()), uInt(w.out.size()))));
    return file.out + w.out;
}

Module deserialize(const std::string& bytes) {
    if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
        throw BytecodeError("not a compiled shader (bad magic)");
    Reader head(bytes, 8);
    const uint32_t version = head.u32();
    const uint32_t size = head.u32();
    const uint32_t crc = head.u32();
    // Damage first: a file whose bytes are wrong is corrupt whatever version it claims.
    if (bytes.size() - head.pos != size) throw BytecodeError("truncated file");
    if (crc32(0, reinterpret_cast<const Bytef*>(bytes.data() + head.pos), uInt(size)) != crc)
        throw BytecodeError("corrupt compiled shader (checksum mismatch)");
    if (version != kBytecodeVersion)
        throw BytecodeError("stale compiled shader: bytecode version " + versionText(version) + ", this renderer reads " +
                            versionText(kBytecodeVersion) + "; recompile it with slc");

    Reader r(bytes, head.pos);
    Module m;
    const uint8_t kind = r.u8();
    if (kind > uint8_t(ShaderKind::Imager)) throw BytecodeError("bad shader type");
    m.kind = ShaderKind(kind);
    m.name = r.str();
    m.globalsUsed = r.u32();
    m.files.resize(r.count(4));
    for (auto& f : m.files) f = r.str();
    m.symbols.resize(r.count(15));
    for (auto& s : m.symbols) {
        s.name = r.str();
        const uint8_t t = r.u8();
        if (t > uint8_t(Type::String)) throw BytecodeError("bad symbol type");
        s.type = Type(t);
        const uint32_t len = r.u32();
        if (len > kMaxArrayLength) throw BytecodeError("bad array length");
        s.arrayLen = uint16_t(len);
        const uint8_t fl = r.u8();
        s.varying = fl & 1, s.output = (fl >> 1) & 1, s.derivs = (fl >> 2) & 1;
        if (s.derivs && !s.varying) throw BytecodeError("invalid bytecode: uniform symbol with derivatives");
        const uint8_t k = r.u8();
        if (k > uint8_t(SymKind::Const)) throw BytecodeError("bad symbol kind");
        s.kind = SymKind(k);
        s.data = r.u32();
    }
    m.constants.resize(r.count(4));
    for (float& f : m.constants) f = r.f32();
    m.strings.resize(r.count(4));
    for (auto& s : m.strings) s = r.str();
    m.params.resize(r.count(12));
    for (auto& p : m.params) p.symbol = r.u32(), p.initBegin = r.u32(), p.initEnd = r.u32();
    m.mainBegin = r.u32();
    m.mainEnd = r.u32();
    m.code.resize(r.count(16));
    for (auto& in : m.code) {
        const uint32_t word = r.u32();
        if ((word & 0xffff) >= kOpCount) throw BytecodeError("unknown opcode " + std::to_string(word & 0xffff));
        in.op = Op(word & 0xffff);
        in.nargs = uint16_t(word >> 16);
        in.arg = uint32_t(m.args.size());
        r.need(size_t(in.nargs) * 4);
        for (uint32_t k = 0; k < in.nargs; ++k) m.args.push_back(r.u32());
    }
    for (auto& in : m.code) {
        const uint32_t f = r.u32();
        if (f > 65535) throw BytecodeError("bad line table");
        in.file = uint16_t(f), in.line = r.u32(), in.column = r.u32();
    }
    if (r.pos != bytes.size()) throw BytecodeError("trailing bytes after the code");
    verify(m);
    return m;
}

// ---------------------------------------------------------------------------
// Verifier

namespace {

struct Verifier {
    const Module& m;
    // Instructions some range reaches: all of them must be, so that every
    // instruction of a module is verified (the renderer's passes over the whole code,
    // such as specialization's, may then read any of them).
    mutable std::vector<bool> reached = std::vector<bool>(m.code.size(), false);
    [[noreturn]] void fail(size_t pc, const std::string& why) const {
        std::string where = "instruction " + std::to_string(pc);
        if (pc < m.code.size()) {
            where += " (" + std::string(opInfo(m.code[pc].op).name);
            const Instr& in = m.code[pc];
            if (in.file < m.files.size()) where += " at " + m.files[in.file] + ":" + std::to_string(in.line);
            where += ")";
        }
        throw BytecodeError("invalid bytecode: " + where + ": " + why);
    }

    // Operand counts, register indices, writability.
    void operands(size_t pc) const {
        const Instr& in = m.code[pc];
        const int maxArgs = maxOperands(in.op);
        if (in.nargs < minOperands(in.op) || (maxArgs >= 0 && in.nargs > maxArgs))
            fail(pc, "wrong operand count " + std::to_string(in.nargs));
        if (size_t(in.arg) + in.nargs > m.args.size()) fail(pc, "operands out of range");
        for (uint32_t k = 0; k < in.nargs; ++k) {
            const Role role = operandRole(in.op, int(k));
            const uint32_t a = m.args[in.arg + k];
            if (role == Role::Jump) {
                if (a <= pc || a > m.code.size()) fail(pc, "jump target " + std::to_string(a) + " out of range");
                continue;
            }
            if (a >= m.symbols.size()) fail(pc, "register " + std::to_string(a) + " out of range");
            const Symbol& s = m.symbols[a];
            if (writes(role) && s.kind == SymKind::Const) fail(pc, "writes constant " + s.name);
            if (role == Role::String && s.type != Type::String) fail(pc, "operand " + std::to_string(k) + " must be a string");
        }
    }

    const Symbol& S(size_t pc, int k) const { return m.symbols[m.args[m.code[pc].arg + size_t(k)]]; }
    bool isFloat(const Symbol& s) const { return s.type == Type::Float && !s.arrayLen; }
    bool isTrip(const Symbol& s) const { return isTriple(s.type) && !s.arrayLen; }
    bool isMat(const Symbol& s) const { return s.type == Type::Matrix && !s.arrayLen; }
    bool isStr(const Symbol& s) const { return s.type == Type::String && !s.arrayLen; }
    bool floatOrTrip(const Symbol& s) const { return isFloat(s) || isTrip(s); }

    void types(size_t pc) const {
        const Instr& in = m.code[pc];
        const int n = in.nargs;
        auto need = [&](bool ok, const char* what) {
            if (!ok) fail(pc, std::string("operand types: ") + what);
        };
        auto all = [&](int from, bool (Verifier::*pred)(const Symbol&) const) {
            for (int k = from; k < n; ++k)
                if (!(this->*pred)(S(pc, k))) return false;
            return true;
        };
        // A tail of name, value pairs (texture, shadow, occlusion options): the
        // handlers read each name as a string and each value as a string or number.
        auto pairs = [&](int from) {
            if (n < from || (n - from) % 2 != 0) return false;
            for (int k = from; k < n; k += 2)
                if (!isStr(S(pc, k)) || S(pc, k).varying || S(pc, k + 1).arrayLen) return false;
            return true;
        };
        const Shape shape = opInfo(in.op).shape;
        if (shape == Shape::Elem) {
            const Symbol& d = S(pc, 0);
            if (d.type == Type::String) {
                need(in.op == Op::Mov && S(pc, 1).type == Type::String && S(pc, 1).arrayLen == d.arrayLen,
                     "strings only move");
                return;
            }
            for (int k = 1; k < n; ++k) {
                const Symbol& a = S(pc, k);
                need(a.type != Type::String, "no strings");
                need(a.comps() == d.comps() || (a.comps() == 1 && !d.arrayLen) ||
                         (in.op == Op::Mov && a.type == Type::Float && !a.arrayLen && d.type == Type::Matrix),
                     "component counts differ");
                need(in.op == Op::Mov || d.type != Type::Matrix || a.type != Type::Matrix || in.op == Op::Add ||
                         in.op == Op::Sub || in.op == Op::Neg,
                     "matrices only add, subtract, negate and move");
            }
            return;
        }
        switch (in.op) {
            case Op::Nop: return;
            case Op::Select:
                need(isFloat(S(pc, 1)) && S(pc, 2).comps() == S(pc, 0).comps() && S(pc, 3).comps() == S(pc, 0).comps() &&
                         S(pc, 0).type != Type::String,
                     "select d, float c, a, b");
                return;
            case Op::Eq:
            case Op::Ne:
                need(isFloat(S(pc, 0)), "float result");
                need((isStr(S(pc, 1)) && isStr(S(pc, 2))) ||
                         (S(pc, 1).type != Type::String && S(pc, 2).type != Type::String &&
                          (S(pc, 1).comps() == S(pc, 2).comps() || S(pc, 1).comps() == 1 || S(pc, 2).comps() == 1)),
                     "comparable operands");
                return;
            case Op::Lt: case Op::Le: case Op::Gt: case Op::Ge: case Op::And: case Op::Or: case Op::Not:
                need(all(0, &Verifier::isFloat), "floats");
                return;
            case Op::Dot: case Op::Distance:
                need(isFloat(S(pc, 0)) && all(1, &Verifier::isTrip), "float d, triples");
                return;
            case Op::Length:
                need(isFloat(S(pc, 0)) && isTrip(S(pc, 1)), "float d, triple");
                return;
            case Op::Cross: case Op::Normalize: case Op::Faceforward: case Op::Reflect:
                need(all(0, &Verifier::isTrip), "triples");
                return;
            case Op::Refract:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)) && isTrip(S(pc, 2)) && isFloat(S(pc, 3)), "refract(I, N, eta)");
                return;
            case Op::Fresnel:
                need(isFloat(S(pc, 0)) && isFloat(S(pc, 1)) && isTrip(S(pc, 2)) && isTrip(S(pc, 3)) && isTrip(S(pc, 4)) &&
                         isTrip(S(pc, 5)) && isFloat(S(pc, 6)),
                     "fresnel(Kr, Kt, R, T, I, N, eta)");
                return;
            case Op::Comp:
                need(isFloat(S(pc, 0)) && isTrip(S(pc, 1)) && isFloat(S(pc, 2)), "comp(triple, index)");
                return;
            case Op::SetComp:
                need(isTrip(S(pc, 0)) && isFloat(S(pc, 1)) && isFloat(S(pc, 2)), "setcomp(triple, index, value)");
                return;
            case Op::MComp:
                need(isFloat(S(pc, 0)) && isMat(S(pc, 1)) && all(2, &Verifier::isFloat), "comp(matrix, row, column)");
                return;
            case Op::MSetComp:
                need(isMat(S(pc, 0)) && all(1, &Verifier::isFloat), "setcomp(matrix, row, column, value)");
                return;
            case Op::MakeTriple:
                need(isTrip(S(pc, 0)) && all(1, &Verifier::isFloat), "triple of floats");
                return;
            case Op::MakeMatrix:
                need(isMat(S(pc, 0)) && (n == 2 || n == 17) && all(1, &Verifier::isFloat), "matrix of 1 or 16 floats");
                return;
            case Op::MatMul:
                need(all(0, &Verifier::isMat), "matrices");
                return;
            case Op::MatInverse:
                need(isMat(S(pc, 0)) && isMat(S(pc, 1)), "matrices");
                return;
            case Op::Determinant:
                need(isFloat(S(pc, 0)) && isMat(S(pc, 1)), "float d, matrix");
                return;
            case Op::Translate: case Op::Scale:
                need(isMat(S(pc, 0)) && isMat(S(pc, 1)) && isTrip(S(pc, 2)), "matrix, matrix, vector");
                return;
            case Op::Rotate:
                need(isMat(S(pc, 0)) && isMat(S(pc, 1)) && isFloat(S(pc, 2)) && isTrip(S(pc, 3)), "matrix, angle, axis");
                return;
            case Op::SpaceMatrix:
                need(isMat(S(pc, 0)), "matrix result");
                return;
            case Op::XformPoint: case Op::XformVector: case Op::XformNormal:
                need(isTrip(S(pc, 0)) && isMat(S(pc, 1)) && isTrip(S(pc, 2)), "triple, matrix, triple");
                return;
            case Op::CTransform:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 3)), "colours");
                return;
            case Op::ARef: {
                const Symbol &d = S(pc, 0), &a = S(pc, 1);
                need(a.arrayLen > 0 && !d.arrayLen && d.type == a.type && isFloat(S(pc, 2)), "element of array");
                if (d.type == Type::String) need(!S(pc, 2).varying, "uniform index into string array");
                return;
            }
            case Op::ASet: {
                const Symbol &d = S(pc, 0), &v = S(pc, 2);
                need(d.arrayLen > 0 && !v.arrayLen && isFloat(S(pc, 1)) &&
                         (v.type == d.type || (v.comps() == 1 && d.type != Type::String && v.type != Type::String) ||
                          (isTriple(d.type) && isTriple(v.type))),
                     "array element of the array's type");
                if (d.type == Type::String) need(!S(pc, 1).varying, "uniform index into string array");
                return;
            }
            case Op::Noise: case Op::CellNoise: case Op::PNoise: {
                need(floatOrTrip(S(pc, 0)) && all(1, &Verifier::floatOrTrip), "float or triple values");
                const int inputs = in.op == Op::PNoise ? (n - 1) / 2 : n - 1;
                need(in.op != Op::PNoise || n == 3 || n == 5, "pnoise(p, period) or pnoise(p, q, pp, pq)");
                need(inputs == 1 || isFloat(S(pc, 2 + (in.op == Op::PNoise ? 1 : 0) * 0)), "the second input is a float");
                return;
            }
            case Op::Random:
                need(floatOrTrip(S(pc, 0)), "float or triple");
                return;
            case Op::Spline:
                need(floatOrTrip(S(pc, 0)) && isFloat(S(pc, 1)) && !S(pc, 1).varying && isFloat(S(pc, 2)),
                     "spline(uniform basis, t, values...)");
                for (int k = 3; k < n; ++k)
                    need(S(pc, k).type == S(pc, 0).type || (S(pc, k).arrayLen && n == 4 && typeComps(S(pc, k).type) == S(pc, 0).comps()),
                         "values of the result's type");
                return;
            case Op::Du: case Op::Dv: case Op::FilterWidth:
                need(floatOrTrip(S(pc, 0)) && floatOrTrip(S(pc, 1)) &&
                         (in.op == Op::FilterWidth ? isFloat(S(pc, 0)) : S(pc, 0).comps() == S(pc, 1).comps()),
                     "derivative of a float or triple");
                return;
            case Op::Deriv:
                need(S(pc, 0).comps() == S(pc, 1).comps() && floatOrTrip(S(pc, 1)) && isFloat(S(pc, 2)), "Deriv(num, float den)");
                return;
            case Op::Filterstep:
                need(all(0, &Verifier::isFloat), "floats");
                return;
            case Op::Area: case Op::Depth:
                need(isFloat(S(pc, 0)) && isTrip(S(pc, 1)), "float of a point");
                return;
            case Op::CalcNormal:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)), "normal of a point");
                return;
            case Op::Ambient:
                need(isTrip(S(pc, 0)), "colour");
                return;
            case Op::Diffuse:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)), "colour, normal");
                return;
            case Op::Specular: case Op::Phong:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)) && isTrip(S(pc, 2)) && isFloat(S(pc, 3)), "colour, N, V, float");
                return;
            case Op::SpecularBrdf:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)) && isTrip(S(pc, 2)) && isTrip(S(pc, 3)) && isFloat(S(pc, 4)),
                     "colour, L, N, V, roughness");
                return;
            case Op::Trace: case Op::Transmission:
                need(all(0, &Verifier::isTrip), "triples");
                return;
            case Op::Shadow:
                need(isFloat(S(pc, 0)) && isTrip(S(pc, 2)), "float, name, point");
                need(pairs(3), "name, value pairs");
                return;
            case Op::Occlusion: case Op::IndirectDiffuse:
                need((in.op == Op::Occlusion ? isFloat(S(pc, 0)) : isTrip(S(pc, 0))) && isTrip(S(pc, 1)) && isTrip(S(pc, 2)) &&
                         isFloat(S(pc, 3)),
                     "result, point, normal, samples");
                need(pairs(4), "name, value pairs");
                return;
            case Op::Gather:
                need(isFloat(S(pc, 0)) && isStr(S(pc, 1)) && isTrip(S(pc, 2)) && isTrip(S(pc, 3)) && isFloat(S(pc, 4)) &&
                         isFloat(S(pc, 5)) && isFloat(S(pc, 6)),
                     "gather(hit, category, P, dir, angle, sample, flags)");
                need(pairs(7), "name, value pairs");
                return;
            case Op::GatherOutput:
                need(isStr(S(pc, 0)) && floatOrTrip(S(pc, 1)), "gather output (name, value)");
                return;
            case Op::Texture:
                need(floatOrTrip(S(pc, 0)) && isFloat(S(pc, 2)) && isFloat(S(pc, 3)), "texture(name, s, t)");
                need(pairs(4), "name, value pairs");
                return;
            case Op::Environment:
                need(floatOrTrip(S(pc, 0)) && isTrip(S(pc, 2)), "environment(name, direction)");
                need(pairs(3), "name, value pairs");
                return;
            case Op::Concat:
                need(all(0, &Verifier::isStr), "strings");
                need(!S(pc, 0).varying, "uniform string");
                return;
            case Op::Format:
                need(isStr(S(pc, 0)) && !S(pc, 0).varying, "uniform string");
                return;
            case Op::Match:
                need(isFloat(S(pc, 0)) && isStr(S(pc, 1)) && isStr(S(pc, 2)), "match(string pattern, string subject)");
                return;
            case Op::Printf:
                return;
            case Op::Attribute: case Op::Option: case Op::RendererInfo: case Op::LightSource: case Op::SurfaceParam:
                need(isFloat(S(pc, 0)), "float result");
                return;
            case Op::If:
                need(isFloat(S(pc, 0)), "float condition");
                return;
            case Op::Loop:
                need(isFloat(S(pc, 0)), "float condition");
                return;
            case Op::Illuminance:
                need(isTrip(S(pc, 1)) && isTrip(S(pc, 2)) && isFloat(S(pc, 3)), "illuminance(category, P, axis, angle)");
                return;
            case Op::Illuminate:
                need(isTrip(S(pc, 0)) && isTrip(S(pc, 1)) && isFloat(S(pc, 2)), "illuminate(from, axis, angle)");
                return;
            case Op::Solar:
                need(isTrip(S(pc, 0)) && isFloat(S(pc, 1)), "solar(axis, angle)");
                return;
            default: return;
        }
    }

    // Rates: a uniform destination needs uniform inputs, and named uniform registers
    // are not written under varying control (each point would need its own value).
    void rates(size_t pc, bool varyingControl) const {
        const Instr& in = m.code[pc];
        if (opInfo(in.op).flags & kControl) return;
        bool anyVarying = hasFlag(in.op, kNeedsPoints);
        for (int k = 0; k < in.nargs; ++k)
            if (reads(operandRole(in.op, k))) anyVarying |= S(pc, k).varying;
        for (int k = 0; k < in.nargs; ++k) {
            if (!writes(operandRole(in.op, k))) continue;
            const Symbol& d = S(pc, k);
            if (d.varying) continue;
            if (anyVarying && !hasFlag(in.op, kUniformResult))
                fail(pc, "varying value written to uniform register " + d.name);
            if (varyingControl && d.kind != SymKind::Temp)
                fail(pc, "uniform register " + d.name + " written under varying control flow");
        }
    }

    // Structured ranges: every control op's targets nest inside its range.
    void range(size_t begin, size_t end, bool varyingControl, int depth) const {
        if (depth > 256) fail(begin, "control flow nested too deeply");
        size_t pc = begin;
        while (pc < end) {
            reached[pc] = true;
            operands(pc);
            types(pc);
            rates(pc, varyingControl);
            const Instr& in = m.code[pc];
            const uint32_t* a = m.operands(in);
            switch (in.op) {
                case Op::If: {
                    const bool vary = varyingControl || S(pc, 0).varying;
                    if (!(a[1] <= a[2] && a[2] <= end)) fail(pc, "branch targets do not nest");
                    range(pc + 1, a[1], vary, depth + 1);
                    range(a[1], a[2], vary, depth + 1);
                    pc = a[2];
                    continue;
                }
                case Op::Loop: {
                    const bool vary = varyingControl || S(pc, 0).varying;
                    if (!(a[1] <= a[2] && a[2] <= a[3] && a[3] <= end)) fail(pc, "loop targets do not nest");
                    range(pc + 1, a[1], vary, depth + 1);
                    range(a[1], a[2], vary, depth + 1);
                    range(a[2], a[3], vary, depth + 1);
                    pc = a[3];
                    continue;
                }
                case Op::Illuminance:
                case Op::Illuminate:
                case Op::Solar: {
                    const uint32_t e = a[in.nargs - 1];
                    if (e > end) fail(pc, "body does not nest");
                    if (in.op == Op::Illuminance && m.kind == ShaderKind::Light) fail(pc, "illuminance in a light shader");
                    if (in.op != Op::Illuminance && m.kind != ShaderKind::Light) fail(pc, "illuminate/solar outside a light shader");
                    range(pc + 1, e, true, depth + 1);
                    pc = e;
                    continue;
                }
                default: ++pc;
            }
        }
    }

    void run() const {
        for (size_t i = 0; i < m.symbols.size(); ++i) {
            const Symbol& s = m.symbols[i];
            if (s.kind == SymKind::Const) {
                const size_t need = s.type == Type::String ? size_t(s.elements()) : size_t(s.comps());
                const size_t have = s.type == Type::String ? m.strings.size() : m.constants.size();
                if (s.data > have || have - s.data < need) throw BytecodeError("invalid bytecode: constant " + s.name + " out of range");
                if (s.varying) throw BytecodeError("invalid bytecode: varying constant " + s.name);
            }
            if (s.kind == SymKind::Global) {
                if (s.data >= uint32_t(Global::Count)) throw BytecodeError("invalid bytecode: unknown global " + s.name);
                const GlobalInfo& g = globalInfo(Global(s.data));
                if (s.type != g.type || s.arrayLen || s.varying != g.varying)
                    throw BytecodeError("invalid bytecode: global " + s.name + " has the wrong type or rate");
                if (!(m.globalsUsed & globalBit(Global(s.data))))
                    throw BytecodeError("invalid bytecode: global " + s.name + " missing from the globals-used mask");
            }
            if (s.type == Type::String && s.varying) throw BytecodeError("invalid bytecode: varying string " + s.name);
        }
        if (m.mainBegin > m.mainEnd || m.mainEnd > m.code.size()) throw BytecodeError("invalid bytecode: main code out of range");
        for (const Param& p : m.params) {
            if (p.symbol >= m.symbols.size() || m.symbols[p.symbol].kind != SymKind::Param)
                throw BytecodeError("invalid bytecode: parameter register out of range");
            if (p.initBegin > p.initEnd || p.initEnd > m.code.size())
                throw BytecodeError("invalid bytecode: parameter " + m.symbols[p.symbol].name + " default code out of range");
            range(p.initBegin, p.initEnd, false, 0);
        }
        range(m.mainBegin, m.mainEnd, false, 0);
        for (size_t pc = 0; pc < m.code.size(); ++pc)
            if (!reached[pc]) fail(pc, "outside the main code and every parameter's default code");
    }
};

}  // namespace

void verify(const Module& m) { Verifier{m}.run(); }

// ---------------------------------------------------------------------------
// Disassembler

namespace {

std::string symType(const Symbol& s) {
    std::string t = std::string(s.varying ? "varying " : "uniform ") + typeName(s.type);
    if (s.arrayLen) t += "[" + std::to_string(s.arrayLen) + "]";
    return t;
}

std::string constText(const Module& m, const Symbol& s) {
    std::ostringstream o;
    if (s.type == Type::String) {
        for (int e = 0; e < s.elements(); ++e) o << (e ? ", " : "") << '"' << m.strings[s.data + size_t(e)] << '"';
        return o.str();
    }
    const int n = s.comps();
    if (n > 1) o << "(";
    for (int k = 0; k < n; ++k) o << (k ? ", " : "") << m.constants[s.data + size_t(k)];
    if (n > 1) o << ")";
    return o.str();
}

}  // namespace

std::string instrText(const Module& m, const Instr& in) {
    std::ostringstream o;
    o << opInfo(in.op).name;
    for (uint32_t k = 0; k < in.nargs; ++k) {
        const uint32_t a = m.args[in.arg + k];
        o << (k ? ", " : " ");
        if (operandRole(in.op, int(k)) == Role::Jump) {
            o << "@" << a;
        } else if (a < m.symbols.size()) {
            const Symbol& s = m.symbols[a];
            if (s.kind == SymKind::Const) o << constText(m, s);
            else o << s.name;
        } else {
            o << "?" << a;
        }
    }
    return o.str();
}

std::string disassemble(const Module& m, std::string (*sourceLine)(const std::string&, uint32_t)) {
    std::ostringstream o;
    o << "# inkray bytecode " << versionText(kBytecodeVersion) << "\n";
    o << shaderKindName(m.kind) << " " << m.name << "\n";
    o << "globals used:";
    for (uint32_t g = 0; g < uint32_t(Global::Count); ++g)
        if (m.globalsUsed & (1u << g)) o << " " << globalInfo(Global(g)).name;
    o << "\n\nsymbols:\n";
    for (size_t i = 0; i < m.symbols.size(); ++i) {
        const Symbol& s = m.symbols[i];
        o << "  " << i << "\t" << symKindName(s.kind) << (s.output ? " output" : "") << "\t" << symType(s) << "\t" << s.name
          << (s.derivs ? " (derivs)" : "");
        if (s.kind == SymKind::Const) o << " = " << constText(m, s);
        o << "\n";
    }
    std::string lastKey;  // the source line last printed
    auto listing = [&](uint32_t begin, uint32_t end, int indentBase) {
        std::vector<int> closes;  // instruction indices where an indented range ends
        for (uint32_t pc = begin; pc < end; ++pc) {
            const Instr& in = m.code[pc];
            while (!closes.empty() && uint32_t(closes.back()) <= pc) closes.pop_back();
            const std::string file = in.file < m.files.size() ? m.files[in.file] : "";
            const std::string key = file + ":" + std::to_string(in.line);
            if (key != lastKey && in.line) {
                lastKey = key;
                std::string src = sourceLine ? sourceLine(file, in.line) : "";
                size_t a = src.find_first_not_of(" \t");
                src = a == std::string::npos ? "" : src.substr(a);
                o << "  # " << file << ":" << in.line << (src.empty() ? "" : ": " + src) << "\n";
            }
            o << "  " << pc << "\t" << std::string(size_t(indentBase + 2 * int(closes.size())), ' ') << instrText(m, in) << "\n";
            if (opInfo(in.op).flags & kControl) {
                const uint32_t* a = m.operands(in);
                closes.push_back(int(a[in.nargs - 1]));
            }
        }
    };
    o << "\nparameters:\n";
    for (const Param& p : m.params) {
        const Symbol& s = m.symbols[p.symbol];
        o << "  " << (s.output ? "output " : "") << symType(s) << " " << s.name << "  default [" << p.initBegin << ", "
          << p.initEnd << ")\n";
    }
    o << "\ncode:\n";
    for (const Param& p : m.params) listing(p.initBegin, p.initEnd, 0);
    o << "  # main [" << m.mainBegin << ", " << m.mainEnd << ")\n";
    listing(m.mainBegin, m.mainEnd, 0);
    return o.str();
}

}  // namespace inkray::slo

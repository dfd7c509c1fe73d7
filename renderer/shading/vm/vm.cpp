// The VM interpreter: the opcode kernels, masked structured control flow, light
// loops. See vm.h and docs/bytecode.md.
#include "shading/vm/vm.h"

#include <OpenImageIO/texture.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <set>

#include "shading/builtin_lights.h"
#include "shading/vm/noise.h"
#include "shading/vm/noise_batch.h"

namespace inkray::vm {

using slo::Global;
using slo::Instr;
using slo::Op;
using slo::SymKind;
using slo::Type;

// ---------------------------------------------------------------------------
// Programs

std::shared_ptr<const Program> Program::create(slo::Module m, std::string path) {
    slo::verify(m);
    auto p = std::make_shared<Program>();
    p->path = std::move(path);
    p->global.fill(-1);
    p->slots.resize(m.symbols.size());
    for (size_t i = 0; i < m.symbols.size(); ++i) {
        const slo::Symbol& s = m.symbols[i];
        Slot& sl = p->slots[i];
        sl.comps = uint32_t(s.comps());
        sl.varying = s.varying;
        sl.planes = s.derivs ? 3 : 1;
        p->hasDerivs |= s.derivs;
        if (s.type == Type::String) {
            sl.isString = true;
            sl.offset = p->stringSlots;
            p->stringSlots += uint32_t(s.elements());
            p->stringInit.resize(p->stringSlots);
            if (s.kind == SymKind::Const)
                for (int e = 0; e < s.elements(); ++e) {
                    p->stringInit[sl.offset + uint32_t(e)] = m.strings[s.data + uint32_t(e)];
                    if (m.strings[s.data + uint32_t(e)] == "object") p->usesObjectSpace = true;
                }
            continue;
        }
        if (s.varying) {
            sl.offset = p->varyingRows;
            p->varyingRows += sl.comps * sl.planes;
            if (s.kind != SymKind::Temp) {
                if (!p->clearRows.empty() && p->clearRows.back().first + p->clearRows.back().second == sl.offset)
                    p->clearRows.back().second += sl.comps * sl.planes;
                else
                    p->clearRows.push_back({sl.offset, sl.comps * sl.planes});
            }
        } else {
            sl.offset = p->uniformFloats;
            p->uniformFloats += sl.comps;
            p->uniformInit.resize(p->uniformFloats, 0.f);
            if (s.kind == SymKind::Const)
                std::copy_n(m.constants.begin() + s.data, sl.comps, p->uniformInit.begin() + sl.offset);
        }
        if (s.kind == SymKind::Global) p->global[s.data] = int(i);
    }
    if (m.kind == slo::ShaderKind::Light) {
        p->ambientLight = true;
        for (const Instr& in : m.code)
            if (in.op == Op::Illuminate || in.op == Op::Solar) p->ambientLight = false;
    }
    p->module = std::move(m);
    return p;
}

int Program::param(const std::string& name) const {
    for (size_t i = 0; i < module.params.size(); ++i)
        if (module.symbols[module.params[i].symbol].name == name) return int(i);
    return -1;
}

// ---------------------------------------------------------------------------
// Masks and frames

struct Mask {
    int n = 0;       // lanes in the run
    int count = 0;   // active lanes
    bool all = false;
    uint16_t idx[kWidth];
    uint8_t on[kWidth];

    void setAll(int lanes) {
        n = count = lanes;
        all = true;
        for (int i = 0; i < lanes; ++i) on[i] = 1, idx[i] = uint16_t(i);
    }
    void clear(int lanes) {
        n = lanes;
        std::memset(on, 0, sizeof on);
    }
    void finish() {
        count = 0;
        for (int i = 0; i < n; ++i)
            if (on[i]) idx[count++] = uint16_t(i);
        all = count == n;
    }
};

template <class F>
inline void each(const Mask& m, F&& f) {
    if (m.all) {
        for (int i = 0; i < m.n; ++i) f(i);
    } else {
        for (int k = 0; k < m.count; ++k) f(int(m.idx[k]));
    }
}

struct LightResult {
    bool valid = false;
    int pSym = -1;
    float P[3][kWidth];
    float L[3][kWidth], Cl[3][kWidth], Ol[3][kWidth];
    uint8_t lit[kWidth], done[kWidth];
    std::map<std::string, std::pair<int, std::vector<float>>> outputs;  // lightsource() values
};

struct Frame {
    const Program* prog = nullptr;
    int n = 0;
    std::vector<float> uni, var;
    std::vector<std::string> str;
    // Light frames: which lanes an illuminate/solar body lit, and from where.
    uint8_t lit[kWidth];
    float from[3][kWidth];
    float Lset[3][kWidth];  // L as illuminate/solar set it (the shader may not name L)
    bool solar[kWidth];
    // Surface frames: the lights evaluated this run, and the current light.
    std::vector<LightResult> lights;
    int currentLight = -1;
    float Psurf[3][kWidth];  // the shaded points, for lights (the shader may not name P)
    float uvx[4][kWidth];     // du/dx, du/dy, dv/dx, dv/dy: how u and v change across a pixel
    uint32_t randomCounter = 0;
};

Machine::Machine() = default;
Machine::~Machine() = default;

Frame& Machine::push(const Program& p, int n) {
    if (depth_ == frames_.size()) frames_.push_back(std::make_unique<Frame>());
    Frame& f = *frames_[depth_++];
    f.prog = &p;
    f.n = n;
    f.uni = p.uniformInit;
    f.var.resize(size_t(p.varyingRows) * kWidth);
    for (const auto& [row, rows] : p.clearRows)
        for (uint32_t r = 0; r < rows; ++r) std::fill_n(f.var.data() + size_t(row + r) * kWidth, n, 0.f);
    f.str = p.stringInit;
    f.currentLight = -1;
    f.randomCounter = 0;
    std::memset(f.lit, 0, sizeof f.lit);
    return f;
}

void Machine::pop() { --depth_; }

// ---------------------------------------------------------------------------
// Operand access

struct In {
    const float* p;
    uint32_t cs;     // step between components
    uint32_t vs;     // 1 varying, 0 uniform
    uint32_t comps;
    float operator()(uint32_t c, int i) const { return p[(comps == 1 ? 0 : c) * cs + uint32_t(i) * vs]; }
};
struct Out {
    float* p;
    uint32_t cs;
    float& operator()(uint32_t c, int i) const { return p[c * cs + uint32_t(i)]; }
};

namespace {

// Per-component scalar kernels of the Elem opcodes.
struct KMov { float operator()(float a) const { return a; } };
struct KNeg { float operator()(float a) const { return -a; } };
struct KAdd { float operator()(float a, float b) const { return a + b; } };
struct KSub { float operator()(float a, float b) const { return a - b; } };
struct KMul { float operator()(float a, float b) const { return a * b; } };
struct KDiv { float operator()(float a, float b) const { return b == 0 ? 0.f : a / b; } };
struct KMod { float operator()(float a, float b) const { return b == 0 ? 0.f : a - b * std::floor(a / b); } };
struct KMin { float operator()(float a, float b) const { return std::min(a, b); } };
struct KMax { float operator()(float a, float b) const { return std::max(a, b); } };
struct KPow {
    float operator()(float a, float b) const {
        if (a < 0 && b != std::floor(b)) return 0.f;
        return std::pow(a, b);
    }
};
struct KAtan2 { float operator()(float a, float b) const { return std::atan2(a, b); } };
struct KLogBase {
    float operator()(float a, float b) const { return a > 0 && b > 0 && b != 1 ? std::log(a) / std::log(b) : 0.f; }
};
struct KStep { float operator()(float e, float x) const { return x < e ? 0.f : 1.f; } };
struct KClamp { float operator()(float x, float lo, float hi) const { return std::min(std::max(x, lo), hi); } };
struct KMix { float operator()(float a, float b, float t) const { return a * (1 - t) + b * t; } };
struct KSmooth {
    float operator()(float e0, float e1, float x) const {
        if (x <= e0) return 0.f;
        if (x >= e1) return 1.f;
        const float t = (x - e0) / (e1 - e0);
        return t * t * (3 - 2 * t);
    }
};
struct KSin { float operator()(float a) const { return std::sin(a); } };
struct KCos { float operator()(float a) const { return std::cos(a); } };
struct KTan { float operator()(float a) const { return std::tan(a); } };
struct KAsin { float operator()(float a) const { return std::asin(std::clamp(a, -1.f, 1.f)); } };
struct KAcos { float operator()(float a) const { return std::acos(std::clamp(a, -1.f, 1.f)); } };
struct KAtan { float operator()(float a) const { return std::atan(a); } };
struct KExp { float operator()(float a) const { return std::exp(a); } };
struct KLog { float operator()(float a) const { return a > 0 ? std::log(a) : -FLT_MAX; } };
struct KSqrt { float operator()(float a) const { return a > 0 ? std::sqrt(a) : 0.f; } };
struct KInvSqrt { float operator()(float a) const { return a > 0 ? 1.f / std::sqrt(a) : 0.f; } };
struct KAbs { float operator()(float a) const { return std::fabs(a); } };
struct KSign { float operator()(float a) const { return a > 0 ? 1.f : (a < 0 ? -1.f : 0.f); } };
struct KFloor { float operator()(float a) const { return std::floor(a); } };
struct KCeil { float operator()(float a) const { return std::ceil(a); } };
struct KRound { float operator()(float a) const { return std::round(a); } };
struct KRadians { float operator()(float a) const { return a * float(M_PI / 180.0); } };
struct KDegrees { float operator()(float a) const { return a * float(180.0 / M_PI); } };

inline void fill(const Mask& m, float* __restrict d, float v) {
    each(m, [&](int i) { d[i] = v; });
}

template <class F>
void loop1(const Mask& m, float* __restrict d, const float* __restrict a, bool va, F f) {
    if (!va) return fill(m, d, f(a[0]));
    each(m, [&](int i) { d[i] = f(a[i]); });
}

template <class F>
void loop2(const Mask& m, float* __restrict d, const float* __restrict a, bool va, const float* __restrict b, bool vb, F f) {
    if (va && vb) each(m, [&](int i) { d[i] = f(a[i], b[i]); });
    else if (va) {
        const float y = b[0];
        each(m, [&](int i) { d[i] = f(a[i], y); });
    } else if (vb) {
        const float x = a[0];
        each(m, [&](int i) { d[i] = f(x, b[i]); });
    } else {
        fill(m, d, f(a[0], b[0]));
    }
}

template <int VA, int VB, int VC, class F>
void loop3t(const Mask& m, float* __restrict d, const float* __restrict a, const float* __restrict b,
            const float* __restrict c, F f) {
    each(m, [&](int i) { d[i] = f(a[i * VA], b[i * VB], c[i * VC]); });
}

template <class F>
void loop3(const Mask& m, float* d, const float* a, bool va, const float* b, bool vb, const float* c, bool vc, F f) {
    switch ((va ? 4 : 0) | (vb ? 2 : 0) | (vc ? 1 : 0)) {
        case 0: return fill(m, d, f(a[0], b[0], c[0]));
        case 1: return loop3t<0, 0, 1>(m, d, a, b, c, f);
        case 2: return loop3t<0, 1, 0>(m, d, a, b, c, f);
        case 3: return loop3t<0, 1, 1>(m, d, a, b, c, f);
        case 4: return loop3t<1, 0, 0>(m, d, a, b, c, f);
        case 5: return loop3t<1, 0, 1>(m, d, a, b, c, f);
        case 6: return loop3t<1, 1, 0>(m, d, a, b, c, f);
        default: return loop3t<1, 1, 1>(m, d, a, b, c, f);
    }
}

// Shader printf for VMs run without a render's PrintLog (Services::printLog).
PrintLog& processPrintLog() {
    static PrintLog log;
    return log;
}

// A float as an int, saturating (NaN gives 0): indices and periods from shaders.
inline int toInt(float x) {
    if (!(x > -2147483520.f)) return x != x ? 0 : INT32_MIN / 2;
    if (!(x < 2147483520.f)) return INT32_MAX / 2;
    return int(x);
}

inline float dot3(const float a[3], const float b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Colour spaces for ctransform and color "space" (...).
void toRgb(const std::string& space, const float in[3], float out[3], bool& ok) {
    ok = true;
    if (space == "rgb" || space == "RGB") {
        std::copy_n(in, 3, out);
    } else if (space == "hsv") {
        const float h = (in[0] - std::floor(in[0])) * 6, s = in[1], v = in[2];
        const int i = std::clamp(toInt(std::floor(h)), 0, 5);
        const float f = h - std::floor(h), p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
        const float tbl[6][3] = {{v, t, p}, {q, v, p}, {p, v, t}, {p, q, v}, {t, p, v}, {v, p, q}};
        std::copy_n(tbl[i], 3, out);
    } else if (space == "hsl") {
        const float h = in[0], s = in[1], l = in[2];
        const float q = l < 0.5f ? l * (1 + s) : l + s - l * s, p = 2 * l - q;
        auto hue = [&](float t) {
            t -= std::floor(t);
            if (t < 1.f / 6) return p + (q - p) * 6 * t;
            if (t < 0.5f) return q;
            if (t < 2.f / 3) return p + (q - p) * (2.f / 3 - t) * 6;
            return p;
        };
        out[0] = hue(h + 1.f / 3), out[1] = hue(h), out[2] = hue(h - 1.f / 3);
    } else if (space == "xyz" || space == "XYZ") {
        out[0] = 3.2404542f * in[0] - 1.5371385f * in[1] - 0.4985314f * in[2];
        out[1] = -0.9692660f * in[0] + 1.8760108f * in[1] + 0.0415560f * in[2];
        out[2] = 0.0556434f * in[0] - 0.2040259f * in[1] + 1.0572252f * in[2];
    } else if (space == "xyY") {
        const float x = in[0], y = in[1], Y = in[2];
        const float X = y > 0 ? x * Y / y : 0, Z = y > 0 ? (1 - x - y) * Y / y : 0;
        const float xyz[3] = {X, Y, Z};
        toRgb("xyz", xyz, out, ok);
    } else if (space == "YIQ") {
        out[0] = in[0] + 0.9563f * in[1] + 0.6210f * in[2];
        out[1] = in[0] - 0.2721f * in[1] - 0.6474f * in[2];
        out[2] = in[0] - 1.1070f * in[1] + 1.7046f * in[2];
    } else {
        ok = false;
        std::copy_n(in, 3, out);
    }
}

void fromRgb(const std::string& space, const float in[3], float out[3], bool& ok) {
    ok = true;
    const float r = in[0], g = in[1], b = in[2];
    if (space == "rgb" || space == "RGB") {
        std::copy_n(in, 3, out);
    } else if (space == "hsv" || space == "hsl") {
        const float mx = std::max({r, g, b}), mn = std::min({r, g, b}), d = mx - mn;
        float h = 0;
        if (d > 0) {
            if (mx == r) h = (g - b) / d;
            else if (mx == g) h = 2 + (b - r) / d;
            else h = 4 + (r - g) / d;
            h /= 6;
            if (h < 0) h += 1;
        }
        if (space == "hsv") {
            out[0] = h, out[1] = mx > 0 ? d / mx : 0, out[2] = mx;
        } else {
            const float l = (mx + mn) / 2;
            out[0] = h, out[1] = d == 0 ? 0 : d / (1 - std::fabs(2 * l - 1)), out[2] = l;
        }
    } else if (space == "xyz" || space == "XYZ") {
        out[0] = 0.4124564f * r + 0.3575761f * g + 0.1804375f * b;
        out[1] = 0.2126729f * r + 0.7151522f * g + 0.0721750f * b;
        out[2] = 0.0193339f * r + 0.1191920f * g + 0.9503041f * b;
    } else if (space == "xyY") {
        float xyz[3];
        fromRgb("xyz", in, xyz, ok);
        const float sum = xyz[0] + xyz[1] + xyz[2];
        out[0] = sum > 0 ? xyz[0] / sum : 0, out[1] = sum > 0 ? xyz[1] / sum : 0, out[2] = xyz[1];
    } else if (space == "YIQ") {
        out[0] = 0.299f * r + 0.587f * g + 0.114f * b;
        out[1] = 0.596f * r - 0.274f * g - 0.322f * b;
        out[2] = 0.211f * r - 0.523f * g + 0.312f * b;
    } else {
        ok = false;
        std::copy_n(in, 3, out);
    }
}

M44d spaceToWorld(const Services& sv, const Group& g, const std::string& name, bool& ok) {
    ok = true;
    if (name == "current" || name == "world" || name.empty()) return M44d();
    if (name == "shader") return g.shaderToWorld;
    if (name == "object") return g.objectToWorld;
    if (name == "camera" || name == "eye") return sv.cameraToWorld;
    if (name == "screen") return (sv.worldToCamera * sv.cameraToScreen).inverse();
    if (name == "raster") return (sv.worldToCamera * sv.cameraToScreen * sv.screenToRaster).inverse();
    if (name == "NDC") {
        const double xres = sv.scene->options.xres, yres = sv.scene->options.yres;
        M44d toNdc;
        toNdc.setScale(Imath::V3d(1 / xres, 1 / yres, 1));
        return (sv.worldToCamera * sv.cameraToScreen * sv.screenToRaster * toNdc).inverse();
    }
    auto it = sv.scene->coordinateSystems.find(name);
    if (it != sv.scene->coordinateSystems.end()) return it->second;
    ok = false;
    return M44d();
}

void xformP(const float* m, const float p[3], float out[3]) {
    const float x = p[0] * m[0] + p[1] * m[4] + p[2] * m[8] + m[12];
    const float y = p[0] * m[1] + p[1] * m[5] + p[2] * m[9] + m[13];
    const float z = p[0] * m[2] + p[1] * m[6] + p[2] * m[10] + m[14];
    const float w = p[0] * m[3] + p[1] * m[7] + p[2] * m[11] + m[15];
    const float iw = (w != 1 && w != 0) ? 1 / w : 1;
    out[0] = x * iw, out[1] = y * iw, out[2] = z * iw;
}
void xformV(const float* m, const float p[3], float out[3]) {
    const float x = p[0] * m[0] + p[1] * m[4] + p[2] * m[8];
    const float y = p[0] * m[1] + p[1] * m[5] + p[2] * m[9];
    const float z = p[0] * m[2] + p[1] * m[6] + p[2] * m[10];
    out[0] = x, out[1] = y, out[2] = z;
}
bool invert(const float* m, float* out) {
    Imath::M44f a;
    std::copy_n(m, 16, &a[0][0]);
    const float det = a.determinant();
    if (det == 0 || !std::isfinite(det)) {
        std::fill_n(out, 16, 0.f);
        return false;
    }
    Imath::M44f inv = a.inverse();
    std::copy_n(&inv[0][0], 16, out);
    return true;
}

bool categoryMatch(const std::string& lightCats, const std::string& want) {
    // want: "name" (has it), "-name" (lacks it); lightCats is a comma list.
    const bool negate = !want.empty() && want[0] == '-';
    const std::string name = negate ? want.substr(1) : want;
    bool has = false;
    size_t start = 0;
    while (start <= lightCats.size()) {
        size_t e = lightCats.find(',', start);
        if (e == std::string::npos) e = lightCats.size();
        std::string c = lightCats.substr(start, e - start);
        c.erase(0, c.find_first_not_of(' '));
        c.erase(c.find_last_not_of(' ') + 1);
        if (c == name) has = true;
        start = e + 1;
    }
    return negate ? !has : has;
}

}  // namespace

// ---------------------------------------------------------------------------
// One run of one program.

struct Exec {
    Machine& M;
    const Services& sv;
    const Group& g;
    Frame& f;
    const Program& p;
    const slo::Module& m;
    const ShaderInstance& inst;
    Frame* surfaceFrame = nullptr;  // light runs: the surface asking
    Mask uniMask;

    Exec(Machine& mach, const Services& s, const Group& grp, Frame& fr, const ShaderInstance& si)
        : M(mach), sv(s), g(grp), f(fr), p(*fr.prog), m(fr.prog->module), inst(si) {
        uniMask.setAll(1);
    }

    // ---- registers
    const Program::Slot& slot(uint32_t sym) const { return p.slots[sym]; }
    float* ptr(uint32_t sym, uint32_t c = 0, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        if (s.varying) return f.var.data() + (size_t(s.offset) + size_t(plane < s.planes ? plane : 0) * s.comps + c) * kWidth;
        return f.uni.data() + s.offset + c;
    }
    In in(uint32_t sym, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        return In{ptr(sym, 0, plane), s.varying ? uint32_t(kWidth) : 1u, s.varying ? 1u : 0u, s.comps};
    }
    Out out(uint32_t sym, int plane = 0) {
        const Program::Slot& s = p.slots[sym];
        return Out{ptr(sym, 0, plane), s.varying ? uint32_t(kWidth) : 1u};
    }
    std::string& str(uint32_t sym, uint32_t e = 0) { return f.str[p.slots[sym].offset + e]; }
    const Mask& maskFor(uint32_t dest, const Mask& mk) const { return p.slots[dest].varying ? mk : uniMask; }
    // Lane i's batch index.
    uint32_t point(int i) const { return g.points[i]; }

    [[noreturn]] void stop(const Instr& in, const std::string& why) {
        const std::string file = in.file < m.files.size() ? m.files[in.file] : p.path;
        throw RunError{"shader \"" + m.name + "\" (" + file + ":" + std::to_string(in.line) + "): " + why};
    }

    // ---- elementwise opcodes
    template <class F>
    void elem1(const Instr& in, const Mask& mk, F fn) {
        const uint32_t* a = m.operands(in);
        const Program::Slot& d = slot(a[0]);
        const Mask& mm = maskFor(a[0], mk);
        const Program::Slot& s0 = slot(a[1]);
        for (int pl = 0; pl < d.planes; ++pl)
            for (uint32_t c = 0; c < d.comps; ++c)
                loop1(mm, ptr(a[0], c, pl), ptr(a[1], s0.comps == 1 ? 0 : c, pl), s0.varying, fn);
    }
    template <class F>
    void elem2(const Instr& in, const Mask& mk, F fn) {
        const uint32_t* a = m.operands(in);
        const Program::Slot& d = slot(a[0]);
        const Mask& mm = maskFor(a[0], mk);
        const Program::Slot &s0 = slot(a[1]), &s1 = slot(a[2]);
        for (int pl = 0; pl < d.planes; ++pl)
            for (uint32_t c = 0; c < d.comps; ++c)
                loop2(mm, ptr(a[0], c, pl), ptr(a[1], s0.comps == 1 ? 0 : c, pl), s0.varying,
                      ptr(a[2], s1.comps == 1 ? 0 : c, pl), s1.varying, fn);
    }
    template <class F>
    void elem3(const Instr& in, const Mask& mk, F fn) {
        const uint32_t* a = m.operands(in);
        const Program::Slot& d = slot(a[0]);
        const Mask& mm = maskFor(a[0], mk);
        const Program::Slot &s0 = slot(a[1]), &s1 = slot(a[2]), &s2 = slot(a[3]);
        for (int pl = 0; pl < d.planes; ++pl)
            for (uint32_t c = 0; c < d.comps; ++c)
                loop3(mm, ptr(a[0], c, pl), ptr(a[1], s0.comps == 1 ? 0 : c, pl), s0.varying,
                      ptr(a[2], s1.comps == 1 ? 0 : c, pl), s1.varying, ptr(a[3], s2.comps == 1 ? 0 : c, pl), s2.varying, fn);
    }

    // Planes a pure custom opcode computes: all of its destination's.
    int planesOf(uint32_t dest) const { return slot(dest).planes; }
    // After an opcode that computes only plane 0: the neighbours equal it (no
    // derivative through lighting, texture lookups, ...).
    void flatPlanes(uint32_t dest, const Mask& mk) {
        const Program::Slot& d = slot(dest);
        if (d.planes == 1) return;
        for (int pl = 1; pl < 3; ++pl)
            for (uint32_t c = 0; c < d.comps; ++c) {
                const float* s = ptr(dest, c, 0);
                float* o = ptr(dest, c, pl);
                each(mk, [&](int i) { o[i] = s[i]; });
            }
    }

    void run(uint32_t begin, uint32_t end, const Mask& mk);
    void exec(const Instr& in, uint32_t pc, const Mask& mk);
    void custom(const Instr& in, const Mask& mk);
    bool dense(const Instr& in, int n, int pl);
    void derivative(const Instr& in, const Mask& mk);
    void lighting(const Instr& in, const Mask& mk);
    void message(const Instr& in, const Mask& mk);
    void texture(const Instr& in, const Mask& mk);
    void shadowRays(const Instr& in, const Mask& mk);
    std::string format(const Instr& in, int firstArg, int lane);
    LightResult& light(uint32_t li, const In& P, const Mask& mk);
    In surfaceP() { return In{f.Psurf[0], uint32_t(kWidth), 1u, 3u}; }
    void nativeLight(const scene::Light& L, LightResult& r, const Mask& mk);
    void illuminance(const Instr& in, uint32_t pc, const Mask& mk);
    void lightBody(const Instr& in, uint32_t pc, const Mask& mk);
    void occlusion(const Mask& mk, const float* const ox[3], const float* const target[3], const bool* toInfinity,
                   bool fromSurface, float* visible);
};

// Fills a light frame's globals and parameters and runs it for the lanes of `mk`.
static void bindParams(Exec& x, const ShaderInstance& si, const Mask& all);

void Exec::run(uint32_t begin, uint32_t end, const Mask& mk) {
    uint32_t pc = begin;
    while (pc < end) {
        if (++M.steps_ > sv.stepBudget) stop(m.code[pc], "stopped after " + std::to_string(sv.stepBudget) + " steps (an endless loop?)");
        const Instr& in = m.code[pc];
        const uint32_t* a = m.operands(in);
        switch (in.op) {
            case Op::If: {
                const Program::Slot& c = slot(a[0]);
                if (!c.varying) {
                    if (*ptr(a[0]) != 0) run(pc + 1, a[1], mk);
                    else run(a[1], a[2], mk);
                } else {
                    const float* cv = ptr(a[0]);
                    Mask t, e;
                    t.clear(mk.n);
                    e.clear(mk.n);
                    each(mk, [&](int i) { (cv[i] != 0 ? t.on[i] : e.on[i]) = 1; });
                    t.finish(), e.finish();
                    if (t.count && a[1] > pc + 1) run(pc + 1, a[1], t);
                    if (e.count && a[2] > a[1]) run(a[1], a[2], e);
                }
                pc = a[2];
                continue;
            }
            case Op::Loop: {
                Mask lm = mk;
                for (;;) {
                    run(pc + 1, a[1], lm);
                    if (!slot(a[0]).varying) {
                        if (*ptr(a[0]) == 0) break;
                    } else {
                        // Lanes whose condition fails leave the loop for good.
                        const float* cv = ptr(a[0]);
                        Mask next;
                        next.clear(lm.n);
                        each(lm, [&](int i) { next.on[i] = cv[i] != 0; });
                        next.finish();
                        if (!next.count) break;
                        lm = next;
                    }
                    run(a[1], a[2], lm);
                    run(a[2], a[3], lm);
                }
                pc = a[3];
                continue;
            }
            case Op::Illuminance: illuminance(in, pc, mk); pc = a[4]; continue;
            case Op::Illuminate:
            case Op::Solar: lightBody(in, pc, mk); pc = a[in.nargs - 1]; continue;
            default: exec(in, pc, mk); ++pc;
        }
    }
}

void Exec::exec(const Instr& in, uint32_t pc, const Mask& mk) {
    (void)pc;
    switch (in.op) {
        case Op::Nop: return;
        case Op::Mov: {
            const uint32_t* a = m.operands(in);
            if (slot(a[0]).isString) {
                for (int e = 0; e < m.symbols[a[0]].elements(); ++e) str(a[0], uint32_t(e)) = str(a[1], uint32_t(e));
                return;
            }
            return elem1(in, mk, KMov());
        }
        case Op::Neg: return elem1(in, mk, KNeg());
        case Op::Add: return elem2(in, mk, KAdd());
        case Op::Sub: return elem2(in, mk, KSub());
        case Op::Mul: return elem2(in, mk, KMul());
        case Op::Div: return elem2(in, mk, KDiv());
        case Op::Mod: return elem2(in, mk, KMod());
        case Op::Min: return elem2(in, mk, KMin());
        case Op::Max: return elem2(in, mk, KMax());
        case Op::Pow: return elem2(in, mk, KPow());
        case Op::Atan2: return elem2(in, mk, KAtan2());
        case Op::LogBase: return elem2(in, mk, KLogBase());
        case Op::Step: return elem2(in, mk, KStep());
        case Op::Clamp: return elem3(in, mk, KClamp());
        case Op::Mix: return elem3(in, mk, KMix());
        case Op::Smoothstep: return elem3(in, mk, KSmooth());
        case Op::Sin: return elem1(in, mk, KSin());
        case Op::Cos: return elem1(in, mk, KCos());
        case Op::Tan: return elem1(in, mk, KTan());
        case Op::Asin: return elem1(in, mk, KAsin());
        case Op::Acos: return elem1(in, mk, KAcos());
        case Op::Atan: return elem1(in, mk, KAtan());
        case Op::Exp: return elem1(in, mk, KExp());
        case Op::Log: return elem1(in, mk, KLog());
        case Op::Sqrt: return elem1(in, mk, KSqrt());
        case Op::InvSqrt: return elem1(in, mk, KInvSqrt());
        case Op::Abs: return elem1(in, mk, KAbs());
        case Op::Sign: return elem1(in, mk, KSign());
        case Op::Floor: return elem1(in, mk, KFloor());
        case Op::Ceil: return elem1(in, mk, KCeil());
        case Op::Round: return elem1(in, mk, KRound());
        case Op::Radians: return elem1(in, mk, KRadians());
        case Op::Degrees: return elem1(in, mk, KDegrees());
        case Op::Du: case Op::Dv: case Op::Deriv: case Op::FilterWidth: case Op::Area: case Op::CalcNormal:
            return derivative(in, mk);
        case Op::Ambient: case Op::Diffuse: case Op::Specular: case Op::Phong:
            return lighting(in, mk);
        case Op::Attribute: case Op::Option: case Op::RendererInfo: case Op::LightSource: case Op::SurfaceParam:
            return message(in, mk);
        case Op::Texture: case Op::Environment: return texture(in, mk);
        case Op::Transmission: case Op::Shadow: case Op::Trace: return shadowRays(in, mk);
        default: return custom(in, mk);
    }
}

// Pure opcodes with their own shapes, plane by plane.
// The common geometric and logical opcodes over a whole run whose operands are all
// varying (a uniform matrix for transforms): plain loops over the registers, which
// vectorize. Returns false when the opcode or its operands are not covered.
bool Exec::dense(const Instr& in, int n, int pl) {
    const uint32_t* a = m.operands(in);
    for (int k = 1; k < in.nargs; ++k) {
        const Program::Slot& s = slot(a[k]);
        const bool matrixOk = k == 1 && (in.op == Op::XformPoint || in.op == Op::XformVector) && !s.varying;
        if ((!s.varying && !matrixOk) || s.isString || m.symbols[a[k]].arrayLen) return false;
    }
    auto R = [&](int k, uint32_t c) -> const float* { return ptr(a[k], c, pl); };
    auto W = [&](uint32_t c) -> float* { return ptr(a[0], c, pl); };
    switch (in.op) {
        case Op::Dot: {
            const float *x0 = R(1, 0), *x1 = R(1, 1), *x2 = R(1, 2), *y0 = R(2, 0), *y1 = R(2, 1), *y2 = R(2, 2);
            float* o = W(0);
            for (int i = 0; i < n; ++i) o[i] = x0[i] * y0[i] + x1[i] * y1[i] + x2[i] * y2[i];
            return true;
        }
        case Op::Normalize: {
            const float *x0 = R(1, 0), *x1 = R(1, 1), *x2 = R(1, 2);
            float *o0 = W(0), *o1 = W(1), *o2 = W(2);
            for (int i = 0; i < n; ++i) {
                const float v0 = x0[i], v1 = x1[i], v2 = x2[i];
                const float l = std::sqrt(v0 * v0 + v1 * v1 + v2 * v2);
                const float s = l > 0 ? 1 / l : 0;
                o0[i] = v0 * s, o1[i] = v1 * s, o2[i] = v2 * s;
            }
            return true;
        }
        case Op::Faceforward: {
            const float *n0 = R(1, 0), *n1 = R(1, 1), *n2 = R(1, 2), *i0 = R(2, 0), *i1 = R(2, 1), *i2 = R(2, 2);
            const float *r0 = R(3, 0), *r1 = R(3, 1), *r2 = R(3, 2);
            float *o0 = W(0), *o1 = W(1), *o2 = W(2);
            for (int i = 0; i < n; ++i) {
                const float s = -(i0[i] * r0[i] + i1[i] * r1[i] + i2[i] * r2[i]) < 0 ? -1.f : 1.f;
                const float v0 = n0[i], v1 = n1[i], v2 = n2[i];
                o0[i] = v0 * s, o1[i] = v1 * s, o2[i] = v2 * s;
            }
            return true;
        }
        case Op::XformPoint:
        case Op::XformVector: {
            if (slot(a[1]).varying) return false;
            float M[16];
            for (uint32_t k = 0; k < 16; ++k) M[k] = *ptr(a[1], k, 0);
            const float *x0 = R(2, 0), *x1 = R(2, 1), *x2 = R(2, 2);
            float *o0 = W(0), *o1 = W(1), *o2 = W(2);
            const bool point = in.op == Op::XformPoint;
            const bool affine = M[3] == 0 && M[7] == 0 && M[11] == 0 && M[15] == 1;
            if (point && !affine) return false;
            const float t0 = point ? M[12] : 0, t1 = point ? M[13] : 0, t2 = point ? M[14] : 0;
            for (int i = 0; i < n; ++i) {
                const float p0 = x0[i], p1 = x1[i], p2 = x2[i];
                const float r0 = p0 * M[0] + p1 * M[4] + p2 * M[8] + t0;
                const float r1 = p0 * M[1] + p1 * M[5] + p2 * M[9] + t1;
                const float r2 = p0 * M[2] + p1 * M[6] + p2 * M[10] + t2;
                o0[i] = r0, o1[i] = r1, o2[i] = r2;
            }
            return true;
        }
        case Op::Lt: case Op::Le: case Op::Gt: case Op::Ge: case Op::And: case Op::Or: {
            const float *x = R(1, 0), *y = R(2, 0);
            float* o = W(0);
            switch (in.op) {
                case Op::Lt: for (int i = 0; i < n; ++i) o[i] = x[i] < y[i] ? 1.f : 0.f; break;
                case Op::Le: for (int i = 0; i < n; ++i) o[i] = x[i] <= y[i] ? 1.f : 0.f; break;
                case Op::Gt: for (int i = 0; i < n; ++i) o[i] = x[i] > y[i] ? 1.f : 0.f; break;
                case Op::Ge: for (int i = 0; i < n; ++i) o[i] = x[i] >= y[i] ? 1.f : 0.f; break;
                case Op::And: for (int i = 0; i < n; ++i) o[i] = (x[i] != 0 && y[i] != 0) ? 1.f : 0.f; break;
                default: for (int i = 0; i < n; ++i) o[i] = (x[i] != 0 || y[i] != 0) ? 1.f : 0.f; break;
            }
            return true;
        }
        case Op::Not: {
            const float* x = R(1, 0);
            float* o = W(0);
            for (int i = 0; i < n; ++i) o[i] = x[i] == 0 ? 1.f : 0.f;
            return true;
        }
        case Op::Select: {
            if (slot(a[0]).isString) return false;
            const float* c = R(1, 0);
            for (uint32_t k = 0; k < slot(a[0]).comps; ++k) {
                const float *x = R(2, k), *y = R(3, k);
                float* o = W(k);
                for (int i = 0; i < n; ++i) o[i] = c[i] != 0 ? x[i] : y[i];
            }
            return true;
        }
        case Op::MakeTriple: {
            for (uint32_t k = 0; k < 3; ++k) {
                const float* x = R(int(k) + 1, 0);
                float* o = W(k);
                for (int i = 0; i < n; ++i) o[i] = x[i];
            }
            return true;
        }
        default: return false;
    }
}

void Exec::custom(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    const int planes = planesOf(d);
    for (int pl = 0; pl < planes; ++pl) {
        if (mm.all && slot(d).varying && dense(in, mm.n, pl)) continue;
        Out D = out(d, pl);
        auto A = [&](int k) { return this->in(a[k], pl); };
        switch (in.op) {
            case Op::Select: {
                const In c = A(1), x = A(2), y = A(3);
                if (slot(d).isString) {
                    str(d) = *ptr(a[1]) != 0 ? str(a[2]) : str(a[3]);
                    return;
                }
                for (uint32_t k = 0; k < slot(d).comps; ++k) each(mm, [&](int i) { D(k, i) = c(0, i) != 0 ? x(k, i) : y(k, i); });
                break;
            }
            case Op::Eq:
            case Op::Ne: {
                const bool eqOp = in.op == Op::Eq;
                if (slot(a[1]).isString) {
                    const bool eq = str(a[1]) == str(a[2]);
                    each(mm, [&](int i) { D(0, i) = eq == eqOp ? 1.f : 0.f; });
                    break;
                }
                const In x = A(1), y = A(2);
                const uint32_t n = std::max(slot(a[1]).comps, slot(a[2]).comps);
                each(mm, [&](int i) {
                    bool eq = true;
                    for (uint32_t k = 0; k < n; ++k) eq &= x(k, i) == y(k, i);
                    D(0, i) = eq == eqOp ? 1.f : 0.f;
                });
                break;
            }
            case Op::Lt: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) < y(0, i); }); break; }
            case Op::Le: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) <= y(0, i); }); break; }
            case Op::Gt: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) > y(0, i); }); break; }
            case Op::Ge: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) >= y(0, i); }); break; }
            case Op::And: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) != 0 && y(0, i) != 0; }); break; }
            case Op::Or: { const In x = A(1), y = A(2); each(mm, [&](int i) { D(0, i) = x(0, i) != 0 || y(0, i) != 0; }); break; }
            case Op::Not: { const In x = A(1); each(mm, [&](int i) { D(0, i) = x(0, i) == 0; }); break; }
            case Op::Dot: {
                const In x = A(1), y = A(2);
                each(mm, [&](int i) { D(0, i) = x(0, i) * y(0, i) + x(1, i) * y(1, i) + x(2, i) * y(2, i); });
                break;
            }
            case Op::Cross: {
                const In x = A(1), y = A(2);
                each(mm, [&](int i) {
                    const float c0 = x(1, i) * y(2, i) - x(2, i) * y(1, i);
                    const float c1 = x(2, i) * y(0, i) - x(0, i) * y(2, i);
                    const float c2 = x(0, i) * y(1, i) - x(1, i) * y(0, i);
                    D(0, i) = c0, D(1, i) = c1, D(2, i) = c2;
                });
                break;
            }
            case Op::Length: {
                const In x = A(1);
                each(mm, [&](int i) { D(0, i) = std::sqrt(x(0, i) * x(0, i) + x(1, i) * x(1, i) + x(2, i) * x(2, i)); });
                break;
            }
            case Op::Normalize: {
                const In x = A(1);
                each(mm, [&](int i) {
                    const float x0 = x(0, i), x1 = x(1, i), x2 = x(2, i);
                    const float l = std::sqrt(x0 * x0 + x1 * x1 + x2 * x2);
                    const float s = l > 0 ? 1 / l : 0;
                    D(0, i) = x0 * s, D(1, i) = x1 * s, D(2, i) = x2 * s;
                });
                break;
            }
            case Op::Distance: {
                const In x = A(1), y = A(2);
                each(mm, [&](int i) {
                    const float d0 = x(0, i) - y(0, i), d1 = x(1, i) - y(1, i), d2 = x(2, i) - y(2, i);
                    D(0, i) = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
                });
                break;
            }
            case Op::Faceforward: {
                const In n = A(1), ii = A(2), r = A(3);
                each(mm, [&](int i) {
                    const float s = -(ii(0, i) * r(0, i) + ii(1, i) * r(1, i) + ii(2, i) * r(2, i)) < 0 ? -1.f : 1.f;
                    const float n0 = n(0, i), n1 = n(1, i), n2 = n(2, i);
                    D(0, i) = n0 * s, D(1, i) = n1 * s, D(2, i) = n2 * s;
                });
                break;
            }
            case Op::Reflect: {
                const In ii = A(1), n = A(2);
                each(mm, [&](int i) {
                    const float I0 = ii(0, i), I1 = ii(1, i), I2 = ii(2, i), N0 = n(0, i), N1 = n(1, i), N2 = n(2, i);
                    const float k = 2 * (I0 * N0 + I1 * N1 + I2 * N2);
                    D(0, i) = I0 - k * N0, D(1, i) = I1 - k * N1, D(2, i) = I2 - k * N2;
                });
                break;
            }
            case Op::Refract: {
                const In ii = A(1), n = A(2), e = A(3);
                each(mm, [&](int i) {
                    const float I[3] = {ii(0, i), ii(1, i), ii(2, i)}, N[3] = {n(0, i), n(1, i), n(2, i)};
                    const float eta = e(0, i), c = dot3(I, N);
                    const float k = 1 - eta * eta * (1 - c * c);
                    for (uint32_t q = 0; q < 3; ++q) D(q, i) = k < 0 ? 0.f : eta * I[q] - (eta * c + std::sqrt(k)) * N[q];
                });
                break;
            }
            case Op::Fresnel: {
                if (pl) break;
                const In ii = A(4), n = A(5), e = A(6);
                Out kr = out(a[0]), kt = out(a[1]), R = out(a[2]), T = out(a[3]);
                each(mm, [&](int i) {
                    float I[3] = {ii(0, i), ii(1, i), ii(2, i)}, N[3] = {n(0, i), n(1, i), n(2, i)};
                    const float il = std::sqrt(dot3(I, I));
                    if (il > 0)
                        for (float& v : I) v /= il;
                    const float eta = e(0, i);
                    float c = -dot3(I, N);
                    float Nn[3] = {N[0], N[1], N[2]};
                    float et = eta;
                    if (c < 0) c = -c, Nn[0] = -N[0], Nn[1] = -N[1], Nn[2] = -N[2], et = eta > 0 ? 1 / eta : 1;
                    const float k = 1 - et * et * (1 - c * c);
                    float rr[3], tt[3] = {0, 0, 0};
                    for (int q = 0; q < 3; ++q) rr[q] = I[q] + 2 * c * Nn[q];
                    float fr = 1;
                    if (k >= 0) {
                        const float ct = std::sqrt(k);
                        for (int q = 0; q < 3; ++q) tt[q] = et * I[q] + (et * c - ct) * Nn[q];
                        const float rs = (et * c - ct) / (et * c + ct), rp = (c - et * ct) / (c + et * ct);
                        fr = 0.5f * (rs * rs + rp * rp);
                    }
                    kr(0, i) = fr, kt(0, i) = 1 - fr;
                    for (uint32_t q = 0; q < 3; ++q) R(q, i) = rr[q], T(q, i) = tt[q];
                });
                break;
            }
            case Op::Comp: {
                const In x = A(1), k = A(2);
                each(mm, [&](int i) { D(0, i) = x(uint32_t(std::clamp(toInt(k(0, i)), 0, 2)), i); });
                break;
            }
            case Op::SetComp: {
                const In k = A(1), v = A(2);
                each(mm, [&](int i) { D(uint32_t(std::clamp(toInt(k(0, i)), 0, 2)), i) = v(0, i); });
                break;
            }
            case Op::MComp: {
                const In x = A(1), r = A(2), c = A(3);
                each(mm, [&](int i) {
                    D(0, i) = x(uint32_t(std::clamp(toInt(r(0, i)), 0, 3) * 4 + std::clamp(toInt(c(0, i)), 0, 3)), i);
                });
                break;
            }
            case Op::MSetComp: {
                const In r = A(1), c = A(2), v = A(3);
                each(mm, [&](int i) {
                    D(uint32_t(std::clamp(toInt(r(0, i)), 0, 3) * 4 + std::clamp(toInt(c(0, i)), 0, 3)), i) = v(0, i);
                });
                break;
            }
            case Op::MakeTriple: {
                const In x = A(1), y = A(2), z = A(3);
                each(mm, [&](int i) { D(0, i) = x(0, i), D(1, i) = y(0, i), D(2, i) = z(0, i); });
                break;
            }
            case Op::MakeMatrix: {
                if (in.nargs == 2) {
                    const In x = A(1);
                    each(mm, [&](int i) {
                        for (uint32_t k = 0; k < 16; ++k) D(k, i) = (k % 5 == 0) ? x(0, i) : 0.f;
                    });
                } else {
                    for (uint32_t k = 0; k < 16; ++k) {
                        const In x = A(int(k) + 1);
                        each(mm, [&](int i) { D(k, i) = x(0, i); });
                    }
                }
                break;
            }
            case Op::MatMul: {
                const In x = A(1), y = A(2);
                each(mm, [&](int i) {
                    float r[16];
                    for (uint32_t row = 0; row < 4; ++row)
                        for (uint32_t col = 0; col < 4; ++col) {
                            float s = 0;
                            for (uint32_t k = 0; k < 4; ++k) s += x(row * 4 + k, i) * y(k * 4 + col, i);
                            r[row * 4 + col] = s;
                        }
                    for (uint32_t k = 0; k < 16; ++k) D(k, i) = r[k];
                });
                break;
            }
            case Op::MatInverse:
            case Op::Determinant: {
                const In x = A(1);
                each(mm, [&](int i) {
                    float src[16], r[16];
                    for (uint32_t k = 0; k < 16; ++k) src[k] = x(k, i);
                    if (in.op == Op::Determinant) {
                        Imath::M44f a4;
                        std::copy_n(src, 16, &a4[0][0]);
                        D(0, i) = a4.determinant();
                    } else {
                        invert(src, r);
                        for (uint32_t k = 0; k < 16; ++k) D(k, i) = r[k];
                    }
                });
                break;
            }
            case Op::Translate:
            case Op::Scale:
            case Op::Rotate: {
                const In x = A(1);
                each(mm, [&](int i) {
                    Imath::M44f base, t;
                    for (uint32_t k = 0; k < 16; ++k) (&base[0][0])[k] = x(k, i);
                    if (in.op == Op::Translate) {
                        const In v = A(2);
                        t.setTranslation(Imath::V3f(v(0, i), v(1, i), v(2, i)));
                    } else if (in.op == Op::Scale) {
                        const In v = A(2);
                        t.setScale(Imath::V3f(v(0, i), v(1, i), v(2, i)));
                    } else {
                        const In ang = A(2), ax = A(3);
                        Imath::V3f axis(ax(0, i), ax(1, i), ax(2, i));
                        if (axis.length() > 0) t.setAxisAngle(axis.normalized(), ang(0, i));
                    }
                    // RSL: the transform is applied first, then the current one.
                    const Imath::M44f r = t * base;
                    for (uint32_t k = 0; k < 16; ++k) D(k, i) = (&r[0][0])[k];
                });
                break;
            }
            case Op::SpaceMatrix: {
                bool ok1, ok2;
                const M44d from = spaceToWorld(sv, g, str(a[1]), ok1), to = spaceToWorld(sv, g, str(a[2]), ok2);
                if ((!ok1 || !ok2) && sv.warn)
                    sv.warn("shader \"" + m.name + "\": unknown space \"" + (!ok1 ? str(a[1]) : str(a[2])) + "\"; using world space");
                const std::string& toName = str(a[2]);
                const M44d r = (toName == "current" || toName == "world") ? from : from * to.inverse();
                each(mm, [&](int i) {
                    for (uint32_t k = 0; k < 16; ++k) D(k, i) = float((&r[0][0])[k]);
                });
                break;
            }
            case Op::XformPoint:
            case Op::XformVector:
            case Op::XformNormal: {
                const In mat = A(1), v = A(2);
                const bool uniformM = !slot(a[1]).varying;
                float mu[16], inv[16];
                if (uniformM) {
                    for (uint32_t k = 0; k < 16; ++k) mu[k] = mat(k, 0);
                    if (in.op == Op::XformNormal) {
                        invert(mu, inv);
                        // normals: by the inverse transpose
                        for (uint32_t r = 0; r < 4; ++r)
                            for (uint32_t c = 0; c < 4; ++c) mu[r * 4 + c] = inv[c * 4 + r];
                    }
                }
                each(mm, [&](int i) {
                    float local[16];
                    const float* M4 = mu;
                    if (!uniformM) {
                        for (uint32_t k = 0; k < 16; ++k) local[k] = mat(k, i);
                        if (in.op == Op::XformNormal) {
                            float iv[16];
                            invert(local, iv);
                            for (uint32_t r = 0; r < 4; ++r)
                                for (uint32_t c = 0; c < 4; ++c) local[r * 4 + c] = iv[c * 4 + r];
                        }
                        M4 = local;
                    }
                    const float pv[3] = {v(0, i), v(1, i), v(2, i)};
                    float r[3];
                    if (in.op == Op::XformPoint) xformP(M4, pv, r);
                    else xformV(M4, pv, r);
                    D(0, i) = r[0], D(1, i) = r[1], D(2, i) = r[2];
                });
                break;
            }
            case Op::CTransform: {
                const std::string &from = str(a[1]), &to = str(a[2]);
                const In c = A(3);
                bool ok = true;
                each(mm, [&](int i) {
                    const float v[3] = {c(0, i), c(1, i), c(2, i)};
                    float rgb[3], r[3];
                    bool o1, o2;
                    toRgb(from, v, rgb, o1);
                    fromRgb(to, rgb, r, o2);
                    ok &= o1 && o2;
                    D(0, i) = r[0], D(1, i) = r[1], D(2, i) = r[2];
                });
                if (!ok && sv.warn) sv.warn("shader \"" + m.name + "\": unknown colour space in ctransform (\"" + from + "\", \"" + to + "\")");
                break;
            }
            case Op::ARef: {
                const slo::Symbol& arr = m.symbols[a[1]];
                const uint32_t ec = uint32_t(slo::typeComps(arr.type));
                const int len = arr.elements();
                if (slot(d).isString) {
                    str(d) = str(a[1], uint32_t(std::clamp(toInt(*ptr(a[2])), 0, len - 1)));
                    return;
                }
                const In x = A(1), k = A(2);
                each(mm, [&](int i) {
                    const uint32_t e = uint32_t(std::clamp(toInt(k(0, i)), 0, len - 1));
                    for (uint32_t q = 0; q < ec; ++q) D(q, i) = x(e * ec + q, i);
                });
                break;
            }
            case Op::ASet: {
                const slo::Symbol& arr = m.symbols[d];
                const uint32_t ec = uint32_t(slo::typeComps(arr.type));
                const int len = arr.elements();
                if (slot(d).isString) {
                    str(d, uint32_t(std::clamp(toInt(*ptr(a[1])), 0, len - 1))) = str(a[2]);
                    return;
                }
                const In k = A(1), v = A(2);
                const uint32_t vc = slot(a[2]).comps;
                each(mm, [&](int i) {
                    const uint32_t e = uint32_t(std::clamp(toInt(k(0, i)), 0, len - 1));
                    for (uint32_t q = 0; q < ec; ++q) D(e * ec + q, i) = v(vc == 1 ? 0 : q, i);
                });
                break;
            }
            case Op::Noise:
            case Op::PNoise:
            case Op::CellNoise: {
                const int inputs = in.op == Op::PNoise ? (in.nargs - 1) / 2 : in.nargs - 1;
                const In x = A(1);
                const uint32_t xc = slot(a[1]).comps;
                const In y = inputs > 1 ? A(2) : x;
                const In px = in.op == Op::PNoise ? A(1 + inputs) : x;
                const In py = in.op == Op::PNoise && inputs > 1 ? A(2 + inputs) : x;
                const bool periodic = in.op == Op::PNoise;
                const uint32_t dc = slot(d).comps;
                for (uint32_t c = 0; c < dc; ++c) {
                    const uint32_t seed = c * 0x51ed27u;
                    if (in.op == Op::CellNoise) {
                        each(mm, [&](int i) {
                            const uint32_t h = xc == 1 ? noise::hash(uint32_t(noise::floorInt(x(0, i))),
                                                                     inputs > 1 ? uint32_t(noise::floorInt(y(0, i))) : 0u, 0, 0, seed + 7)
                                                       : noise::hash(uint32_t(noise::floorInt(x(0, i))), uint32_t(noise::floorInt(x(1, i))),
                                                                     uint32_t(noise::floorInt(x(2, i))),
                                                                     inputs > 1 ? uint32_t(noise::floorInt(y(0, i))) : 0u, seed + 7);
                            D(c, i) = noise::cell(h);
                        });
                        continue;
                    }
                    // Dense runs of varying inputs go through the vectorized loops.
                    const bool dense = mm.all && !periodic && slot(d).varying && slot(a[1]).varying &&
                                       (inputs == 1 || slot(a[2]).varying) && !(xc == 3 && inputs == 2);
                    if (dense) {
                        float* o = ptr(d, c, pl);
                        if (xc == 1 && inputs == 1) noise::batch1(mm.n, x.p, seed, o);
                        else if (xc == 1) noise::batch2(mm.n, x.p, y.p, seed, o);
                        else noise::batch3(mm.n, x.p, x.p + kWidth, x.p + 2 * kWidth, seed, o);
                        continue;
                    }
                    if (xc == 1 && inputs == 1) {
                        each(mm, [&](int i) {
                            D(c, i) = noise::unsignedNoise(noise::perlin1(x(0, i), seed, periodic ? toInt(px(0, i)) : 0));
                        });
                    } else if (xc == 1) {
                        each(mm, [&](int i) {
                            D(c, i) = noise::unsignedNoise(noise::perlin2(x(0, i), y(0, i), seed, periodic ? toInt(px(0, i)) : 0,
                                                                          periodic ? toInt(py(0, i)) : 0));
                        });
                    } else if (inputs == 1) {
                        each(mm, [&](int i) {
                            D(c, i) = noise::unsignedNoise(noise::perlin3(x(0, i), x(1, i), x(2, i), seed, periodic ? toInt(px(0, i)) : 0,
                                                                          periodic ? toInt(px(1, i)) : 0, periodic ? toInt(px(2, i)) : 0));
                        });
                    } else {
                        each(mm, [&](int i) {
                            D(c, i) = noise::unsignedNoise(noise::perlin4(x(0, i), x(1, i), x(2, i), y(0, i), seed,
                                                                          periodic ? toInt(px(0, i)) : 0, periodic ? toInt(px(1, i)) : 0,
                                                                          periodic ? toInt(px(2, i)) : 0, periodic ? toInt(py(0, i)) : 0));
                        });
                    }
                }
                break;
            }
            case Op::Random: {
                if (pl) break;
                const uint32_t call = f.randomCounter++;
                const uint32_t dc = slot(d).comps;
                each(mm, [&](int i) {
                    const uint32_t key = g.sampleKeys ? g.sampleKeys[point(i)] : point(i);
                    for (uint32_t c = 0; c < dc; ++c)
                        D(c, i) = noise::cell(noise::hash(key, call, c, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x2545f491u));
                });
                break;
            }
            case Op::Spline: {
                const uint32_t dc = slot(d).comps;
                const In t = A(1);
                const bool arrayForm = in.nargs == 3 && m.symbols[a[2]].arrayLen;
                const int nv = arrayForm ? m.symbols[a[2]].elements() : in.nargs - 2;
                each(mm, [&](int i) {
                    auto value = [&](int k, uint32_t c) {
                        if (arrayForm) return this->in(a[2], pl)(uint32_t(k) * dc + c, i);
                        return this->in(a[2 + k], pl)(c, i);
                    };
                    const int segs = nv - 3;
                    float x = std::clamp(t(0, i), 0.f, 1.f) * float(segs);
                    int s = std::min(toInt(x), segs - 1);
                    const float u = x - float(s);
                    for (uint32_t c = 0; c < dc; ++c) {
                        const float p0 = value(s, c), p1 = value(s + 1, c), p2 = value(s + 2, c), p3 = value(s + 3, c);
                        D(c, i) = 0.5f * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u * u +
                                          (-p0 + 3 * p1 - 3 * p2 + p3) * u * u * u);
                    }
                });
                break;
            }
            case Op::Filterstep: {
                const In e = A(1), x = A(2), w = A(3);
                each(mm, [&](int i) {
                    const float width = w(0, i);
                    if (!(width > 0)) {
                        D(0, i) = x(0, i) < e(0, i) ? 0.f : 1.f;
                        return;
                    }
                    D(0, i) = std::clamp((x(0, i) - e(0, i)) / width + 0.5f, 0.f, 1.f);
                });
                break;
            }
            case Op::SpecularBrdf: {
                const In L = A(1), N = A(2), V = A(3), r = A(4);
                each(mm, [&](int i) {
                    float l[3] = {L(0, i), L(1, i), L(2, i)}, v[3] = {V(0, i), V(1, i), V(2, i)};
                    const float ll = std::sqrt(dot3(l, l)), vl = std::sqrt(dot3(v, v));
                    float h[3];
                    for (int q = 0; q < 3; ++q) h[q] = (ll > 0 ? l[q] / ll : 0) + (vl > 0 ? v[q] / vl : 0);
                    const float hl = std::sqrt(dot3(h, h));
                    const float n[3] = {N(0, i), N(1, i), N(2, i)};
                    const float nh = hl > 0 ? std::max(0.f, dot3(n, h) / hl) : 0;
                    const float rough = r(0, i);
                    const float s = rough > 0 ? std::pow(nh, 1 / rough) : 0;
                    D(0, i) = D(1, i) = D(2, i) = s;
                });
                break;
            }
            case Op::Depth: {
                if (pl) break;
                const In P = A(1);
                const M44d& w2c = sv.worldToCamera;
                const float nearC = sv.nearClip, farC = std::min(sv.farClip, 1e30f);
                each(mm, [&](int i) {
                    const V3f pc = xformPoint(w2c, V3f(P(0, i), P(1, i), P(2, i)));
                    D(0, i) = (pc.z - nearC) / (farC - nearC);
                });
                break;
            }
            case Op::Concat: {
                std::string s;
                for (int k = 1; k < in.nargs; ++k) s += str(a[k]);
                str(d) = s;
                return;
            }
            case Op::Format: str(d) = format(in, 1, 0); return;
            case Op::Printf: {
                if (pl) break;
                // Uniform arguments print once per run, not once per point; a line
                // already printed is not printed again.
                bool uniformArgs = true;
                for (int k = 0; k < in.nargs; ++k) uniformArgs &= !slot(a[k]).varying;
                auto print = [&](int lane) {
                    std::string s = format(in, 0, lane);
                    PrintLog& log = sv.printLog ? *sv.printLog : processPrintLog();
                    std::lock_guard<std::mutex> lock(log.mutex);
                    if (log.printed.size() < 4096 && !log.printed.insert(s).second) return;
                    if (log.budget <= 0) return;
                    std::fputs(s.c_str(), stdout);
                    if (--log.budget == 0) std::fputs("[printf: further shader output suppressed]\n", stdout);
                };
                if (uniformArgs) {
                    if (mk.count) print(mk.all ? 0 : int(mk.idx[0]));
                } else {
                    each(mk, [&](int i) { print(i); });
                }
                return;
            }
            default: stop(in, std::string("opcode ") + slo::opInfo(in.op).name + " is not implemented by this VM");
        }
        if (in.op == Op::Random || in.op == Op::Depth || in.op == Op::Fresnel) {
            flatPlanes(d, mm);
            break;
        }
    }
}

std::string Exec::format(const Instr& in, int firstArg, int lane) {
    const uint32_t* a = m.operands(in);
    const std::string& fmt = str(a[firstArg]);
    std::string outS;
    int arg = firstArg + 1;
    char buf[64];
    for (size_t k = 0; k < fmt.size(); ++k) {
        const char c = fmt[k];
        if (c == '\\' && k + 1 < fmt.size()) {
            const char e = fmt[++k];
            outS += e == 'n' ? '\n' : e == 't' ? '\t' : e;
            continue;
        }
        if (c != '%' || k + 1 >= fmt.size()) {
            outS += c;
            continue;
        }
        // %[flags width .prec]conv
        size_t j = k + 1;
        std::string spec = "%";
        while (j < fmt.size() && std::strchr("-+ #0123456789.", fmt[j])) spec += fmt[j++];
        if (j >= fmt.size()) break;
        const char conv = fmt[j];
        k = j;
        if (conv == '%') {
            outS += '%';
            continue;
        }
        if (arg >= in.nargs) {
            outS += "<missing>";
            continue;
        }
        const uint32_t s = a[arg++];
        const slo::Symbol& sym = m.symbols[s];
        if (sym.type == Type::String) {
            std::snprintf(buf, sizeof buf, (spec + "s").c_str(), str(s).c_str());
            outS += buf;
            continue;
        }
        const In v = this->in(s);
        const int lanesIdx = slot(s).varying ? lane : 0;
        const uint32_t n = slot(s).comps;
        const std::string f = spec + (conv == 'd' || conv == 'i' ? ".0f" : "f");
        if (n > 1) outS += n == 16 ? "[" : "(";
        for (uint32_t q = 0; q < n; ++q) {
            if (q) outS += n == 16 ? " " : ",";
            std::snprintf(buf, sizeof buf, (conv == 'f' || conv == 'g' || conv == 'e' ? spec + conv : f).c_str(),
                          double(v(q, lanesIdx)));
            outS += buf;
        }
        if (n > 1) outS += n == 16 ? "]" : ")";
    }
    return outS;
}

// ---------------------------------------------------------------------------
// Derivatives: values at the neighbouring pixels are planes 1 and 2.

void Exec::derivative(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    Out D = out(d);
    const In x0 = this->in(a[1], 0), x1 = this->in(a[1], 1), x2 = this->in(a[1], 2);
    const bool has = slot(a[1]).planes == 3;
    const uint32_t n = slot(a[1]).comps;
    // du/dx etc. per lane (filled when the run starts).
    auto uvDeriv = [&](int i, float& dudx, float& dudy, float& dvdx, float& dvdy) {
        dudx = f.uvx[0][i], dudy = f.uvx[1][i], dvdx = f.uvx[2][i], dvdy = f.uvx[3][i];
    };
    switch (in.op) {
        case Op::FilterWidth:
            each(mm, [&](int i) {
                if (!has) {
                    D(0, i) = 0;
                    return;
                }
                if (n == 1) {
                    D(0, i) = std::fabs(x1(0, i) - x0(0, i)) + std::fabs(x2(0, i) - x0(0, i));
                    return;
                }
                const V3f dx(x1(0, i) - x0(0, i), x1(1, i) - x0(1, i), x1(2, i) - x0(2, i));
                const V3f dy(x2(0, i) - x0(0, i), x2(1, i) - x0(1, i), x2(2, i) - x0(2, i));
                D(0, i) = std::sqrt(dx.cross(dy).length());
            });
            break;
        case Op::Area:
            each(mm, [&](int i) {
                if (!has) {
                    D(0, i) = 0;
                    return;
                }
                const V3f dx(x1(0, i) - x0(0, i), x1(1, i) - x0(1, i), x1(2, i) - x0(2, i));
                const V3f dy(x2(0, i) - x0(0, i), x2(1, i) - x0(1, i), x2(2, i) - x0(2, i));
                D(0, i) = dx.cross(dy).length();
            });
            break;
        case Op::CalcNormal:
            // dP/dx x dP/dy, on the side of the surface normal (as dPdu x dPdv is).
            each(mm, [&](int i) {
                const V3f px(x1(0, i) - x0(0, i), x1(1, i) - x0(1, i), x1(2, i) - x0(2, i));
                const V3f py(x2(0, i) - x0(0, i), x2(1, i) - x0(1, i), x2(2, i) - x0(2, i));
                V3f c = has ? px.cross(py) : V3f(0, 0, 0);
                const V3f ref = g.batch->N.get(point(i));
                if (c.dot(ref) < 0) c = -c;
                if (!(c.length2() > 0)) c = ref;
                D(0, i) = c.x, D(1, i) = c.y, D(2, i) = c.z;
            });
            break;
        case Op::Du:
        case Op::Dv:
            each(mm, [&](int i) {
                float dudx, dudy, dvdx, dvdy;
                uvDeriv(i, dudx, dudy, dvdx, dvdy);
                const float det = dudx * dvdy - dudy * dvdx;
                float du[3] = {0, 0, 0}, dv[3] = {0, 0, 0};
                if (has && det != 0)
                    for (uint32_t c = 0; c < n; ++c) {
                        const float fx = x1(c, i) - x0(c, i), fy = x2(c, i) - x0(c, i);
                        du[c] = (fx * dvdy - fy * dvdx) / det;
                        dv[c] = (fy * dudx - fx * dudy) / det;
                    }
                for (uint32_t c = 0; c < n; ++c) D(c, i) = in.op == Op::Du ? du[c] : dv[c];
            });
            break;
        case Op::Deriv: {
            const In y0 = this->in(a[2], 0), y1 = this->in(a[2], 1), y2 = this->in(a[2], 2);
            const bool hasY = slot(a[2]).planes == 3;
            each(mm, [&](int i) {
                const float bx = hasY ? y1(0, i) - y0(0, i) : 0, by = hasY ? y2(0, i) - y0(0, i) : 0;
                const float den = bx * bx + by * by;
                for (uint32_t c = 0; c < n; ++c) {
                    const float fx = has ? x1(c, i) - x0(c, i) : 0, fy = has ? x2(c, i) - x0(c, i) : 0;
                    D(c, i) = den > 0 ? (fx * bx + fy * by) / den : 0;
                }
            });
            break;
        }
        default: break;
    }
    flatPlanes(d, mm);
}

// ---------------------------------------------------------------------------
// Lights

void Exec::nativeLight(const scene::Light& L, LightResult& r, const Mask& mk) {
    const shading::LightCone cone(L);
    const V3f dir = cone.dir;
    each(mk, [&](int i) {
        const V3f P(r.P[0][i], r.P[1][i], r.P[2][i]);
        V3f toLight;
        float atten = 1;
        if (L.type == scene::LightType::Distant) {
            toLight = -dir;
        } else {
            toLight = L.from - P;
            const float dist2 = toLight.length2();
            atten = 1.f / std::max(dist2, 1e-12f);
            if (L.type == scene::LightType::Spot) atten *= cone.spot(L, -toLight.normalized().dot(dir));
        }
        for (int c = 0; c < 3; ++c) {
            r.L[c][i] = toLight[c];
            r.Cl[c][i] = L.color[c] * atten;
            r.Ol[c][i] = 1;
        }
        r.lit[i] = L.type != scene::LightType::Ambient;
    });
    if (!L.shadows || L.type == scene::LightType::Ambient) return;
    float target[3][kWidth];
    bool inf[kWidth] = {};
    each(mk, [&](int i) {
        for (int c = 0; c < 3; ++c) target[c][i] = L.type == scene::LightType::Distant ? r.L[c][i] : L.from[c];
        inf[i] = L.type == scene::LightType::Distant;
    });
    const float* o[3] = {r.P[0], r.P[1], r.P[2]};
    const float* t[3] = {target[0], target[1], target[2]};
    float vis[kWidth];
    Mask lit;  // shadow rays only where the light reaches
    lit.clear(mk.n);
    each(mk, [&](int i) { lit.on[i] = r.lit[i] && (r.Cl[0][i] > 0 || r.Cl[1][i] > 0 || r.Cl[2][i] > 0); });
    lit.finish();
    occlusion(lit, o, t, inf, true, vis);
    each(lit, [&](int i) {
        for (int c = 0; c < 3; ++c) r.Cl[c][i] *= vis[i];
    });
}

// Shadow rays from the lanes' points (moved off the surface when they are the
// surface points) to targets, or along directions to infinity. visible[i] = 0/1.
void Exec::occlusion(const Mask& mk, const float* const ox[3], const float* const target[3], const bool* toInfinity,
                     bool fromSurface, float* visible) {
    if (!mk.count) return;
    const shading::ShadingBatch& b = *g.batch;
    std::vector<float> buf(size_t(mk.count) * 9);
    float *Ox = buf.data(), *Oy = Ox + mk.count, *Oz = Oy + mk.count, *Dx = Oz + mk.count, *Dy = Dx + mk.count,
          *Dz = Dy + mk.count, *tn = Dz + mk.count, *tf = tn + mk.count, *vis = tf + mk.count;
    int k = 0;
    each(mk, [&](int i) {
        V3f o(ox[0][i], ox[1][i], ox[2][i]);
        const V3f t(target[0][i], target[1][i], target[2][i]);
        V3f dir = toInfinity[i] ? t : t - o;
        if (fromSurface) {
            const uint32_t bi = point(i);
            const V3f P = b.P.get(bi);
            if ((o - P).length() <= 1e-4f * (1 + P.length())) {
                o = b.shadowOrigin(bi, dir);
                if (!toInfinity[i]) dir = t - o;
            }
        }
        const float len = dir.length();
        const V3f dn = len > 0 ? dir / len : V3f(0, 0, 1);
        const V3f ng = b.Ng.get(point(i));
        const float scale = 1e-4f * (1 + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
        o += (ng.dot(dn) >= 0 ? ng : -ng) * scale;
        Ox[k] = o.x, Oy[k] = o.y, Oz[k] = o.z, Dx[k] = dn.x, Dy[k] = dn.y, Dz[k] = dn.z;
        tn[k] = 0;
        tf[k] = toInfinity[i] ? INFINITY : len * (1 - 1e-4f);
        ++k;
    });
    if (sv.tracer) sv.tracer->occluded(size_t(mk.count), Ox, Oy, Oz, Dx, Dy, Dz, tn, tf, vis);
    else std::fill_n(vis, mk.count, 1.f);
    k = 0;
    each(mk, [&](int i) { visible[i] = vis[k++]; });
}

LightResult& Exec::light(uint32_t li, const In& P, const Mask& mk) {
    if (f.lights.size() < sv.lights.size()) f.lights.resize(sv.lights.size());
    LightResult& r = f.lights[li];
    // Cached when every active lane was evaluated at the same position.
    bool hit = r.valid;
    if (hit)
        each(mk, [&](int i) {
            hit = hit && r.done[i] && r.P[0][i] == P(0, i) && r.P[1][i] == P(1, i) && r.P[2][i] == P(2, i);
        });
    if (hit) return r;
    if (!r.valid) std::memset(r.done, 0, sizeof r.done), r.outputs.clear();
    r.valid = true;
    each(mk, [&](int i) {
        for (uint32_t c = 0; c < 3; ++c) r.P[c][i] = P(c, i);
        r.done[i] = 1;
        r.lit[i] = 0;
    });
    const LightInstance& L = sv.lights[li];
    if (!L.shader) {
        nativeLight(*L.desc, r, mk);
        return r;
    }
    // Run the light shader for these lanes, in its own frame.
    const ShaderInstance& si = *L.shader;
    const Program& lp = *si.program;
    Frame& lf = M.push(lp, f.n);
    Group lg = g;
    lg.shaderToWorld = si.shaderToWorld;
    Exec x(M, sv, lg, lf, si);
    x.surfaceFrame = &f;
    auto setGlobal = [&](Global gl, const float src[3][kWidth]) {
        const int s = lp.global[size_t(gl)];
        if (s < 0) return;
        Out o = x.out(uint32_t(s));
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) o(c, i) = src[c][i];
        });
    };
    setGlobal(Global::Ps, r.P);
    if (lp.global[size_t(Global::E)] >= 0) {
        float* e = x.ptr(uint32_t(lp.global[size_t(Global::E)]));
        e[0] = sv.eye.x, e[1] = sv.eye.y, e[2] = sv.eye.z;
    }
    Mask all;
    all.setAll(f.n);
    bindParams(x, si, mk);
    x.run(lp.module.mainBegin, lp.module.mainEnd, mk);
    auto get = [&](Global gl, float dst[3][kWidth], float dflt) {
        const int s = lp.global[size_t(gl)];
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) dst[c][i] = s < 0 ? dflt : x.in(uint32_t(s))(c, i);
        });
    };
    get(Global::Cl, r.Cl, 0);
    get(Global::Ol, r.Ol, 1);
    if (lp.global[size_t(Global::L)] >= 0) get(Global::L, r.L, 0);
    else
        each(mk, [&](int i) {
            for (int c = 0; c < 3; ++c) r.L[c][i] = lf.Lset[c][i];
        });
    each(mk, [&](int i) {
        r.lit[i] = lp.ambientLight ? 1 : lf.lit[i];
        // The light's L points from the light to the surface; illuminance's the other way.
        for (int c = 0; c < 3; ++c) r.L[c][i] = -r.L[c][i];
    });
    for (const slo::Param& prm : lp.module.params) {
        const slo::Symbol& s = lp.module.symbols[prm.symbol];
        if (!s.output || s.type == Type::String) continue;
        auto& o = r.outputs[s.name];
        o.first = s.comps();
        o.second.resize(size_t(s.comps()) * kWidth);
        const In v = x.in(prm.symbol);
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < uint32_t(s.comps()); ++c) o.second[size_t(c) * kWidth + size_t(i)] = v(c, i);
        });
    }
    M.pop();
    return r;
}

void Exec::illuminance(const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const std::string cat = str(a[0]);
    const In axis = this->in(a[2]), angle = this->in(a[3]);
    const uint32_t end = a[4];
    if (!g.lights) return;
    for (uint32_t li : *g.lights) {
        const LightInstance& L = sv.lights[li];
        const bool ambient = L.shader ? L.shader->program->ambientLight : L.desc->type == scene::LightType::Ambient;
        if (ambient) continue;
        if (!cat.empty() && !categoryMatch(L.category, cat)) continue;
        LightResult& r = light(li, this->in(a[1]), mk);
        Mask lm;
        lm.clear(mk.n);
        const bool uniformAngle = !slot(a[3]).varying;
        const float cosUniform = uniformAngle ? std::cos(angle(0, 0)) : 0.f;
        each(mk, [&](int i) {
            if (!r.lit[i]) return;
            const float ax[3] = {axis(0, i), axis(1, i), axis(2, i)};
            const float ang = angle(0, i);
            if (ang < float(M_PI) - 1e-6f && (ax[0] != 0 || ax[1] != 0 || ax[2] != 0)) {
                const float Lv[3] = {r.L[0][i], r.L[1][i], r.L[2][i]};
                const float ll = std::sqrt(dot3(Lv, Lv)), al = std::sqrt(dot3(ax, ax));
                if (!(dot3(Lv, ax) >= (uniformAngle ? cosUniform : std::cos(ang)) * ll * al)) return;
            }
            lm.on[i] = 1;
        });
        lm.finish();
        if (!lm.count) continue;
        auto setG = [&](Global gl, float src[3][kWidth]) {
            const int s = p.global[size_t(gl)];
            if (s < 0) return;
            Out o = out(uint32_t(s));
            each(lm, [&](int i) {
                for (uint32_t c = 0; c < 3; ++c) o(c, i) = src[c][i];
            });
        };
        setG(Global::L, r.L);
        setG(Global::Cl, r.Cl);
        setG(Global::Ol, r.Ol);
        f.currentLight = int(li);
        run(pc + 1, end, lm);
    }
    f.currentLight = -1;
}

void Exec::lightBody(const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const bool isSolar = in.op == Op::Solar;
    const In axis = this->in(a[isSolar ? 0 : 1]), angle = this->in(a[isSolar ? 1 : 2]);
    const int Ls = p.global[size_t(Global::L)], Pss = p.global[size_t(Global::Ps)];
    Mask lm;
    lm.clear(mk.n);
    float Lv[3][kWidth];
    const bool uniformAngle = !slot(a[isSolar ? 1 : 2]).varying;
    const float cosUniform = uniformAngle ? std::cos(angle(0, 0)) : 0.f;
    each(mk, [&](int i) {
        const float ax[3] = {axis(0, i), axis(1, i), axis(2, i)};
        if (isSolar) {
            for (int c = 0; c < 3; ++c) Lv[c][i] = ax[c], f.from[c][i] = -ax[c];
            f.solar[i] = true;
            lm.on[i] = 1;
            return;
        }
        const In from = this->in(a[0]);
        const float ps[3] = {Pss >= 0 ? this->in(uint32_t(Pss))(0, i) : 0.f, Pss >= 0 ? this->in(uint32_t(Pss))(1, i) : 0.f,
                             Pss >= 0 ? this->in(uint32_t(Pss))(2, i) : 0.f};
        for (uint32_t c = 0; c < 3; ++c) {
            f.from[c][i] = from(c, i);
            Lv[c][i] = ps[c] - from(c, i);
        }
        f.solar[i] = false;
        const float ang = angle(0, i);
        if (ang < float(M_PI) - 1e-6f && (ax[0] != 0 || ax[1] != 0 || ax[2] != 0)) {
            const float l[3] = {Lv[0][i], Lv[1][i], Lv[2][i]};
            const float c = uniformAngle ? cosUniform : std::cos(ang);
            if (!(dot3(l, ax) >= c * std::sqrt(dot3(l, l)) * std::sqrt(dot3(ax, ax)))) return;
        }
        lm.on[i] = 1;
    });
    lm.finish();
    if (!lm.count) return;
    if (Ls >= 0) {
        Out o = out(uint32_t(Ls));
        each(lm, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) o(c, i) = Lv[c][i];
        });
    }
    each(lm, [&](int i) {
        f.lit[i] = 1;
        for (int c = 0; c < 3; ++c) f.Lset[c][i] = Lv[c][i];
    });
    run(pc + 1, a[in.nargs - 1], lm);
}

void Exec::lighting(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    each(mk, [&](int i) { D(0, i) = D(1, i) = D(2, i) = 0; });
    if (!g.lights) return flatPlanes(d, mk);
    for (uint32_t li : *g.lights) {
        const LightInstance& L = sv.lights[li];
        const bool ambient = L.shader ? L.shader->program->ambientLight : L.desc->type == scene::LightType::Ambient;
        if ((in.op == Op::Ambient) != ambient) continue;
        LightResult& r = light(li, surfaceP(), mk);
        if (in.op == Op::Ambient) {
            each(mk, [&](int i) {
                for (uint32_t c = 0; c < 3; ++c) D(c, i) += r.Cl[c][i];
            });
            continue;
        }
        const In N = this->in(a[1]);
        const In V = in.op == Op::Diffuse ? N : this->in(a[2]);
        const In R = in.op == Op::Diffuse ? N : this->in(a[3]);
        each(mk, [&](int i) {
            if (!r.lit[i]) return;
            const float Lv[3] = {r.L[0][i], r.L[1][i], r.L[2][i]};
            const float ll = std::sqrt(dot3(Lv, Lv));
            if (!(ll > 0)) return;
            const float Ln[3] = {Lv[0] / ll, Lv[1] / ll, Lv[2] / ll};
            const float n[3] = {N(0, i), N(1, i), N(2, i)};
            const float nl = dot3(n, Ln);

            if (!(nl > 0)) return;  // illuminance(P, N, PI/2)
            float w = 0;
            if (in.op == Op::Diffuse) {
                w = nl;
            } else if (in.op == Op::Specular) {
                float v[3] = {V(0, i), V(1, i), V(2, i)};
                const float vl = std::sqrt(dot3(v, v));
                float h[3];
                for (int q = 0; q < 3; ++q) h[q] = Ln[q] + (vl > 0 ? v[q] / vl : 0);
                const float hl = std::sqrt(dot3(h, h));
                const float nh = hl > 0 ? std::max(0.f, dot3(n, h) / hl) : 0;
                const float rough = R(0, i);
                w = rough > 0 ? std::pow(nh, 1 / rough) : 0;
            } else {
                float v[3] = {V(0, i), V(1, i), V(2, i)};
                const float vl = std::sqrt(dot3(v, v));
                for (float& q : v) q = vl > 0 ? -q / vl : 0;
                const float k = 2 * dot3(v, n);
                const float refl[3] = {v[0] - k * n[0], v[1] - k * n[1], v[2] - k * n[2]};
                w = std::pow(std::max(0.f, dot3(refl, Ln)), R(0, i));
            }
            for (uint32_t c = 0; c < 3; ++c) D(c, i) += r.Cl[c][i] * w;
        });
    }
    flatPlanes(d, mk);
}

void Exec::shadowRays(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    float src[3][kWidth], dst[3][kWidth], vis[kWidth];
    bool inf[kWidth];
    const bool isLight = m.kind == slo::ShaderKind::Light;
    if (in.op == Op::Trace) {
        // The colour along P + t R: the renderer shades the hits (recursively, up to
        // Option "trace" "maxdepth"); black beyond the depth, like other renderers.
        each(mk, [&](int i) { D(0, i) = D(1, i) = D(2, i) = 0; });
        if (!sv.tracer || sv.rayDepth >= sv.maxRayDepth || !mk.count) return flatPlanes(d, mk);
        const In P = this->in(a[1]), R = this->in(a[2]);
        const shading::ShadingBatch& b = *g.batch;
        std::vector<float> buf(size_t(mk.count) * 9);
        float *Ox = buf.data(), *Oy = Ox + mk.count, *Oz = Oy + mk.count, *Dx = Oz + mk.count, *Dy = Dx + mk.count,
              *Dz = Dy + mk.count, *rgb = Dz + mk.count;
        int k = 0;
        each(mk, [&](int i) {
            V3f o(P(0, i), P(1, i), P(2, i));
            V3f dir(R(0, i), R(1, i), R(2, i));
            dir = dir.length() > 0 ? dir.normalized() : V3f(0, 0, 1);
            const V3f ng = b.Ng.get(point(i));
            const float scale = 1e-4f * (1 + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
            o += (ng.dot(dir) >= 0 ? ng : -ng) * scale;
            Ox[k] = o.x, Oy[k] = o.y, Oz[k] = o.z, Dx[k] = dir.x, Dy[k] = dir.y, Dz[k] = dir.z;
            ++k;
        });
        sv.tracer->trace(size_t(mk.count), Ox, Oy, Oz, Dx, Dy, Dz, sv.rayDepth + 1, rgb);
        k = 0;
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) D(c, i) = rgb[size_t(k) * 3 + c];
            ++k;
        });
        return flatPlanes(d, mk);
    }
    if (in.op == Op::Transmission) {
        const In A0 = this->in(a[1]), B0 = this->in(a[2]);
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) src[c][i] = A0(c, i), dst[c][i] = B0(c, i);
            inf[i] = false;
        });
    } else {
        // shadow(name, P): from P toward the current light.
        const In P = this->in(a[2]);
        each(mk, [&](int i) {
            for (uint32_t c = 0; c < 3; ++c) src[c][i] = P(c, i);
            if (isLight) {
                inf[i] = f.solar[i];
                for (int c = 0; c < 3; ++c) dst[c][i] = f.from[c][i];
            } else {
                const int Ls = p.global[size_t(Global::L)];
                inf[i] = false;
                for (uint32_t c = 0; c < 3; ++c) dst[c][i] = P(c, i) + (Ls >= 0 ? this->in(uint32_t(Ls))(c, i) : 0.f);
            }
        });
    }
    const float* o[3] = {src[0], src[1], src[2]};
    const float* t[3] = {dst[0], dst[1], dst[2]};
    occlusion(mk, o, t, inf, true, vis);
    each(mk, [&](int i) {
        if (in.op == Op::Shadow) D(0, i) = 1 - vis[i];
        else D(0, i) = D(1, i) = D(2, i) = vis[i];
    });
    flatPlanes(d, mk);
}

void Exec::texture(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    const uint32_t dc = slot(d).comps;
    auto* ts = static_cast<OIIO::TextureSystem*>(sv.textureSystem);
    const std::string file = sv.resolveTexture ? sv.resolveTexture(sv, str(a[1])) : str(a[1]);
    OIIO::TextureOpt opt;
    opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
    const int firstPair = in.op == Op::Texture ? 4 : 3;
    float blur = 0, width = 1;
    for (int k = firstPair; k + 1 < in.nargs; k += 2) {
        const std::string& name = str(a[k]);
        if (m.symbols[a[k + 1]].type == Type::String) {
            if (name == "filter") continue;
            continue;
        }
        const float v = *ptr(a[k + 1]);
        if (name == "blur") blur = v;
        else if (name == "width") width = v;
        else if (name == "swidth") opt.swidth = v;
        else if (name == "twidth") opt.twidth = v;
        else if (name == "fill") opt.fill = v;
        else if (name == "firstchannel") opt.firstchannel = std::clamp(toInt(v), 0, 64);
    }
    opt.sblur = opt.tblur = blur;
    opt.swidth *= width, opt.twidth *= width;
    const OIIO::ustring name(file);
    bool failed = false;
    each(mk, [&](int i) {
        float res[4] = {0, 0, 0, 0};
        bool ok = false;
        if (ts && !file.empty()) {
            if (in.op == Op::Texture) {
                const In s0 = this->in(a[2], 0), s1 = this->in(a[2], 1), s2 = this->in(a[2], 2);
                const In t0 = this->in(a[3], 0), t1 = this->in(a[3], 1), t2 = this->in(a[3], 2);
                const float s = s0(0, i), t = t0(0, i);
                ok = ts->texture(name, opt, s, t, s1(0, i) - s, t1(0, i) - t, s2(0, i) - s, t2(0, i) - t, int(dc), res);
            } else {
                const In R = this->in(a[2]);
                const Imath::V3f dir(R(0, i), R(1, i), R(2, i)), zero(0, 0, 0);
                ok = ts->environment(name, opt, dir, zero, zero, int(dc), res);
            }
        }
        failed |= !ok;
        for (uint32_t c = 0; c < dc; ++c) D(c, i) = res[c];
    });
    if (failed && sv.warn) sv.warn("shader \"" + m.name + "\": cannot read texture \"" + str(a[1]) + "\"");
    flatPlanes(d, mk);
}

void Exec::message(const Instr& in, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const std::string& name = str(a[1]);
    const uint32_t dst = a[2];
    const slo::Symbol& ds = m.symbols[dst];
    Out found = out(a[0]);
    const Mask& fm = maskFor(a[0], mk);
    auto setFound = [&](bool v) { each(fm, [&](int i) { found(0, i) = v ? 1.f : 0.f; }); };
    // Uniform values: floats (or strings) into the destination.
    auto give = [&](const std::vector<float>& fl, const std::vector<std::string>* strs) {
        if (ds.type == Type::String) {
            if (!strs || strs->size() < size_t(ds.elements())) return setFound(false);
            for (int e = 0; e < ds.elements(); ++e) str(dst, uint32_t(e)) = (*strs)[size_t(e)];
            return setFound(true);
        }
        if (strs || fl.size() != size_t(ds.comps())) return setFound(false);
        Out o = out(dst);
        each(maskFor(dst, mk), [&](int i) {
            for (uint32_t c = 0; c < fl.size(); ++c) o(c, i) = fl[c];
        });
        setFound(true);
    };
    switch (in.op) {
        case Op::Attribute: {
            const scene::Attributes& at = sv.scene->attributes[g.attributes];
            if (name == "identifier:id" && ds.type == Type::Float && !ds.arrayLen && slot(dst).varying) {
                // Per point: the primitive's object number (1-based; named primitives share one).
                Out o = out(dst);
                each(maskFor(dst, mk), [&](int i) { o(0, i) = float(g.batch->objectId[point(i)]); });
                return setFound(true);
            }
            if (name == "identifier:name") {
                std::vector<std::string> s{at.identifier};
                return give({}, &s);
            }
            if (name == "Sides") return give({float(at.sides)}, nullptr);
            if (name == "ShadingRate" || name == "shadingrate") return give({at.shadingRate}, nullptr);
            if (name == "Color") return give({at.color.x, at.color.y, at.color.z}, nullptr);
            auto it = at.extra.find(name);
            if (it == at.extra.end()) return setFound(false);
            const rib::Param& prm = it->second;
            if (prm.isStringType()) return give({}, &prm.strings);
            std::vector<float> v = prm.floats;
            if (prm.isIntType()) v.assign(prm.ints.begin(), prm.ints.end());
            return give(v, nullptr);
        }
        case Op::Option: {
            const scene::Options& o = sv.scene->options;
            if (name == "Format") return give({float(o.xres), float(o.yres), o.pixelAspect}, nullptr);
            if (name == "FrameAspectRatio")
                return give({o.frameAspect > 0 ? o.frameAspect : float(o.xres) * o.pixelAspect / float(o.yres)}, nullptr);
            if (name == "CropWindow") return give({o.crop[0], o.crop[1], o.crop[2], o.crop[3]}, nullptr);
            if (name == "Frame") return give({float(o.frame)}, nullptr);
            if (name == "PixelSamples") return give({o.xsamples, o.ysamples}, nullptr);
            // Option "penink": the hatching shaders' level-of-detail settings, when the scene sets them.
            const scene::PeninkOptions& pk = o.penink;
            for (const auto& [key, value] : {std::pair<const char*, float>{"penink:autolod", pk.autoLod},
                                             {"penink:pixelspacing", pk.pixelSpacing},
                                             {"penink:minwidth", pk.minWidth},
                                             {"penink:maxwidth", pk.maxWidth},
                                             {"penink:maxcoverage", pk.maxCoverage}})
                if (name == key) return value >= 0 ? give({value}, nullptr) : setFound(false);
            return setFound(false);
        }
        case Op::RendererInfo: {
            if (name == "renderer") {
                std::vector<std::string> s{"inkray"};
                return give({}, &s);
            }
            if (name == "version") return give({0, 3, 0, 0}, nullptr);
            if (name == "versionstring") {
                std::vector<std::string> s{"0.3.0"};
                return give({}, &s);
            }
            return setFound(false);
        }
        case Op::LightSource: {
            if (f.currentLight < 0 || size_t(f.currentLight) >= f.lights.size()) return setFound(false);
            const LightResult& r = f.lights[size_t(f.currentLight)];
            auto it = r.outputs.find(name);
            if (it == r.outputs.end() || it->second.first != ds.comps() || ds.type == Type::String) return setFound(false);
            Out o = out(dst);
            each(mk, [&](int i) {
                for (int c = 0; c < it->second.first; ++c) o(uint32_t(c), i) = it->second.second[size_t(c) * kWidth + size_t(i)];
            });
            return setFound(true);
        }
        case Op::SurfaceParam: {
            if (!surfaceFrame) return setFound(false);
            const Program& sp = *surfaceFrame->prog;
            const int pi = sp.param(name);
            if (pi < 0) return setFound(false);
            const uint32_t ssym = sp.module.params[size_t(pi)].symbol;
            const slo::Symbol& s = sp.module.symbols[ssym];
            if (s.type == Type::String || s.comps() != ds.comps()) return setFound(false);
            const Program::Slot& sl = sp.slots[ssym];
            Out o = out(dst);
            each(mk, [&](int i) {
                for (uint32_t c = 0; c < sl.comps; ++c)
                    o(c, i) = sl.varying ? surfaceFrame->var[(size_t(sl.offset) + c) * kWidth + size_t(i)]
                                         : surfaceFrame->uni[sl.offset + c];
            });
            return setFound(true);
        }
        default: return setFound(false);
    }
}

// ---------------------------------------------------------------------------
// Runs

static void bindParams(Exec& x, const ShaderInstance& si, const Mask& mk) {
    const slo::Module& m = x.m;
    for (size_t pi = 0; pi < m.params.size(); ++pi) {
        const slo::Param& prm = m.params[pi];
        const ShaderInstance::Bound* b = nullptr;
        for (const auto& bb : si.bound)
            if (bb.param == int(pi)) b = &bb;
        const Group::PrimvarValue* pv = nullptr;
        for (const auto& v : x.g.primvars)
            if (v.param == int(pi)) pv = &v;
        const slo::Symbol& s = m.symbols[prm.symbol];
        if (pv && x.slot(prm.symbol).varying && uint32_t(pv->comps) == x.slot(prm.symbol).comps) {
            // Defaults first (for points whose mesh lacks the primvar), then the values.
            if (b) {
                const Program::Slot& sl = x.slot(prm.symbol);
                for (int pl = 0; pl < sl.planes; ++pl) {
                    Out o = x.out(prm.symbol, pl);
                    each(mk, [&](int i) {
                        for (uint32_t c = 0; c < sl.comps && c < b->floats.size(); ++c) o(c, i) = b->floats[c];
                    });
                }
            } else {
                x.run(prm.initBegin, prm.initEnd, mk);
            }
            const Program::Slot& sl = x.slot(prm.symbol);
            for (int pl = 0; pl < sl.planes; ++pl) {
                const float* src = pl == 0 ? pv->data : pl == 1 ? pv->dx : pv->dy;
                if (!src) src = pv->data;
                Out o = x.out(prm.symbol, pl);
                each(mk, [&](int i) {
                    const uint32_t bi = x.point(i);
                    if (pv->present && !pv->present[bi]) return;
                    for (uint32_t c = 0; c < sl.comps; ++c) o(c, i) = src[size_t(bi) * sl.comps + c];
                });
            }
            continue;
        }
        if (!b) {
            x.run(prm.initBegin, prm.initEnd, mk);
            continue;
        }
        if (s.type == Type::String) {
            for (int e = 0; e < s.elements() && size_t(e) < b->strings.size(); ++e) x.str(prm.symbol, uint32_t(e)) = b->strings[size_t(e)];
            continue;
        }
        const Program::Slot& sl = x.slot(prm.symbol);
        for (int pl = 0; pl < sl.planes; ++pl) {
            Out o = x.out(prm.symbol, pl);
            const Mask& mm = x.maskFor(prm.symbol, mk);
            each(mm, [&](int i) {
                for (uint32_t c = 0; c < sl.comps && c < b->floats.size(); ++c) o(c, i) = b->floats[c];
            });
        }
    }
}

void Machine::runSurface(const Services& sv, const ShaderInstance& shader, const Group& g) {
    steps_ = 0;
    sawNaN_ = false;
    depth_ = 0;
    const Program& p = *shader.program;
    Frame& f = push(p, g.n);
    f.lights.clear();
    surface_ = &f;
    Exec x(*this, sv, g, f, shader);
    Mask all;
    all.setAll(g.n);
    const shading::ShadingBatch& b = *g.batch;
    // Globals, with neighbour planes where the shader takes derivatives.
    auto setV3 = [&](Global gl, const shading::Vec3Array& src, const shading::Vec3Array* delta) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        for (int pl = 0; pl < sl.planes; ++pl) {
            Out o = x.out(uint32_t(s), pl);
            const float sign = pl == 0 ? 0.f : 1.f;
            const shading::Vec3Array* dd = pl == 1 ? &b.dPdx : &b.dPdy;
            for (int i = 0; i < g.n; ++i) {
                const uint32_t bi = g.points[i];
                o(0, i) = src.x[bi] + (delta ? sign * dd->x[bi] : 0.f);
                o(1, i) = src.y[bi] + (delta ? sign * dd->y[bi] : 0.f);
                o(2, i) = src.z[bi] + (delta ? sign * dd->z[bi] : 0.f);
            }
        }
    };
    setV3(Global::P, b.P, &b.dPdx);
    for (int i = 0; i < g.n; ++i) {
        const uint32_t bi = g.points[i];
        f.Psurf[0][i] = b.P.x[bi], f.Psurf[1][i] = b.P.y[bi], f.Psurf[2][i] = b.P.z[bi];
    }
    setV3(Global::I, b.I, &b.dPdx);
    setV3(Global::N, b.N, nullptr);
    setV3(Global::Ng, b.Ng, nullptr);
    setV3(Global::dPdu, b.dPdu, nullptr);
    setV3(Global::dPdv, b.dPdv, nullptr);
    setV3(Global::Cs, b.Cs, nullptr);
    setV3(Global::Os, b.Os, nullptr);
    // How u and v change across the pixel: dPdx and dPdy projected onto (dPdu, dPdv)
    // in the least-squares sense (for shaders that take derivatives).
    for (int i = 0; i < (p.hasDerivs ? g.n : 0); ++i) {
        const uint32_t bi = g.points[i];
        const V3f du = b.dPdu.get(bi), dv = b.dPdv.get(bi);
        const float uu = du.dot(du), uv = du.dot(dv), vv = dv.dot(dv);
        const float det = uu * vv - uv * uv;
        for (int k = 0; k < 2; ++k) {
            const V3f dp = k == 0 ? b.dPdx.get(bi) : b.dPdy.get(bi);
            float da = 0, dc = 0;
            if (det > 0) {
                const float pu = dp.dot(du), pv = dp.dot(dv);
                da = (pu * vv - pv * uv) / det, dc = (pv * uu - pu * uv) / det;
            }
            f.uvx[k][i] = da;      // du/dx, du/dy
            f.uvx[2 + k][i] = dc;  // dv/dx, dv/dy
        }
    }
    // u, v, s, t at the neighbouring pixels.
    auto setF = [&](Global gl, const std::vector<float>& src, int which) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        for (int pl = 0; pl < sl.planes; ++pl) {
            float* o = x.ptr(uint32_t(s), 0, pl);
            for (int i = 0; i < g.n; ++i) {
                const uint32_t bi = g.points[i];
                float v = src[bi];
                if (pl) v += f.uvx[(which == 0 ? 0 : 2) + (pl - 1)][i];
                o[i] = v;
            }
        }
    };
    setF(Global::u, b.u, 0);
    setF(Global::v, b.v, 1);
    setF(Global::s, b.s, 0);
    setF(Global::t, b.t, 1);
    auto setScalar = [&](Global gl, float v) {
        const int s = p.global[size_t(gl)];
        if (s < 0) return;
        const Program::Slot& sl = p.slots[size_t(s)];
        if (!sl.varying) {
            *x.ptr(uint32_t(s)) = v;
            return;
        }
        for (int pl = 0; pl < sl.planes; ++pl) std::fill_n(x.ptr(uint32_t(s), 0, pl), g.n, v);
    };
    setScalar(Global::ncomps, 3);
    setScalar(Global::time, 0);
    for (Global du : {Global::du, Global::dv}) {
        const int s = p.global[size_t(du)];
        if (s < 0) continue;
        float* o = x.ptr(uint32_t(s));
        for (int i = 0; i < g.n; ++i) {
            const uint32_t bi = g.points[i];
            const V3f d = du == Global::du ? b.dPdu.get(bi) : b.dPdv.get(bi);
            const float l = d.length();
            o[i] = l > 0 ? (b.dPdx.get(bi).length() + b.dPdy.get(bi).length()) * 0.5f / l : 0.f;
        }
    }
    if (p.global[size_t(Global::E)] >= 0) {
        float* e = x.ptr(uint32_t(p.global[size_t(Global::E)]));
        e[0] = sv.eye.x, e[1] = sv.eye.y, e[2] = sv.eye.z;
    }
    if (p.global[size_t(Global::Oi)] >= 0) {
        // Oi starts as Os (opaque unless the shader says otherwise).
        Out o = x.out(uint32_t(p.global[size_t(Global::Oi)]));
        for (int i = 0; i < g.n; ++i) {
            const uint32_t bi = g.points[i];
            o(0, i) = b.Os.x[bi], o(1, i) = b.Os.y[bi], o(2, i) = b.Os.z[bi];
        }
    }
    bindParams(x, shader, all);
    x.run(p.module.mainBegin, p.module.mainEnd, all);
    const int ci = p.global[size_t(Global::Ci)];
    if (ci >= 0)
        for (uint32_t c = 0; c < 3; ++c) {
            const float* v = x.ptr(uint32_t(ci), c);
            bool nan = false;
            for (int i = 0; i < g.n; ++i) nan |= v[i] != v[i];
            sawNaN_ |= nan;
        }
}

bool Machine::readGlobal(slo::Global gl, std::vector<float>& outv) const {
    const Frame& f = *surface_;
    const int s = f.prog->global[size_t(gl)];
    if (s < 0) return false;
    const Program::Slot& sl = f.prog->slots[size_t(s)];
    outv.resize(size_t(sl.comps) * size_t(f.n));
    for (uint32_t c = 0; c < sl.comps; ++c)
        for (int i = 0; i < f.n; ++i)
            outv[size_t(c) * size_t(f.n) + size_t(i)] =
                sl.varying ? f.var[(size_t(sl.offset) + c) * kWidth + size_t(i)] : f.uni[sl.offset + c];
    return true;
}

void Machine::readColor(slo::Global gl, float* out3) const {
    std::vector<float> v;
    if (!readGlobal(gl, v)) return;
    std::copy(v.begin(), v.end(), out3);
}

int Machine::readOutput(const std::string& name, std::vector<float>& outv) const {
    const Frame& f = *surface_;
    const int pi = f.prog->param(name);
    if (pi < 0) return 0;
    const uint32_t sym = f.prog->module.params[size_t(pi)].symbol;
    const Program::Slot& sl = f.prog->slots[sym];
    if (sl.isString) return 0;
    outv.resize(size_t(sl.comps) * size_t(f.n));
    for (int i = 0; i < f.n; ++i)
        for (uint32_t c = 0; c < sl.comps; ++c)
            outv[size_t(i) * sl.comps + c] = sl.varying ? f.var[(size_t(sl.offset) + c) * kWidth + size_t(i)] : f.uni[sl.offset + c];
    return int(sl.comps);
}

}  // namespace inkray::vm

// Colour opcodes: ctransform between the RSL colour spaces.
#include "shading/vm/exec.h"

namespace inkray::vm {

namespace {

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

}  // namespace

void Exec::colour(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    forPlanes(in, [&](int, const Out& D, const auto& A) {
        switch (op) {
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
            default: wrongHandler(in);
        }
    });
}

}  // namespace inkray::vm

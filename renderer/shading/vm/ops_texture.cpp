// Texture opcodes: texture() and environment(), through OpenImageIO's texture
// system (output/oiio_backend.h, opened on the first lookup).
#include "shading/vm/exec.h"

#include "output/oiio_backend.h"

namespace inkray::vm {

void Exec::texture(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    const uint32_t dc = slot(d).comps;
    // environment("raytrace", R), PRMan's and Pixie's convention: a traced ray.
    if (op == Op::Environment && str(a[1]) == "raytrace") {
        if (dc == 3) {
            traceColours(in, surfaceP(), this->in(a[2]), D, mk);
        } else {
            float rgb[3][kWidth];
            traceColours(in, surfaceP(), this->in(a[2]), Out{rgb[0], uint32_t(kWidth)}, mk);
            each(mk, [&](int i) { D(0, i) = rgb[0][i]; });  // a float lookup is the first channel
        }
        return flatPlanes(d, mk);
    }
    output::OiioBackend* ts = sv.textures ? sv.textures() : nullptr;
    const std::string file = sv.resolveTexture ? sv.resolveTexture(sv, str(a[1])) : str(a[1]);
    output::TextureQuery opt;
    const int firstPair = op == Op::Texture ? 4 : 3;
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
        else if (name == "firstchannel") opt.firstChannel = std::clamp(toInt(v), 0, 64);
    }
    opt.sblur = opt.tblur = blur;
    charge(in, uint64_t(mk.count));  // a filtered lookup: about an instruction over a run
    opt.swidth *= width, opt.twidth *= width;
    bool failed = false;
    each(mk, [&](int i) {
        float res[4] = {0, 0, 0, 0};
        bool ok = false;
        if (ts && !file.empty()) {
            if (op == Op::Texture) {
                const In s0 = this->in(a[2], 0), s1 = this->in(a[2], 1), s2 = this->in(a[2], 2);
                const In t0 = this->in(a[3], 0), t1 = this->in(a[3], 1), t2 = this->in(a[3], 2);
                const float s = s0(0, i), t = t0(0, i);
                ok = ts->texture(file, opt, s, t, s1(0, i) - s, t1(0, i) - t, s2(0, i) - s, t2(0, i) - t, int(dc), res);
            } else {
                const In R = this->in(a[2]);
                const float dir[3] = {R(0, i), R(1, i), R(2, i)};
                ok = ts->environment(file, opt, dir, int(dc), res);
            }
        }
        failed |= !ok;
        for (uint32_t c = 0; c < dc; ++c) D(c, i) = res[c];
    });
    // (A name the scene may not read has been reported by resolveTexture.)
    const bool refused = file.empty() && !str(a[1]).empty() && sv.resolveTexture;
    if (failed && !refused && sv.warn) sv.warn("shader \"" + m.name + "\": cannot read texture \"" + str(a[1]) + "\"");
    flatPlanes(d, mk);
}

}  // namespace inkray::vm

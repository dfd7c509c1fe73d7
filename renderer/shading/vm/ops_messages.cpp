// Strings, printf and message passing: concat, format, printf, attribute(),
// option(), rendererinfo(), lightsource() and surface().
#include <cstdio>
#include <mutex>

#include "regex_match.h"
#include "shading/vm/exec.h"

namespace inkray::vm {

namespace {

// Where printf goes when the caller gave no log of its own (tools and tests that
// run the VM directly).
PrintLog& processPrintLog() {
    static PrintLog log;
    return log;
}

}  // namespace

void Exec::strings(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    // Strings are capped: a concat() in a loop doubles its length each time.
    auto capped = [&](std::string&& s) {
        if (s.size() > kMaxString)
            stop(in, std::string(op == Op::Format ? "format()" : "concat()") + ": a string longer than " +
                         std::to_string(kMaxString) + " characters");
        charge(in, s.size() / 256);
        str(a[0]) = std::move(s);
    };
    if (op == Op::Format) {
        capped(format(in, 1, 0));
        return;
    }
    if (op == Op::Match) {
        bool found = false;
        std::string why;
        if (!slo::regexMatch(str(a[1]), str(a[2]), found, why, [&](uint64_t cost) { charge(in, cost); }))
            stop(in, "match(): " + why);
        const Out D = out(a[0]);
        each(maskFor(a[0], mk), [&](int i) { D(0, i) = found ? 1.f : 0.f; });
        flatPlanes(a[0], maskFor(a[0], mk));
        return;
    }
    size_t length = 0;
    for (int k = 1; k < in.nargs; ++k) length += str(a[k]).size();
    if (length > kMaxString) capped(std::string(kMaxString + 1, ' '));
    std::string s;
    s.reserve(length);
    for (int k = 1; k < in.nargs; ++k) s += str(a[k]);
    capped(std::move(s));
}

void Exec::print(Op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    // Uniform arguments print once per run, not once per point; a line
    // already printed is not printed again.
    bool uniformArgs = true;
    for (int k = 0; k < in.nargs; ++k) uniformArgs &= !slot(a[k]).varying;
    auto printLane = [&](int lane) {
        std::string s = format(in, 0, lane);
        PrintLog& log = sv.printLog ? *sv.printLog : processPrintLog();
        std::lock_guard<std::mutex> lock(log.mutex);
        if (log.budget <= 0) return;
        // Lines are remembered by hash: a shader printing long distinct lines
        // (up to kMaxString each) must not keep them all.
        const uint64_t h = std::hash<std::string>{}(s);
        if (log.printed.size() < 4096 && !log.printed.insert(h).second) return;
        std::fputs(s.c_str(), stdout);
        if (--log.budget == 0) std::fputs("[printf: further shader output suppressed]\n", stdout);
    };
    if (uniformArgs) {
        if (mk.count) printLane(mk.all ? 0 : int(mk.idx[0]));
    } else {
        each(mk, [&](int i) { printLane(i); });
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

void Exec::message(Op op, const Instr& in, uint32_t, const Mask& mk) {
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
    switch (op) {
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
                                             {"penink:maxcoverage", pk.maxCoverage},
                                             {"penink:filterscale", pk.filterScale}})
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

}  // namespace inkray::vm

// Lights and shading: native and shader lights, illuminance/illuminate/solar,
// ambient/diffuse/specular/phong, specularbrdf, and the ray opcodes (shadow,
// transmission, trace).
#include "shading/builtin_lights.h"
#include "shading/vm/exec.h"

namespace inkray::vm {

namespace {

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

void Exec::specularBrdf(Op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    for (int pl = 0; pl < planesOf(d); ++pl) {
        const Out D = out(d, pl);
        auto A = [&](int k) { return this->in(a[k], pl); };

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
    }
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
    charge(uint64_t(mk.count));  // a shadow ray: about an instruction over a run
    const shading::ShadingBatch& b = *g.batch;
    // In passes over the rays' columns: gathered per lane, the arithmetic in loops
    // that vectorize, the surface's shadow origin (a mesh lookup) only for the rays
    // that leave from the surface.
    const size_t n = size_t(mk.count);
    // (Buffers on the stack: a shadow ray through a see-through surface may shade it,
    // and its shader may cast shadow rays of its own. Separate arrays, so the
    // column loops vectorize.)
    alignas(64) float Ox[kWidth], Oy[kWidth], Oz[kWidth], Dx[kWidth], Dy[kWidth], Dz[kWidth], tn[kWidth], tf[kWidth],
        vis[kWidth];
    alignas(64) float Tx[kWidth], Ty[kWidth], Tz[kWidth], Gx[kWidth], Gy[kWidth], Gz[kWidth], Px[kWidth], Py[kWidth],
        Pz[kWidth];
    alignas(64) uint8_t inf[kWidth], atSurface[kWidth];
    {
        size_t k = 0;
        each(mk, [&](int i) {
            const uint32_t bi = point(i);
            Ox[k] = ox[0][i], Oy[k] = ox[1][i], Oz[k] = ox[2][i];
            Tx[k] = target[0][i], Ty[k] = target[1][i], Tz[k] = target[2][i];
            inf[k] = toInfinity[i];
            Gx[k] = b.Ng.x[bi], Gy[k] = b.Ng.y[bi], Gz[k] = b.Ng.z[bi];
            Px[k] = b.P.x[bi], Py[k] = b.P.y[bi], Pz[k] = b.P.z[bi];
            ++k;
        });
    }
    for (size_t k = 0; k < n; ++k) {
        Dx[k] = inf[k] ? Tx[k] : Tx[k] - Ox[k];
        Dy[k] = inf[k] ? Ty[k] : Ty[k] - Oy[k];
        Dz[k] = inf[k] ? Tz[k] : Tz[k] - Oz[k];
        const float ex = Ox[k] - Px[k], ey = Oy[k] - Py[k], ez = Oz[k] - Pz[k];
        const float pl = std::sqrt(Px[k] * Px[k] + Py[k] * Py[k] + Pz[k] * Pz[k]);
        atSurface[k] = fromSurface && std::sqrt(ex * ex + ey * ey + ez * ez) <= 1e-4f * (1 + pl);
    }
    if (fromSurface) {
        size_t k = 0;
        each(mk, [&](int i) {
            if (atSurface[k]) {
                const V3f o = b.shadowOrigin(point(i), V3f(Dx[k], Dy[k], Dz[k]));
                Ox[k] = o.x, Oy[k] = o.y, Oz[k] = o.z;
                if (!inf[k]) Dx[k] = Tx[k] - o.x, Dy[k] = Ty[k] - o.y, Dz[k] = Tz[k] - o.z;
            }
            ++k;
        });
    }
    // Imath measures a tiny vector more carefully than the square root of its
    // squared length: such rays (none in practice) are finished the scalar way.
    struct Tiny {
        size_t k;
        V3f o, d;
        float tf;
    };
    std::vector<Tiny> tiny;
    for (size_t k = 0; k < n; ++k) {
        const float l2 = Dx[k] * Dx[k] + Dy[k] * Dy[k] + Dz[k] * Dz[k];
        if (!(l2 > 0 && l2 < 2 * std::numeric_limits<float>::min())) continue;
        V3f o(Ox[k], Oy[k], Oz[k]);
        const V3f dir(Dx[k], Dy[k], Dz[k]), ng(Gx[k], Gy[k], Gz[k]);
        const float len = dir.length();
        const V3f dn = len > 0 ? dir / len : V3f(0, 0, 1);
        const float scale = 1e-4f * (1 + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
        o += (ng.dot(dn) >= 0 ? ng : -ng) * scale;
        tiny.push_back({k, o, dn, inf[k] ? INFINITY : len * (1 - 1e-4f)});
    }
    for (size_t k = 0; k < n; ++k) {
        const float len = std::sqrt(Dx[k] * Dx[k] + Dy[k] * Dy[k] + Dz[k] * Dz[k]);
        const bool some = len > 0;
        const float by = some ? len : 1.f;
        const float dx = some ? Dx[k] / by : 0.f, dy = some ? Dy[k] / by : 0.f, dz = some ? Dz[k] / by : 1.f;
        float big = std::fabs(Ox[k]);
        if (big < std::fabs(Oy[k])) big = std::fabs(Oy[k]);
        if (big < std::fabs(Oz[k])) big = std::fabs(Oz[k]);
        const float scale = 1e-4f * (1 + big);
        const bool front = Gx[k] * dx + Gy[k] * dy + Gz[k] * dz >= 0;
        const float gx = front ? Gx[k] : -Gx[k], gy = front ? Gy[k] : -Gy[k], gz = front ? Gz[k] : -Gz[k];
        Ox[k] = Ox[k] + gx * scale, Oy[k] = Oy[k] + gy * scale, Oz[k] = Oz[k] + gz * scale;
        tn[k] = 0;
        tf[k] = inf[k] ? INFINITY : len * (1 - 1e-4f);
        Dx[k] = dx, Dy[k] = dy, Dz[k] = dz;
    }
    for (const Tiny& t : tiny) {
        Ox[t.k] = t.o.x, Oy[t.k] = t.o.y, Oz[t.k] = t.o.z;
        Dx[t.k] = t.d.x, Dy[t.k] = t.d.y, Dz[t.k] = t.d.z;
        tf[t.k] = t.tf;
    }
    if (sv.tracer) sv.tracer->occluded(n, Ox, Oy, Oz, Dx, Dy, Dz, tn, tf, vis, sv.rayDepth);
    else std::fill_n(vis, n, 1.f);
    size_t k = 0;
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
    if (lp.global[size_t(Global::Ns)] >= 0) {
        // The lit point's normal: the surface shader's N as it is now (a bump may have
        // changed it), else the batch's.
        float ns[3][kWidth];
        const int Nsym = p.global[size_t(Global::N)];
        const In Nv = Nsym >= 0 ? this->in(uint32_t(Nsym)) : In{nullptr, 0, 0, 3};
        each(mk, [&](int i) {
            const V3f n = Nsym >= 0 ? V3f(Nv(0, i), Nv(1, i), Nv(2, i)) : g.batch->N.get(point(i));
            for (int c = 0; c < 3; ++c) ns[c][i] = n[c];
        });
        setGlobal(Global::Ns, ns);
    }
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

void Exec::illuminance(Op, const Instr& in, uint32_t pc, const Mask& mk) {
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

void Exec::lightBody(Op, const Instr& in, uint32_t pc, const Mask& mk) {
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

void Exec::lighting(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    each(mk, [&](int i) { D(0, i) = D(1, i) = D(2, i) = 0; });
    if (!g.lights) return flatPlanes(d, mk);
    for (uint32_t li : *g.lights) {
        const LightInstance& L = sv.lights[li];
        const bool ambient = L.shader ? L.shader->program->ambientLight : L.desc->type == scene::LightType::Ambient;
        if ((op == Op::Ambient) != ambient) continue;
        LightResult& r = light(li, surfaceP(), mk);
        if (op == Op::Ambient) {
            each(mk, [&](int i) {
                for (uint32_t c = 0; c < 3; ++c) D(c, i) += r.Cl[c][i];
            });
            continue;
        }
        const In N = this->in(a[1]);
        const In V = op == Op::Diffuse ? N : this->in(a[2]);
        const In R = op == Op::Diffuse ? N : this->in(a[3]);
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
            if (op == Op::Diffuse) {
                w = nl;
            } else if (op == Op::Specular) {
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

// The colour along P + t R for the lanes of `mk`, into D's three components: the
// renderer shades the hits (recursively, up to Option "trace" "maxdepth"); black
// beyond the depth, like other renderers. trace(), and environment("raytrace", R).
void Exec::traceColours(const Instr& in, const In& P, const In& R, Out D, const Mask& mk) {
    each(mk, [&](int i) { D(0, i) = D(1, i) = D(2, i) = 0; });
    if (!sv.tracer || sv.rayDepth >= sv.maxRayDepth || !mk.count) return;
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
    charge(in, 8 * uint64_t(mk.count));  // a ray and the shading of its hit
    sv.tracer->trace(size_t(mk.count), Ox, Oy, Oz, Dx, Dy, Dz, nullptr, sv.rayDepth + 1, rgb, nullptr);
    k = 0;
    each(mk, [&](int i) {
        for (uint32_t c = 0; c < 3; ++c) D(c, i) = rgb[size_t(k) * 3 + c];
        ++k;
    });
}

void Exec::rays(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    Out D = out(d);
    float src[3][kWidth], dst[3][kWidth], vis[kWidth];
    bool inf[kWidth];
    const bool isLight = m.kind == slo::ShaderKind::Light;
    if (op == Op::Trace) {
        traceColours(in, this->in(a[1]), this->in(a[2]), D, mk);
        return flatPlanes(d, mk);
    }
    if (op == Op::Transmission) {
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
        if (op == Op::Shadow) D(0, i) = 1 - vis[i];
        else D(0, i) = D(1, i) = D(2, i) = vis[i];
    });
    flatPlanes(d, mk);
}

}  // namespace inkray::vm

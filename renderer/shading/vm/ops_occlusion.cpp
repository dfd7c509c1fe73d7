// Hemisphere-sampling opcodes: occlusion() and indirectdiffuse(), ray traced
// through the renderer's tracer in one batch of rays per run (all lanes, all
// samples), so Embree sees full packets.
//
// Sample directions come from a (0,2)-sequence (the first two Sobol dimensions)
// scrambled per point with a hash of the point's sample key and the call: every
// power-of-two prefix is stratified in both dimensions, and the result depends
// only on (seed, frame, pixel, sample), never on threads or tiles.
#include "shading/vm/exec.h"

#include "output/oiio_backend.h"
#include "shading/vm/noise.h"

namespace inkray::vm {
namespace {

constexpr int kDefaultSamples = 16;
constexpr int kMaxSamples = 4096;

uint32_t reverseBits(uint32_t x) {
    x = (x << 16) | (x >> 16);
    x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
    x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
    x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
    x = ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
    return x;
}

// Sobol's second dimension: the generator matrix is Pascal's triangle mod 2.
uint32_t sobolSecond(uint32_t i) {
    uint32_t r = 0;
    for (uint32_t v = 1u << 31; i; i >>= 1, v ^= v >> 1)
        if (i & 1) r ^= v;
    return r;
}

float unitFloat(uint32_t bits) { return (float(bits >> 8) + 0.5f) * (1.f / 16777216.f); }

// An orthonormal basis about unit n (Duff et al., "Building an Orthonormal Basis,
// Revisited", JCGT 2017).
void basisAbout(const V3f& n, V3f& t, V3f& b) {
    const float sign = std::copysign(1.f, n.z);
    const float a = -1.f / (sign + n.z);
    const float c = n.x * n.y * a;
    t = V3f(1 + sign * n.x * n.x * a, sign * c, -sign * n.x);
    b = V3f(c, sign + n.y * n.y * a, -n.y);
}

// Point j of a point's scrambled (0,2)-sequence in the cone about n (with t, b its
// basis) whose half-angle has this sine and cosine: uniform in solid angle, or
// cosine-weighted. Not normalized (unit up to rounding).
V3f coneDirection(uint32_t j, const uint32_t scramble[2], float sinMax, float cosMax, bool uniform, const V3f& t,
                  const V3f& b, const V3f& n) {
    const float u1 = unitFloat(reverseBits(j) ^ scramble[0]);
    const float u2 = unitFloat(sobolSecond(j) ^ scramble[1]);
    float sinT, cosT;
    if (uniform) {
        cosT = 1 - u1 * (1 - cosMax);
        sinT = std::sqrt(std::max(0.f, 1 - cosT * cosT));
    } else {
        sinT = std::sqrt(u1) * sinMax;
        cosT = std::sqrt(std::max(0.f, 1 - sinT * sinT));
    }
    const float phi = float(2 * M_PI) * u2;
    return t * (sinT * std::cos(phi)) + b * (sinT * std::sin(phi)) + n * cosT;
}

struct HemisphereParams {
    float maxDist = INFINITY;
    float coneAngle = float(M_PI / 2);
    float bias = 0;
    int sides = shading::Tracer::kFrontSide | shading::Tracer::kBackSide;
    bool adaptive = true;
    int minSamples = 0;  // 0: a quarter of the samples, at least 4
    int samples = 0;     // a "samples" pair overrides the positional count
    bool uniform = false;
    std::string environment;
};

}  // namespace

void Exec::hemisphere(Op op, const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Out D = out(d);
    const uint32_t dc = slot(d).comps;
    each(mk, [&](int i) {
        for (uint32_t c = 0; c < dc; ++c) D(c, i) = 0;
    });
    const char* fn = op == Op::Occlusion ? "occlusion()" : "indirectdiffuse()";
    HemisphereParams hp;
    for (int k = 4; k + 1 < in.nargs; k += 2) {
        const std::string& name = str(a[k]);
        if (m.symbols[a[k + 1]].type == Type::String) {
            const std::string& v = str(a[k + 1]);
            if (name == "hitsides") {
                if (v == "front") hp.sides = shading::Tracer::kFrontSide;
                else if (v == "back") hp.sides = shading::Tracer::kBackSide;
                else if (v == "both") hp.sides = shading::Tracer::kFrontSide | shading::Tracer::kBackSide;
                else stop(in, std::string(fn) + ": \"hitsides\" is \"front\", \"back\" or \"both\", not \"" + v + "\"");
            } else if (name == "distribution") {
                if (v == "cosine") hp.uniform = false;
                else if (v == "uniform") hp.uniform = true;
                else stop(in, std::string(fn) + ": \"distribution\" is \"cosine\" or \"uniform\", not \"" + v + "\"");
            } else if (name == "environmentmap") {
                hp.environment = v;
            }
            continue;
        }
        const float v = *ptr(a[k + 1]);
        if (!std::isfinite(v) && !(name == "maxdist" && v > 0)) continue;
        if (name == "maxdist") hp.maxDist = v > 0 ? v : INFINITY;
        else if (name == "coneangle") hp.coneAngle = std::clamp(v, 1e-4f, float(M_PI / 2));
        else if (name == "bias") hp.bias = std::max(0.f, v);
        else if (name == "adaptive") hp.adaptive = v != 0;
        else if (name == "minsamples") hp.minSamples = std::clamp(toInt(v), 1, kMaxSamples);
        else if (name == "samples") hp.samples = std::clamp(toInt(v), 1, kMaxSamples);
    }
    // Rays that shade what they hit stop at the trace depth, as trace() does.
    if (!sv.tracer || !mk.count) return flatPlanes(d, mk);
    if (op == Op::IndirectDiffuse && sv.rayDepth >= sv.maxRayDepth) return flatPlanes(d, mk);

    const shading::ShadingBatch& b = *g.batch;
    const In P = this->in(a[1]), N = this->in(a[2]), count = this->in(a[3]);
    // Per lane: the origin (off the surface), the basis, the sample count and the scramble.
    struct Lane {
        V3f o, n, t, bt;
        int samples;
        uint32_t scramble[2];
    };
    std::vector<Lane> lanes(size_t(mk.count));
    const float sinMax = std::sin(hp.coneAngle), cosMax = std::cos(hp.coneAngle);
    int k = 0;
    each(mk, [&](int i) {
        Lane& L = lanes[size_t(k++)];
        V3f o(P(0, i), P(1, i), P(2, i));
        V3f n(N(0, i), N(1, i), N(2, i));
        n = n.length() > 0 ? n.normalized() : V3f(0, 0, 1);
        const uint32_t bi = point(i);
        const V3f Pb = b.P.get(bi);
        // From the surface point: onto the smooth surface the vertex normals describe,
        // so rays near the horizon do not hit the neighbouring facets.
        if ((o - Pb).length() <= 1e-4f * (1 + Pb.length())) o = b.shadowOrigin(bi, n);
        const float eps = 1e-4f * (1 + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
        const V3f ng = b.Ng.get(bi);
        L.o = o + (ng.dot(n) >= 0 ? ng : -ng) * eps;
        L.n = n;
        basisAbout(n, L.t, L.bt);
        const float c = hp.samples ? float(hp.samples) : count(0, i);
        L.samples = c >= 1 ? std::min(kMaxSamples, toInt(c)) : kDefaultSamples;
        const uint32_t key = g.sampleKeys ? g.sampleKeys[bi] : bi;
        for (uint32_t j = 0; j < 2; ++j)
            L.scramble[j] = noise::hash(key, pc, j, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x3c6ef372u);
    });

    // Two rounds when adaptive: a first power-of-two prefix for every lane, then the
    // rest only where the first rays disagreed (some hit, some escaped).
    std::vector<int> first(lanes.size());
    for (size_t l = 0; l < lanes.size(); ++l) {
        const int s = lanes[l].samples;
        int f = s;
        if (hp.adaptive && s >= 8) {
            const int want = hp.minSamples ? hp.minSamples : std::max(4, s / 4);
            f = 1;
            while (f < want) f <<= 1;
            f = std::min(f, s);
        }
        first[l] = f;
    }
    std::vector<float> hitsSeen(lanes.size(), 0), taken(lanes.size(), 0);
    std::vector<V3f> colour(op == Op::IndirectDiffuse ? lanes.size() : 0, V3f(0, 0, 0));
    std::vector<uint8_t> agreed(lanes.size(), 1);
    std::vector<float> soa, tnear, tfar, vis, rgb, alpha;
    std::vector<uint32_t> owner;
    output::OiioBackend* ts = nullptr;
    const std::string envFile =
        hp.environment.empty() ? std::string() : sv.resolveTexture ? sv.resolveTexture(sv, hp.environment) : hp.environment;
    if (!envFile.empty() && sv.textures) ts = sv.textures();
    const V3f bg = sv.scene ? sv.scene->options.background : V3f(0, 0, 0);
    bool envFailed = false;
    for (int round = 0; round < 2; ++round) {
        // The round's rays, straight into the tracer's structure of arrays.
        size_t nr = 0;
        for (size_t l = 0; l < lanes.size(); ++l) {
            const int from = round == 0 ? 0 : first[l], to = round == 0 ? first[l] : (agreed[l] ? first[l] : lanes[l].samples);
            nr += size_t(std::max(0, to - from));
        }
        if (!nr) continue;
        soa.resize(nr * 6);
        owner.resize(nr);
        float *Ox = soa.data(), *Oy = Ox + nr, *Oz = Oy + nr, *Dx = Oz + nr, *Dy = Dx + nr, *Dz = Dy + nr;
        size_t r = 0;
        for (size_t l = 0; l < lanes.size(); ++l) {
            const Lane& L = lanes[l];
            const int from = round == 0 ? 0 : first[l], to = round == 0 ? first[l] : (agreed[l] ? first[l] : L.samples);
            for (int j = from; j < to; ++j, ++r) {
                const V3f dir = coneDirection(uint32_t(j), L.scramble, sinMax, cosMax, hp.uniform, L.t, L.bt, L.n);
                Ox[r] = L.o.x, Oy[r] = L.o.y, Oz[r] = L.o.z, Dx[r] = dir.x, Dy[r] = dir.y, Dz[r] = dir.z;
                owner[r] = uint32_t(l);
            }
        }
        tnear.assign(nr, hp.bias);
        tfar.assign(nr, hp.maxDist);
        if (op == Op::Occlusion) {
            vis.resize(nr);
            sv.tracer->occludedSides(nr, Ox, Oy, Oz, Dx, Dy, Dz, tnear.data(), tfar.data(), hp.sides, vis.data());
            for (size_t r = 0; r < nr; ++r) hitsSeen[owner[r]] += 1 - vis[r], taken[owner[r]] += 1;
        } else {
            // The bias moves the origins along the rays (trace() has no tnear).
            std::vector<float> moved(soa);
            for (size_t r = 0; r < nr; ++r)
                for (size_t c = 0; c < 3; ++c) moved[c * nr + r] += soa[(3 + c) * nr + r] * hp.bias;
            rgb.resize(3 * nr);
            alpha.resize(nr);
            sv.tracer->trace(nr, moved.data(), moved.data() + nr, moved.data() + 2 * nr, Dx, Dy, Dz, tfar.data(),
                             sv.rayDepth + 1, rgb.data(), alpha.data());
            for (size_t r = 0; r < nr; ++r) {
                // Where a ray escapes it sees the environment map, or black: not the
                // render's background colour.
                V3f c(rgb[3 * r], rgb[3 * r + 1], rgb[3 * r + 2]);
                const float miss = 1 - alpha[r];
                if (miss > 0) {
                    V3f env(0, 0, 0);
                    if (ts) {
                        float res[3] = {0, 0, 0};
                        const float dir[3] = {Dx[r], Dy[r], Dz[r]};
                        output::TextureQuery q;
                        if (ts->environment(envFile, q, dir, 3, res)) env = V3f(res[0], res[1], res[2]);
                        else envFailed = true;
                    } else if (!envFile.empty()) {
                        envFailed = true;
                    }
                    c += (env - bg) * miss;
                }
                colour[owner[r]] += c;
                hitsSeen[owner[r]] += alpha[r];
                taken[owner[r]] += 1;
            }
        }
        // Occlusion is settled where the first rays all hit or all escaped; indirect
        // light only where they all escaped into black.
        if (round == 0)
            for (size_t l = 0; l < lanes.size(); ++l)
                agreed[l] = op == Op::Occlusion ? hitsSeen[l] == 0 || hitsSeen[l] == taken[l]
                                                : hitsSeen[l] == 0 && envFile.empty();
    }
    if (envFailed && sv.warn)
        sv.warn("shader \"" + m.name + "\": cannot read environment map \"" + hp.environment + "\"");
    k = 0;
    each(mk, [&](int i) {
        const size_t l = size_t(k++);
        const float w = taken[l] > 0 ? 1.f / taken[l] : 0.f;
        if (op == Op::Occlusion) {
            D(0, i) = hitsSeen[l] * w;
        } else {
            for (uint32_t c = 0; c < 3; ++c) D(c, i) = colour[l][int(c)] * w;
        }
    });
    flatPlanes(d, mk);
}

// gather(category, P, dir, angle, samples, ...): the parser makes it a loop over the
// sample numbers; each Gather traces lane i's ray number e, the (0,2)-sequence
// point e of the lane's scrambled sequence mapped into the cone (cosine-weighted
// by default, as PRMan's), so the rays of one point are stratified over the loop.
void Exec::gather(Op op, const Instr& in, uint32_t pc, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    if (!gatherRays) gatherRays = std::make_unique<GatherRays>();
    GatherRays& G = *gatherRays;
    if (op == Op::GatherOutput) {
        const std::string& name = str(a[0]);
        const uint32_t d = a[1];
        const Out D = out(d);
        const uint32_t dc = slot(d).comps;
        const float(*src)[kWidth] = name == "surface:Ci"      ? G.Ci
                                    : name == "surface:Oi"    ? G.Oi
                                    : name == "ray:direction" ? G.dir
                                    : name == "ray:origin"    ? G.origin
                                    : name == "primitive:P"   ? G.P
                                                              : G.Ng;  // primitive:N, primitive:Ng
        each(mk, [&](int i) {
            if (!G.hit[i]) return;
            if (name == "ray:length") {
                D(0, i) = G.length[i];
                return;
            }
            for (uint32_t c = 0; c < dc; ++c) D(c, i) = src[dc == 1 ? 0 : c][i];
        });
        return flatPlanes(d, mk);
    }
    const uint32_t d = a[0];
    const Out D = out(d);
    const bool traced = str(a[1]) == "illuminance";
    const In P = this->in(a[2]), axis = this->in(a[3]), angle = this->in(a[4]), index = this->in(a[5]);
    const bool shade = *ptr(a[6]) != 0;
    float maxDist = INFINITY, bias = 0;
    bool uniform = false;
    for (int k = 7; k + 1 < in.nargs; k += 2) {
        const std::string& name = str(a[k]);
        if (m.symbols[a[k + 1]].type == Type::String) {
            const std::string& v = str(a[k + 1]);
            if (name == "distribution") {
                if (v == "cosine") uniform = false;
                else if (v == "uniform") uniform = true;
                else stop(in, "gather(): \"distribution\" is \"cosine\" or \"uniform\", not \"" + v + "\"");
            }
            continue;
        }
        const float v = *ptr(a[k + 1]);
        if (name == "maxdist" && v > 0) maxDist = v;
        else if (name == "bias" && std::isfinite(v)) bias = std::max(0.f, v);
    }
    const shading::ShadingBatch& b = *g.batch;
    const size_t n = size_t(mk.count);
    std::vector<float> soa(n * 6), tfar(n, maxDist), t(n, INFINITY), ng(3 * n, 0.f), rgb, alpha;
    float *Ox = soa.data(), *Oy = Ox + n, *Oz = Oy + n, *Dx = Oz + n, *Dy = Dx + n, *Dz = Dy + n;
    int r = 0;
    each(mk, [&](int i) {
        V3f o(P(0, i), P(1, i), P(2, i));
        V3f n0(axis(0, i), axis(1, i), axis(2, i));
        n0 = n0.length() > 0 ? n0.normalized() : V3f(0, 0, 1);
        V3f tx, ty;
        basisAbout(n0, tx, ty);
        const uint32_t bi = point(i);
        const uint32_t key = g.sampleKeys ? g.sampleKeys[bi] : bi;
        const uint32_t j = uint32_t(std::clamp(toInt(index(0, i)), 0, 1 << 24));
        const uint32_t scramble[2] = {noise::hash(key, pc, 0, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x3c6ef372u),
                                      noise::hash(key, pc, 1, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x3c6ef372u)};
        const float half = std::clamp(angle(0, i), 0.f, float(M_PI / 2));
        const V3f dir = coneDirection(j, scramble, std::sin(half), std::cos(half), uniform, tx, ty, n0).normalized();
        // Off the surface, to the side the ray leaves by, then the bias along it.
        const V3f gn = b.Ng.get(bi);
        const float eps = 1e-4f * (1 + std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)}));
        o += (gn.dot(dir) >= 0 ? gn : -gn) * eps + dir * bias;
        Ox[r] = o.x, Oy[r] = o.y, Oz[r] = o.z, Dx[r] = dir.x, Dy[r] = dir.y, Dz[r] = dir.z;
        ++r;
    });
    if (traced && sv.tracer && n) {
        charge(in, uint64_t(n));
        sv.tracer->firstHits(n, Ox, Oy, Oz, Dx, Dy, Dz, tfar.data(), t.data(), ng.data());
        if (shade && sv.rayDepth < sv.maxRayDepth) {
            charge(in, 8 * uint64_t(n));
            rgb.assign(3 * n, 0.f);
            alpha.assign(n, 0.f);
            sv.tracer->trace(n, Ox, Oy, Oz, Dx, Dy, Dz, tfar.data(), sv.rayDepth + 1, rgb.data(), alpha.data());
        }
    }
    r = 0;
    each(mk, [&](int i) {
        const size_t k = size_t(r++);
        const bool hit = traced ? std::isfinite(t[k]) : true;
        G.hit[i] = hit;
        D(0, i) = hit ? 1.f : 0.f;
        G.length[i] = t[k];
        const float o[3] = {Ox[k], Oy[k], Oz[k]}, dv[3] = {Dx[k], Dy[k], Dz[k]};
        for (int c = 0; c < 3; ++c) {
            G.origin[c][i] = o[c], G.dir[c][i] = dv[c];
            G.P[c][i] = hit && traced ? o[c] + dv[c] * t[k] : 0.f;
            G.Ng[c][i] = ng[3 * k + size_t(c)];
            G.Ci[c][i] = rgb.empty() ? 0.f : rgb[3 * k + size_t(c)];
            G.Oi[c][i] = alpha.empty() ? 0.f : alpha[k];
        }
    });
    flatPlanes(d, mk);
}

}  // namespace inkray::vm

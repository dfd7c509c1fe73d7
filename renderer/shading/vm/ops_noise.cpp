// Noise opcodes: Perlin noise (plain and periodic), cell noise, random numbers
// from (seed, frame, pixel, sample), and splines.
#include "shading/vm/exec.h"
#include "shading/vm/noise.h"
#include "shading/vm/noise_batch.h"
#include "spline_basis.h"

namespace inkray::vm {

void Exec::noise(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    // A gradient noise is some twenty operations a point and component.
    charge(in, uint64_t(mm.count) * slot(d).comps * uint64_t(planesOf(d)) / 8);
    forPlanes(in, [&](int pl, const Out& D, const auto& A) {
        switch (op) {
            case Op::Noise:
            case Op::PNoise:
            case Op::CellNoise: {
                const int inputs = op == Op::PNoise ? (in.nargs - 1) / 2 : in.nargs - 1;
                const In x = A(1);
                const uint32_t xc = slot(a[1]).comps;
                const In y = inputs > 1 ? A(2) : x;
                const In px = op == Op::PNoise ? A(1 + inputs) : x;
                const In py = op == Op::PNoise && inputs > 1 ? A(2 + inputs) : x;
                const bool periodic = op == Op::PNoise;
                const uint32_t dc = slot(d).comps;
                // A dense vector noise of a point: its three components in one pass.
                if (op == Op::Noise && dc == 3 && xc == 3 && inputs == 1 && mm.all && slot(d).varying &&
                    slot(a[1]).varying && d != a[1]) {
                    const uint32_t seeds[3] = {0u, 0x51ed27u, 2u * 0x51ed27u};
                    noise::batch3x3(mm.n, x.p, x.p + kWidth, x.p + 2 * kWidth, seeds, ptr(d, 0, pl), ptr(d, 1, pl),
                                    ptr(d, 2, pl));
                    break;
                }
                for (uint32_t c = 0; c < dc; ++c) {
                    const uint32_t seed = c * 0x51ed27u;
                    if (op == Op::CellNoise) {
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
            default: wrongHandler(in);
        }
    });
}

void Exec::random(Op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    const Out D = out(d);

    const uint32_t call = f.randomCounter++;
    const uint32_t dc = slot(d).comps;
    if (!slot(d).varying) {
        // Uniform (assigned to a uniform variable): one value per attribute block, the
        // rate at which a run's uniform values are shared, whatever tile or thread
        // shades it.
        const uint32_t block = g.batch ? g.batch->attributes[point(0)] : 0;
        for (uint32_t c = 0; c < dc; ++c)
            D(c, 0) = noise::cell(noise::hash(block, call, c, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x6a09e667u));
        return;
    }
    each(mm, [&](int i) {
        const uint32_t key = g.sampleKeys ? g.sampleKeys[point(i)] : point(i);
        for (uint32_t c = 0; c < dc; ++c)
            D(c, i) = noise::cell(noise::hash(key, call, c, uint32_t(sv.frame), uint32_t(sv.seed) ^ 0x2545f491u));
    });
    flatPlanes(d, mm);
}

void Exec::spline(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    forPlanes(in, [&](int pl, const Out& D, const auto& A) {
        switch (op) {
            case Op::Spline: {
                const uint32_t dc = slot(d).comps;
                const auto basis = slo::SplineBasis(std::clamp(toInt(*ptr(a[1])), 0, int(slo::SplineBasis::Count) - 1));
                const slo::SplineBasisInfo& B = slo::splineBasisInfo(basis);
                const In t = A(2);
                const bool arrayForm = in.nargs == 4 && m.symbols[a[3]].arrayLen;
                const int nv = arrayForm ? m.symbols[a[3]].elements() : in.nargs - 3;
                // (The compiler and the verifier make nv >= 4; a short array still
                // stays inside the values.)
                const int segs = nv >= 4 ? slo::splineSegments(basis, nv) : 1;
                each(mm, [&](int i) {
                    auto value = [&](int k, uint32_t c) {
                        k = std::min(k, nv - 1);
                        if (arrayForm) return this->in(a[3], pl)(uint32_t(k) * dc + c, i);
                        return this->in(a[3 + k], pl)(c, i);
                    };
                    const float x = std::clamp(t(0, i), 0.f, 1.f) * float(segs);
                    const int s = std::min(toInt(x), segs - 1);
                    const float u = x - float(s);
                    const float w[4] = {u * u * u, u * u, u, 1};
                    float weight[4];
                    for (int k = 0; k < 4; ++k)
                        weight[k] = w[0] * B.m[0][k] + w[1] * B.m[1][k] + w[2] * B.m[2][k] + w[3] * B.m[3][k];
                    const int first = s * B.step;
                    for (uint32_t c = 0; c < dc; ++c) {
                        float v = 0;
                        for (int k = 0; k < 4; ++k) v += weight[k] * value(first + k, c);
                        D(c, i) = v;
                    }
                });
                break;
            }
            default: wrongHandler(in);
        }
    });
}

}  // namespace inkray::vm

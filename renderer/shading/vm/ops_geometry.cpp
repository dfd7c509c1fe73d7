// Geometric opcodes: dot and cross products, lengths, normalization, face
// forwarding, reflection and refraction, Fresnel terms, camera depth and the
// derivatives (finite differences over one pixel).
#include "shading/vm/exec.h"

namespace inkray::vm {

void Exec::geometry(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    if (op == Op::Fresnel) {
        // Four results; plane 0 only.
        const In ii = this->in(a[4]), n = this->in(a[5]), e = this->in(a[6]);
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
        for (int k = 0; k < 4; ++k) flatPlanes(a[k], mm);
        return;
    }
    for (int pl = 0; pl < planesOf(d); ++pl) {
        switch (op) {
            case Op::Dot:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    D(0, i) = A(1, 0, i) * A(2, 0, i) + A(1, 1, i) * A(2, 1, i) + A(1, 2, i) * A(2, 2, i);
                });
                break;
            case Op::Cross:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float x0 = A(1, 0, i), x1 = A(1, 1, i), x2 = A(1, 2, i);
                    const float y0 = A(2, 0, i), y1 = A(2, 1, i), y2 = A(2, 2, i);
                    D(0, i) = x1 * y2 - x2 * y1, D(1, i) = x2 * y0 - x0 * y2, D(2, i) = x0 * y1 - x1 * y0;
                });
                break;
            case Op::Length:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float x0 = A(1, 0, i), x1 = A(1, 1, i), x2 = A(1, 2, i);
                    D(0, i) = std::sqrt(x0 * x0 + x1 * x1 + x2 * x2);
                });
                break;
            case Op::Normalize:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float x0 = A(1, 0, i), x1 = A(1, 1, i), x2 = A(1, 2, i);
                    const float l = std::sqrt(x0 * x0 + x1 * x1 + x2 * x2);
                    const float s = l > 0 ? 1 / l : 0;
                    D(0, i) = x0 * s, D(1, i) = x1 * s, D(2, i) = x2 * s;
                });
                break;
            case Op::Distance:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float d0 = A(1, 0, i) - A(2, 0, i), d1 = A(1, 1, i) - A(2, 1, i), d2 = A(1, 2, i) - A(2, 2, i);
                    D(0, i) = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
                });
                break;
            case Op::Faceforward:
                // N flipped to face -I: sign(-I.Nref) * N
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float s = -(A(2, 0, i) * A(3, 0, i) + A(2, 1, i) * A(3, 1, i) + A(2, 2, i) * A(3, 2, i)) < 0 ? -1.f : 1.f;
                    const float n0 = A(1, 0, i), n1 = A(1, 1, i), n2 = A(1, 2, i);
                    D(0, i) = n0 * s, D(1, i) = n1 * s, D(2, i) = n2 * s;
                });
                break;
            case Op::Reflect:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float I0 = A(1, 0, i), I1 = A(1, 1, i), I2 = A(1, 2, i);
                    const float N0 = A(2, 0, i), N1 = A(2, 1, i), N2 = A(2, 2, i);
                    const float k = 2 * (I0 * N0 + I1 * N1 + I2 * N2);
                    D(0, i) = I0 - k * N0, D(1, i) = I1 - k * N1, D(2, i) = I2 - k * N2;
                });
                break;
            case Op::Refract:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    const float I[3] = {A(1, 0, i), A(1, 1, i), A(1, 2, i)}, N[3] = {A(2, 0, i), A(2, 1, i), A(2, 2, i)};
                    const float eta = A(3, 0, i), c = dot3(I, N);
                    const float k = 1 - eta * eta * (1 - c * c);
                    for (uint32_t q = 0; q < 3; ++q) D(q, i) = k < 0 ? 0.f : eta * I[q] - (eta * c + std::sqrt(k)) * N[q];
                });
                break;
            default: wrongHandler(in);
        }
    }
}

void Exec::depth(Op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    const Out D = out(d);

    const In P = this->in(a[1]);
    const M44d& w2c = sv.worldToCamera;
    const float nearC = sv.nearClip, farC = std::min(sv.farClip, 1e30f);
    each(mm, [&](int i) {
        const V3f pc = xformPoint(w2c, V3f(P(0, i), P(1, i), P(2, i)));
        D(0, i) = (pc.z - nearC) / (farC - nearC);
    });
    flatPlanes(d, mm);
}

void Exec::derivative(Op op, const Instr& in, uint32_t, const Mask& mk) {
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
    switch (op) {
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
                for (uint32_t c = 0; c < n; ++c) D(c, i) = op == Op::Du ? du[c] : dv[c];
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
        default: wrongHandler(in);
    }
    flatPlanes(d, mm);
}

}  // namespace inkray::vm

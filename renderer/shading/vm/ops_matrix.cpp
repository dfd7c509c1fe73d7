// Components, arrays and matrices: comp/setcomp, array elements, matrix entries,
// matrix construction and arithmetic, coordinate-system matrices and transforms.
#include "shading/vm/exec.h"

namespace inkray::vm {

namespace {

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

}  // namespace


void Exec::components(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    forPlanes(in, [&](int pl, const Out& D, const auto& A) {
        switch (op) {
            case Op::Comp: {
                const In x = A(1), k = A(2);
                each(mm, [&](int i) { D(0, i) = x(uint32_t(slo::scalar::clampedIndex(k(0, i), 3)), i); });
                break;
            }
            case Op::SetComp: {
                const In k = A(1), v = A(2);
                each(mm, [&](int i) { D(uint32_t(slo::scalar::clampedIndex(k(0, i), 3)), i) = v(0, i); });
                break;
            }
            case Op::MComp: {
                const In x = A(1), r = A(2), c = A(3);
                each(mm, [&](int i) {
                    D(0, i) = x(uint32_t(slo::scalar::clampedIndex(r(0, i), 4) * 4 + slo::scalar::clampedIndex(c(0, i), 4)), i);
                });
                break;
            }
            case Op::MSetComp: {
                const In r = A(1), c = A(2), v = A(3);
                each(mm, [&](int i) {
                    D(uint32_t(slo::scalar::clampedIndex(r(0, i), 4) * 4 + slo::scalar::clampedIndex(c(0, i), 4)), i) = v(0, i);
                });
                break;
            }
            case Op::MakeTriple:
                lanes(in, mm, pl, [](const auto& A, const auto& D, int i) {
                    D(0, i) = A(1, 0, i), D(1, i) = A(2, 0, i), D(2, i) = A(3, 0, i);
                });
                break;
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
            case Op::ARef: {
                const slo::Symbol& arr = m.symbols[a[1]];
                const uint32_t ec = uint32_t(slo::typeComps(arr.type));
                const int len = arr.elements();
                if (slot(d).isString) {
                    str(d) = str(a[1], uint32_t(slo::scalar::clampedIndex(*ptr(a[2]), len)));
                    return;
                }
                const In x = A(1), k = A(2);
                each(mm, [&](int i) {
                    const uint32_t e = uint32_t(slo::scalar::clampedIndex(k(0, i), len));
                    for (uint32_t q = 0; q < ec; ++q) D(q, i) = x(e * ec + q, i);
                });
                break;
            }
            case Op::ASet: {
                const slo::Symbol& arr = m.symbols[d];
                const uint32_t ec = uint32_t(slo::typeComps(arr.type));
                const int len = arr.elements();
                if (slot(d).isString) {
                    str(d, uint32_t(slo::scalar::clampedIndex(*ptr(a[1]), len))) = str(a[2]);
                    return;
                }
                const In k = A(1), v = A(2);
                const uint32_t vc = slot(a[2]).comps;
                each(mm, [&](int i) {
                    const uint32_t e = uint32_t(slo::scalar::clampedIndex(k(0, i), len));
                    for (uint32_t q = 0; q < ec; ++q) D(e * ec + q, i) = v(vc == 1 ? 0 : q, i);
                });
                break;
            }
            default: wrongHandler(in);
        }
    });
}

void Exec::matrix(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    forPlanes(in, [&](int, const Out& D, const auto& A) {
        switch (op) {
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
                    if (op == Op::Determinant) {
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
                    if (op == Op::Translate) {
                        const In v = A(2);
                        t.setTranslation(Imath::V3f(v(0, i), v(1, i), v(2, i)));
                    } else if (op == Op::Scale) {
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
            default: wrongHandler(in);
        }
    });
}

void Exec::transform(Op op, const Instr& in, uint32_t, const Mask& mk) {
    const uint32_t* a = m.operands(in);
    const uint32_t d = a[0];
    const Mask& mm = maskFor(d, mk);
    const bool normal = op == Op::XformNormal, point = op == Op::XformPoint;
    // Normals go by the inverse transpose.
    auto forNormals = [](float* M) {
        float inv[16];
        invert(M, inv);
        for (uint32_t r = 0; r < 4; ++r)
            for (uint32_t c = 0; c < 4; ++c) M[r * 4 + c] = inv[c * 4 + r];
    };
    if (!slot(a[1]).varying) {
        // One matrix for the run: read once, then a loop per plane that vectorizes.
        float M[16];
        for (uint32_t k = 0; k < 16; ++k) M[k] = *ptr(a[1], k);
        if (normal) forNormals(M);
        const bool affine = M[3] == 0 && M[7] == 0 && M[11] == 0 && M[15] == 1;
        const float t0 = point ? M[12] : 0, t1 = point ? M[13] : 0, t2 = point ? M[14] : 0;
        for (int pl = 0; pl < planesOf(d); ++pl) {
            if (point && !affine) {
                lanes(in, mm, pl, [&](const auto& A, const auto& D, int i) {
                    const float pv[3] = {A(2, 0, i), A(2, 1, i), A(2, 2, i)};
                    float r[3];
                    xformP(M, pv, r);
                    D(0, i) = r[0], D(1, i) = r[1], D(2, i) = r[2];
                }, 1u << 1);
                continue;
            }
            lanes(in, mm, pl, [&](const auto& A, const auto& D, int i) {
                const float p0 = A(2, 0, i), p1 = A(2, 1, i), p2 = A(2, 2, i);
                const float r0 = p0 * M[0] + p1 * M[4] + p2 * M[8] + t0;
                const float r1 = p0 * M[1] + p1 * M[5] + p2 * M[9] + t1;
                const float r2 = p0 * M[2] + p1 * M[6] + p2 * M[10] + t2;
                D(0, i) = r0, D(1, i) = r1, D(2, i) = r2;
            }, 1u << 1);
        }
        return;
    }
    for (int pl = 0; pl < planesOf(d); ++pl) {
        const Out D = out(d, pl);
        const In mat = this->in(a[1], pl), v = this->in(a[2], pl);
        each(mm, [&](int i) {
            float M[16];
            for (uint32_t k = 0; k < 16; ++k) M[k] = mat(k, i);
            if (normal) forNormals(M);
            const float pv[3] = {v(0, i), v(1, i), v(2, i)};
            float r[3];
            if (point) xformP(M, pv, r);
            else xformV(M, pv, r);
            D(0, i) = r[0], D(1, i) = r[1], D(2, i) = r[2];
        });
    }
}

}  // namespace inkray::vm

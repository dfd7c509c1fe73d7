#include "shading/shading_points.h"

#include <algorithm>

namespace inkray::shading {

void ShadingBatch::resize(size_t n) {
    count = n;
    for (Vec3Array* a : {&P, &N, &Ng, &I, &dPdu, &dPdv, &dPdx, &dPdy, &Cs, &Os}) a->resize(n);
    u.resize(n), v.resize(n), s.resize(n), t.resize(n), depth.resize(n);
    objectId.resize(n), attributes.resize(n), where.resize(n), sampleKey.resize(n);
}

int ShadingBatch::primvar(const std::string& name, std::vector<float>& out, std::vector<uint8_t>* present) const {
    int comps = 0;
    for (size_t i = 0; i < count && comps == 0; ++i)
        if (const scene::Primvar* pv = where[i].mesh->findPrimvar(name)) comps = pv->components;
    if (comps == 0) return 0;
    out.assign(count * size_t(comps), 0.f);
    if (present) present->assign(count, 0);
    for (size_t i = 0; i < count; ++i) {
        const SurfaceRef& w = where[i];
        const scene::Primvar* pv = w.mesh->findPrimvar(name);
        if (!pv || pv->components != comps) continue;
        if (present) (*present)[i] = 1;
        float* o = &out[i * size_t(comps)];
        const size_t c = size_t(comps);
        const float b0 = 1 - w.b1 - w.b2;
        const uint32_t* tri = &w.mesh->indices[3 * size_t(w.triangle)];
        switch (pv->storage) {
            case scene::PrimvarStorage::Constant:
                for (size_t k = 0; k < c; ++k) o[k] = pv->data[k];
                break;
            case scene::PrimvarStorage::Triangle:
                for (size_t k = 0; k < c; ++k) o[k] = pv->data[w.triangle * c + k];
                break;
            case scene::PrimvarStorage::Vertex:
                for (size_t k = 0; k < c; ++k)
                    o[k] = b0 * pv->data[tri[0] * c + k] + w.b1 * pv->data[tri[1] * c + k] +
                           w.b2 * pv->data[tri[2] * c + k];
                break;
            case scene::PrimvarStorage::Corner: {
                size_t base = 3 * size_t(w.triangle) * c;
                for (size_t k = 0; k < c; ++k)
                    o[k] = b0 * pv->data[base + k] + w.b1 * pv->data[base + c + k] + w.b2 * pv->data[base + 2 * c + k];
                break;
            }
        }
        if (w.instance && comps == 3) {
            V3f v(o[0], o[1], o[2]);
            if (pv->type == rib::ParamType::Point) v = xformPoint(*w.instance, v);
            else if (pv->type == rib::ParamType::Vector) v = xformVector(*w.instance, v);
            else if (pv->type == rib::ParamType::Normal) v = xformNormal(*w.instanceInverse, v);
            o[0] = v.x, o[1] = v.y, o[2] = v.z;
        }
    }
    return comps;
}

V3f ShadingBatch::shadowOrigin(size_t i, const V3f& towards) const {
    const SurfaceRef& w = where[i];
    const scene::Mesh& m = *w.mesh;
    if (m.N.empty()) return P.get(i);
    const uint32_t* tri = &m.indices[3 * size_t(w.triangle)];
    const float b[3] = {1 - w.b1 - w.b2, w.b1, w.b2};
    V3f p(0, 0, 0);
    for (int k = 0; k < 3; ++k) p += m.P[tri[k]] * b[k];
    // The side: the interpolated world normal against `towards`.
    const float side = N.get(i).dot(towards) >= 0 ? 1.f : -1.f;
    V3f shift(0, 0, 0);
    for (int k = 0; k < 3; ++k) {
        const V3f n = m.N[tri[k]] * side;
        const float d = std::min(0.f, (p - m.P[tri[k]]).dot(n));
        shift -= n * (d * b[k]);
    }
    if (w.instance) return xformPoint(*w.instance, p + shift);
    return P.get(i) + shift;
}

}  // namespace inkray::shading

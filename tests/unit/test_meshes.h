// Analytic meshes shared by the geometry tests (sections, skeletons, fluid
// fields): grids wrapped into cylinders and tori, and a UV sphere.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "util/math.h"

namespace inkray::testing {

struct Grid {
    std::vector<V3f> P;
    std::vector<uint32_t> indices;
};

// nu x (nv + 1) vertices (nu x nv when wrapV), wrapped in u: f(s, t) with s, t in [0, 1].
template <class F>
Grid wrapped(int nu, int nv, bool wrapV, F f) {
    Grid m;
    const int rows = wrapV ? nv : nv + 1;
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < nu; ++i) m.P.push_back(f(float(i) / float(nu), float(j) / float(nv)));
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const uint32_t a = uint32_t(j * nu + i), b = uint32_t(j * nu + (i + 1) % nu);
            const uint32_t c = uint32_t(((j + 1) % rows) * nu + (i + 1) % nu), d = uint32_t(((j + 1) % rows) * nu + i);
            m.indices.insert(m.indices.end(), {a, b, c, a, c, d});
        }
    return m;
}

// Radius r along z from 0 to h, open at both ends.
inline Grid cylinder(int nu, int nv, float r, float h) {
    const float pi = float(M_PI);
    return wrapped(nu, nv, false, [&](float s, float t) {
        return V3f(r * std::cos(2 * pi * s), r * std::sin(2 * pi * s), h * t);
    });
}

// Major radius R about z, tube radius a.
inline Grid torus(int nu, int nv, float R, float a) {
    const float pi = float(M_PI);
    return wrapped(nu, nv, true, [&](float s, float t) {
        const float u = 2 * pi * s, v = 2 * pi * t;
        return V3f((R + a * std::cos(v)) * std::cos(u), (R + a * std::cos(v)) * std::sin(u), a * std::sin(v));
    });
}

// Radius r about the origin: nu segments around z, nv rings from pole to pole
// (a vertex at each pole, fans around them), outward-facing.
inline Grid uvSphere(int nu, int nv, float r) {
    const float pi = float(M_PI);
    Grid m;
    m.P.push_back(V3f(0, 0, r));
    for (int j = 1; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const float th = pi * float(j) / float(nv), ph = 2 * pi * float(i) / float(nu);
            m.P.push_back(V3f(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th)));
        }
    m.P.push_back(V3f(0, 0, -r));
    const uint32_t south = uint32_t(m.P.size() - 1);
    auto at = [&](int j, int i) { return uint32_t(1 + (j - 1) * nu + (i % nu)); };
    for (int i = 0; i < nu; ++i) m.indices.insert(m.indices.end(), {0, at(1, i), at(1, i + 1)});
    for (int j = 1; j + 1 < nv; ++j)
        for (int i = 0; i < nu; ++i)
            m.indices.insert(m.indices.end(), {at(j, i), at(j + 1, i), at(j + 1, i + 1), at(j, i), at(j + 1, i + 1), at(j, i + 1)});
    for (int i = 0; i < nu; ++i) m.indices.insert(m.indices.end(), {south, at(nv - 1, i + 1), at(nv - 1, i)});
    return m;
}

}  // namespace inkray::testing

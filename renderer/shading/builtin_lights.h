// The built-in models of the standard lights (distantlight, pointlight, spotlight),
// shared by the default surface and the VM's fallback for lights with no shader.
#pragma once
#include <algorithm>
#include <cmath>

#include "scene/scene_desc.h"

namespace inkray::shading {

// The direction a light shines (from -> to), and its spot cone's cosines.
struct LightCone {
    V3f dir;
    float cosOuter, cosInner;
    explicit LightCone(const scene::Light& L) {
        dir = L.to - L.from;
        dir = dir.length() > 0 ? dir.normalized() : V3f(0, 0, 1);
        cosOuter = std::cos(L.coneAngle);
        cosInner = std::cos(std::max(0.f, L.coneAngle - L.coneDeltaAngle));
    }
    // The spotlight's factor for `c`, the cosine between the axis and the direction
    // from the light to the point: the beam distribution and the soft cone edge.
    float spot(const scene::Light& L, float c) const {
        float cone = 1;
        if (c <= cosOuter) cone = 0;
        else if (c < cosInner) {
            const float t = (c - cosOuter) / (cosInner - cosOuter);
            cone = t * t * (3 - 2 * t);
        }
        return std::pow(std::max(c, 0.f), L.beamDistribution) * cone;
    }
};

}  // namespace inkray::shading

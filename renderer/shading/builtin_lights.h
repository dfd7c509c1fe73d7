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
    // From a point P towards the light L (not ambient): the unit direction, the
    // distance (infinite for distant lights) and the falloff (1 / d^2 for point
    // and spot lights, times the spot's cone). The VM keeps its own: there L is
    // the unnormalized vector RSL defines.
    void toward(const scene::Light& L, const V3f& P, V3f& toLight, float& dist, float& atten) const {
        dist = INFINITY, atten = 1;
        if (L.type == scene::LightType::Distant) {
            toLight = -dir;
            return;
        }
        toLight = L.from - P;
        dist = toLight.length();
        toLight = dist > 0 ? toLight * (1.f / dist) : V3f(0, 0, 1);
        atten = 1.f / std::max(dist * dist, 1e-12f);
        if (L.type == scene::LightType::Spot) atten *= spot(L, -toLight.dot(dir));
    }
};

}  // namespace inkray::shading

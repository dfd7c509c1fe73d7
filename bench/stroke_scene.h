// The frame the stroke benchmarks draw: a mesh seen from `angle` degrees around
// it, filling a 1920x1080 frame, lit by one distant light with shadows, with one
// stroke layer (the disk line cache off: cold means cold).
#pragma once
#include <algorithm>
#include <cmath>

#include "scene/scene_desc.h"

namespace inkray::bench {

inline scene::SceneDesc strokeScene(const scene::Mesh& mesh, const scene::StrokeLayer& layer, float angle) {
    scene::SceneDesc sc;
    sc.options.xres = 1920, sc.options.yres = 1080;
    sc.options.strokes.cacheDir = "off";
    sc.camera.projection = scene::ProjectionType::Perspective;
    sc.camera.fov = 30;
    V3f lo(1e30f), hi(-1e30f);
    for (const V3f& p : mesh.P)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    const V3f centre = (lo + hi) * 0.5f;
    const float radius = (hi - lo).length() * 0.5f;
    M44d toCentre, turn, back;
    toCentre.setTranslation(Imath::V3d(-centre.x, -centre.y, -centre.z));
    turn.setAxisAngle(Imath::V3d(0, 1, 0), double(angle) * M_PI / 180);
    back.setTranslation(Imath::V3d(0, 0, double(radius) / std::tan(15 * M_PI / 180)));
    sc.camera.worldToCamera = toCentre * turn * back;
    scene::Light L;
    L.type = scene::LightType::Distant;
    L.from = V3f(-1, 2, -2), L.to = V3f(0, 0, 0), L.shadows = true;
    sc.lights.push_back(L);
    scene::Attributes at;
    at.lights = {0};
    at.strokes = {layer};
    sc.attributes.push_back(at);
    scene::Mesh m = mesh;
    m.attributes = 0, m.objectId = 1;
    sc.meshes.push_back(m);
    return sc;
}

}  // namespace inkray::bench

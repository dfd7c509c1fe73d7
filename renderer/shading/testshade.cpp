#include "shading/testshade.h"

#include "shading/sl_shading.h"
#include "util/diagnostics.h"

namespace inkray::shading {

TestShadeResult testShade(const std::string& shader, const TestShadeOptions& o) {
    TestShadeResult res;
    // A run of its own: no compiled shaders or messages shared with other runs.
    ShaderMemory memory;
    Diagnostics diagnostics;  // compile errors count too
    scene::SceneDesc sc;
    sc.options.xres = o.xres, sc.options.yres = o.yres;
    sc.options.shaderPath = o.searchPath;
    sc.options.shaderOptimize = o.optimize;
    sc.camera.projection = scene::ProjectionType::Perspective;
    M44d w2c;
    w2c.setTranslation(Imath::V3d(0, 0, 5));
    sc.camera.worldToCamera = w2c;
    scene::Attributes at;
    at.surface.name = shader;
    at.surface.params = o.params;
    for (size_t i = 0; i < o.lights.size(); ++i) {
        scene::Light L;
        L.shader = o.lights[i].shader;
        L.type = scene::LightType::Distant;
        L.from = o.lights[i].from, L.to = o.lights[i].to;
        L.color = V3f(o.lights[i].intensity);
        rib::Param f, t, in;
        f.name = "from", f.decl.type = rib::ParamType::Point, f.floats = {L.from.x, L.from.y, L.from.z};
        t.name = "to", t.decl.type = rib::ParamType::Point, t.floats = {L.to.x, L.to.y, L.to.z};
        in.name = "intensity", in.decl.type = rib::ParamType::Float, in.floats = {o.lights[i].intensity};
        L.params.params = {f, t, in};
        sc.lights.push_back(L);
        at.lights.push_back(uint32_t(i));
    }
    sc.attributes.push_back(at);
    // The square as two triangles, so points have a surface to refer to.
    scene::Mesh mesh;
    mesh.kind = "testshade";
    mesh.P = {V3f(-1, -1, 0), V3f(1, -1, 0), V3f(1, 1, 0), V3f(-1, 1, 0)};
    mesh.uv = {V2f(0, 0), V2f(1, 0), V2f(1, 1), V2f(0, 1)};
    mesh.N = {V3f(0, 0, -1), V3f(0, 0, -1), V3f(0, 0, -1), V3f(0, 0, -1)};
    mesh.indices = {0, 1, 2, 0, 2, 3};
    mesh.objectId = 1;
    sc.meshes.push_back(mesh);
    const scene::Mesh& m = sc.meshes[0];

    auto shared = std::make_shared<SlScene>(sc, w2c, memory, diagnostics);
    if (!shared->surfaces[0]) {
        std::string why;
        shared->library->find(shader, why);
        res.messages = why;
        return res;
    }
    SlShading stage(shared);
    if (o.width > 0) stage.setRunWidth(o.width);
    const size_t n = size_t(o.xres) * size_t(o.yres);
    ShadingBatch b;
    b.resize(n);
    const V3f eye(0, 0, -5);
    for (int y = 0; y < o.yres; ++y)
        for (int x = 0; x < o.xres; ++x) {
            const size_t i = size_t(y) * size_t(o.xres) + size_t(x);
            const float u = (float(x) + 0.5f) / float(o.xres), v = 1 - (float(y) + 0.5f) / float(o.yres);
            const V3f P(2 * u - 1, 2 * v - 1, 0);
            b.P.set(i, P);
            b.N.set(i, V3f(0, 0, -1));
            b.Ng.set(i, V3f(0, 0, -1));
            b.I.set(i, P - eye);
            b.dPdu.set(i, V3f(2, 0, 0));
            b.dPdv.set(i, V3f(0, 2, 0));
            b.dPdx.set(i, V3f(2.f / float(o.xres), 0, 0));
            b.dPdy.set(i, V3f(0, -2.f / float(o.yres), 0));
            b.Cs.set(i, V3f(1, 1, 1));
            b.Os.set(i, V3f(1, 1, 1));
            b.u[i] = b.s[i] = u;
            b.v[i] = b.t[i] = v;
            b.depth[i] = 5;
            b.objectId[i] = 1;
            b.attributes[i] = 0;
            // Barycentrics in the triangle that holds the point.
            SurfaceRef w;
            w.mesh = &m;
            if (u >= v) w.triangle = 0, w.b1 = u - v, w.b2 = v;
            else w.triangle = 1, w.b1 = u, w.b2 = v - u;
            b.where[i] = w;
            b.sampleKey[i] = uint32_t(i) * 2654435761u;
        }
    ShadingContext ctx{&sc, nullptr};
    ShadingOutputs out;
    stage.shade(ctx, b, out);
    res.Ci.resize(n * 3), res.Oi.resize(n * 3);
    for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) res.Ci[i * 3 + size_t(c)] = out.Ci.get(i)[c], res.Oi[i * 3 + size_t(c)] = out.Oi.get(i)[c];
    for (const std::string& name : o.outputs) {
        auto it = out.aovs.find(name);
        res.outputs.push_back(it == out.aovs.end() ? std::vector<float>() : it->second.data);
        res.outputComps.push_back(it == out.aovs.end() ? 0 : it->second.components);
    }
    res.ok = diagnostics.errorCount() == 0;
    return res;
}

}  // namespace inkray::shading

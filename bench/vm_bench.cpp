// Shading-language benchmark: the plane-hatching shader (shaders/planehatch.sl) run
// by the batched VM against the same shader written in C++ and called once per hit,
// on the spine benchmark's frame. Shading time is the time inside the shading stage
// (one thread, so it is not shared); render and trace-only times use two threads.
// Prints key=value figures, medians of --runs runs (default 5).
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "bench_cli.h"
#include "render/renderer.h"
#include "scene/scene_builder.h"
#include "shading/sl_shading.h"
#include "shading/vm/noise.h"
#include "bench_session.h"
#include "trace_only.h"

using namespace inkray;

namespace {

// Times the shading stage it wraps.
class TimedStage : public shading::ShadingStage {
public:
    TimedStage(std::unique_ptr<shading::ShadingStage> inner, std::atomic<int64_t>* ns) : inner_(std::move(inner)), ns_(ns) {}
    uint32_t globalsUsed() const override { return inner_->globalsUsed(); }
    void shade(const shading::ShadingContext& ctx, const shading::ShadingBatch& b, shading::ShadingOutputs& out) override {
        const auto t0 = std::chrono::steady_clock::now();
        inner_->shade(ctx, b, out);
        *ns_ += std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    }

private:
    std::unique_ptr<shading::ShadingStage> inner_;
    std::atomic<int64_t>* ns_;
};

// planehatch.sl by hand: the same formulas and noise, one hit at a time, one
// shadow ray per hit and light.
class NativeHatch : public shading::ShadingStage {
public:
    uint32_t globalsUsed() const override {
        using namespace shading;
        return kUseP | kUseN | kUseNg | kUseI | kUseOs;
    }
    void shade(const shading::ShadingContext& ctx, const shading::ShadingBatch& b, shading::ShadingOutputs& out) override {
        out.resize(b.count);
        for (size_t i = 0; i < b.count; ++i) shadeOne(ctx, b, i, out);
    }

private:
    static float smoothstep(float e0, float e1, float x) {
        if (x <= e0) return 0;
        if (x >= e1) return 1;
        const float t = (x - e0) / (e1 - e0);
        return t * t * (3 - 2 * t);
    }
    void shadeOne(const shading::ShadingContext& ctx, const shading::ShadingBatch& b, size_t i, shading::ShadingOutputs& out) {
        const scene::Attributes& at = ctx.scene->attributes[b.attributes[i]];
        const rib::ParamList& prm = at.surface.params;
        const float detail = prm.getFloat("detail", 40), freq = prm.getFloat("noisefreq", 10), amp = prm.getFloat("noiseamp", 0.1f);
        const float widthofink = prm.getFloat("widthofink", 0.9f), clip = prm.getFloat("clipvalue", 0.85f);
        const float taper = prm.getFloat("taperinitialise", 0.05f);
        const M44d& toWorld = at.surface.shaderToWorld;
        const M44d toShader = toWorld.inverse();
        V3f PP = xformPoint(toShader, b.P.get(i));
        const V3f q = PP * freq;
        for (int c = 0; c < 3; ++c)
            PP[c] += vm::noise::unsignedNoise(vm::noise::perlin3(q.x, q.y, q.z, uint32_t(c) * 0x51ed27u)) * amp;
        const V3f dir = V3f(1, 0.3f, 0.2f).normalized();
        const float d = PP.dot(dir) * detail;
        const float stripe = d - std::floor(d);
        V3f Nf = b.N.get(i).normalized();
        if (b.I.get(i).dot(b.Ng.get(i)) > 0) Nf = -Nf;
        float lit = 0;
        for (uint32_t li : at.lights) {
            const scene::Light& L = ctx.scene->lights[li];
            const V3f toLight = (L.from - L.to).normalized();
            const float cosine = toLight.dot(Nf);
            if (cosine < 0) continue;
            float visible = 1;
            if (L.shadows) {
                const V3f o = b.shadowOrigin(i, toLight) + b.Ng.get(i) * (b.Ng.get(i).dot(toLight) >= 0 ? 1e-4f : -1e-4f);
                const float tn = 0, tf = INFINITY;
                ctx.tracer->occluded(1, &o.x, &o.y, &o.z, &toLight.x, &toLight.y, &toLight.z, &tn, &tf, &visible, ctx.rayDepth);
            }
            lit += L.color.x * visible * cosine;
        }
        const float width = widthofink * (1 - smoothstep(taper, clip, lit));
        const float ink = stripe < width ? 1.f : 0.f;
        out.Ci.set(i, b.Os.get(i) * (1 - ink));
        out.Oi.set(i, b.Os.get(i));
    }
};

// One render of `scene` on two threads, as a user's would run: its render time.
double renderTwoThreadsMs(const scene::SceneDesc& scene, render::Session& session) {
    render::RenderSettings rs;
    rs.session = &session;
    rs.threads = 2;
    render::Renderer renderer(scene, rs);
    render::RenderStats st;
    renderer.render(&st);
    return st.renderMs;
}

}  // namespace

int main(int argc, char** argv) try {
    std::string sceneFile = INKRAY_BENCH_DIR "/torus_hatch.rib";
    bool vmOnly = false;  // --vm-only: just the batched VM's shading (for profiling)
    bench::Cli cli("vm_bench", "The shading VM against native C++ shading and the trace-only time");
    cli.app().add_option("scene", sceneFile, "the RIB scene (default bench/torus_hatch.rib)");
    cli.app().add_flag("--vm-only", vmOnly, "only the batched VM's shading (for profiling)");
    std::string penFile = INKRAY_BENCH_DIR "/torus_penink.rib";
    bool noPen = false;
    cli.app().add_option("--penink-scene", penFile, "the penink scene (default bench/torus_penink.rib)");
    cli.app().add_flag("--no-penink", noPen, "skip the penink figures");
    cli.parse(argc, argv);
    const int runs = cli.runs();
    const bool pen = !noPen;
    const scene::SceneDesc scene = bench::loadScene(sceneFile);
    accel::EmbreeScene es(scene);
    bench::printSceneLine(sceneFile, es, scene, runs);
    const M44d w2c = render::CameraModel(scene.options, scene.camera).worldToCamera();
    render::Session& session = bench::session();
    auto shared = std::make_shared<shading::SlScene>(scene, w2c, session.shaders, session.diagnostics);
    // The same frame without shadow rays: the shading alone, with no ray casts on
    // either side (the native shader casts one ray per hit, the VM a batch).
    scene::SceneDesc unshadowed = scene;
    for (scene::Light& L : unshadowed.lights) {
        L.shadows = false;
        auto& ps = L.params.params;
        ps.erase(std::remove_if(ps.begin(), ps.end(), [](const rib::Param& p) { return p.name == "shadowname"; }), ps.end());
    }
    auto sharedUnshadowed = std::make_shared<shading::SlScene>(unshadowed, w2c, session.shaders, session.diagnostics);
    std::vector<double> nativeFlat, vmFlat;
    std::vector<double> trace, renderMs, nativeMs, vmMs, vmOneMs;
    uint64_t hits = 0;
    if (vmOnly) {
        for (int r = 0; r < runs; ++r) {
            std::atomic<int64_t> ns{0};
            render::RenderSettings rs;
            rs.session = &session;
            rs.threads = 1;
            rs.makeStage = [&] {
                return std::unique_ptr<shading::ShadingStage>(new TimedStage(std::make_unique<shading::SlShading>(shared), &ns));
            };
            render::Renderer renderer(scene, rs);
            renderer.render();
            vmMs.push_back(double(ns.load()) * 1e-6);
        }
        std::printf("vm_ms=%.1f\n", bench::median(vmMs));
        return 0;
    }
    for (int r = 0; r < runs; ++r) {
        trace.push_back(bench::traceOnly(scene, es, 2, &hits));
        renderMs.push_back(renderTwoThreadsMs(scene, session));
        auto shadingTime = [&](std::function<std::unique_ptr<shading::ShadingStage>()> make, const scene::SceneDesc* s = nullptr) {
            std::atomic<int64_t> ns{0};
            render::RenderSettings rs;
            rs.session = &session;
            rs.threads = 1;
            rs.makeStage = [&] { return std::unique_ptr<shading::ShadingStage>(new TimedStage(make(), &ns)); };
            render::Renderer renderer(s ? *s : scene, rs);
            renderer.render();
            return double(ns.load()) * 1e-6;
        };
        nativeMs.push_back(shadingTime([] { return std::unique_ptr<shading::ShadingStage>(new NativeHatch()); }));
        vmMs.push_back(shadingTime([&] { return std::unique_ptr<shading::ShadingStage>(new shading::SlShading(shared)); }));
        nativeFlat.push_back(shadingTime([] { return std::unique_ptr<shading::ShadingStage>(new NativeHatch()); }, &unshadowed));
        vmFlat.push_back(
            shadingTime([&] { return std::unique_ptr<shading::ShadingStage>(new shading::SlShading(sharedUnshadowed)); }, &unshadowed));
        vmOneMs.push_back(shadingTime([&] {
            auto s = std::make_unique<shading::SlShading>(shared);
            s->setRunWidth(1);
            return std::unique_ptr<shading::ShadingStage>(std::move(s));
        }));
    }
    const double t = bench::median(trace), rm = bench::median(renderMs), nm = bench::median(nativeMs);
    const double vmm = bench::median(vmMs), v1 = bench::median(vmOneMs);
    std::printf("trace_only_ms=%.1f\nrender_ms=%.1f\nrender_over_trace=%.3f\n", t, rm, rm / t);
    std::printf("native_ms=%.1f\nvm_ms=%.1f\nvm_over_native=%.3f\n", nm, vmm, vmm / nm);
    std::printf("vm_one_point_ms=%.1f\nvm_one_point_over_native=%.3f\n", v1, v1 / nm);
    const double nf = bench::median(nativeFlat), vf = bench::median(vmFlat);
    std::printf("native_unshadowed_ms=%.1f\nvm_unshadowed_ms=%.1f\nvm_over_native_unshadowed=%.3f\n", nf, vf, vf / nf);
    // The shipped pen-and-ink shader on the same frame (the second shader):
    // its render against the trace-only time of its own scene, in the same runs.
    if (pen) {
        const scene::SceneDesc penScene = bench::loadScene(penFile);
        accel::EmbreeScene penEs(penScene);
        std::vector<double> penTrace, penRender;
        for (int r = 0; r < runs; ++r) {
            uint64_t penHits = 0;
            penTrace.push_back(bench::traceOnly(penScene, penEs, 2, &penHits));
            penRender.push_back(renderTwoThreadsMs(penScene, session));
        }
        const double pt = bench::median(penTrace), pr = bench::median(penRender);
        std::printf("penink_trace_only_ms=%.1f\npenink_render_ms=%.1f\npenink_render_over_trace=%.3f\n", pt, pr, pr / pt);
    }
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("vm_bench", e);
}

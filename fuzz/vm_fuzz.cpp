// libFuzzer target: the bytecode verifier and the VM. The input is a .slo payload
// (the bytes after the header); the harness adds a valid header and checksum, so
// mutations reach the verifier instead of stopping at the checksum. Whatever the
// verifier accepts runs over 16 synthetic points with a small step budget: it may
// be stopped, never crash.
#include <memory>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include <zlib.h>

#include "bytecode.h"
#include "shading/vm/specialize.h"
#include "shading/vm/vm.h"

using namespace inkray;

namespace {

std::string withHeader(const uint8_t* data, size_t size) {
    std::string out(slo::kMagic, 8);
    auto u32 = [&](uint32_t v) {
        for (int i = 0; i < 4; ++i) out.push_back(char((v >> (8 * i)) & 0xff));
    };
    u32(slo::kBytecodeVersion);
    u32(uint32_t(size));
    u32(uint32_t(crc32(0, data, uInt(size))));
    out.append(reinterpret_cast<const char*>(data), size);
    return out;
}

struct World {
    scene::SceneDesc scene;
    shading::ShadingBatch batch;
    std::vector<uint32_t> points;
    World() {
        scene::Attributes at;
        scene::Light L;
        L.type = scene::LightType::Distant;
        L.from = V3f(0, 0, -1), L.to = V3f(0, 0, 0);
        scene.lights.push_back(L);
        at.lights = {0};
        scene.attributes.push_back(at);
        scene::Mesh m;
        m.P = {V3f(-1, -1, 0), V3f(1, -1, 0), V3f(1, 1, 0)};
        m.indices = {0, 1, 2};
        scene.meshes.push_back(m);
        batch.resize(16);
        for (size_t i = 0; i < 16; ++i) {
            const float u = float(i % 4) / 4, v = float(i / 4) / 4;
            batch.P.set(i, V3f(u, v, 0));
            batch.N.set(i, V3f(0, 0, -1));
            batch.Ng.set(i, V3f(0, 0, -1));
            batch.I.set(i, V3f(u, v, 5));
            batch.dPdu.set(i, V3f(1, 0, 0));
            batch.dPdv.set(i, V3f(0, 1, 0));
            batch.dPdx.set(i, V3f(0.01f, 0, 0));
            batch.dPdy.set(i, V3f(0, 0.01f, 0));
            batch.Cs.set(i, V3f(1, 1, 1));
            batch.Os.set(i, V3f(1, 1, 1));
            batch.u[i] = batch.s[i] = u;
            batch.v[i] = batch.t[i] = v;
            batch.where[i].mesh = &scene.meshes[0];
            batch.where[i].b1 = u / 2, batch.where[i].b2 = v / 2;
            points.push_back(uint32_t(i));
        }
    }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static World world;
    std::shared_ptr<const vm::Program> prog;
    try {
        prog = vm::Program::create(slo::deserialize(withHeader(data, size)), "fuzz.slo");
    } catch (const slo::BytecodeError&) {
        return 0;
    }
    vm::Services sv;
    sv.scene = &world.scene;
    // printf() formats its text but prints none (it would bury the fuzzer's stats).
    static const std::shared_ptr<vm::PrintLog> silent = [] {
        auto l = std::make_shared<vm::PrintLog>();
        l->budget = 0;
        return l;
    }();
    sv.printLog = silent;
    sv.stepBudget = 20000;
    vm::LightInstance li;
    li.desc = &world.scene.lights[0];
    sv.lights.push_back(li);
    vm::Group g;
    g.batch = &world.batch;
    g.points = world.points.data();
    g.n = 16;
    g.lights = &world.scene.attributes[0].lights;
    // The program as written and specialized for its defaults (specialize.h): a
    // verified module must specialize to a verified one that gives the same bits.
    auto run = [&](std::shared_ptr<const vm::Program> p, std::vector<float>& ci) {
        vm::ShaderInstance inst;
        inst.program = std::move(p);
        inst.name = "fuzz";
        vm::Machine machine;
        try {
            machine.runSurface(sv, inst, g);
        } catch (const vm::RunError&) {
            return false;
        }
        ci.resize(3 * size_t(g.n));
        machine.readColor(slo::Global::Ci, ci.data());
        return true;
    };
    std::vector<float> general, specialized;
    const bool ranGeneral = run(prog, general);
    auto special = vm::specialize(prog, {});
    if (special != prog && run(special, specialized) && ranGeneral &&
        std::memcmp(general.data(), specialized.data(), general.size() * sizeof(float)) != 0)
        std::abort();
    return 0;
}

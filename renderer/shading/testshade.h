// testshade: runs a surface shader over a grid of synthetic points without Embree
// or a RIB scene, as OSL's testshade does: the square [-1, 1]^2 at z = 0 seen from
// the camera at z = -5 (so N = (0, 0, -1)), u and s growing with x, v and t with
// y. Used by the VM tests and the `testshade` command.
#pragma once
#include <string>
#include <vector>

#include "scene/scene_desc.h"

namespace inkray::shading {

struct TestShadeOptions {
    int xres = 16, yres = 16;
    int width = 0;  // points per VM run (0: the VM's batch width); 1 runs them one at a time
    rib::ParamList params;
    std::vector<std::string> searchPath;
    // Lights: distant lights (from, to, intensity), by default one along +z.
    struct DistantLight {
        V3f from{0, 0, -1}, to{0, 0, 0};
        float intensity = 1;
        std::string shader = "distantlight";  // any light shader taking from, to, intensity
    };
    std::vector<DistantLight> lights{DistantLight()};
    std::vector<std::string> outputs;  // output parameters to read back
    int optimize = 2;
};

struct TestShadeResult {
    std::vector<float> Ci, Oi;  // xres*yres*3, row-major, y down
    std::vector<std::vector<float>> outputs;  // per requested output, xres*yres*comps
    std::vector<int> outputComps;
    bool ok = false;
    std::string messages;  // compile errors, run errors
};

TestShadeResult testShade(const std::string& shader, const TestShadeOptions& options);

}  // namespace inkray::shading

// The folders the benchmarks' scenes read besides their own (their --allow-path):
// the project's scenes and benchmark scenes and the shared models.
#pragma once
#include <string>
#include <vector>

#include "scene/scene_builder.h"

namespace inkray::bench {

inline scene::BuilderOptions builderOptions() {
    scene::BuilderOptions o;
    o.extraRoots = {std::string(INKRAY_SOURCE_DIR) + "/scenes", std::string(INKRAY_SOURCE_DIR) + "/bench",
                    std::string(INKRAY_SHARED_DIR) + "/models"};
    return o;
}

}  // namespace inkray::bench

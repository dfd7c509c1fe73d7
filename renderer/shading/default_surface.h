// The built-in surface used where no shader is bound or a shader is missing (as
// Aqsis does): Cs times Lambert from the lights that illuminate the point, with
// ray-traced shadows for lights that ask for them; a headlight when no light does.
#pragma once
#include "shading/shading_points.h"

namespace inkray::shading {

class DefaultSurface : public ShadingStage {
public:
    void shade(const ShadingContext& ctx, const ShadingBatch& batch, ShadingOutputs& out) override;
    uint32_t globalsUsed() const override { return kUseP | kUseN | kUseNg | kUseI | kUseCs | kUseOs; }

private:
    // Scratch arrays reused across batches (one DefaultSurface per thread).
    std::vector<float> ox_, oy_, oz_, dx_, dy_, dz_, tn_, tf_, vis_, cos_;
    std::vector<float> rr_, rg_, rb_;
    std::vector<uint8_t> lit_;
    std::vector<uint32_t> who_;
};

}  // namespace inkray::shading

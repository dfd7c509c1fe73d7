// Pixel reconstruction filters with RenderMan's definitions and widths (the full
// width of the support, so "gaussian" 2 2 reaches one pixel either side).
#pragma once
#include <string>

namespace inkray::render {

class PixelFilter {
public:
    // Throws std::invalid_argument for an unknown name.
    PixelFilter(const std::string& name, float xwidth, float ywidth);
    // Weight of a sample at offset (dx, dy) pixels from the pixel centre.
    float eval(float dx, float dy) const;
    float radiusX() const { return rx_; }
    float radiusY() const { return ry_; }
    const std::string& name() const { return name_; }

private:
    enum Kind { Box, Triangle, Gaussian, CatmullRom, Mitchell, Sinc } kind_;
    std::string name_;
    float xw_, yw_, rx_, ry_;
};

}  // namespace inkray::render

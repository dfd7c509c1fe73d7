// Pixel reconstruction filters with RenderMan's definitions and widths (the full
// width of the support, so "gaussian" 2 2 reaches one pixel either side).
#pragma once
#include <algorithm>
#include <string>
#include <vector>

namespace inkray::render {

class PixelFilter {
public:
    // Throws std::invalid_argument for an unknown name.
    PixelFilter(const std::string& name, float xwidth, float ywidth);
    // Weight of a sample at offset (dx, dy) pixels from the pixel centre.
    float eval(float dx, float dy) const;
    // Every filter but catmull-rom (radial in RenderMan) is a product of one
    // function of x and one of y: then the splat weighs a sample by two lookups
    // in precomputed tables (linear between 4096 entries over the radius).
    bool separable() const { return kind_ != CatmullRom; }
    float weightX(float dx) const { return lookup(tableX_, rx_, dx); }
    float weightY(float dy) const { return lookup(tableY_, ry_, dy); }
    // Separable filters: the integral of the x (y) factor from a to b, from a table of
    // its running integral (shading cells splatted by their area, renderer.cpp).
    float areaX(float a, float b) const { return odd(cumX_, rx_, b) - odd(cumX_, rx_, a); }
    float areaY(float a, float b) const { return odd(cumY_, ry_, b) - odd(cumY_, ry_, a); }
    float radiusX() const { return rx_; }
    float radiusY() const { return ry_; }
    const std::string& name() const { return name_; }

private:
    static constexpr int kTable = 4096;
    float eval1(float d, float width, float radius) const;  // the 1-D factor, |d| <= radius
    static float lookup(const std::vector<float>& table, float radius, float d) {
        const float a = d < 0 ? -d : d;
        if (!(a <= radius)) return 0;
        const float f = a / radius * float(kTable);
        const int i = int(f);
        if (i >= kTable) return table[kTable];
        const float t = f - float(i);
        return table[size_t(i)] * (1 - t) + table[size_t(i) + 1] * t;
    }
    // The integral from 0 to d (an odd function of d; constant past the radius).
    static float odd(const std::vector<float>& cum, float radius, float d) {
        const float a = std::min(d < 0 ? -d : d, radius);
        const float f = a / radius * float(kTable);
        const int i = std::min(int(f), kTable - 1);
        const float t = f - float(i);
        const float v = cum[size_t(i)] * (1 - t) + cum[size_t(i) + 1] * t;
        return d < 0 ? -v : v;
    }
    std::vector<float> cumX_, cumY_;
    enum Kind { Box, Triangle, Gaussian, CatmullRom, Mitchell, Sinc } kind_;
    std::vector<float> tableX_, tableY_;
    std::string name_;
    float xw_, yw_, rx_, ry_;
};

}  // namespace inkray::render

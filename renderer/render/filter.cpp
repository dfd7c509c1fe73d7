#include "render/filter.h"

#include <cmath>
#include <stdexcept>

namespace inkray::render {

namespace {
constexpr float kPiF = 3.14159265358979f;

float mitchell1D(float x) {  // B = C = 1/3, support [-2, 2]
    const float B = 1.f / 3, C = 1.f / 3;
    x = std::fabs(x);
    if (x < 1) return ((12 - 9 * B - 6 * C) * x * x * x + (-18 + 12 * B + 6 * C) * x * x + (6 - 2 * B)) / 6;
    if (x < 2) return ((-B - 6 * C) * x * x * x + (6 * B + 30 * C) * x * x + (-12 * B - 48 * C) * x + (8 * B + 24 * C)) / 6;
    return 0;
}

float sinc1D(float x) {
    if (std::fabs(x) < 1e-6f) return 1;
    return std::sin(kPiF * x) / (kPiF * x);
}
}  // namespace

PixelFilter::PixelFilter(const std::string& name, float xwidth, float ywidth)
    : name_(name), xw_(xwidth), yw_(ywidth), rx_(xwidth * 0.5f), ry_(ywidth * 0.5f) {
    if (name == "box") kind_ = Box;
    else if (name == "triangle") kind_ = Triangle;
    else if (name == "gaussian") kind_ = Gaussian;
    else if (name == "catmull-rom") kind_ = CatmullRom;
    else if (name == "mitchell") kind_ = Mitchell;
    else if (name == "sinc") kind_ = Sinc;
    else throw std::invalid_argument("unknown filter '" + name + "'");
    if (separable()) {
        tableX_.resize(kTable + 1), tableY_.resize(kTable + 1);
        for (int i = 0; i <= kTable; ++i) {
            tableX_[size_t(i)] = eval1(rx_ * float(i) / float(kTable), xw_, rx_);
            tableY_[size_t(i)] = eval1(ry_ * float(i) / float(kTable), yw_, ry_);
        }
        // Running integrals by the trapezoid rule over the same entries.
        cumX_.assign(kTable + 1, 0.f), cumY_.assign(kTable + 1, 0.f);
        double ax = 0, ay = 0;
        for (int i = 1; i <= kTable; ++i) {
            ax += 0.5 * double(tableX_[size_t(i - 1)] + tableX_[size_t(i)]) * double(rx_) / kTable;
            ay += 0.5 * double(tableY_[size_t(i - 1)] + tableY_[size_t(i)]) * double(ry_) / kTable;
            cumX_[size_t(i)] = float(ax), cumY_[size_t(i)] = float(ay);
        }
    }
}

float PixelFilter::eval1(float d, float width, float radius) const {
    switch (kind_) {
        case Box: return 1;
        case Triangle: return 1 - std::fabs(d) / radius;
        case Gaussian: {
            const float a = 2 * d / width;
            return std::exp(-2 * a * a);
        }
        case Mitchell: return mitchell1D(4 * d / width);
        case Sinc: return sinc1D(d);
        case CatmullRom: break;
    }
    return 0;
}

float PixelFilter::eval(float x, float y) const {
    if (std::fabs(x) > rx_ || std::fabs(y) > ry_) return 0;
    switch (kind_) {
        case Box: return 1;
        case Triangle: return (1 - std::fabs(x) / rx_) * (1 - std::fabs(y) / ry_);
        case Gaussian: {
            // RiGaussianFilter: exp(-2 (x'^2 + y'^2)) with x' = 2x / xwidth.
            float a = 2 * x / xw_, b = 2 * y / yw_;
            return std::exp(-2 * (a * a + b * b));
        }
        case CatmullRom: {
            // RiCatmullRomFilter is radial with support radius 2 at width 4; scaled to the width.
            float a = 4 * x / xw_, b = 4 * y / yw_;
            float r = std::sqrt(a * a + b * b);
            if (r < 1) return 1.5f * r * r * r - 2.5f * r * r + 1;
            if (r < 2) return -0.5f * r * r * r + 2.5f * r * r - 4 * r + 2;
            return 0;
        }
        case Mitchell: return mitchell1D(4 * x / xw_) * mitchell1D(4 * y / yw_);
        case Sinc: return sinc1D(x) * sinc1D(y);
    }
    return 0;
}

}  // namespace inkray::render

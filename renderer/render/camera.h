// The RenderMan camera: raster -> screen -> camera -> world rays, the pixel range of
// the crop window, and the constant ray differentials of one pixel step.
#pragma once
#include "scene/scene_desc.h"

namespace inkray::render {

struct PixelRange {
    int x0 = 0, x1 = 0, y0 = 0, y1 = 0;  // [x0, x1) x [y0, y1)
    int width() const { return x1 - x0; }
    int height() const { return y1 - y0; }
};

class CameraModel {
public:
    CameraModel(const scene::Options& options, const scene::Camera& camera);

    // World-space ray through raster position (x, y); y grows downward. The
    // direction is not normalized: its camera-space z is 1, so t is camera depth.
    void ray(float x, float y, V3f& origin, V3f& direction) const {
        origin = rayOrigin_ + dOdx * x + dOdy * y;
        direction = rayDir_ + dDdx * x + dDdy * y;
    }
    // Camera-space depth of a world point.
    float depth(const V3f& p) const { return depthAxis_.dot(p) + depthOffset_; }

    // Raster position (y down) and camera depth of a world point; false behind the
    // near plane.
    bool project(const V3f& p, V2f& raster, float& depth) const;
    bool perspective() const { return perspective_; }
    // World-space size of one pixel at camera depth `depth` (the footprint of a pixel).
    float pixelSizeAt(float depth) const;
    PixelRange crop() const { return crop_; }
    int xres() const { return xres_; }
    int yres() const { return yres_; }
    const M44d& worldToCamera() const { return worldToCamera_; }
    const M44d& cameraToWorld() const { return cameraToWorld_; }
    float nearClip() const { return near_; }
    float farClip() const { return far_; }
    // One-pixel steps of ray origin and direction, world space.
    V3f dOdx, dOdy, dDdx, dDdy;
    float screen[4];  // left right bottom top

private:
    void exactRay(float x, float y, V3f& origin, V3f& direction) const;
    V3f rayOrigin_, rayDir_;  // at raster (0, 0); rays are affine in raster position
    V3f depthAxis_;
    float depthOffset_ = 0;
    bool perspective_;
    float tanHalfFov_ = 1;
    int xres_, yres_;
    PixelRange crop_;
    M44d worldToCamera_, cameraToWorld_;
    float near_, far_;
};

}  // namespace inkray::render

#include "render/camera.h"

#include <algorithm>
#include <cmath>

namespace inkray::render {

CameraModel::CameraModel(const scene::Options& o, const scene::Camera& c)
    : perspective_(c.projection == scene::ProjectionType::Perspective),
      xres_(o.xres),
      yres_(o.yres),
      worldToCamera_(c.worldToCamera),
      cameraToWorld_(c.worldToCamera.inverse()),
      near_(c.nearClip),
      far_(c.farClip) {
    scene::effectiveScreenWindow(o, c, screen);
    if (perspective_) tanHalfFov_ = std::tan(c.fov * 0.5f * kPi / 180.f);
    // RenderMan crop: pixels from ceil(res * min) to ceil(res * max) - 1.
    crop_.x0 = std::clamp(int(std::ceil(o.xres * o.crop[0])), 0, o.xres);
    crop_.x1 = std::clamp(int(std::ceil(o.xres * o.crop[1])), 0, o.xres);
    crop_.y0 = std::clamp(int(std::ceil(o.yres * o.crop[2])), 0, o.yres);
    crop_.y1 = std::clamp(int(std::ceil(o.yres * o.crop[3])), 0, o.yres);
    if (crop_.x1 <= crop_.x0) crop_.x1 = std::min(o.xres, crop_.x0 + 1);
    if (crop_.y1 <= crop_.y0) crop_.y1 = std::min(o.yres, crop_.y0 + 1);
    // Origins and directions are affine in the raster position for both
    // projections: evaluate once exactly, then step.
    V3f o0, d0, ox, dx, oy, dy;
    exactRay(0, 0, o0, d0);
    exactRay(float(xres_), 0, ox, dx);
    exactRay(0, float(yres_), oy, dy);
    rayOrigin_ = o0, rayDir_ = d0;
    dOdx = (ox - o0) / float(xres_), dDdx = (dx - d0) / float(xres_);
    dOdy = (oy - o0) / float(yres_), dDdy = (dy - d0) / float(yres_);
    depthAxis_ = V3f(float(worldToCamera_[0][2]), float(worldToCamera_[1][2]), float(worldToCamera_[2][2]));
    depthOffset_ = float(worldToCamera_[3][2]);
}

bool CameraModel::project(const V3f& p, V2f& raster, float& depth) const {
    const V3f c = xformPoint(worldToCamera_, p);
    depth = c.z;
    if (perspective_ && !(c.z > 1e-6f)) return false;
    const float sx = perspective_ ? c.x / (c.z * tanHalfFov_) : c.x;
    const float sy = perspective_ ? c.y / (c.z * tanHalfFov_) : c.y;
    raster.x = (sx - screen[0]) / (screen[1] - screen[0]) * float(xres_);
    raster.y = (screen[3] - sy) / (screen[3] - screen[2]) * float(yres_);
    return std::isfinite(raster.x) && std::isfinite(raster.y);
}

float CameraModel::pixelSizeAt(float depth) const {
    return perspective_ ? dDdx.length() * std::max(depth, 0.f) : dOdx.length();
}

void CameraModel::exactRay(float x, float y, V3f& origin, V3f& direction) const {
    float sx = screen[0] + (screen[1] - screen[0]) * (x / float(xres_));
    float sy = screen[3] - (screen[3] - screen[2]) * (y / float(yres_));
    V3f oc, dc;
    if (perspective_) {
        oc = V3f(0, 0, 0);
        dc = V3f(sx * tanHalfFov_, sy * tanHalfFov_, 1);
    } else {
        oc = V3f(sx, sy, 0);
        dc = V3f(0, 0, 1);
    }
    origin = xformPoint(cameraToWorld_, oc);
    direction = xformVector(cameraToWorld_, dc);
}

}  // namespace inkray::render

// SPDX-License-Identifier: MIT
// Camera: a pinhole camera that makes one ray per pixel by reverse perspective projection.
#pragma once

#include <tritrace/geometry/ray.h>
#include <tritrace/math/aabb.h>

namespace tritrace {

/// Where the camera is and what it sees. `up` need not be perpendicular to the view direction,
/// only not parallel to it.
struct CameraDesc {
    Vec3 eye{0, 0, 1};
    Vec3 target{0, 0, 0};
    Vec3 up{0, 1, 0};
    float fov_y_degrees = 45.0f; ///< full vertical field of view, in (0, 180)
    int width = 512;
    int height = 512;
};

/// A pinhole camera. Pixel (x, y) has y = 0 at the top row; its ray passes through the point
/// (x + sx, y + sy) on the image plane, where (sx, sy) in [0,1)^2 is the sample position
/// (0.5, 0.5 is the pixel centre). Rays start at the eye with t in [0, inf) and directions that
/// are not normalised: the forward component is 1, so t measures depth along the view axis.
class Camera {
public:
    /// Throws std::invalid_argument naming the field when the description is unusable (eye ==
    /// target, up parallel to the view, non-positive size, fov outside (0, 180), non-finite).
    explicit Camera(const CameraDesc& desc);

    /// A camera that sees all of `bounds` from the front-right and a little above, looking at
    /// its centre with +y up. An empty box gives a camera looking at the origin.
    static CameraDesc frame(const Aabb& bounds, int width, int height, float fov_y_degrees = 45.0f);

    const CameraDesc& desc() const noexcept { return desc_; }
    int width() const noexcept { return desc_.width; }
    int height() const noexcept { return desc_.height; }

    Ray generate_ray(int x, int y, float sx = 0.5f, float sy = 0.5f) const noexcept {
        const float px =
            (2.0f * (static_cast<float>(x) + sx) / static_cast<float>(desc_.width) - 1.0f) *
            half_w_;
        const float py =
            (1.0f - 2.0f * (static_cast<float>(y) + sy) / static_cast<float>(desc_.height)) *
            half_h_;
        Ray r;
        r.org = desc_.eye;
        r.dir = forward_ + right_ * px + up_ * py;
        return r;
    }

private:
    CameraDesc desc_;
    Vec3 forward_, right_, up_;
    float half_w_ = 1, half_h_ = 1;
};

} // namespace tritrace

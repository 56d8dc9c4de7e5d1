// SPDX-License-Identifier: MIT
// Camera set-up and auto-framing.
#include <tritrace/render/camera.h>

#include <cmath>
#include <stdexcept>

namespace tritrace {

namespace {
constexpr float kPi = 3.14159265358979f;
}

Camera::Camera(const CameraDesc& d)
    : desc_(d) {
    if (d.width <= 0 || d.height <= 0)
        throw std::invalid_argument("camera: width and height must be positive");
    if (!is_finite(d.eye) || !is_finite(d.target) || !is_finite(d.up))
        throw std::invalid_argument("camera: eye, target and up must be finite");
    if (!(d.fov_y_degrees > 0.0f && d.fov_y_degrees < 180.0f))
        throw std::invalid_argument("camera: fov must be in (0, 180) degrees");
    const Vec3 view = d.target - d.eye;
    if (!is_finite(view))
        throw std::invalid_argument("camera: eye and target are too far apart for float");
    if (view == Vec3{})
        throw std::invalid_argument("camera: eye and target are the same point");
    if (d.up == Vec3{})
        throw std::invalid_argument("camera: up is zero");
    forward_ = normalize(view);
    const Vec3 side = cross(forward_, d.up);
    // Against the unit up vector, so that the test does not depend on up's length.
    const Vec3 unit_side = cross(forward_, normalize(d.up));
    if (!(dot(unit_side, unit_side) > 1e-12f))
        throw std::invalid_argument("camera: up is parallel to the view direction");
    right_ = normalize(side);
    up_ = cross(right_, forward_);
    half_h_ = std::tan(0.5f * d.fov_y_degrees * kPi / 180.0f);
    half_w_ = half_h_ * static_cast<float>(d.width) / static_cast<float>(d.height);
}

CameraDesc Camera::frame(const Aabb& bounds, int width, int height, float fov_y_degrees) {
    CameraDesc d;
    d.width = width;
    d.height = height;
    d.fov_y_degrees = fov_y_degrees;
    if (bounds.empty())
        return d;
    const Vec3 c = bounds.center();
    const float radius = std::max(0.5f * length(bounds.extent()), 1e-6f);
    // Fit the bounding sphere into the narrower of the two fields of view, with a small margin.
    const float half_v = 0.5f * fov_y_degrees * kPi / 180.0f;
    const float half_h =
        std::atan(std::tan(half_v) * static_cast<float>(width) / static_cast<float>(height));
    const float dist = 1.05f * radius / std::sin(std::min(half_v, half_h));
    const Vec3 view_dir = normalize(Vec3{0.45f, 0.35f, 1.0f});
    d.eye = c + view_dir * dist;
    d.target = c;
    d.up = {0, 1, 0};
    return d;
}

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Benchmark ray sets: primary rays from a camera, and the diffuse and shadow rays that follow.
#pragma once

#include <tritrace/render/camera.h>
#include <tritrace/scene/scene.h>

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace tritrace {

enum class RaySetKind { Primary, Diffuse, Shadow };

constexpr std::string_view to_string(RaySetKind k) noexcept {
    return k == RaySetKind::Primary ? "primary" : k == RaySetKind::Diffuse ? "diffuse" : "shadow";
}
std::optional<RaySetKind> parse_ray_set_kind(std::string_view s) noexcept;

/// One ray through each pixel centre, row by row from the top.
std::vector<Ray> make_primary_rays(const Camera& camera);

/// For each primary ray that hits: a cosine-weighted direction about the geometric normal on
/// the side the ray came from (Diffuse), or a segment to `light` (Shadow, t in [0, 1)). Origins
/// are moved off the surface by 1e-4 of the scene's size along that normal. Deterministic for a
/// given `seed`; rays are in primary order, misses skipped.
std::vector<Ray> make_secondary_rays(const Scene& scene, std::span<const Ray> primary,
                                     RaySetKind kind, std::uint64_t seed = 1,
                                     std::optional<Vec3> light = std::nullopt);

/// The default point light for shadow rays: above and in front of the scene bounds.
Vec3 default_light(const Aabb& bounds);

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Primary, diffuse-bounce and shadow ray sets for benchmarks and `tritrace rays`.
#include <tritrace/core/parallel.h>
#include <tritrace/math/rng.h>
#include <tritrace/render/ray_sets.h>

#include <cmath>

namespace tritrace {

std::optional<RaySetKind> parse_ray_set_kind(std::string_view s) noexcept {
    for (RaySetKind k : {RaySetKind::Primary, RaySetKind::Diffuse, RaySetKind::Shadow})
        if (s == to_string(k))
            return k;
    return std::nullopt;
}

std::vector<Ray> make_primary_rays(const Camera& camera) {
    std::vector<Ray> rays(static_cast<std::size_t>(camera.width()) * camera.height());
    for (int y = 0; y < camera.height(); ++y)
        for (int x = 0; x < camera.width(); ++x)
            rays[static_cast<std::size_t>(y) * camera.width() + x] = camera.generate_ray(x, y);
    return rays;
}

Vec3 default_light(const Aabb& b) {
    const Vec3 e = b.extent();
    return b.center() + Vec3{0.3f * e.x, 1.5f * e.y + 0.5f * e.x, 0.8f * e.z + 0.5f * e.x};
}

std::vector<Ray> make_secondary_rays(const Scene& scene, std::span<const Ray> primary,
                                     RaySetKind kind, std::uint64_t seed,
                                     std::optional<Vec3> light) {
    std::vector<Hit> hits(primary.size());
    scene.intersect(primary, hits);
    const Aabb bounds = scene.mesh().bounds();
    const Vec3 light_pos = light.value_or(default_light(bounds));
    const float offset = 1e-4f * std::max(length(bounds.extent()), 1e-20f);
    std::vector<Ray> out;
    out.reserve(primary.size());
    for (std::size_t i = 0; i < primary.size(); ++i) {
        if (!hits[i].found())
            continue;
        const Ray& r = primary[i];
        const auto c = scene.mesh().corners(hits[i].prim);
        Vec3 n = normalize(cross(c[1] - c[0], c[2] - c[0]));
        if (dot(n, r.dir) > 0)
            n = -n;
        const Vec3 p = r.org + r.dir * hits[i].t + n * offset;
        Ray s;
        s.org = p;
        if (kind == RaySetKind::Shadow) {
            s.dir = light_pos - p;
            s.t_max = 1.0f - 1e-4f;
        } else {
            // Cosine-weighted hemisphere about n (Malley's method), one stream per ray.
            Pcg32 rng(seed, i);
            const float u1 = rng.next_float(), u2 = rng.next_float();
            const float rad = std::sqrt(u1), phi = 6.28318530718f * u2;
            const Vec3 a = std::fabs(n.x) > 0.9f ? Vec3{0, 1, 0} : Vec3{1, 0, 0};
            const Vec3 t = normalize(cross(a, n)), b = cross(n, t);
            s.dir = t * (rad * std::cos(phi)) + b * (rad * std::sin(phi)) +
                    n * std::sqrt(std::max(0.0f, 1 - u1));
        }
        out.push_back(s);
    }
    return out;
}

} // namespace tritrace

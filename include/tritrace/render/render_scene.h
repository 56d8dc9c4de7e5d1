// SPDX-License-Identifier: MIT
// RenderScene: a SceneDesc made ready to shade: one BVH over every instance, materials with
// their textures decoded, shading attributes per corner, and the lights with the
// distributions that sample them.
#pragma once

#include <tritrace/io/scene_desc.h>
#include <tritrace/math/rng.h>
#include <tritrace/render/camera.h>
#include <tritrace/render/sampling.h>
#include <tritrace/render/texture.h>
#include <tritrace/scene/scene.h>

#include <memory>
#include <string>
#include <vector>

namespace tritrace {

/// Where a ray met a surface, with everything shading needs.
struct SurfacePoint {
    Vec3 p;            ///< position (from the barycentrics, for a robust ray offset)
    Vec3 ng;           ///< unit geometric normal, facing the incoming ray
    Vec3 ns;           ///< unit shading normal (interpolated, normal-mapped), on ng's side
    Vec3 wo;           ///< unit direction back along the incoming ray
    bool front = true; ///< the ray hit the side the triangle's winding makes the front
    Vec2 uv{0, 0};
    Vec3 color{1, 1, 1}; ///< vertex colour
    std::uint32_t prim = kInvalidPrim;
    std::uint32_t material = 0;
};

struct LightSample {
    Vec3 wi;        ///< unit direction to the light
    float dist = 0; ///< distance to the light point (infinite for distant lights)
    Vec3 li;        ///< incident radiance (or irradiance for delta lights) before the pdf
    float pdf =
        0; ///< solid-angle density of wi, light selection included (1 for deltas... see delta)
    bool delta = false; ///< point, spot or directional: no MIS
};

class RenderScene {
public:
    /// Builds the BVH and decodes textures. Missing or broken textures become warnings (the
    /// material keeps its plain colour), as does an environment map that cannot be read.
    static Expected<RenderScene> build(const SceneDesc& desc, const SceneOptions& accel = {});

    RenderScene(RenderScene&&) noexcept;
    RenderScene& operator=(RenderScene&&) noexcept;
    ~RenderScene();

    const Scene& geometry() const noexcept { return *scene_; }
    const MaterialDesc& material(std::uint32_t id) const noexcept { return materials_[id]; }
    std::size_t material_count() const noexcept { return materials_.size(); }
    const std::vector<std::string>& warnings() const noexcept { return warnings_; }
    /// Camera placement from the scene file (may be empty).
    const std::optional<CameraSpec>& camera_spec() const noexcept { return camera_; }
    /// Number of light sources: emissive triangles, punctual lights, the environment.
    std::size_t light_count() const noexcept { return light_dist_.size(); }
    std::size_t emissive_triangle_count() const noexcept { return tri_lights_.size(); }
    /// True when the scene had no light of any kind and a default sky and sun were added.
    bool default_lighting() const noexcept { return default_lighting_; }

    /// The shading point of `hit` on `ray` (which must have hit).
    SurfacePoint surface(const Ray& ray, const Hit& hit) const noexcept;
    /// Texture-and-vertex-colour-modulated base colour, metallic, roughness and emission.
    Vec3 base_color(const SurfacePoint& sp) const noexcept;
    void metallic_roughness(const SurfacePoint& sp, float& metallic,
                            float& roughness) const noexcept;
    float opacity(const SurfacePoint& sp) const noexcept;
    /// Radiance emitted towards sp.wo.
    Vec3 emitted(const SurfacePoint& sp) const noexcept;
    /// Radiance arriving from the environment along unit direction `dir`.
    Vec3 environment(const Vec3& dir) const noexcept;
    bool has_environment() const noexcept { return env_.enabled; }

    /// Samples a light for shading point `sp` with three uniform numbers.
    bool sample_light(const SurfacePoint& sp, float u0, float u1, float u2,
                      LightSample& out) const noexcept;
    /// Solid-angle density with which sample_light() would pick direction `wi` from `from`,
    /// arriving at emissive triangle `prim` at distance `dist` (0 if it is not a light).
    float light_pdf(const Vec3& from, const Vec3& wi, float dist,
                    std::uint32_t prim) const noexcept;
    /// Density of sample_light() choosing the environment along `wi`.
    float environment_pdf(const Vec3& wi) const noexcept;

private:
    RenderScene();
    void apply_normal_map(SurfacePoint& sp, const MaterialDesc& m,
                          std::size_t corner0) const noexcept;
    Vec3 env_lookup(const Vec3& dir) const noexcept;
    void build_lights(const SceneDesc& desc);

    std::unique_ptr<Scene> scene_;
    std::vector<MaterialDesc> materials_;
    std::vector<Texture> textures_;
    std::vector<std::uint32_t> tri_material_;
    std::vector<Vec3> normals_, colors_;
    std::vector<Vec2> uvs_;
    std::vector<std::array<float, 4>> tangents_;
    std::vector<std::string> warnings_;
    std::optional<CameraSpec> camera_;

    struct TriLight {
        std::uint32_t prim;
        float area;
    };
    struct PunctualLight {
        LightDesc desc;
        float cos_inner, cos_outer;
    };
    std::vector<TriLight> tri_lights_;
    std::vector<std::int32_t> prim_light_; ///< prim -> index in light_dist_, -1 if none
    std::vector<PunctualLight> punctual_;
    Distribution1D light_dist_; ///< [tri lights..., punctual..., environment]
    struct Environment {
        bool enabled = false;
        Vec3 color{0, 0, 0};
        float strength = 1, rotation = 0;
        Image map;
        Distribution1D rows;
        std::vector<Distribution1D> cols;
    } env_;
    std::size_t env_light_index_ = 0;
    bool default_lighting_ = false;
    float scene_radius_ = 1;
};

} // namespace tritrace

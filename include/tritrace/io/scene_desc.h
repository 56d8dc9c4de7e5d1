// SPDX-License-Identifier: MIT
// SceneDesc: what a scene file says (meshes, materials, textures, lights, camera, settings),
// independent of the format it came from. The renderer turns it into something it can trace.
#pragma once

#include <tritrace/geometry/mesh.h>
#include <tritrace/math/vec3.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tritrace {

using Vec2 = std::array<float, 2>;

/// An image file a material refers to. Colour textures (base colour, emission) are sRGB-encoded
/// unless they are float images; data textures (normal, metallic-roughness) are linear.
struct TextureDesc {
    std::string path;
    bool srgb = true;
    enum class Wrap { Repeat, Clamp, Mirror } wrap = Wrap::Repeat;
    /// In-memory encoded image (glTF .glb buffers, data: URIs); used instead of `path` if set.
    std::vector<unsigned char> encoded;
};

/// A metallic-roughness material with an optional dielectric specular layer (what MTL's Ks
/// describes) and transmission (glass). Texture ids index SceneDesc::textures, -1 for none.
struct MaterialDesc {
    std::string name;
    Vec3 base_color{0.8f, 0.8f, 0.8f};   ///< linear albedo of the diffuse (or metal) lobe
    int base_color_texture = -1;         ///< multiplies base_color
    float metallic = 0;                  ///< 1: a conductor with F0 = base_color
    float roughness = 0.5f;              ///< perceptual; GGX alpha = roughness^2
    int metallic_roughness_texture = -1; ///< glTF layout: G = roughness, B = metallic
    /// F0 of the dielectric specular layer for metallic = 0 (MTL Ks). Unset: 0.04 from ior 1.5
    /// for glTF materials; OBJ materials without Ks have none.
    std::optional<Vec3> specular;
    float ior = 1.5f;
    float transmission = 0;    ///< 1: glass (refracting dielectric); roughness blurs it
    Vec3 emission{0, 0, 0};    ///< emitted radiance (linear, already scaled by its strength)
    int emission_texture = -1; ///< multiplies emission
    int normal_texture = -1;   ///< tangent-space normal map
    float normal_scale = 1;
    float opacity = 1; ///< 0..1: cut-out (stochastic pass-through) for alpha < 1
    bool two_sided = true;
    /// Emission leaves the front face (the side the corners wind counter-clockwise around)
    /// only, as in pbrt and Mitsuba, unless this is set (glTF doubleSided materials).
    bool emit_back = false;

    /// The default material under a name.
    static MaterialDesc named(std::string n) {
        MaterialDesc m;
        m.name = std::move(n);
        return m;
    }
};

/// Triangles plus the per-corner attributes a file may give (each array empty, or 3 entries per
/// triangle), and a material per triangle (empty: material 0 or the default).
struct MeshDesc {
    std::string name;
    TriangleMesh mesh;
    std::vector<Vec3> normals; ///< shading normals per corner
    std::vector<Vec2> uvs;     ///< texture coordinates per corner
    std::vector<Vec3> colors;  ///< linear vertex colours per corner (multiply the base colour)
    std::vector<std::uint32_t> materials;       ///< index into SceneDesc::materials per triangle
    std::vector<std::array<float, 4>> tangents; ///< per corner: xyz and handedness (optional)
};

/// A row-major 3x4 affine transform (the bottom row is 0 0 0 1).
struct Affine {
    std::array<float, 12> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};

    Vec3 point(const Vec3& p) const noexcept {
        return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
                m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
    }
    Vec3 vector(const Vec3& v) const noexcept {
        return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
                m[8] * v.x + m[9] * v.y + m[10] * v.z};
    }
    /// Transforms a normal by the inverse transpose (not normalised).
    Vec3 normal(const Vec3& n) const noexcept;
    /// this * o (apply o first).
    Affine operator*(const Affine& o) const noexcept;
    bool is_identity() const noexcept { return *this == Affine{}; }
    bool operator==(const Affine&) const = default;

    static Affine translate(const Vec3& t) noexcept;
    static Affine scale(const Vec3& s) noexcept;
    /// Rotation by a unit quaternion (x, y, z, w).
    static Affine rotate(float qx, float qy, float qz, float qw) noexcept;
    /// Rotation about a unit axis by `degrees`.
    static Affine rotate_axis(const Vec3& axis, float degrees) noexcept;
};

/// A placement of mesh `mesh` with `transform`; `material` overrides the mesh's own.
struct InstanceDesc {
    std::uint32_t mesh = 0;
    Affine transform;
    std::optional<std::uint32_t> material;
};

struct LightDesc {
    enum class Type { Point, Spot, Directional } type = Type::Point;
    Vec3 position{0, 0, 0};
    Vec3 direction{0, -1, 0}; ///< where spot and directional lights shine (need not be unit)
    Vec3 color{1, 1, 1};
    /// Point and spot: radiant intensity in W/sr (glTF candela are converted by the loader).
    /// Directional: irradiance on a surface facing the light, in W/m^2.
    float intensity = 1;
    float inner_cone_degrees = 0;  ///< spot: full intensity inside (half angle)
    float outer_cone_degrees = 45; ///< spot: dark outside (half angle)
};

struct EnvironmentDesc {
    Vec3 color{0, 0, 0}; ///< constant radiance (multiplies the map when there is one)
    std::string map;     ///< lat-long .hdr or .exr, +y up
    float strength = 1;
    float rotation_degrees = 0; ///< about +y
};

/// Camera placement; unset fields are framed from the scene's bounds.
struct CameraSpec {
    std::optional<Vec3> eye, target, up;
    std::optional<float> fov_y_degrees;
};

struct SceneDesc {
    std::vector<MeshDesc> meshes;
    std::vector<InstanceDesc> instances; ///< empty: each mesh once, untransformed
    std::vector<MaterialDesc> materials;
    std::vector<TextureDesc> textures;
    std::vector<LightDesc> lights;
    std::optional<EnvironmentDesc> environment;
    std::optional<CameraSpec> camera;
    std::vector<std::string> warnings; ///< non-fatal problems (missing textures, ...)
};

} // namespace tritrace

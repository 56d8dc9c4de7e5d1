// SPDX-License-Identifier: MIT
// load_scene_desc: the scene formats by extension, the JSON scene format, instance flattening.
#include <tritrace/core/file.h>
#include <tritrace/io/scene_io.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

namespace tritrace {

// --- Affine ---------------------------------------------------------------------------------

Affine Affine::operator*(const Affine& o) const noexcept {
    Affine r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) {
            float s = j == 3 ? m[std::size_t(4 * i + 3)] : 0.0f;
            for (int k = 0; k < 3; ++k)
                s += m[std::size_t(4 * i + k)] * o.m[std::size_t(4 * k + j)];
            r.m[std::size_t(4 * i + j)] = s;
        }
    return r;
}

Vec3 Affine::normal(const Vec3& n) const noexcept {
    // Inverse transpose of the linear part = cofactor matrix / det; the scale does not matter.
    const float a = m[0], b = m[1], c = m[2], d = m[4], e = m[5], f = m[6], g = m[8], h = m[9],
                i = m[10];
    const float c00 = e * i - f * h, c01 = f * g - d * i, c02 = d * h - e * g;
    const float c10 = c * h - b * i, c11 = a * i - c * g, c12 = b * g - a * h;
    const float c20 = b * f - c * e, c21 = c * d - a * f, c22 = a * e - b * d;
    const float det = a * c00 + b * c01 + c * c02;
    const float s = det < 0 ? -1.0f : 1.0f; // keep normals on the same side under mirroring
    return Vec3{c00 * n.x + c10 * n.y + c20 * n.z, c01 * n.x + c11 * n.y + c21 * n.z,
                c02 * n.x + c12 * n.y + c22 * n.z} *
           s;
}

Affine Affine::translate(const Vec3& t) noexcept {
    Affine a;
    a.m[3] = t.x, a.m[7] = t.y, a.m[11] = t.z;
    return a;
}

Affine Affine::scale(const Vec3& s) noexcept {
    Affine a;
    a.m[0] = s.x, a.m[5] = s.y, a.m[10] = s.z;
    return a;
}

Affine Affine::rotate(float x, float y, float z, float w) noexcept {
    Affine a;
    a.m = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),     0,
           2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),     0,
           2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y), 0};
    return a;
}

Affine Affine::rotate_axis(const Vec3& axis, float degrees) noexcept {
    const float len = length(axis);
    if (!(len > 0))
        return {};
    const Vec3 u = axis / len;
    const float half = degrees * 3.14159265358979f / 360.0f, s = std::sin(half);
    return rotate(u.x * s, u.y * s, u.z * s, std::cos(half));
}

namespace {

/// Appends `part` to `out`, renumbering meshes, materials and textures; the part's instances
/// (or its meshes, when it has none) are placed with `place`, and take `material` if given.
void merge(SceneDesc& out, SceneDesc part, const Affine& place,
           std::optional<std::uint32_t> material) {
    const auto mesh0 = std::uint32_t(out.meshes.size());
    const auto mat0 = std::uint32_t(out.materials.size());
    const int tex0 = int(out.textures.size());
    for (auto& m : part.materials) {
        for (int* t : {&m.base_color_texture, &m.metallic_roughness_texture, &m.emission_texture,
                       &m.normal_texture})
            if (*t >= 0)
                *t += tex0;
        out.materials.push_back(std::move(m));
    }
    for (auto& t : part.textures)
        out.textures.push_back(std::move(t));
    if (part.instances.empty())
        for (std::uint32_t i = 0; i < part.meshes.size(); ++i)
            part.instances.push_back({i, Affine{}, std::nullopt});
    for (auto& m : part.meshes) {
        for (auto& id : m.materials)
            id += mat0;
        out.meshes.push_back(std::move(m));
    }
    for (auto& inst : part.instances) {
        InstanceDesc placed;
        placed.mesh = inst.mesh + mesh0;
        placed.transform = place * inst.transform;
        if (material)
            placed.material = material;
        else if (inst.material)
            placed.material = *inst.material + mat0;
        out.instances.push_back(placed);
    }
    for (auto& l : part.lights) {
        l.position = place.point(l.position);
        l.direction = place.vector(l.direction);
        out.lights.push_back(l);
    }
    if (!out.camera && part.camera)
        out.camera = part.camera;
    if (!out.environment && part.environment)
        out.environment = part.environment;
    for (auto& w : part.warnings)
        out.warnings.push_back(std::move(w));
}

// --- JSON scene -------------------------------------------------------------------------------

using nlohmann::json;

/// Field access that names the field in every error ("objects[2].scale: ...").
class Reader {
public:
    Reader(const std::string& path)
        : path_(path) {}

    [[noreturn]] void fail(const std::string& where, const std::string& msg) const {
        throw Error{path_, 0, 0, where + ": " + msg};
    }
    float number(const json& j, const std::string& where) const {
        if (!j.is_number())
            fail(where, "expected a number, found " + std::string(j.type_name()));
        const double v = j.get<double>();
        if (!std::isfinite(v) || std::fabs(v) > 3.4e38)
            fail(where, "number out of range");
        return float(v);
    }
    Vec3 vec3(const json& j, const std::string& where) const {
        if (j.is_number()) { // a grey level / uniform scale
            const float v = number(j, where);
            return {v, v, v};
        }
        if (!j.is_array() || j.size() != 3)
            fail(where, "expected 3 numbers");
        return {number(j[0], where + "[0]"), number(j[1], where + "[1]"),
                number(j[2], where + "[2]")};
    }
    /// Colours, intensities and strengths: light cannot be negative.
    float amount(const json& j, const std::string& where) const {
        const float v = number(j, where);
        if (v < 0)
            fail(where, "must not be negative");
        return v;
    }
    Vec3 colour(const json& j, const std::string& where) const {
        const Vec3 v = vec3(j, where);
        if (v.x < 0 || v.y < 0 || v.z < 0)
            fail(where, "must not be negative");
        return v;
    }
    std::string string(const json& j, const std::string& where) const {
        if (!j.is_string())
            fail(where, "expected a string, found " + std::string(j.type_name()));
        return j.get<std::string>();
    }
    void only(const json& obj, const std::string& where,
              std::initializer_list<const char*> keys) const {
        if (!obj.is_object())
            fail(where, "expected an object, found " + std::string(obj.type_name()));
        for (auto it = obj.begin(); it != obj.end(); ++it)
            if (std::none_of(keys.begin(), keys.end(),
                             [&](const char* k) { return it.key() == k; }))
                fail(where, "unknown key '" + it.key() + "'");
    }

private:
    const std::string& path_;
};

MaterialDesc json_material(const Reader& r, const json& j, const std::string& where,
                           const std::string& name, const std::filesystem::path& dir,
                           SceneDesc& scene) {
    r.only(j, where,
           {"base_color", "base_color_texture", "metallic", "roughness", "specular", "ior",
            "transmission", "emission", "emission_strength", "two_sided_emission", "opacity",
            "normal_texture"});
    MaterialDesc m;
    m.name = name;
    auto tex = [&](const char* key, bool srgb) {
        TextureDesc t;
        t.path = (dir / r.string(j[key], where + "." + key)).string();
        t.srgb = srgb;
        scene.textures.push_back(t);
        return int(scene.textures.size() - 1);
    };
    if (j.contains("base_color"))
        m.base_color = r.colour(j["base_color"], where + ".base_color");
    if (j.contains("base_color_texture"))
        m.base_color_texture = tex("base_color_texture", true);
    if (j.contains("normal_texture"))
        m.normal_texture = tex("normal_texture", false);
    auto unit = [&](const char* key, float& out) {
        if (j.contains(key)) {
            out = r.number(j[key], where + "." + key);
            if (out < 0 || out > 1)
                r.fail(where + "." + key, "must be in [0, 1]");
        }
    };
    unit("metallic", m.metallic);
    unit("roughness", m.roughness);
    unit("transmission", m.transmission);
    unit("opacity", m.opacity);
    if (j.contains("specular"))
        m.specular = r.colour(j["specular"], where + ".specular");
    if (j.contains("ior")) {
        m.ior = r.number(j["ior"], where + ".ior");
        if (m.ior < 1 || m.ior > 4)
            r.fail(where + ".ior", "must be in [1, 4]");
    }
    if (j.contains("emission"))
        m.emission = r.colour(j["emission"], where + ".emission");
    if (j.contains("two_sided_emission")) {
        if (!j["two_sided_emission"].is_boolean())
            r.fail(where + ".two_sided_emission", "expected true or false");
        m.emit_back = j["two_sided_emission"].get<bool>();
    }
    if (j.contains("emission_strength"))
        m.emission = m.emission * r.amount(j["emission_strength"], where + ".emission_strength");
    return m;
}

Affine json_transform(const Reader& r, const json& o, const std::string& where) {
    Affine a;
    if (o.contains("matrix")) {
        const json& m = o["matrix"];
        if (!m.is_array() || (m.size() != 12 && m.size() != 16))
            r.fail(where + ".matrix", "expected 12 or 16 numbers (row-major)");
        for (std::size_t i = 0; i < 12; ++i)
            a.m[i] = r.number(m[i], where + ".matrix");
        return a;
    }
    // translate * rotate * scale, as in glTF.
    if (o.contains("translate"))
        a = a * Affine::translate(r.vec3(o["translate"], where + ".translate"));
    if (o.contains("rotate")) {
        const json& rot = o["rotate"];
        if (!rot.is_array() || rot.size() != 4)
            r.fail(where + ".rotate", "expected [axis_x, axis_y, axis_z, degrees]");
        const Vec3 axis{r.number(rot[0], where + ".rotate"), r.number(rot[1], where + ".rotate"),
                        r.number(rot[2], where + ".rotate")};
        if (!(length(axis) > 0))
            r.fail(where + ".rotate", "zero rotation axis");
        a = a * Affine::rotate_axis(axis, r.number(rot[3], where + ".rotate"));
    }
    if (o.contains("scale"))
        a = a * Affine::scale(r.vec3(o["scale"], where + ".scale"));
    return a;
}

std::size_t line_of(std::string_view text, std::size_t byte) {
    return 1 + std::size_t(std::count(
                   text.begin(), text.begin() + std::ptrdiff_t(std::min(byte, text.size())), '\n'));
}

} // namespace

Expected<SceneDesc> load_json_scene(const std::string& path, const LoadLimits& limits,
                                    std::string* settings) {
    auto bytes = read_file(path, limits.max_file_bytes);
    if (!bytes)
        return bytes.error();
    return parse_json_scene(std::string_view(bytes->data(), bytes->size()), path, limits, settings);
}

Expected<SceneDesc> parse_json_scene(std::string_view text, const std::string& path,
                                     const LoadLimits& limits, std::string* settings) {
    json doc;
    try {
        doc = json::parse(text.begin(), text.end());
    } catch (const json::parse_error& e) {
        std::string msg = e.what();
        if (auto p = msg.find("parse error"); p != std::string::npos)
            msg = msg.substr(p);
        return Error{path, e.byte ? line_of(text, e.byte - 1) : 0, 0, "invalid JSON: " + msg};
    } catch (const json::exception& e) { // e.g. a number too large for a double
        return Error{path, 0, 0, std::string("invalid JSON: ") + e.what()};
    }
    const Reader r(path);
    const std::filesystem::path dir = std::filesystem::path(path).parent_path();
    SceneDesc scene;
    try {
        r.only(doc, "scene", {"camera", "environment", "lights", "materials", "objects", "render"});
        // Named materials first, so objects can refer to them.
        std::map<std::string, std::uint32_t> named;
        if (doc.contains("materials")) {
            if (!doc["materials"].is_object())
                r.fail("materials", "expected an object of name: material");
            for (auto it = doc["materials"].begin(); it != doc["materials"].end(); ++it) {
                named[it.key()] = std::uint32_t(scene.materials.size());
                MaterialDesc m =
                    json_material(r, it.value(), "materials." + it.key(), it.key(), dir, scene);
                scene.materials.push_back(std::move(m));
            }
        }
        if (!doc.contains("objects") || !doc["objects"].is_array() || doc["objects"].empty())
            r.fail("objects", "expected a non-empty array of objects");
        for (std::size_t i = 0; i < doc["objects"].size(); ++i) {
            const json& o = doc["objects"][i];
            const std::string where = "objects[" + std::to_string(i) + "]";
            r.only(o, where, {"file", "material", "translate", "rotate", "scale", "matrix"});
            if (!o.contains("file"))
                r.fail(where, "needs a \"file\"");
            const std::string file = (dir / r.string(o["file"], where + ".file")).string();
            if (lower_extension(file) == ".json")
                r.fail(where + ".file", "scene files cannot include other scene files");
            std::optional<std::uint32_t> mat;
            if (o.contains("material")) {
                const json& mj = o["material"];
                if (mj.is_string()) {
                    auto it = named.find(mj.get<std::string>());
                    if (it == named.end())
                        r.fail(where + ".material",
                               "no material named '" + mj.get<std::string>() + "'");
                    mat = it->second;
                } else {
                    mat = std::uint32_t(scene.materials.size());
                    MaterialDesc m = json_material(r, mj, where + ".material", where, dir, scene);
                    scene.materials.push_back(std::move(m));
                }
            }
            auto part = load_scene_desc(file, limits, nullptr);
            if (!part)
                return part.error();
            merge(scene, std::move(*part), json_transform(r, o, where), mat);
        }
        if (doc.contains("camera")) {
            const json& c = doc["camera"];
            r.only(c, "camera", {"eye", "target", "up", "fov"});
            CameraSpec spec;
            if (c.contains("eye"))
                spec.eye = r.vec3(c["eye"], "camera.eye");
            if (c.contains("target"))
                spec.target = r.vec3(c["target"], "camera.target");
            if (c.contains("up"))
                spec.up = r.vec3(c["up"], "camera.up");
            if (c.contains("fov")) {
                spec.fov_y_degrees = r.number(c["fov"], "camera.fov");
                if (!(*spec.fov_y_degrees > 0 && *spec.fov_y_degrees < 180))
                    r.fail("camera.fov", "must be in (0, 180) degrees");
            }
            scene.camera = spec; // the file's camera wins over one from a glTF object
        }
        if (doc.contains("environment")) {
            const json& e = doc["environment"];
            r.only(e, "environment", {"color", "map", "strength", "rotation"});
            EnvironmentDesc env;
            if (e.contains("color"))
                env.color = r.colour(e["color"], "environment.color");
            if (e.contains("map")) {
                env.map = (dir / r.string(e["map"], "environment.map")).string();
                if (!e.contains("color"))
                    env.color = {1, 1, 1};
            }
            if (e.contains("strength"))
                env.strength = r.amount(e["strength"], "environment.strength");
            if (e.contains("rotation"))
                env.rotation_degrees = r.number(e["rotation"], "environment.rotation");
            scene.environment = env;
        }
        if (doc.contains("lights")) {
            if (!doc["lights"].is_array())
                r.fail("lights", "expected an array");
            for (std::size_t i = 0; i < doc["lights"].size(); ++i) {
                const json& l = doc["lights"][i];
                const std::string where = "lights[" + std::to_string(i) + "]";
                r.only(l, where,
                       {"type", "position", "direction", "color", "intensity", "inner_cone",
                        "outer_cone"});
                LightDesc d;
                const std::string type =
                    l.contains("type") ? r.string(l["type"], where + ".type") : "point";
                if (type == "point")
                    d.type = LightDesc::Type::Point;
                else if (type == "spot")
                    d.type = LightDesc::Type::Spot;
                else if (type == "directional")
                    d.type = LightDesc::Type::Directional;
                else
                    r.fail(where + ".type",
                           "must be point, spot or directional, not '" + type + "'");
                if (l.contains("position"))
                    d.position = r.vec3(l["position"], where + ".position");
                if (l.contains("direction"))
                    d.direction = r.vec3(l["direction"], where + ".direction");
                if (d.type != LightDesc::Type::Point && !(length(d.direction) > 0))
                    r.fail(where + ".direction", "must not be zero");
                if (l.contains("color"))
                    d.color = r.colour(l["color"], where + ".color");
                if (l.contains("intensity"))
                    d.intensity = r.amount(l["intensity"], where + ".intensity");
                if (l.contains("inner_cone"))
                    d.inner_cone_degrees = r.number(l["inner_cone"], where + ".inner_cone");
                if (l.contains("outer_cone"))
                    d.outer_cone_degrees = r.number(l["outer_cone"], where + ".outer_cone");
                if (d.type == LightDesc::Type::Spot &&
                    !(d.outer_cone_degrees > 0 && d.outer_cone_degrees <= 90 &&
                      d.inner_cone_degrees >= 0 && d.inner_cone_degrees <= d.outer_cone_degrees))
                    r.fail(where, "spot cones must satisfy 0 <= inner_cone <= outer_cone <= 90");
                scene.lights.push_back(d);
            }
        }
        if (settings)
            *settings = doc.contains("render") ? doc["render"].dump() : "";
    } catch (const Error& e) {
        return e;
    } catch (const json::exception& e) { // a type the checks above did not expect
        return Error{path, 0, 0, std::string("invalid scene: ") + e.what()};
    }
    return scene;
}

Expected<SceneDesc> load_scene_desc(const std::string& path, const LoadLimits& limits,
                                    std::string* settings) {
    if (settings)
        settings->clear();
    const std::string ext = lower_extension(path);
    if (ext == ".json")
        return load_json_scene(path, limits, settings);
    if (ext == ".gltf" || ext == ".glb")
        return load_gltf(path, limits);
    if (ext != ".obj" && ext != ".ply" && ext != ".stl")
        return Error{path, 0, 0,
                     "unknown scene format (expected .obj, .ply, .stl, .gltf, .glb or .json)"};
    auto bytes = read_file(path, limits.max_file_bytes);
    if (!bytes)
        return bytes.error();
    const std::string_view view(bytes->data(), bytes->size());
    if (ext == ".obj")
        return parse_obj_scene(view, path, limits);
    if (ext == ".ply")
        return parse_ply_scene(view, path);
    return parse_stl(view, path);
}

MeshDesc flatten(const SceneDesc& scene) {
    MeshDesc out;
    std::vector<InstanceDesc> instances = scene.instances;
    if (instances.empty())
        for (std::uint32_t i = 0; i < scene.meshes.size(); ++i)
            instances.push_back({i, Affine{}, std::nullopt});
    std::size_t tris = 0, verts = 0;
    bool normals = false, uvs = false, colors = false, tangents = false;
    for (const auto& inst : instances) {
        const MeshDesc& m = scene.meshes[inst.mesh];
        tris += m.mesh.triangle_count();
        verts += m.mesh.vertex_count();
        normals |= !m.normals.empty();
        uvs |= !m.uvs.empty();
        colors |= !m.colors.empty();
        tangents |= !m.tangents.empty();
    }
    out.mesh.vertices.reserve(verts);
    out.mesh.triangles.reserve(tris);
    out.materials.reserve(tris);
    constexpr float nan = std::numeric_limits<float>::quiet_NaN();
    for (const auto& inst : instances) {
        const MeshDesc& m = scene.meshes[inst.mesh];
        const auto v0 = std::uint32_t(out.mesh.vertices.size());
        const bool identity = inst.transform.is_identity();
        for (const Vec3& p : m.mesh.vertices)
            out.mesh.vertices.push_back(identity ? p : inst.transform.point(p));
        for (std::size_t t = 0; t < m.mesh.triangle_count(); ++t) {
            const auto& tri = m.mesh.triangles[t];
            out.mesh.triangles.push_back({tri[0] + v0, tri[1] + v0, tri[2] + v0});
            out.materials.push_back(inst.material         ? *inst.material
                                    : m.materials.empty() ? kDefaultMaterial
                                                          : m.materials[t]);
            for (int k = 0; k < 3; ++k) {
                const std::size_t c = 3 * t + std::size_t(k);
                if (normals)
                    out.normals.push_back(m.normals.empty() ? Vec3{nan, nan, nan}
                                          : identity        ? m.normals[c]
                                                            : inst.transform.normal(m.normals[c]));
                if (uvs)
                    out.uvs.push_back(m.uvs.empty() ? Vec2{0, 0} : m.uvs[c]);
                if (colors)
                    out.colors.push_back(m.colors.empty() ? Vec3{1, 1, 1} : m.colors[c]);
                if (tangents) {
                    std::array<float, 4> tan{nan, nan, nan, 1};
                    if (!m.tangents.empty()) {
                        tan = m.tangents[c];
                        const Vec3 v = inst.transform.vector({tan[0], tan[1], tan[2]});
                        tan = {v.x, v.y, v.z, tan[3]};
                    }
                    out.tangents.push_back(tan);
                }
            }
        }
    }
    return out;
}

} // namespace tritrace

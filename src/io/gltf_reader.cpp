// SPDX-License-Identifier: MIT
// glTF 2.0 through tinygltf (Debian's libtinygltf-dev): the node hierarchy flattened into mesh
// instances, PBR metallic-roughness materials, the first camera, KHR_lights_punctual.
// Images are not decoded here: their encoded bytes go to the renderer's texture loader.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_INCLUDE_STB_IMAGE
#define TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE
#include <tritrace/core/file.h>
#include <tritrace/io/scene_io.h>

#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace tritrace {

namespace {

constexpr float kPi = 3.14159265358979f;

/// Keeps the encoded bytes of every image (file or buffer) for the renderer to decode.
bool keep_encoded(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                  const unsigned char* bytes, int size, void*) {
    image->image.assign(bytes, bytes + size);
    image->as_is = true;
    return true;
}

class GltfReader {
public:
    GltfReader(const tinygltf::Model& model, const std::string& path)
        : m_(model)
        , path_(path) {}

    Expected<SceneDesc> run() {
        for (std::size_t i = 0; i < m_.materials.size(); ++i)
            out_.materials.push_back(material(m_.materials[i]));
        const std::uint32_t fallback = std::uint32_t(out_.materials.size());
        out_.materials.push_back(MaterialDesc::named("default"));
        default_material_ = fallback;
        const int scene = m_.defaultScene >= 0 ? m_.defaultScene : 0;
        if (!m_.scenes.empty()) {
            if (std::size_t(scene) >= m_.scenes.size())
                return fail("default scene " + std::to_string(scene) + " does not exist");
            for (int n : m_.scenes[std::size_t(scene)].nodes)
                if (auto e = visit(n, Affine{}, 0))
                    return *e;
        } else {
            for (std::size_t n = 0; n < m_.nodes.size(); ++n)
                if (auto e = visit(int(n), Affine{}, 0))
                    return *e;
        }
        if (out_.meshes.empty())
            return fail("no triangle meshes in the scene");
        return std::move(out_);
    }

private:
    Error fail(std::string msg) const { return Error{path_, 0, 0, std::move(msg)}; }

    static Affine node_transform(const tinygltf::Node& n) {
        Affine a;
        if (n.matrix.size() == 16) { // column-major 4x4
            for (int r = 0; r < 3; ++r)
                for (int c = 0; c < 4; ++c)
                    a.m[std::size_t(4 * r + c)] = float(n.matrix[std::size_t(4 * c + r)]);
            return a;
        }
        if (n.translation.size() == 3)
            a = a * Affine::translate({float(n.translation[0]), float(n.translation[1]),
                                       float(n.translation[2])});
        if (n.rotation.size() == 4)
            a = a * Affine::rotate(float(n.rotation[0]), float(n.rotation[1]), float(n.rotation[2]),
                                   float(n.rotation[3]));
        if (n.scale.size() == 3)
            a = a * Affine::scale({float(n.scale[0]), float(n.scale[1]), float(n.scale[2])});
        return a;
    }

    std::optional<Error> visit(int index, const Affine& parent, int depth) {
        if (index < 0 || std::size_t(index) >= m_.nodes.size())
            return fail("node " + std::to_string(index) + " does not exist");
        if (depth > 64)
            return fail("node hierarchy deeper than 64 (a cycle?)");
        const tinygltf::Node& n = m_.nodes[std::size_t(index)];
        const Affine world = parent * node_transform(n);
        if (n.mesh >= 0)
            if (auto e = mesh_instance(n.mesh, world))
                return e;
        if (n.camera >= 0 && !out_.camera && std::size_t(n.camera) < m_.cameras.size()) {
            const auto& cam = m_.cameras[std::size_t(n.camera)];
            if (cam.type == "perspective") {
                CameraSpec spec;
                spec.eye = world.point({0, 0, 0});
                spec.target = world.point({0, 0, -1});
                spec.up = world.vector({0, 1, 0});
                spec.fov_y_degrees = float(cam.perspective.yfov * 180.0 / kPi);
                out_.camera = spec;
            }
        }
        if (auto it = n.extensions.find("KHR_lights_punctual"); it != n.extensions.end()) {
            const int li = it->second.Has("light") ? it->second.Get("light").GetNumberAsInt() : -1;
            if (li >= 0 && std::size_t(li) < m_.lights.size())
                light(m_.lights[std::size_t(li)], world);
        }
        for (int c : n.children)
            if (auto e = visit(c, world, depth + 1))
                return e;
        return std::nullopt;
    }

    void light(const tinygltf::Light& l, const Affine& world) {
        LightDesc d;
        if (l.color.size() == 3)
            d.color = {float(l.color[0]), float(l.color[1]), float(l.color[2])};
        // Photometric to radiometric at 683 lm/W (as Blender's importer does).
        d.intensity = float(l.intensity / 683.0);
        d.position = world.point({0, 0, 0});
        d.direction = world.vector({0, 0, -1});
        if (l.type == "directional") {
            d.type = LightDesc::Type::Directional;
        } else if (l.type == "spot") {
            d.type = LightDesc::Type::Spot;
            d.inner_cone_degrees = float(l.spot.innerConeAngle * 180.0 / kPi);
            d.outer_cone_degrees = float(l.spot.outerConeAngle * 180.0 / kPi);
        } else {
            d.type = LightDesc::Type::Point;
        }
        out_.lights.push_back(d);
    }

    int texture(int tex_index, bool srgb) {
        if (tex_index < 0 || std::size_t(tex_index) >= m_.textures.size())
            return -1;
        const auto& t = m_.textures[std::size_t(tex_index)];
        if (t.source < 0 || std::size_t(t.source) >= m_.images.size())
            return -1;
        const auto& img = m_.images[std::size_t(t.source)];
        TextureDesc d;
        d.srgb = srgb;
        d.encoded = img.image;
        d.path = img.uri.empty() ? path_ + "#image" + std::to_string(t.source)
                                 : (std::filesystem::path(path_).parent_path() / img.uri).string();
        if (t.sampler >= 0 && std::size_t(t.sampler) < m_.samplers.size()) {
            const int w = m_.samplers[std::size_t(t.sampler)].wrapS;
            d.wrap = w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? TextureDesc::Wrap::Clamp
                     : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? TextureDesc::Wrap::Mirror
                                                                  : TextureDesc::Wrap::Repeat;
        }
        if (d.encoded.empty())
            out_.warnings.push_back(path_ + ": image " + std::to_string(t.source) +
                                    " could not be read; its material uses plain colours");
        out_.textures.push_back(std::move(d));
        return int(out_.textures.size() - 1);
    }

    MaterialDesc material(const tinygltf::Material& g) {
        MaterialDesc m;
        m.name = g.name;
        const auto& pbr = g.pbrMetallicRoughness;
        if (pbr.baseColorFactor.size() == 4) {
            m.base_color = {float(pbr.baseColorFactor[0]), float(pbr.baseColorFactor[1]),
                            float(pbr.baseColorFactor[2])};
            if (g.alphaMode == "BLEND")
                m.opacity = float(pbr.baseColorFactor[3]);
        }
        m.metallic = float(pbr.metallicFactor);
        m.roughness = float(pbr.roughnessFactor);
        m.base_color_texture = texture(pbr.baseColorTexture.index, true);
        m.metallic_roughness_texture = texture(pbr.metallicRoughnessTexture.index, false);
        m.normal_texture = texture(g.normalTexture.index, false);
        m.normal_scale = float(g.normalTexture.scale);
        m.specular = Vec3{0.04f, 0.04f, 0.04f};
        float strength = 1;
        if (auto it = g.extensions.find("KHR_materials_emissive_strength");
            it != g.extensions.end())
            if (it->second.Has("emissiveStrength"))
                strength = float(it->second.Get("emissiveStrength").GetNumberAsDouble());
        if (g.emissiveFactor.size() == 3)
            m.emission = Vec3{float(g.emissiveFactor[0]), float(g.emissiveFactor[1]),
                              float(g.emissiveFactor[2])} *
                         strength;
        m.emission_texture = texture(g.emissiveTexture.index, true);
        if (auto it = g.extensions.find("KHR_materials_ior"); it != g.extensions.end())
            if (it->second.Has("ior"))
                m.ior = float(it->second.Get("ior").GetNumberAsDouble());
        if (auto it = g.extensions.find("KHR_materials_transmission"); it != g.extensions.end())
            if (it->second.Has("transmissionFactor"))
                m.transmission = float(it->second.Get("transmissionFactor").GetNumberAsDouble());
        if (m.ior >= 1.0f) {
            const float f = (m.ior - 1) / (m.ior + 1);
            m.specular = Vec3{f * f, f * f, f * f};
        }
        m.two_sided = g.doubleSided;
        m.emit_back = g.doubleSided;
        return m;
    }

    /// Element `i` of an accessor as up to 4 floats (normalized integers mapped to [0, 1]).
    struct View {
        const unsigned char* data = nullptr;
        std::size_t stride = 0, count = 0;
        int type = 0, components = 0;
        bool normalized = false;

        float component(std::size_t i, int c) const {
            const unsigned char* p = data + i * stride;
            switch (type) {
            case TINYGLTF_COMPONENT_TYPE_FLOAT: {
                float f;
                std::memcpy(&f, p + 4 * c, 4);
                return f;
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
                return normalized ? p[c] / 255.0f : float(p[c]);
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
                std::uint16_t s;
                std::memcpy(&s, p + 2 * c, 2);
                return normalized ? s / 65535.0f : float(s);
            }
            case TINYGLTF_COMPONENT_TYPE_BYTE:
                return normalized ? std::max(float(std::int8_t(p[c])) / 127.0f, -1.0f)
                                  : float(std::int8_t(p[c]));
            case TINYGLTF_COMPONENT_TYPE_SHORT: {
                std::int16_t s;
                std::memcpy(&s, p + 2 * c, 2);
                return normalized ? std::max(s / 32767.0f, -1.0f) : float(s);
            }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
                std::uint32_t u;
                std::memcpy(&u, p + 4 * c, 4);
                return float(u);
            }
            }
            return 0;
        }
        std::uint32_t index(std::size_t i) const {
            const unsigned char* p = data + i * stride;
            if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE)
                return p[0];
            if (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
                std::uint16_t s;
                std::memcpy(&s, p, 2);
                return s;
            }
            std::uint32_t u;
            std::memcpy(&u, p, 4);
            return u;
        }
    };

    /// A strided view of `count` elements in buffer view `bv_index` at `offset`.
    Expected<View> raw_view(int bv_index, std::size_t offset, std::size_t count, int ctype,
                            int components, bool normalized, const std::string& what) const {
        if (bv_index < 0 || std::size_t(bv_index) >= m_.bufferViews.size())
            return fail(what + ": buffer view " + std::to_string(bv_index) + " does not exist");
        const auto& bv = m_.bufferViews[std::size_t(bv_index)];
        if (bv.buffer < 0 || std::size_t(bv.buffer) >= m_.buffers.size())
            return fail(what + ": buffer view without a buffer");
        const auto& buf = m_.buffers[std::size_t(bv.buffer)].data;
        View v;
        v.type = ctype;
        v.components = components;
        const int csize = tinygltf::GetComponentSizeInBytes(std::uint32_t(ctype));
        if (components <= 0 || csize <= 0)
            return fail(what + ": bad accessor type");
        const std::size_t elem = std::size_t(components) * std::size_t(csize);
        v.stride = bv.byteStride ? bv.byteStride : elem;
        v.count = count;
        v.normalized = normalized;
        const std::size_t begin = bv.byteOffset + offset;
        const std::size_t need = count ? (count - 1) * v.stride + elem : 0;
        if (bv.byteOffset > buf.size() || bv.byteLength > buf.size() - bv.byteOffset ||
            begin > buf.size() || need > buf.size() - begin)
            return fail(what + " reaches past the end of its buffer");
        v.data = buf.data() + begin;
        return v;
    }

    const tinygltf::Accessor* accessor(int index) const {
        return index >= 0 && std::size_t(index) < m_.accessors.size()
                   ? &m_.accessors[std::size_t(index)]
                   : nullptr;
    }

    /// Accessor `index` as floats (`components` per element; normalized integers mapped to
    /// [0, 1] or [-1, 1]), with sparse substitutions applied and an accessor without a buffer
    /// view read as zeros, as the specification says.
    Expected<std::vector<float>> floats(int index, int& components, const std::string& what) const {
        const tinygltf::Accessor* a = accessor(index);
        if (!a)
            return fail(what + ": accessor " + std::to_string(index) + " does not exist");
        components = tinygltf::GetNumComponentsInType(std::uint32_t(a->type));
        if (components <= 0 || components > 16)
            return fail(what + ": bad accessor type");
        const std::size_t count = a->count;
        if (count > (std::size_t(1) << 31))
            return fail(what + ": accessor too large");
        std::vector<float> out(count * std::size_t(components), 0.0f);
        if (a->bufferView >= 0) {
            auto v = raw_view(a->bufferView, a->byteOffset, count, a->componentType, components,
                              a->normalized, what + " (accessor " + std::to_string(index) + ")");
            if (!v)
                return v.error();
            for (std::size_t i = 0; i < count; ++i)
                for (int c = 0; c < components; ++c)
                    out[i * std::size_t(components) + std::size_t(c)] = v->component(i, c);
        }
        if (a->sparse.isSparse) {
            const std::size_t n = std::size_t(std::max(0, a->sparse.count));
            auto iv =
                raw_view(a->sparse.indices.bufferView,
                         std::size_t(std::max(0, a->sparse.indices.byteOffset)), n,
                         a->sparse.indices.componentType, 1, false, what + " (sparse indices)");
            if (!iv)
                return iv.error();
            auto vv = raw_view(
                a->sparse.values.bufferView, std::size_t(std::max(0, a->sparse.values.byteOffset)),
                n, a->componentType, components, a->normalized, what + " (sparse values)");
            if (!vv)
                return vv.error();
            for (std::size_t k = 0; k < n; ++k) {
                const std::uint32_t i = iv->index(k);
                if (i >= count)
                    return fail(what + ": sparse index " + std::to_string(i) + " out of range");
                for (int c = 0; c < components; ++c)
                    out[std::size_t(i) * std::size_t(components) + std::size_t(c)] =
                        vv->component(k, c);
            }
        }
        return out;
    }

    Expected<std::vector<std::uint32_t>> index_list(int index, const std::string& what) const {
        const tinygltf::Accessor* a = accessor(index);
        if (!a)
            return fail(what + ": index accessor " + std::to_string(index) + " does not exist");
        if (a->componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
            a->componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
            a->componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
            return fail(what + ": indices must be unsigned integers");
        if (a->sparse.isSparse || a->bufferView < 0) {
            int comps = 0;
            auto f = floats(index, comps, what);
            if (!f)
                return f.error();
            std::vector<std::uint32_t> out(f->size());
            for (std::size_t i = 0; i < out.size(); ++i)
                out[i] = std::uint32_t((*f)[i]);
            return out;
        }
        auto v = raw_view(a->bufferView, a->byteOffset, a->count, a->componentType, 1, false,
                          what + " (indices)");
        if (!v)
            return v.error();
        std::vector<std::uint32_t> out(a->count);
        for (std::size_t i = 0; i < out.size(); ++i)
            out[i] = v->index(i);
        return out;
    }

    std::optional<Error> mesh_instance(int mesh_index, const Affine& world) {
        if (std::size_t(mesh_index) >= m_.meshes.size())
            return fail("mesh " + std::to_string(mesh_index) + " does not exist");
        const auto& gm = m_.meshes[std::size_t(mesh_index)];
        for (std::size_t pi = 0; pi < gm.primitives.size(); ++pi) {
            const auto& prim = gm.primitives[pi];
            if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
                prim.mode != TINYGLTF_MODE_TRIANGLE_FAN && prim.mode != -1) {
                out_.warnings.push_back(path_ + ": mesh '" + gm.name + "' primitive " +
                                        std::to_string(pi) + " is points or lines; skipped");
                continue;
            }
            // One MeshDesc per (mesh, primitive), shared by every node that uses it.
            const auto key = std::make_pair(mesh_index, int(pi));
            auto found = built_.find(key);
            if (found == built_.end()) {
                auto m = build_primitive(gm, prim);
                if (!m)
                    return m.error();
                found = built_.emplace(key, std::uint32_t(out_.meshes.size())).first;
                out_.meshes.push_back(std::move(*m));
            }
            InstanceDesc inst;
            inst.mesh = found->second;
            inst.transform = world;
            out_.instances.push_back(inst);
        }
        return std::nullopt;
    }

    Expected<MeshDesc> build_primitive(const tinygltf::Mesh& gm, const tinygltf::Primitive& prim) {
        const std::string what = "mesh '" + gm.name + "'";
        auto pos_it = prim.attributes.find("POSITION");
        if (pos_it == prim.attributes.end())
            return fail(what + " has a primitive without POSITION");
        int pc = 0;
        auto pos = floats(pos_it->second, pc, what + " POSITION");
        if (!pos)
            return pos.error();
        if (pc != 3)
            return fail(what + ": POSITION must be VEC3");
        const std::size_t nv = pos->size() / 3;
        MeshDesc d;
        d.name = gm.name;
        d.mesh.vertices.resize(nv);
        for (std::size_t i = 0; i < nv; ++i) {
            d.mesh.vertices[i] = {(*pos)[3 * i], (*pos)[3 * i + 1], (*pos)[3 * i + 2]};
            if (!is_finite(d.mesh.vertices[i]))
                return fail(what + ": non-finite POSITION " + std::to_string(i));
        }
        std::vector<std::uint32_t> idx;
        if (prim.indices >= 0) {
            auto il = index_list(prim.indices, what);
            if (!il)
                return il.error();
            idx = std::move(*il);
            for (std::uint32_t i : idx)
                if (i >= nv)
                    return fail(what + ": index " + std::to_string(i) + " out of range (" +
                                std::to_string(nv) + " vertices)");
        } else {
            idx.resize(nv);
            for (std::size_t i = 0; i < idx.size(); ++i)
                idx[i] = std::uint32_t(i);
        }
        // Strips and fans to a triangle list (every other strip triangle flipped to keep the
        // winding).
        if (prim.mode == TINYGLTF_MODE_TRIANGLE_STRIP || prim.mode == TINYGLTF_MODE_TRIANGLE_FAN) {
            std::vector<std::uint32_t> list;
            for (std::size_t i = 0; i + 2 < idx.size(); ++i) {
                if (prim.mode == TINYGLTF_MODE_TRIANGLE_FAN)
                    list.insert(list.end(), {idx[0], idx[i + 1], idx[i + 2]});
                else if (i % 2 == 0)
                    list.insert(list.end(), {idx[i], idx[i + 1], idx[i + 2]});
                else
                    list.insert(list.end(), {idx[i + 1], idx[i], idx[i + 2]});
            }
            idx = std::move(list);
        }
        const std::size_t tris = idx.size() / 3;
        d.mesh.triangles.resize(tris);
        for (std::size_t t = 0; t < tris; ++t)
            d.mesh.triangles[t] = {idx[3 * t], idx[3 * t + 1], idx[3 * t + 2]};
        // Per-vertex attributes, expanded per corner.
        auto corners = [&](const char* name, int want, auto&& store) -> std::optional<Error> {
            auto it = prim.attributes.find(name);
            if (it == prim.attributes.end())
                return std::nullopt;
            int comps = 0;
            auto v = floats(it->second, comps, what + " " + name);
            if (!v)
                return v.error();
            if (v->size() / std::size_t(std::max(comps, 1)) < nv || comps < want)
                return fail(what + ": " + name + " has too few entries");
            for (std::size_t c = 0; c < 3 * tris; ++c)
                store(v->data() + std::size_t(idx[c]) * std::size_t(comps));
            return std::nullopt;
        };
        if (auto e = corners("NORMAL", 3, [&](const float* f) {
                d.normals.push_back({f[0], f[1], f[2]});
            }))
            return *e;
        if (auto e = corners("TEXCOORD_0", 2, [&](const float* f) {
                d.uvs.push_back({f[0], 1.0f - f[1]}); // glTF: v down
            }))
            return *e;
        if (auto e = corners("COLOR_0", 3, [&](const float* f) {
                d.colors.push_back({f[0], f[1], f[2]});
            }))
            return *e;
        if (auto e = corners("TANGENT", 4, [&](const float* f) {
                d.tangents.push_back({f[0], f[1], f[2], f[3]});
            }))
            return *e;
        const std::uint32_t mat =
            prim.material >= 0 && std::size_t(prim.material) < m_.materials.size()
                ? std::uint32_t(prim.material)
                : default_material_;
        d.materials.assign(tris, mat);
        return d;
    }

    const tinygltf::Model& m_;
    const std::string& path_;
    SceneDesc out_;
    std::uint32_t default_material_ = 0;
    std::map<std::pair<int, int>, std::uint32_t> built_;
};

} // namespace

Expected<SceneDesc> parse_gltf(std::string_view bytes, const std::string& path, bool binary) {
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(keep_encoded, nullptr);
    tinygltf::Model model;
    std::string err, warn;
    const std::string base = std::filesystem::path(path).parent_path().string();
    bool ok = false;
    try {
        ok = binary
                 ? loader.LoadBinaryFromMemory(&model, &err, &warn,
                                               reinterpret_cast<const unsigned char*>(bytes.data()),
                                               static_cast<unsigned int>(bytes.size()), base)
                 : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(),
                                              static_cast<unsigned int>(bytes.size()), base);
    } catch (const std::exception& e) { // nlohmann::json throws on some malformed input
        err = e.what();
    }
    if (!ok) {
        while (!err.empty() && (err.back() == '\n' || err.back() == ' '))
            err.pop_back();
        return Error{path, 0, 0, "not a valid glTF file: " + (err.empty() ? "unknown error" : err)};
    }
    // extensionsRequired: "required to properly load this asset" (the glTF 2.0 specification).
    // Reading around one (Draco- or meshopt-compressed buffers, say) would give wrong geometry.
    constexpr std::string_view kSupported[] = {
        "KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_materials_ior",
        "KHR_materials_transmission", "KHR_mesh_quantization"};
    for (const std::string& ext : model.extensionsRequired)
        if (std::find(std::begin(kSupported), std::end(kSupported), ext) == std::end(kSupported)) {
            std::string known;
            for (std::string_view k : kSupported)
                known += (known.empty() ? "" : ", ") + std::string(k);
            return Error{path, 0, 0,
                         "requires the glTF extension '" + ext +
                             "', which tritrace does not read (it reads " + known + ")"};
        }
    auto scene = GltfReader(model, path).run();
    if (scene && !warn.empty())
        scene->warnings.push_back(path + ": " + warn);
    return scene;
}

Expected<SceneDesc> load_gltf(const std::string& path, const LoadLimits& limits) {
    auto bytes = read_file(path, std::min<std::size_t>(limits.max_file_bytes, 0xFFFFFFFFu));
    if (!bytes)
        return bytes.error();
    return parse_gltf(std::string_view(bytes->data(), bytes->size()), path,
                      lower_extension(path) == ".glb");
}

} // namespace tritrace

// SPDX-License-Identifier: MIT
// libFuzzer target for the scene-file parsers of the renderer. The first byte picks one:
// 0 OBJ with attributes, 1 MTL, 2 STL, 3 JSON scene, 4 glTF (text), 5 GLB, 6 PLY with colours.
// Any input must give a SceneDesc whose indices are all in range, or an Error; flatten() of a
// valid result must not fail either.
#include <tritrace/io/scene_io.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

namespace {

void check(const tritrace::SceneDesc& d) {
    for (const auto& m : d.meshes) {
        m.mesh.validate();
        const std::size_t corners = 3 * m.mesh.triangle_count();
        for (std::size_t n : {m.normals.size(), m.uvs.size(), m.colors.size(), m.tangents.size()})
            if (n != 0 && n != corners)
                throw std::logic_error("attribute count");
        for (std::uint32_t id : m.materials)
            if (id >= d.materials.size())
                throw std::logic_error("material id");
    }
    for (const auto& inst : d.instances)
        if (inst.mesh >= d.meshes.size() || (inst.material && *inst.material >= d.materials.size()))
            throw std::logic_error("instance");
    for (const auto& m : d.materials)
        for (int t : {m.base_color_texture, m.metallic_roughness_texture, m.emission_texture,
                      m.normal_texture})
            if (t >= int(d.textures.size()))
                throw std::logic_error("texture id");
    const tritrace::MeshDesc flat = tritrace::flatten(d);
    flat.mesh.validate();
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size < 1)
        return 0;
    const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
    // A path in a folder that does not exist: referenced files (mtllib, images, objects) are
    // then missing, which the loaders must handle too.
    const std::string path = "/nonexistent-fuzz-dir/input";
    tritrace::Expected<tritrace::SceneDesc> result = tritrace::Error{};
    switch (data[0] % 7) {
    case 0:
        result = tritrace::parse_obj_scene(bytes, path + ".obj");
        break;
    case 1: {
        tritrace::SceneDesc d;
        auto ids = tritrace::parse_mtl(bytes, path + ".mtl", d);
        if (ids)
            check(d);
        return 0;
    }
    case 2:
        result = tritrace::parse_stl(bytes, path + ".stl");
        break;
    case 3:
        result = tritrace::parse_json_scene(bytes, path + ".json", {}, nullptr);
        break;
    case 4:
        result = tritrace::parse_gltf(bytes, path + ".gltf", false);
        break;
    case 5:
        result = tritrace::parse_gltf(bytes, path + ".glb", true);
        break;
    default:
        result = tritrace::parse_ply_scene(bytes, path + ".ply");
        break;
    }
    if (result)
        check(*result);
    else {
        volatile std::size_t n = result.error().to_string().size();
        (void)n;
    }
    return 0;
}

// SPDX-License-Identifier: MIT
// load_mesh: read the file, pick the parser by extension.
#include <tritrace/core/file.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/scene_io.h>

#include <algorithm>
#include <cctype>

namespace tritrace {

Expected<TriangleMesh> load_mesh(const std::string& path, const LoadLimits& limits) {
    const std::string ext = lower_extension(path);
    if (ext == ".stl" || ext == ".gltf" || ext == ".glb" || ext == ".json") {
        // Scene formats: their instances flattened into one mesh, materials dropped.
        auto scene = load_scene_desc(path, limits);
        if (!scene)
            return scene.error();
        return std::move(flatten(*scene).mesh);
    }
    if (ext != ".obj" && ext != ".ply")
        return Error{path, 0, 0,
                     "unknown scene format (expected .obj, .ply, .stl, .gltf, .glb or .json)"};
    auto bytes = read_file(path, limits.max_file_bytes);
    if (!bytes)
        return bytes.error();
    const std::string_view view(bytes->data(), bytes->size());
    return ext == ".obj" ? parse_obj(view, path) : parse_ply(view, path);
}

} // namespace tritrace

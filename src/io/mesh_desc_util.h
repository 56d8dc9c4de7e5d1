// SPDX-License-Identifier: MIT
// Private: building a MeshDesc from a parsed mesh, shared by the scene-file readers.
#pragma once

#include <tritrace/io/scene_desc.h>

#include <filesystem>
#include <string>
#include <vector>

namespace tritrace::detail {

/// A MeshDesc holding `mesh`, named after the file's stem.
inline MeshDesc named_mesh(TriangleMesh mesh, const std::string& path) {
    MeshDesc d;
    d.name = std::filesystem::path(path).stem().string();
    d.mesh = std::move(mesh);
    return d;
}

/// Per-vertex values as per-corner ones (3 per triangle, in triangle order); empty when there
/// is not one value per vertex.
inline std::vector<Vec3> per_corner(const TriangleMesh& mesh, const std::vector<Vec3>& per_vertex) {
    std::vector<Vec3> out;
    if (per_vertex.size() != mesh.vertex_count())
        return out;
    out.reserve(3 * mesh.triangle_count());
    for (const auto& tri : mesh.triangles)
        for (std::uint32_t v : tri)
            out.push_back(per_vertex[v]);
    return out;
}

} // namespace tritrace::detail

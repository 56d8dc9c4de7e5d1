// SPDX-License-Identifier: MIT
// TriangleMesh: indexed triangles, the geometry every accelerator and loader shares.
#pragma once

#include <tritrace/math/aabb.h>
#include <tritrace/math/vec3.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tritrace {

/// Vertex positions and triangles as three vertex indices each. Triangle ids are positions in
/// `triangles`. Degenerate triangles are kept (so ids stay stable) and are never hit.
struct TriangleMesh {
    std::vector<Vec3> vertices;
    std::vector<std::array<std::uint32_t, 3>> triangles;

    std::size_t triangle_count() const noexcept { return triangles.size(); }
    std::size_t vertex_count() const noexcept { return vertices.size(); }

    /// The three corners of triangle `i` (unchecked; call validate() once first).
    std::array<Vec3, 3> corners(std::size_t i) const noexcept {
        const auto& t = triangles[i];
        return {vertices[t[0]], vertices[t[1]], vertices[t[2]]};
    }

    /// Throws std::out_of_range naming the triangle when an index is not a vertex.
    void validate() const;
    /// Bounds of the vertices used by triangles (empty box for an empty mesh).
    Aabb bounds() const;
    /// Number of triangles that no kernel can hit (see is_degenerate()).
    std::size_t degenerate_count() const;
};

/// True when a triangle has zero area or a non-finite corner. The edges and their cross product
/// are formed in double: float differences are exact there, so only triangles whose area is zero
/// (collinear or repeated corners) or within double rounding of zero count as degenerate.
bool is_degenerate(const Vec3& p0, const Vec3& p1, const Vec3& p2) noexcept;
/// The same test for double corners (the cross product in double, compared with zero).
bool is_degenerate(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2) noexcept;

} // namespace tritrace

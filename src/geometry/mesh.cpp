// SPDX-License-Identifier: MIT
// TriangleMesh checks and the exact degeneracy test shared by every kernel.
#include <tritrace/geometry/mesh.h>

#include <stdexcept>
#include <string>

namespace tritrace {

void TriangleMesh::validate() const {
    const std::size_t n = vertices.size();
    for (std::size_t i = 0; i < triangles.size(); ++i)
        for (std::uint32_t idx : triangles[i])
            if (idx >= n)
                throw std::out_of_range("TriangleMesh: triangle " + std::to_string(i) +
                                        " has vertex index " + std::to_string(idx) + " but only " +
                                        std::to_string(n) + " vertices");
}

Aabb TriangleMesh::bounds() const {
    Aabb b;
    for (const auto& t : triangles)
        for (std::uint32_t idx : t)
            if (is_finite(vertices[idx]))
                b.extend(vertices[idx]);
    return b;
}

std::size_t TriangleMesh::degenerate_count() const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < triangles.size(); ++i) {
        const auto c = corners(i);
        n += is_degenerate(c[0], c[1], c[2]) ? 1 : 0;
    }
    return n;
}

bool is_degenerate(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2) noexcept {
    if (!is_finite(p0) || !is_finite(p1) || !is_finite(p2))
        return true;
    const Vec3d n = cross(p1 - p0, p2 - p0);
    return n.x == 0 && n.y == 0 && n.z == 0;
}

bool is_degenerate(const Vec3& p0, const Vec3& p1, const Vec3& p2) noexcept {
    return is_degenerate(Vec3d(p0), Vec3d(p1), Vec3d(p2));
}

} // namespace tritrace

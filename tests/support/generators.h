// SPDX-License-Identifier: MIT
// Test support: seeded scene and ray generators, shared by every test binary.
#pragma once

#include <tritrace/accel/bvh.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <cstdint>
#include <random>
#include <vector>

namespace tritrace::test {

/// A closed icosphere of radius 1 at the origin, subdivided `level` times (20 * 4^level
/// triangles), every edge shared by exactly two triangles. Vertices are pushed onto the sphere.
TriangleMesh make_icosphere(int level);
/// The same sphere with radius `radius` around `centre` (each vertex centre + v * radius).
TriangleMesh make_icosphere(int level, float radius, const Vec3& centre);

/// `count` random triangles with corners in [-1, 1]^3 (some long and thin).
TriangleMesh make_random_triangles(std::uint64_t seed, std::size_t count);
/// Appends `src`'s triangles to `dst`, its vertices scaled by `scale`.
void append_mesh(TriangleMesh& dst, const TriangleMesh& src, float scale = 1.0f);

/// Rays from points in [-2, 2]^3 towards random points in [-1, 1]^3, t in [0, inf).
std::vector<Ray> make_random_rays(std::uint64_t seed, std::size_t count);

/// Calls `shoot(target)` for every vertex and every edge midpoint of `mesh` (each edge once per
/// triangle using it): the targets of the watertightness tests.
template <typename F>
void for_each_vertex_and_edge_midpoint(const TriangleMesh& mesh, F&& shoot) {
    for (const Vec3& v : mesh.vertices)
        shoot(v);
    for (std::size_t i = 0; i < mesh.triangle_count(); ++i) {
        const auto c = mesh.corners(i);
        shoot((c[0] + c[1]) * 0.5f);
        shoot((c[1] + c[2]) * 0.5f);
        shoot((c[2] + c[0]) * 0.5f);
    }
}

/// The SIMD paths this build and CPU can run (the scalar one always).
std::vector<SimdPath> supported_simd_paths();

/// A uniform float in [lo, hi) from a 64-bit engine.
inline float uniform(std::mt19937_64& rng, float lo, float hi) {
    return std::uniform_real_distribution<float>(lo, hi)(rng);
}

} // namespace tritrace::test

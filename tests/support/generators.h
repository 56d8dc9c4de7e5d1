// SPDX-License-Identifier: MIT
// Test support: seeded scene and ray generators, shared by every test binary.
#pragma once

#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <cstdint>
#include <random>
#include <vector>

namespace tritrace::test {

/// A closed icosphere of radius 1 at the origin, subdivided `level` times (20 * 4^level
/// triangles), every edge shared by exactly two triangles. Vertices are pushed onto the sphere.
TriangleMesh make_icosphere(int level);

/// `count` random triangles with corners in [-1, 1]^3 (some long and thin).
TriangleMesh make_random_triangles(std::uint64_t seed, std::size_t count);

/// Rays from points in [-2, 2]^3 towards random points in [-1, 1]^3, t in [0, inf).
std::vector<Ray> make_random_rays(std::uint64_t seed, std::size_t count);

/// A uniform float in [lo, hi) from a 64-bit engine.
inline float uniform(std::mt19937_64& rng, float lo, float hi) {
    return std::uniform_real_distribution<float>(lo, hi)(rng);
}

} // namespace tritrace::test

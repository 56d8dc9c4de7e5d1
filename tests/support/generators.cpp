// SPDX-License-Identifier: MIT
// Seeded generators for tests: icospheres, random triangle soups and rays.
#include "generators.h"

#include <map>
#include <utility>

namespace tritrace::test {

TriangleMesh make_icosphere(int level) {
    const float t = 1.6180339887f;
    TriangleMesh m;
    m.vertices = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                  {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
    m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                   {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                   {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                   {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (auto& v : m.vertices)
        v = normalize(v);
    for (int l = 0; l < level; ++l) {
        std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
        auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
            const auto key = std::minmax(a, b);
            auto it = mid.find(key);
            if (it != mid.end())
                return it->second;
            const auto id = static_cast<std::uint32_t>(m.vertices.size());
            m.vertices.push_back(normalize((m.vertices[a] + m.vertices[b]) * 0.5f));
            mid.emplace(key, id);
            return id;
        };
        std::vector<std::array<std::uint32_t, 3>> next;
        for (const auto& tri : m.triangles) {
            const std::uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                                c = midpoint(tri[2], tri[0]);
            next.push_back({tri[0], a, c});
            next.push_back({tri[1], b, a});
            next.push_back({tri[2], c, b});
            next.push_back({a, b, c});
        }
        m.triangles = std::move(next);
    }
    return m;
}

std::vector<SimdPath> supported_simd_paths() {
    std::vector<SimdPath> out;
    for (SimdPath p : {SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512})
        if (simd_path_supported(p))
            out.push_back(p);
    return out;
}

TriangleMesh make_icosphere(int level, float radius, const Vec3& centre) {
    TriangleMesh m = make_icosphere(level);
    for (Vec3& v : m.vertices)
        v = centre + v * radius;
    return m;
}

TriangleMesh make_random_triangles(std::uint64_t seed, std::size_t count) {
    std::mt19937_64 rng(seed);
    TriangleMesh m;
    for (std::size_t i = 0; i < count; ++i) {
        const Vec3 c{uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)};
        const float size = uniform(rng, 0.01f, 0.5f);
        const auto base = static_cast<std::uint32_t>(m.vertices.size());
        for (int k = 0; k < 3; ++k)
            m.vertices.push_back(c + Vec3{uniform(rng, -size, size), uniform(rng, -size, size),
                                          uniform(rng, -size, size)});
        m.triangles.push_back({base, base + 1, base + 2});
    }
    return m;
}

void append_mesh(TriangleMesh& dst, const TriangleMesh& src, float scale) {
    const auto base = static_cast<std::uint32_t>(dst.vertices.size());
    for (const Vec3& v : src.vertices)
        dst.vertices.push_back(v * scale);
    for (const auto& t : src.triangles)
        dst.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
}

std::vector<Ray> make_random_rays(std::uint64_t seed, std::size_t count) {
    std::mt19937_64 rng(seed);
    std::vector<Ray> rays(count);
    for (Ray& r : rays) {
        r.org = {uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -2, 2)};
        const Vec3 to{uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)};
        r.dir = to - r.org;
        if (dot(r.dir, r.dir) == 0)
            r.dir = {0, 0, 1};
    }
    return rays;
}

} // namespace tritrace::test

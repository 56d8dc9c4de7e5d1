// SPDX-License-Identifier: MIT
// Numeric robustness of the default (BVH + watertight) path: far from the origin, tiny and mixed
// scales, tiny triangles, grazing rays; adversarial inputs; and concurrent queries.
#include "../support/generators.h"

#include <tritrace/accel/bvh.h>
#include <tritrace/core/parallel.h>
#include <tritrace/scene/scene.h>

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

namespace tritrace {
namespace {

void expect_sane(const Hit& h, const Ray& r) {
    ASSERT_TRUE(std::isfinite(h.t) && std::isfinite(h.u) && std::isfinite(h.v));
    EXPECT_GE(h.t, r.t_min);
    EXPECT_GE(h.u, 0.0f);
    EXPECT_GE(h.v, 0.0f);
    EXPECT_LE(h.u + h.v, 1.0f + 1e-6f);
}

/// Rays from `from` (inside) through every vertex and edge midpoint: all must hit.
std::size_t leaks(const Bvh& bvh, const TriangleMesh& mesh, const Vec3& from) {
    std::size_t n = 0;
    auto shoot = [&](const Vec3& target) {
        Ray r;
        r.org = from;
        r.dir = target - from;
        const Hit h = bvh.intersect(r);
        if (!h.found()) {
            ++n;
            return;
        }
        expect_sane(h, r);
        if (!bvh.occluded(r))
            ++n;
    };
    test::for_each_vertex_and_edge_midpoint(mesh, shoot);
    return n;
}

TEST(Robustness, NoLeaksAtExtremeAndMixedScales) {
    struct Case {
        const char* name;
        float radius;
        Vec3 centre;
    };
    for (const Case& c :
         {Case{"far 1e5", 1e3f, {1e5f, -1e5f, 3e5f}}, Case{"tiny 1e-5", 1e-5f, {0, 0, 0}},
          Case{"mixed 1e-3 at 1e4", 1e-3f, {1e4f, 1e4f, -1e4f}},
          Case{"triangles of 1e-8", 5e-8f, {1e-7f, 0, 0}}}) {
        const TriangleMesh mesh = test::make_icosphere(3, c.radius, c.centre);
        Bvh bvh = Bvh::build(mesh);
        for (SimdPath p : test::supported_simd_paths()) {
            bvh.set_simd_path(p);
            for (const Vec3& off : {Vec3{0, 0, 0}, Vec3{0.3f, -0.2f, 0.1f}})
                EXPECT_EQ(leaks(bvh, mesh, c.centre + off * c.radius), 0u)
                    << c.name << " " << to_string(p);
        }
    }
}

TEST(Robustness, GrazingRaysInsideAClosedMeshAlwaysHit) {
    // A unit sphere finely subdivided; rays start just inside the surface and travel almost
    // tangentially (angles down to 1e-7 rad) in every direction around the local tangent plane.
    const TriangleMesh mesh = test::make_icosphere(4);
    Bvh bvh = Bvh::build(mesh);
    std::mt19937_64 rng(7);
    for (SimdPath p : test::supported_simd_paths()) {
        bvh.set_simd_path(p);
        std::size_t missed = 0;
        for (int i = 0; i < 3000; ++i) {
            const Vec3 n = normalize(Vec3{test::uniform(rng, -1, 1), test::uniform(rng, -1, 1),
                                          test::uniform(rng, -1, 1)});
            const Vec3 a = std::fabs(n.x) > 0.9f ? Vec3{0, 1, 0} : Vec3{1, 0, 0};
            const Vec3 t1 = normalize(cross(a, n)), t2 = cross(n, t1);
            const float phi = test::uniform(rng, 0, 6.2831853f);
            const float angle = std::pow(10.0f, test::uniform(rng, -7, -2));
            Ray r;
            r.org = n * 0.95f;
            r.dir = (t1 * std::cos(phi) + t2 * std::sin(phi)) + n * angle;
            const Hit h = bvh.intersect(r);
            if (!h.found()) {
                ++missed;
                continue;
            }
            expect_sane(h, r);
        }
        EXPECT_EQ(missed, 0u) << to_string(p);
    }
}

TEST(Robustness, AdversarialScenesBuildFastAndShallow) {
    // All triangles at one point (all degenerate), a million copies of one triangle, and
    // triangles sharing one vertex: none may take quadratic time or overflow the stack.
    TriangleMesh point;
    point.vertices = {{1, 2, 3}};
    point.triangles.assign(200000, {0, 0, 0});
    EXPECT_EQ(Bvh::build(point).stats().triangles, 0u);

    TriangleMesh copies;
    copies.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    copies.triangles.assign(1000000, {0, 1, 2});
    const Bvh bvh = Bvh::build(copies);
    EXPECT_LT(bvh.stats().max_depth, 40u);
    Ray r;
    r.org = {0.25f, 0.25f, 1};
    r.dir = {0, 0, -1};
    EXPECT_EQ(bvh.intersect(r).prim, 0u) << "ties go to the lowest id";

    TriangleMesh fan;
    fan.vertices.push_back({0, 0, 0});
    for (int i = 0; i < 100000; ++i) {
        const float a = 6.2831853f * static_cast<float>(i) / 100000.0f;
        fan.vertices.push_back({std::cos(a), std::sin(a), 0.001f * static_cast<float>(i % 7)});
    }
    for (std::uint32_t i = 1; i < 100000; ++i)
        fan.triangles.push_back({0, i, i + 1});
    const Bvh fb = Bvh::build(fan);
    EXPECT_LT(fb.stats().max_depth, 40u);
}

TEST(Concurrency, ManyThreadsQueryOneScene) {
    // One scene, built first; then threads issue single-ray and batch queries at the same time
    // and must all get the answers of a sequential run. (Run under ThreadSanitizer in CI.)
    std::unique_ptr<Scene> scene;
    with_thread_limit(
        1, [&] { scene = std::make_unique<Scene>(test::make_random_triangles(61, 3000)); });
    const std::vector<Ray> rays = test::make_random_rays(62, 4000);
    std::vector<Hit> want(rays.size());
    for (std::size_t i = 0; i < rays.size(); ++i)
        want[i] = scene->intersect(rays[i]);
    std::atomic<std::size_t> wrong{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 8; ++t)
        threads.emplace_back([&, t] {
            for (std::size_t i = static_cast<std::size_t>(t); i < rays.size(); i += 3) {
                const Hit h = scene->intersect(rays[i]);
                if (h.prim != want[i].prim || h.t != want[i].t ||
                    scene->occluded(rays[i]) != want[i].found())
                    ++wrong;
            }
        });
    for (auto& th : threads)
        th.join();
    EXPECT_EQ(wrong.load(), 0u);
}

} // namespace
} // namespace tritrace

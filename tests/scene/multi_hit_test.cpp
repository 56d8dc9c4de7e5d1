// SPDX-License-Identifier: MIT
// Scene::intersect_all, winding_number and contains: each surface crossing once, against
// geometry whose answer is known in closed form.
#include "../support/generators.h"

#include <tritrace/scene/scene.h>

#include <gtest/gtest.h>

#include <cmath>

namespace tritrace {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// An axis-aligned box [lo, hi]^3 as 12 triangles, outward facing, corners shared.
TriangleMesh make_box(float lo, float hi) {
    TriangleMesh m;
    for (int i = 0; i < 8; ++i)
        m.vertices.push_back({i & 1 ? hi : lo, i & 2 ? hi : lo, i & 4 ? hi : lo});
    // Quads (counter-clockwise seen from outside), split along one diagonal.
    const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                             {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
        m.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[1]), std::uint32_t(q[2])});
        m.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[2]), std::uint32_t(q[3])});
    }
    return m;
}

std::vector<SceneOptions> all_options() {
    std::vector<SceneOptions> out;
    for (AccelKind a : {AccelKind::Bvh, AccelKind::BruteForce})
        for (KernelKind k : {KernelKind::Watertight, KernelKind::Moller}) {
            SceneOptions o;
            o.accel = a;
            o.kernel = k;
            out.push_back(o);
        }
    return out;
}

TEST(IntersectAll, ThroughEveryVertexAndEdgeOfASphereCrossesTwice) {
    // Rays from outside, aimed at a vertex (5 or 6 triangles meet) or an edge midpoint (2 meet)
    // from roughly above it, cross the convex sphere exactly twice.
    const Scene scene(test::make_icosphere(3));
    std::vector<Hit> hits;
    int rays = 0;
    test::for_each_vertex_and_edge_midpoint(scene.mesh(), [&](const Vec3& target) {
        const Vec3 org = target * 3.0f + Vec3{0.1f, -0.2f, 0.15f};
        const Ray ray{org, 0.0f, target - org, kInf};
        hits.clear();
        ASSERT_EQ(scene.intersect_all(ray, hits), 2u)
            << "target " << target.x << ' ' << target.y << ' ' << target.z;
        EXPECT_LT(hits[0].t, hits[1].t);
        EXPECT_NEAR(hits[0].t, 1.0f, 1e-5f); // the target is on the first crossing
        ++rays;
    });
    EXPECT_GT(rays, 1000);
}

TEST(IntersectAll, SameCrossingsWithEveryAcceleratorAndKernel) {
    const TriangleMesh mesh = test::make_random_triangles(7, 2000);
    const auto rays = test::make_random_rays(8, 500);
    std::vector<std::vector<std::uint32_t>> reference;
    for (const SceneOptions& opt : all_options()) {
        const Scene scene(mesh, opt);
        std::vector<std::vector<std::uint32_t>> prims;
        std::size_t total = 0;
        for (const Ray& r : rays) {
            std::vector<Hit> hits;
            scene.intersect_all(r, hits);
            std::vector<std::uint32_t> p;
            for (std::size_t i = 0; i < hits.size(); ++i) {
                p.push_back(hits[i].prim);
                if (i > 0) {
                    EXPECT_LE(hits[i - 1].t, hits[i].t);
                }
            }
            // The closest hit is the first of all hits (with this kernel and this scene).
            const Hit closest = scene.intersect(r);
            if (closest.found()) {
                ASSERT_FALSE(hits.empty());
                EXPECT_EQ(hits[0].t, closest.t);
            } else {
                EXPECT_TRUE(hits.empty());
            }
            total += p.size();
            std::sort(p.begin(), p.end());
            prims.push_back(std::move(p));
        }
        EXPECT_GT(total, rays.size()); // random soup: many rays cross several triangles
        if (opt.kernel == KernelKind::Watertight) {
            if (reference.empty())
                reference = prims;
            else
                EXPECT_EQ(prims, reference) << "bvh and brute force disagree";
        }
    }
}

TEST(IntersectAll, RespectsTheRayInterval) {
    const Scene scene(make_box(-1, 1));
    const Ray full{{-5, 0.1f, 0.2f}, 0.0f, {1, 0, 0}, kInf};
    std::vector<Hit> hits;
    EXPECT_EQ(scene.intersect_all(full, hits), 2u);
    EXPECT_FLOAT_EQ(hits[0].t, 4.0f);
    EXPECT_FLOAT_EQ(hits[1].t, 6.0f);
    hits.clear();
    EXPECT_EQ(scene.intersect_all({full.org, 4.5f, full.dir, kInf}, hits), 1u);
    hits.clear();
    EXPECT_EQ(scene.intersect_all({full.org, 0.0f, full.dir, 3.0f}, hits), 0u);
    hits.clear();
    EXPECT_EQ(scene.intersect_all({full.org, 0.0f, {0, 0, 0}, kInf}, hits), 0u); // invalid
    EXPECT_EQ(scene.intersect_all({{NAN, 0, 0}, 0.0f, full.dir, kInf}, hits), 0u);
}

TEST(IntersectAll, AQuadDiagonalIsOneCrossingButTwoSeparateSheetsAreTwo) {
    TriangleMesh quad;
    quad.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    quad.triangles = {{0, 1, 2}, {0, 2, 3}};
    // The same two triangles with their own corners: no shared corner, so two surfaces.
    TriangleMesh sheets = quad;
    sheets.vertices.push_back({0, 0, 0});
    sheets.vertices.push_back({1, 1, 0});
    sheets.triangles[1] = {4, 5, 3};
    const Ray diag{{0.25f, 0.25f, 1}, 0.0f, {0, 0, -1}, kInf};
    std::vector<Hit> hits;
    EXPECT_EQ(Scene(quad).intersect_all(diag, hits), 1u);
    hits.clear();
    // Corner positions are compared, not indices: a soup with equal positions is one surface.
    EXPECT_EQ(Scene(sheets).intersect_all(diag, hits), 1u);
    sheets.vertices[4] = {0, 0, 1e-3f};
    hits.clear();
    EXPECT_EQ(Scene(sheets).intersect_all(diag, hits), 2u);
}

TEST(WindingNumber, SignFollowsOrientation) {
    TriangleMesh box = make_box(-1, 1);
    const Scene outward(box);
    for (auto& t : box.triangles)
        std::swap(t[1], t[2]);
    const Scene inward(box);
    const Vec3 dir{0.3f, 0.5f, 0.8f};
    EXPECT_EQ(outward.winding_number({0, 0, 0}, dir), 1);
    EXPECT_EQ(inward.winding_number({0, 0, 0}, dir), -1);
    EXPECT_EQ(outward.winding_number({3, 0, 0}, dir), 0);
    // Through the box's edges and corners from inside: still one crossing.
    EXPECT_EQ(outward.winding_number({0, 0, 0}, {1, 1, 0}), 1);
    EXPECT_EQ(outward.winding_number({0, 0, 0}, {1, 1, 1}), 1);
    EXPECT_EQ(outward.winding_number({0, 0, 0}, {-1, 0, 1}), 1);
    // From outside through an edge of the box and out through the opposite one.
    EXPECT_EQ(outward.winding_number({-2, -2, 0.5f}, {1, 1, 0}), 0);
}

TEST(Contains, MatchesTheSphereAndTheBox) {
    const Scene sphere(test::make_icosphere(4));
    const Scene box(make_box(-1, 1));
    std::mt19937_64 rng(11);
    // The icosphere's faces lie within 1 - cos(half the edge angle) of the unit sphere.
    int checked = 0;
    for (int i = 0; i < 4000; ++i) {
        const Vec3 p{test::uniform(rng, -1.5f, 1.5f), test::uniform(rng, -1.5f, 1.5f),
                     test::uniform(rng, -1.5f, 1.5f)};
        const float r = std::sqrt(dot(p, p));
        if (std::fabs(r - 1) > 0.01f) {
            EXPECT_EQ(sphere.contains(p), r < 1) << p.x << ' ' << p.y << ' ' << p.z;
            ++checked;
        }
        const float m = std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
        if (std::fabs(m - 1) > 1e-4f) {
            EXPECT_EQ(box.contains(p), m < 1);
        }
    }
    EXPECT_GT(checked, 3500);
    // Grid points line up with the box's edges and diagonals in many directions.
    for (float x = -1.5f; x <= 1.5f; x += 0.25f)
        for (float y = -1.5f; y <= 1.5f; y += 0.25f)
            for (float z = -1.5f; z <= 1.5f; z += 0.25f) {
                const float m = std::max({std::fabs(x), std::fabs(y), std::fabs(z)});
                if (m != 1) {
                    EXPECT_EQ(box.contains({x, y, z}), m < 1) << x << ' ' << y << ' ' << z;
                }
            }
    EXPECT_FALSE(box.contains({NAN, 0, 0}));
    EXPECT_FALSE(box.contains({kInf, 0, 0}));
    EXPECT_FALSE(Scene(TriangleMesh{}).contains({0, 0, 0}));
}

} // namespace
} // namespace tritrace

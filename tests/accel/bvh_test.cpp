// SPDX-License-Identifier: MIT
// The BVH against the brute-force oracle (bit-identical hits on every SIMD path), its
// invariants, refit, save/load and the awkward inputs of docs/robustness.md.
#include "../support/generators.h"

#include <tritrace/accel/brute_force.h>
#include <tritrace/accel/bvh.h>
#include <tritrace/accel/traverse.h>
#include <tritrace/core/file.h>
#include <tritrace/core/hash.h>
#include <tritrace/core/parallel.h>
#include <tritrace/geometry/kernels.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>

namespace tritrace {
namespace {

std::vector<SimdPath> supported_paths() {
    return test::supported_simd_paths();
}

/// Scenes that stress different things: random soup, a closed sphere, many coincident
/// triangles, a mix with degenerate ones.
TriangleMesh scene_for(int kind, std::uint64_t seed) {
    switch (kind) {
    case 0:
        return test::make_random_triangles(seed, 300);
    case 1:
        return test::make_icosphere(3);
    case 2: {
        TriangleMesh m = test::make_random_triangles(seed, 5);
        for (int i = 0; i < 200; ++i)
            m.triangles.push_back(m.triangles[static_cast<std::size_t>(i) % 5]);
        return m;
    }
    default: {
        TriangleMesh m = test::make_random_triangles(seed, 100);
        m.triangles.push_back({0, 0, 0});
        m.vertices.push_back({1, 1, 1});
        const auto v = static_cast<std::uint32_t>(m.vertices.size() - 1);
        m.triangles.push_back({v, v, 1});
        return m;
    }
    }
}

void expect_same_hit(const Hit& got, const Hit& want, std::size_t ray) {
    ASSERT_EQ(got.prim, want.prim) << "ray " << ray;
    if (want.found()) {
        EXPECT_EQ(got.t, want.t) << "ray " << ray;
        EXPECT_EQ(got.u, want.u) << "ray " << ray;
        EXPECT_EQ(got.v, want.v) << "ray " << ray;
    }
}

/// Each way the batch API may trace incoherent closest-hit rays; Auto last, so that a test
/// leaves a Bvh as it was built.
constexpr IncoherentRays kIncoherentWays[] = {IncoherentRays::Streams, IncoherentRays::Walks,
                                              IncoherentRays::Auto};

const char* to_string(IncoherentRays way) {
    return way == IncoherentRays::Streams ? "streams"
           : way == IncoherentRays::Walks ? "walks"
                                          : "auto";
}

/// Every SIMD path of `bvh` against the oracle's hits `want`: single rays, closest-hit batches
/// (by each way of tracing incoherent rays) and any-hit batches, and occluded(). Any-hit
/// queries, single or batched, must give the scalar path's single-ray any-hit bit for bit (every
/// any-hit walk takes children in the same order). With `skip_infinite`, rays whose oracle hit
/// has t = +inf (t overflowed: which of the hits there is nearest is moot) are left out.
void expect_every_path_matches(Bvh& bvh, const std::vector<Ray>& rays, const std::vector<Hit>& want,
                               bool skip_infinite = false) {
    auto skipped = [&](std::size_t i) {
        return skip_infinite && want[i].found() && !std::isfinite(want[i].t);
    };
    bvh.set_simd_path(SimdPath::Scalar);
    std::vector<Hit> any_want(rays.size());
    for (std::size_t i = 0; i < rays.size(); ++i)
        any_want[i] = bvh.intersect(rays[i], Query::AnyHit);
    for (SimdPath p : supported_paths()) {
        SCOPED_TRACE(to_string(p));
        bvh.set_simd_path(p);
        std::vector<Hit> closest(rays.size()), any(rays.size());
        bvh.intersect(rays, any, Query::AnyHit);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            if (skipped(i))
                continue;
            expect_same_hit(bvh.intersect(rays[i]), want[i], i);
            EXPECT_EQ(bvh.occluded(rays[i]), want[i].found()) << "ray " << i;
            EXPECT_EQ(any[i].found(), want[i].found()) << "ray " << i;
            expect_same_hit(bvh.intersect(rays[i], Query::AnyHit), any_want[i], i);
            expect_same_hit(any[i], any_want[i], i);
        }
        for (IncoherentRays way : kIncoherentWays) {
            SCOPED_TRACE(to_string(way));
            bvh.set_incoherent_rays(way);
            bvh.intersect(rays, closest, Query::Closest);
            for (std::size_t i = 0; i < rays.size(); ++i)
                if (!skipped(i))
                    expect_same_hit(closest[i], want[i], i);
        }
    }
}

/// The oracle's hits for `rays`.
template <class Oracle>
std::vector<Hit> oracle_hits(const Oracle& oracle, const std::vector<Ray>& rays) {
    std::vector<Hit> want(rays.size());
    for (std::size_t i = 0; i < rays.size(); ++i)
        want[i] = oracle.intersect(rays[i]);
    return want;
}

TEST(Bvh, BitIdenticalToBruteForceOnEveryPath) {
    for (int kind = 0; kind < 4; ++kind)
        for (std::uint64_t seed = 1; seed <= 3; ++seed) {
            SCOPED_TRACE("scene kind " + std::to_string(kind) + " seed " + std::to_string(seed));
            const TriangleMesh mesh = scene_for(kind, seed);
            const BruteForce<WatertightKernel, float> oracle(mesh);
            std::vector<Ray> rays = test::make_random_rays(seed * 31, 2000);
            if (kind == 1) // from inside the sphere too
                for (std::size_t i = 0; i < 500; ++i)
                    rays[i].org = rays[i].org * 0.1f;
            for (std::size_t i = 0; i < 100; ++i) // finite segments
                rays[i].t_max = 0.5f;
            for (BuildQuality q : {BuildQuality::Fast, BuildQuality::Medium, BuildQuality::High})
                for (std::size_t leaf : {1, 4, 8}) {
                    BvhBuildConfig cfg;
                    cfg.quality = q;
                    cfg.max_leaf_size = leaf;
                    Bvh bvh = Bvh::build(mesh, cfg);
                    for (SimdPath path : supported_paths()) {
                        SCOPED_TRACE(std::string(to_string(path)) + " leaf " +
                                     std::to_string(leaf));
                        bvh.set_simd_path(path);
                        for (std::size_t i = 0; i < rays.size(); ++i) {
                            expect_same_hit(bvh.intersect(rays[i]), oracle.intersect(rays[i]), i);
                            EXPECT_EQ(bvh.occluded(rays[i]), oracle.occluded(rays[i]))
                                << "ray " << i;
                        }
                    }
                }
        }
}

TEST(Bvh, AgreesWithDoublePrecisionOracle) {
    const TriangleMesh mesh = test::make_random_triangles(99, 500);
    const BruteForce<WatertightKernel, double> oracle(mesh);
    const Bvh bvh = Bvh::build(mesh);
    const auto rays = test::make_random_rays(98, 5000);
    std::size_t hits = 0, differ = 0;
    for (const Ray& r : rays) {
        const Hitd want = oracle.intersect(Rayd{Vec3d(r.org), r.t_min, Vec3d(r.dir), r.t_max});
        const Hit got = bvh.intersect(r);
        if (want.prim != got.prim) {
            // Only near-ties in t (or grazing edges) may pick another triangle; t must agree.
            ++differ;
            ASSERT_TRUE(want.found() && got.found());
            EXPECT_NEAR(got.t, want.t, 1e-4 * std::max(1.0, want.t));
            continue;
        }
        if (!want.found())
            continue;
        ++hits;
        EXPECT_NEAR(got.t, want.t, 1e-5 * std::max(1.0, want.t));
        EXPECT_NEAR(got.u, want.u, 1e-4);
        EXPECT_NEAR(got.v, want.v, 1e-4);
    }
    EXPECT_GT(hits, 500u);
    EXPECT_LT(differ, 10u);
}

TEST(Bvh, GenericTraversalWithOtherKernelsMatchesBruteForce) {
    const TriangleMesh mesh = test::make_random_triangles(5, 400);
    const Bvh bvh = Bvh::build(mesh);
    const BruteForce<MollerKernel, float> oracle(mesh);
    std::vector<MollerKernel<float>::Record> recs;
    for (std::size_t i = 0; i < mesh.triangle_count(); ++i) {
        const auto c = mesh.corners(i);
        recs.push_back(MollerKernel<float>::prepare(c[0], c[1], c[2]));
    }
    std::vector<Ray> rays = test::make_random_rays(6, 3000);
    for (std::size_t i = 0; i < 300; ++i) { // directions too short for the clamped inverse
        rays.push_back(rays[i]);
        rays.back().dir = rays[i].dir * 1e-30f;
    }
    for (const Ray& r : rays) {
        const auto rd = MollerKernel<float>::prepare(r);
        const Hit got =
            traverse<Query::Closest>(bvh, r, [&](std::uint32_t p, float tm, Crossing<float>& c) {
                return MollerKernel<float>::intersect(recs[p], r, rd, tm, c);
            });
        const Hit want = oracle.intersect(r);
        ASSERT_EQ(got.prim, want.prim);
        EXPECT_EQ(got.t, want.t);
    }
}

TEST(Bvh, InvariantsHold) {
    for (int kind = 0; kind < 4; ++kind) {
        const TriangleMesh mesh = scene_for(kind, 3);
        BvhBuildConfig cfg;
        cfg.max_leaf_size = 8;
        const Bvh bvh = Bvh::build(mesh, cfg);
        std::multiset<std::uint32_t> seen;
        // Walk the tree: each child box holds everything under it.
        struct Item {
            NodeRef ref;
            Aabb box;
        };
        std::vector<Item> stack{{bvh.root(), Aabb{}}};
        bool root = true;
        while (!stack.empty()) {
            const Item it = stack.back();
            stack.pop_back();
            if (it.ref.is_leaf()) {
                EXPECT_LE(it.ref.packet_count(), 2u) << "leaf size 8 is two packets";
                for (std::uint32_t k = 0; k < it.ref.packet_count(); ++k) {
                    const TriPacket4& pk = bvh.packets()[it.ref.first_packet() + k];
                    for (int lane = 0; lane < 4; ++lane) {
                        if (pk.prim[lane] == kInvalidPrim)
                            continue;
                        seen.insert(pk.prim[lane]);
                        for (const Vec3& p : mesh.corners(pk.prim[lane]))
                            if (!root) {
                                EXPECT_GE(p.x, it.box.lo.x);
                                EXPECT_LE(p.z, it.box.hi.z);
                            }
                    }
                }
                continue;
            }
            const Bvh8Node& n = bvh.nodes()[it.ref.node()];
            for (int i = 0; i < 8; ++i) {
                if (n.child[i].empty())
                    continue;
                Aabb b{{n.lo(0, i), n.lo(1, i), n.lo(2, i)}, {n.hi(0, i), n.hi(1, i), n.hi(2, i)}};
                if (!root) {
                    EXPECT_GE(b.lo.x, it.box.lo.x);
                    EXPECT_LE(b.hi.y, it.box.hi.y);
                }
                if (!n.child[i].is_leaf()) {
                    EXPECT_GT(n.child[i].node(), it.ref.node()) << "children after parents";
                }
                stack.push_back({n.child[i], b});
            }
            root = false;
        }
        // Each non-degenerate triangle exactly once; degenerate ones left out.
        for (std::uint32_t i = 0; i < mesh.triangle_count(); ++i) {
            const auto c = mesh.corners(i);
            EXPECT_EQ(seen.count(i), is_degenerate(c[0], c[1], c[2]) ? 0u : 1u) << "triangle " << i;
        }
        EXPECT_EQ(bvh.stats().triangles, seen.size());
    }
}

TEST(Bvh, NarrowNodesKeepTheirLimitAndGiveTheOracleHitsOnEveryPath) {
    const TriangleMesh mesh = test::make_icosphere(3);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    std::vector<Ray> rays = test::make_random_rays(17, 1500);
    for (std::size_t i = 0; i < 300; ++i) // from inside the sphere
        rays[i].org = rays[i].org * 0.1f;
    // Coherent groups for the packet walks: 16-ray fans from one origin.
    for (int g = 0; g < 32; ++g)
        for (int l = 0; l < 16; ++l) {
            Ray r = rays[static_cast<std::size_t>(g)];
            r.org = Vec3{0.1f * g - 1.5f, 0.3f, 3.0f};
            r.dir = Vec3{0.01f * l - 0.08f, 0.005f * l, -1.0f};
            rays.push_back(r);
        }
    const std::vector<Hit> want = oracle_hits(oracle, rays);
    for (std::size_t width : {2, 3, 4}) {
        SCOPED_TRACE("max_children " + std::to_string(width));
        BvhBuildConfig cfg;
        cfg.max_children = width;
        Bvh bvh = Bvh::build(mesh, cfg);
        std::size_t full = 0;
        for (const Bvh8Node& n : bvh.nodes()) {
            int used = 0;
            for (int i = 0; i < 8; ++i)
                if (!n.child[i].empty()) {
                    EXPECT_EQ(used, i) << "children fill the first slots";
                    ++used;
                }
            EXPECT_LE(used, static_cast<int>(width));
            full += used == static_cast<int>(width);
        }
        EXPECT_GT(full, bvh.nodes().size() / 2) << "most nodes use every slot they may";
        expect_every_path_matches(bvh, rays, want);
        // Narrow trees save, load and refit like full ones.
        const std::string dir = TT_BINARY_DIR "/bvh_narrow_test";
        std::filesystem::create_directories(dir);
        const std::string file = dir + "/w" + std::to_string(width) + ".bvh";
        ASSERT_TRUE(bvh.save(file));
        const auto back = Bvh::load(file, mesh);
        ASSERT_TRUE(back) << back.error().to_string();
        TriangleMesh moved = mesh;
        for (Vec3& v : moved.vertices)
            v = v * 0.7f + Vec3{0.1f, 0.2f, -0.1f};
        Bvh refitted = Bvh::build(mesh, cfg);
        refitted.refit(moved);
        const BruteForce<WatertightKernel, float> moved_oracle(moved);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            expect_same_hit(back->intersect(rays[i]), oracle.intersect(rays[i]), i);
            expect_same_hit(refitted.intersect(rays[i]), moved_oracle.intersect(rays[i]), i);
        }
    }
}

// Large enough for the parallel binning (over 2^16 triangles), the parallel partition of the
// root (over 2^18) and the sampled binning of large nodes: the tree must not depend on the
// thread count or on the binning code (AVX2 or portable), every leaf box must hold its
// triangles, and the hits must be the oracle's.
TEST(Bvh, LargeBuildsGiveOneTreeForAnyThreadCountOrBinningCode) {
    TriangleMesh mesh = test::make_random_triangles(7, 100000);
    test::append_mesh(mesh, test::make_icosphere(6), 0.5f); // 81920 small, even triangles
    test::append_mesh(mesh, test::make_icosphere(6), 0.8f); // 81920 more: 263,840 in all
    ASSERT_GT(mesh.triangle_count(), std::size_t(1) << 18);
    auto build = [&](unsigned threads, bool simd) {
        BvhBuildConfig cfg;
        cfg.simd = simd;
        std::optional<Bvh> out;
        with_thread_limit(threads, [&] { out.emplace(Bvh::build(mesh, cfg)); });
        return std::move(*out);
    };
    const Bvh a = build(2, true), b = build(1, true), c = build(2, false);
    for (const Bvh* other : {&b, &c}) {
        ASSERT_EQ(a.root().bits, other->root().bits);
        ASSERT_EQ(a.nodes().size(), other->nodes().size());
        ASSERT_EQ(a.packets().size(), other->packets().size());
        for (std::size_t i = 0; i < a.nodes().size(); ++i)
            for (int k = 0; k < 8; ++k) {
                ASSERT_EQ(a.nodes()[i].child[k].bits, other->nodes()[i].child[k].bits);
                for (int axis = 0; axis < 3; ++axis) {
                    ASSERT_EQ(a.nodes()[i].lo(axis, k), other->nodes()[i].lo(axis, k));
                    ASSERT_EQ(a.nodes()[i].hi(axis, k), other->nodes()[i].hi(axis, k));
                }
            }
        for (std::size_t i = 0; i < a.packets().size(); ++i)
            for (int lane = 0; lane < 4; ++lane)
                ASSERT_EQ(a.packets()[i].prim[lane], other->packets()[i].prim[lane]);
    }
    // Every leaf's box (in its parent) holds the corners of its triangles, or, for a triangle
    // that pre-splitting cut into pieces in several leaves, overlaps the triangle's box.
    std::vector<int> leaves_of(mesh.triangle_count(), 0);
    for (const Bvh8Node& n : a.nodes())
        for (int k = 0; k < 8; ++k)
            if (!n.child[k].empty() && n.child[k].is_leaf()) {
                std::set<std::uint32_t> here;
                for (std::uint32_t p = 0; p < n.child[k].packet_count(); ++p)
                    for (std::uint32_t prim : a.packets()[n.child[k].first_packet() + p].prim)
                        if (prim != kInvalidPrim)
                            here.insert(prim);
                for (std::uint32_t prim : here)
                    ++leaves_of[prim];
            }
    std::size_t placed = 0;
    for (const Bvh8Node& n : a.nodes())
        for (int k = 0; k < 8; ++k) {
            if (n.child[k].empty() || !n.child[k].is_leaf())
                continue;
            for (std::uint32_t p = 0; p < n.child[k].packet_count(); ++p) {
                const TriPacket4& pk = a.packets()[n.child[k].first_packet() + p];
                for (int lane = 0; lane < 4; ++lane) {
                    if (pk.prim[lane] == kInvalidPrim)
                        continue;
                    ++placed;
                    const auto corners = mesh.corners(pk.prim[lane]);
                    if (leaves_of[pk.prim[lane]] > 1) {
                        const Vec3 lo = min(min(corners[0], corners[1]), corners[2]),
                                   hi = max(max(corners[0], corners[1]), corners[2]);
                        for (int axis = 0; axis < 3; ++axis) {
                            ASSERT_LE(n.lo(axis, k), hi[axis]);
                            ASSERT_GE(n.hi(axis, k), lo[axis]);
                        }
                        continue;
                    }
                    for (const Vec3& v : corners)
                        for (int axis = 0; axis < 3; ++axis) {
                            ASSERT_GE(v[axis], n.lo(axis, k));
                            ASSERT_LE(v[axis], n.hi(axis, k));
                        }
                }
            }
        }
    EXPECT_EQ(placed, a.stats().triangles);
    // One triangle per leaf: every subtree uses its whole node budget (2 refs - 1 nodes).
    BvhBuildConfig single;
    single.max_leaf_size = 1;
    const Bvh ones = Bvh::build(mesh, single);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    for (const Ray& r : test::make_random_rays(8, 100)) { // the oracle: 264K tests a ray
        const Hit want = oracle.intersect(r);
        for (const Bvh* bvh : {&a, &ones}) {
            const Hit got = bvh->intersect(r);
            ASSERT_EQ(want.prim, got.prim);
            ASSERT_EQ(want.t, got.t);
        }
    }
}

TEST(Bvh, BuildRejectsVertexIndicesOutOfRangeNamingTheTriangle) {
    TriangleMesh mesh = test::make_random_triangles(3, 20000); // several parallel chunks
    mesh.triangles[12345][1] = static_cast<std::uint32_t>(mesh.vertices.size());
    try {
        (void)Bvh::build(mesh);
        FAIL() << "expected std::out_of_range";
    } catch (const std::out_of_range& e) {
        EXPECT_NE(std::string(e.what()).find("triangle 12345"), std::string::npos) << e.what();
    }
}

TEST(Bvh, EmptyAndSingleTriangleScenes) {
    const Bvh empty = Bvh::build(TriangleMesh{});
    Ray r;
    r.dir = {0, 0, 1};
    EXPECT_FALSE(empty.intersect(r).found());
    EXPECT_FALSE(empty.occluded(r));
    TriangleMesh one;
    one.vertices = {{-1, -1, 2}, {1, -1, 2}, {0, 1, 2}};
    one.triangles = {{0, 1, 2}};
    const Bvh bvh = Bvh::build(one);
    EXPECT_TRUE(bvh.root().is_leaf());
    const Hit h = bvh.intersect(r);
    ASSERT_TRUE(h.found());
    EXPECT_EQ(h.t, 2.0f);
    TriangleMesh only_degenerate = one;
    only_degenerate.triangles = {{0, 0, 1}};
    EXPECT_FALSE(Bvh::build(only_degenerate).intersect(r).found());
}

TEST(Bvh, InvalidRaysMissOnEveryPath) {
    Bvh bvh = Bvh::build(test::make_icosphere(2));
    const float nan = std::numeric_limits<float>::quiet_NaN(),
                inf = std::numeric_limits<float>::infinity();
    std::vector<Ray> bad(6);
    for (Ray& r : bad)
        r.dir = {0, 0, 1};
    bad[0].org.x = nan;
    bad[1].dir.y = inf;
    bad[2].dir = {0, 0, 0};
    bad[3].t_min = nan;
    bad[4].t_min = 2;
    bad[4].t_max = 1;
    bad[5].t_max = nan;
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (const Ray& r : bad) {
            EXPECT_FALSE(bvh.intersect(r).found());
            EXPECT_FALSE(bvh.occluded(r));
        }
    }
}

TEST(Bvh, AxisParallelRaysAndZeroDirectionComponents) {
    const TriangleMesh mesh = test::make_icosphere(3);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    Bvh bvh = Bvh::build(mesh);
    std::vector<Ray> rays;
    for (float a = -1.1f; a <= 1.1f; a += 0.05f)
        for (int axis = 0; axis < 3; ++axis)
            for (float sign : {1.0f, -1.0f}) {
                Ray r;
                r.org = {a, 0.3f, -0.2f};
                r.org[axis] = -3 * sign;
                r.dir = {0, 0, 0};
                r.dir[axis] = sign;
                if (axis == 0)
                    r.dir.y = -0.0f;
                rays.push_back(r);
                // Components below the 1e-30 clamp of the inverse (a subnormal among them),
                // either sign: every path must clamp them alike.
                for (float tiny : {1e-31f, -3e-35f, 1e-40f, -1e-40f}) {
                    r.dir[(axis + 1) % 3] = tiny;
                    r.dir[(axis + 2) % 3] = -tiny * 0.5f;
                    rays.push_back(r);
                }
            }
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (std::size_t i = 0; i < rays.size(); ++i)
            expect_same_hit(bvh.intersect(rays[i]), oracle.intersect(rays[i]), i);
    }
}

TEST(Bvh, TinyDirectionComponentsFromABoxFace) {
    // The origin lies on the leaf box's lower y face and the direction's y component is below
    // the 1e-30 clamp of the inverse (where 1/d would overflow and 0 * inf be a NaN), subnormal
    // or zero: the ray grazes just above (or below) the triangle's edge y = 0, and every path
    // must agree with the oracle, one ray at a time and in batches. The same again with y and
    // z swapped, so that the tiny component is the last axis the box tests take (a NaN from
    // an unclamped inverse would then decide the test, not be overwritten by a later axis).
    for (bool swap_yz : {false, true}) {
        auto v = [&](float x, float y, float z) { return swap_yz ? Vec3{x, z, y} : Vec3{x, y, z}; };
        TriangleMesh tri;
        tri.vertices = {v(2, 0, -1), v(2, 0, 1), v(2, 1, 0)};
        tri.triangles = {{0, 1, 2}};
        for (std::uint32_t k = 0; k < 40; ++k) { // far away: the triangle gets a leaf of its own
            const float x = 50.0f + float(k);
            tri.vertices.insert(tri.vertices.end(), {v(x, 5, -1), v(x, 5, 1), v(x, 6, 0)});
            tri.triangles.push_back({3 * k + 3, 3 * k + 4, 3 * k + 5});
        }
        const BruteForce<WatertightKernel, float> oracle(tri);
        Bvh bvh = Bvh::build(tri);
        std::size_t hits = 0;
        for (float tiny : {1e-40f, 1e-35f, 1e-31f, -1e-40f, -1e-31f, 0.0f}) {
            Ray r;
            r.org = v(0, 0, 0.25f);
            r.dir = v(1, tiny, 0);
            const Hit want = oracle.intersect(r);
            hits += want.found();
            for (SimdPath p : supported_paths()) {
                bvh.set_simd_path(p);
                expect_same_hit(bvh.intersect(r), want, 0);
                EXPECT_EQ(bvh.occluded(r), want.found()) << to_string(p) << " " << tiny;
                std::vector<Ray> batch(16, r);
                std::vector<Hit> out(16);
                bvh.intersect(batch, out);
                for (const Hit& h : out)
                    expect_same_hit(h, want, 0);
                // Among rays of other octants, so that the batch paths take it in a stream.
                std::vector<Ray> mixed;
                for (int k = 0; k < 27; ++k) {
                    mixed.push_back(r);
                    Ray other = r;
                    other.dir = v(-1.0f, 0.25f * float(k % 3) - 0.3f, (k & 1) ? 0.5f : -0.5f);
                    mixed.push_back(other);
                }
                for (Query q : {Query::Closest, Query::AnyHit}) {
                    std::vector<Hit> got(mixed.size());
                    bvh.intersect(mixed, got, q);
                    for (std::size_t i = 0; i < mixed.size(); i += 2) {
                        if (q == Query::Closest)
                            expect_same_hit(got[i], want, i);
                        else
                            EXPECT_EQ(got[i].found(), want.found()) << to_string(p) << " " << i;
                    }
                }
            }
        }
        EXPECT_GE(hits, 3u) << swap_yz; // the upward ones hit
        EXPECT_FALSE(bvh.root().is_leaf());
    }
}

TEST(Bvh, CoherentBatchesOfExtremeDirectionsMatchSingleRays) {
    // Camera rays whose directions are scaled by 1e-25 to 1e30 (t scales the other way) and
    // whose t_max is finite or not: the batch paths set up their packets in vector lanes and
    // pick frustum or packet walks by a beam estimate that overflows or underflows here (a
    // NaN or infinite beam must choose some walk, never a wrong hit). Every ray's batch hit
    // must be the scalar single-ray one bit for bit, and the oracle's.
    const TriangleMesh mesh = test::make_icosphere(3);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    Bvh bvh = Bvh::build(mesh);
    const Camera cam(Camera::frame(mesh.bounds(), 48, 32));
    const std::vector<Ray> base = make_primary_rays(cam);
    std::size_t found = 0;
    for (float scale : {1e-25f, 1e-12f, 1.0f, 1e12f, 1e30f}) {
        for (float t_max : {std::numeric_limits<float>::infinity(), 1e38f}) {
            std::vector<Ray> rays = base;
            for (Ray& r : rays) {
                r.dir = r.dir * scale;
                r.t_max = t_max;
            }
            bvh.set_simd_path(SimdPath::Scalar);
            std::vector<Hit> want(rays.size());
            for (std::size_t i = 0; i < rays.size(); ++i) {
                want[i] = bvh.intersect(rays[i]);
                found += want[i].found();
                if (i % 37 == 0) {
                    const Hit o = oracle.intersect(rays[i]);
                    EXPECT_EQ(o.found(), want[i].found()) << "scale " << scale << " ray " << i;
                    if (o.found() && want[i].found()) {
                        EXPECT_EQ(o.prim, want[i].prim) << "scale " << scale << " ray " << i;
                    }
                }
            }
            for (SimdPath p : supported_paths()) {
                bvh.set_simd_path(p);
                std::vector<Hit> got(rays.size());
                bvh.intersect(rays, got);
                for (std::size_t i = 0; i < rays.size(); ++i)
                    expect_same_hit(got[i], want[i], i);
                std::vector<Hit> occ(rays.size());
                bvh.intersect(rays, occ, Query::AnyHit);
                for (std::size_t i = 0; i < rays.size(); ++i)
                    EXPECT_EQ(occ[i].found(), want[i].found())
                        << to_string(p) << " scale " << scale << " ray " << i;
            }
        }
    }
    EXPECT_GT(found, base.size()); // the sphere fills part of every image
}

/// A build of `mesh`, and a second one on the scalar path whose single-ray hits are the
/// reference for the batch paths.
struct BvhAndReference {
    Bvh bvh, reference;
};
BvhAndReference build_with_scalar_reference(const TriangleMesh& mesh) {
    BvhAndReference b{Bvh::build(mesh), Bvh::build(mesh)};
    b.reference.set_simd_path(SimdPath::Scalar);
    return b;
}

TEST(Bvh, IncoherentBatchesWithTiedDirectionComponentsMatchSingleRays) {
    // Directions whose components tie in magnitude (the watertight test's dominant axis is
    // the first of equals as setup_ray takes it), are -0, tiny or zero, in an order with no
    // coherence, so that batches go through the octant streams, which set up eight rays at a
    // time: every ray's batch hit must be the scalar single-ray one bit for bit, for batch
    // sizes that leave a part of eight, and with invalid rays and t_min < 0 mixed in. The
    // single-ray API too: the x86 paths choose the permutation by a table of every outcome of
    // the comparisons and signs (setup_ray_sse), the scalar path by arithmetic (set_shear).
    TriangleMesh mesh = test::make_icosphere(3);
    test::append_mesh(mesh, test::make_random_triangles(11, 300));
    BvhAndReference built = build_with_scalar_reference(mesh);
    Bvh &bvh = built.bvh, &reference = built.reference;
    const BruteForce<WatertightKernel, float> oracle(mesh);
    const float values[] = {1.0f, -1.0f, 0.5f, -0.5f, 0.0f, -0.0f, 1e-31f, -1e-40f, 2.0f};
    std::mt19937_64 rng(5);
    std::uniform_int_distribution<int> pick(0, 8);
    std::vector<Ray> rays;
    for (int i = 0; i < 4003; ++i) {
        Ray r;
        r.org = {test::uniform(rng, -0.3f, 0.3f), test::uniform(rng, -0.3f, 0.3f),
                 test::uniform(rng, -0.3f, 0.3f)};
        if (i % 3 == 0) // from outside as well
            r.org = r.org * 8.0f;
        r.dir = {values[pick(rng)], values[pick(rng)], values[pick(rng)]};
        if (std::abs(r.dir[max_abs_axis(r.dir)]) < 0.5f) // (docs/robustness.md: short ones)
            r.dir[i % 3] = (i & 4) ? -1.0f : 1.0f;
        if (i % 89 == 0)
            r.t_min = -0.5f;
        if (i % 97 == 0)
            r.org.y = std::numeric_limits<float>::quiet_NaN();
        if (i % 101 == 0)
            r.t_min = r.t_max = 0.25f;
        rays.push_back(r);
    }
    std::vector<Hit> want(rays.size());
    std::size_t found = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
        want[i] = reference.intersect(rays[i]);
        found += want[i].found();
        if (i % 41 == 0)
            expect_same_hit(want[i], oracle.intersect(rays[i]), i);
    }
    EXPECT_GT(found, rays.size() / 2);
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            SCOPED_TRACE(std::string(to_string(p)) + " single ray " + std::to_string(i));
            expect_same_hit(bvh.intersect(rays[i]), want[i], i);
            ASSERT_EQ(bvh.occluded(rays[i]), want[i].found());
        }
        for (std::size_t n : {rays.size(), std::size_t{13}, std::size_t{7}})
            for (IncoherentRays way : kIncoherentWays) {
                bvh.set_incoherent_rays(way);
                const std::span<const Ray> batch(rays.data(), n);
                std::vector<Hit> closest(n), any(n);
                bvh.intersect(batch, closest, Query::Closest);
                bvh.intersect(batch, any, Query::AnyHit);
                for (std::size_t i = 0; i < n; ++i) {
                    SCOPED_TRACE(std::string(to_string(p)) + " " + to_string(way) + " ray " +
                                 std::to_string(i));
                    expect_same_hit(closest[i], want[i], i);
                    ASSERT_EQ(any[i].found(), want[i].found());
                }
            }
    }
}

TEST(Bvh, IncoherentClosestHitsAreTheSameByStreamsWalksAndTheTimedChoice) {
    // Diffuse-like rays (random directions from points on and around the surfaces, some with
    // t_min < 0, some invalid, some finite segments), many chunks of them, so that the
    // Auto choice probes both ways and may switch between them within one batch: whichever
    // way traced a ray, its closest hit must be the scalar single-ray one bit for bit, on
    // every path, for one thread and many, and for batch sizes that leave a few rays over.
    TriangleMesh mesh = test::make_icosphere(4);
    test::append_mesh(mesh, test::make_random_triangles(3, 2000));
    BvhAndReference built = build_with_scalar_reference(mesh);
    Bvh &bvh = built.bvh, &reference = built.reference;
    std::vector<Ray> rays = test::make_random_rays(17, 60000);
    for (std::size_t i = 0; i < rays.size(); ++i) {
        if (i % 2 == 0) // from close to the sphere, as bounces start
            rays[i].org =
                rays[i].org * (0.2f / std::max(1e-3f, std::sqrt(dot(rays[i].org, rays[i].org))));
        if (i % 211 == 0)
            rays[i].t_min = -0.25f;
        if (i % 307 == 0)
            rays[i].dir.x = std::numeric_limits<float>::quiet_NaN();
        if (i % 13 == 0)
            rays[i].t_max = 0.3f;
    }
    std::vector<Hit> want(rays.size());
    std::size_t found = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
        want[i] = reference.intersect(rays[i]);
        found += want[i].found();
    }
    EXPECT_GT(found, rays.size() / 4);
    EXPECT_LT(found, rays.size());
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (IncoherentRays way : kIncoherentWays) {
            bvh.set_incoherent_rays(way);
            for (unsigned threads : {1u, 0u}) {
                SCOPED_TRACE(std::string(to_string(p)) + " " + to_string(way) + " threads " +
                             std::to_string(threads));
                for (std::size_t n : {rays.size(), std::size_t{1029}}) {
                    std::vector<Hit> got(n);
                    with_thread_limit(threads, [&] {
                        parallel_for(n, 4096, [&](std::size_t b, std::size_t e) {
                            bvh.intersect(std::span<const Ray>(rays.data() + b, e - b),
                                          std::span<Hit>(got.data() + b, e - b));
                        });
                    });
                    for (std::size_t i = 0; i < n; ++i)
                        expect_same_hit(got[i], want[i], i);
                }
            }
        }
    }
}

TEST(Bvh, ShortDirectionsGiveTheOracleHits) {
    // Directions whose every component is tiny (the longest 1e-36 to 1e-19, others down to
    // subnormal or zero): below kShortDirection the walks' clamp of the inverse would cut
    // boxes short, so Bvh::intersect traces them scaled by a power of two. Every path, single
    // rays and batches (coherent and not), must give the float oracle's hit bit for bit where
    // that hit's t is finite.
    TriangleMesh mesh = test::make_icosphere(3);
    test::append_mesh(mesh, test::make_random_triangles(13, 200));
    Bvh bvh = Bvh::build(mesh);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    std::mt19937_64 rng(17);
    std::vector<Ray> rays;
    for (float len : {1e-36f, 3e-31f, 1e-25f, 4e-20f}) {
        for (int i = 0; i < 200; ++i) {
            Ray r;
            r.org = {test::uniform(rng, -0.4f, 0.4f), test::uniform(rng, -0.4f, 0.4f),
                     test::uniform(rng, -0.4f, 0.4f)};
            Vec3 d{test::uniform(rng, -1, 1), test::uniform(rng, -1, 1), test::uniform(rng, -1, 1)};
            if (i % 5 == 0)
                d[i % 3] = 0.0f;
            if (i % 7 == 0)
                d[(i + 1) % 3] = 1e-9f; // subnormal once scaled by len
            r.dir = d * len;
            if (i % 2 == 0) // camera-like runs of similar rays too
                r.dir = Vec3{0.3f, -0.2f, 1.0f} * len + r.dir * 0.01f;
            if (i % 11 == 0)
                r.t_max = 0.5f / len;
            rays.push_back(r);
        }
    }
    std::vector<Hit> want(rays.size());
    std::size_t found = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
        want[i] = oracle.intersect(rays[i]);
        found += want[i].found() && std::isfinite(want[i].t);
    }
    EXPECT_GT(found, rays.size() / 2);
    expect_every_path_matches(bvh, rays, want, true);
}

TEST(Bvh, OverflowingEdgeFunctionsMissInsteadOfHittingAtZero) {
    // Triangles about 1e19-1e20 from the ray origins: the watertight test's edge functions,
    // products of two such coordinates, reach the float range's end, and their sum (det) can
    // overflow while each is finite; with a long direction (small t) 1 / det = 0 then made
    // t = 0, a hit at the ray's origin, far from every triangle. Such rays must miss, on every
    // path and in the oracle alike.
    for (float scale : {1.2e19f, 1e20f}) {
        TriangleMesh mesh = test::make_icosphere(2);
        for (Vec3& v : mesh.vertices)
            v = v * scale;
        Bvh bvh = Bvh::build(mesh);
        const BruteForce<WatertightKernel, float> oracle(mesh);
        std::mt19937_64 rng(23);
        std::vector<Ray> rays;
        for (float len : {1e20f, 1e30f, 3e38f})
            for (int i = 0; i < 150; ++i) {
                Ray r;
                r.org = Vec3{test::uniform(rng, -1, 1), test::uniform(rng, -1, 1),
                             test::uniform(rng, -1, 1)} *
                        (4.0f * scale);
                if (std::abs(r.org[max_abs_axis(r.org)]) < 2.0f * scale)
                    r.org[i % 3] = 3.0f * scale; // outside the sphere of radius `scale`
                const Vec3 to =
                    Vec3{test::uniform(rng, -0.7f, 0.7f), test::uniform(rng, -0.7f, 0.7f),
                         test::uniform(rng, -0.7f, 0.7f)} *
                        scale -
                    r.org;
                r.dir = to * (len / std::abs(to[max_abs_axis(to)]));
                rays.push_back(r);
            }
        std::vector<Hit> want(rays.size());
        for (std::size_t i = 0; i < rays.size(); ++i) {
            want[i] = oracle.intersect(rays[i]);
            if (want[i].found()) {
                EXPECT_GT(want[i].t, 0.0f) << "scale " << scale << " ray " << i;
            }
        }
        for (SimdPath p : supported_paths()) {
            bvh.set_simd_path(p);
            std::vector<Hit> batch(rays.size());
            bvh.intersect(rays, batch);
            for (std::size_t i = 0; i < rays.size(); ++i) {
                SCOPED_TRACE(std::string(to_string(p)) + " scale " + std::to_string(scale));
                expect_same_hit(bvh.intersect(rays[i]), want[i], i);
                expect_same_hit(batch[i], want[i], i);
                EXPECT_EQ(bvh.occluded(rays[i]), want[i].found()) << i;
            }
        }
    }
}

TEST(Bvh, RaysRunningInABoxFaceFindTheEdgeInIt) {
    // A direction component of exactly +-0 and an origin exactly on a face of a leaf's box in
    // that axis, with t_min > 0: the ray runs in the face for ever, and crosses the
    // triangle's edge that lies in it (a hit on the boundary, which the watertight test
    // counts). With the zero clamped to 1e-30 the box's exit in that axis came out as t = 0
    // and the box was culled. Both faces, both signs of zero, on every path, single and batch.
    for (float face_x : {2.0f, 1.0f}) {
        TriangleMesh mesh;
        // x in [1, 2]: the edge from (face_x, 4, -1) to (face_x, 6, 1) lies in the plane x = face_x
        const float other = face_x == 2.0f ? 1.0f : 2.0f;
        mesh.vertices = {{other, 5, 0}, {face_x, 4, -1}, {face_x, 6, 1}};
        mesh.triangles = {{0, 1, 2}};
        for (std::uint32_t k = 0; k < 40; ++k) { // far away: the triangle gets a leaf of its own
            const float x = 50.0f + float(k);
            mesh.vertices.insert(mesh.vertices.end(), {{x, 5, -1}, {x, 5, 1}, {x, 6, 0}});
            mesh.triangles.push_back({3 * k + 3, 3 * k + 4, 3 * k + 5});
        }
        Bvh bvh = Bvh::build(mesh);
        ASSERT_FALSE(bvh.root().is_leaf());
        const BruteForce<WatertightKernel, float> oracle(mesh);
        for (float zero : {0.0f, -0.0f})
            for (float t_min : {0.0f, 0.5f}) {
                Ray r;
                r.org = {face_x, 0, 0};
                r.dir = {zero, 1, 0};
                r.t_min = t_min;
                const Hit want = oracle.intersect(r);
                ASSERT_TRUE(want.found());
                ASSERT_EQ(want.prim, 0u);
                for (SimdPath p : supported_paths()) {
                    SCOPED_TRACE(std::string(to_string(p)) + " face " + std::to_string(face_x) +
                                 (std::signbit(zero) ? " -0" : " +0") + " t_min " +
                                 std::to_string(t_min));
                    bvh.set_simd_path(p);
                    expect_same_hit(bvh.intersect(r), want, 0);
                    EXPECT_TRUE(bvh.occluded(r));
                    std::vector<Ray> batch(24, r);
                    for (std::size_t i = 1; i < batch.size(); i += 2) // and among other octants
                        batch[i].dir = {-1.0f, 0.25f * float(i % 3) - 0.3f, (i & 2) ? 0.5f : -0.5f};
                    for (Query q : {Query::Closest, Query::AnyHit}) {
                        std::vector<Hit> got(batch.size());
                        bvh.intersect(batch, got, q);
                        std::vector<Hit> same(16);
                        bvh.intersect(std::vector<Ray>(16, r), same, q);
                        for (std::size_t i = 0; i < batch.size(); i += 2)
                            EXPECT_EQ(got[i].prim, 0u) << i;
                        for (const Hit& h : same)
                            EXPECT_EQ(h.prim, 0u);
                    }
                }
            }
    }
}

TEST(Bvh, SweepOfSceneOriginAndDirectionScalesAgreesWithTheOracle) {
    // Scenes from 1e-20 to 1e20 in size, some far from the world origin (1e12 away at 1e6,
    // where a float has 16 steps across a triangle), against origins from on the scene to 1e30
    // away and directions from 1e-20 to 1e30 long, some with a component of exactly +-0, some
    // with a finite t interval: on every path, single rays, batches and any-hit queries agree
    // with the float oracle bit for bit. (Directions below 1e-30 or above 1e37 are left out:
    // there the oracle's own arithmetic overflows or its hits come at subnormal t;
    // docs/robustness.md.) This sweep found the overflowing edge functions and the rays
    // running in a box face.
    struct Config {
        float scale, offset;
    };
    for (const Config cfg : {Config{1, 0}, Config{1, 1e6f}, Config{1e-3f, 1e4f},
                             Config{1e6f, 1e12f}, Config{1e-20f, 0}, Config{1e20f, 0}}) {
        TriangleMesh mesh = test::make_icosphere(2);
        test::append_mesh(mesh, test::make_random_triangles(3, 200));
        const Vec3 shift{cfg.offset, -cfg.offset, 0.5f * cfg.offset};
        for (Vec3& v : mesh.vertices)
            v = v * cfg.scale + shift;
        Bvh bvh = Bvh::build(mesh);
        const BruteForce<WatertightKernel, float> oracle(mesh);
        std::mt19937_64 rng(1);
        auto u = [&] { return test::uniform(rng, -1, 1); };
        std::vector<Ray> rays;
        for (float os : {0.0f, 1e-30f, 1e-10f, 0.5f, 3.0f, 1e10f, 1e30f})
            for (float ds : {1e-20f, 1e-5f, 1.0f, 1e10f, 1e30f})
                for (int i = 0; i < 40; ++i) {
                    Ray r;
                    r.org = Vec3{u(), u(), u()} * (os * cfg.scale) + shift;
                    Vec3 d = Vec3{u(), u(), u()} * (0.8f * cfg.scale) + shift - r.org;
                    if (i % 4 == 0)
                        d = Vec3{u(), u(), u()};
                    if (i % 6 == 3)
                        d[i % 3] = (i & 8) ? -0.0f : 0.0f;
                    const float len = std::abs(d[max_abs_axis(d)]);
                    if (!(len > 0) || !std::isfinite(len))
                        continue;
                    r.dir = d * (ds / len);
                    if (i % 5 == 1)
                        r.t_max = cfg.scale / ds;
                    if (i % 5 == 2)
                        r.t_min = 1e-3f * cfg.scale / ds;
                    rays.push_back(r);
                }
        std::vector<Hit> want(rays.size());
        std::size_t found = 0;
        for (std::size_t i = 0; i < rays.size(); ++i) {
            want[i] = oracle.intersect(rays[i]);
            found += want[i].found();
        }
        // (at 1e20 most triangles are beyond the edge functions' range: misses, documented)
        EXPECT_GT(found, cfg.scale > 1e18f ? std::size_t{10} : rays.size() / 10) << cfg.scale;
        SCOPED_TRACE("scale " + std::to_string(cfg.scale) + " offset " +
                     std::to_string(cfg.offset));
        expect_every_path_matches(bvh, rays, want, true);
    }
}

TEST(Bvh, ClosestHitsDoNotDependOnTheOrderOfManyEnteredChildren) {
    // A dense soup of large triangles, half of them repeated (equal boxes, equal distances,
    // equal t): most nodes have 3-8 children that a ray enters, which the AVX-512 single-ray
    // walk orders with a sorting network, the others by an insertion sort. Rays start
    // outside, inside the boxes (entry distance t_min for many children at once) and with
    // t_min -0, < 0 (the robust walk) and > 0; every path must give the scalar path's hits,
    // which the oracle checks.
    TriangleMesh mesh;
    std::mt19937_64 rng(77);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (int i = 0; i < 1500; ++i) {
        const Vec3 c{u(rng), u(rng), u(rng)};
        const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
        for (int k = 0; k < 3; ++k)
            mesh.vertices.push_back(c + Vec3{0.6f * u(rng), 0.6f * u(rng), 0.6f * u(rng)});
        mesh.triangles.push_back({base, base + 1, base + 2});
        if (i % 2 == 0)
            mesh.triangles.push_back({base, base + 1, base + 2});
    }
    std::vector<Ray> rays = test::make_random_rays(78, 3000);
    for (std::size_t i = 0; i < rays.size(); ++i) {
        if (i % 3 == 0) // from inside the soup
            rays[i].org = rays[i].org * 0.2f;
        const float t_mins[5] = {0.0f, -0.0f, -1.0f, 0.25f, -1e-3f};
        rays[i].t_min = t_mins[i % 5];
    }
    const BruteForce<WatertightKernel, float> oracle(mesh);
    for (std::size_t leaf : {1, 4}) {
        BvhBuildConfig cfg;
        cfg.max_leaf_size = leaf;
        Bvh bvh = Bvh::build(mesh, cfg);
        bvh.set_simd_path(SimdPath::Scalar);
        std::vector<Hit> want(rays.size());
        for (std::size_t i = 0; i < rays.size(); ++i) {
            want[i] = bvh.intersect(rays[i]);
            if (i % 7 == 0)
                expect_same_hit(want[i], oracle.intersect(rays[i]), i);
        }
        for (SimdPath path : supported_paths()) {
            SCOPED_TRACE(std::string(to_string(path)) + " leaf " + std::to_string(leaf));
            bvh.set_simd_path(path);
            for (std::size_t i = 0; i < rays.size(); ++i)
                expect_same_hit(bvh.intersect(rays[i]), want[i], i);
        }
    }
}

TEST(Bvh, WatertightThroughVerticesAndEdgesOfClosedMesh) {
    const TriangleMesh sphere = test::make_icosphere(4);
    Bvh bvh = Bvh::build(sphere);
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        std::size_t leaks = 0;
        auto shoot = [&](const Vec3& target) {
            Ray r;
            r.org = {0.05f, -0.02f, 0.01f};
            r.dir = target - r.org;
            leaks += bvh.intersect(r).found() ? 0 : 1;
            leaks += bvh.occluded(r) ? 0 : 1;
        };
        test::for_each_vertex_and_edge_midpoint(sphere, shoot);
        EXPECT_EQ(leaks, 0u) << to_string(p);
    }
}

TEST(Bvh, BatchesThroughVerticesAndEdgesAreWatertightAndMatchSingleRays) {
    // Rays from inside a closed sphere at its vertices and edge midpoints, where edge functions
    // come out exactly 0, in batches: in mesh order (neighbouring targets: coherent groups, and
    // stream leaves reached by several rays of mixed permutations) and shuffled (incoherent
    // streams); every hit must be the single-ray one, and none may leak.
    const TriangleMesh sphere = test::make_icosphere(4);
    Bvh bvh = Bvh::build(sphere);
    std::vector<Ray> rays;
    for (const Vec3 org : {Vec3{0.05f, -0.02f, 0.01f}, Vec3{0, 0, 0}, Vec3{-0.3f, 0.2f, 0.4f}})
        test::for_each_vertex_and_edge_midpoint(sphere, [&](const Vec3& target) {
            Ray r;
            r.org = org;
            r.dir = target - org;
            rays.push_back(r);
        });
    std::vector<Ray> shuffled = rays;
    std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937_64(7));
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (const std::vector<Ray>* set : {&rays, &shuffled})
            for (Query q : {Query::Closest, Query::AnyHit}) {
                std::vector<Hit> hits(set->size());
                bvh.intersect(*set, hits, q);
                std::size_t leaks = 0;
                for (std::size_t i = 0; i < set->size(); ++i) {
                    leaks += hits[i].found() ? 0 : 1;
                    if (q == Query::Closest)
                        expect_same_hit(hits[i], bvh.intersect((*set)[i]), i);
                }
                EXPECT_EQ(leaks, 0u) << to_string(p) << (set == &rays ? " in order" : " shuffled")
                                     << (q == Query::Closest ? " closest" : " any-hit");
            }
    }
}

TEST(Bvh, RefitFollowsMovedVertices) {
    TriangleMesh mesh = test::make_random_triangles(11, 300);
    Bvh bvh = Bvh::build(mesh);
    for (Vec3& v : mesh.vertices)
        v = v * 1.5f + Vec3{0.3f, -0.2f, 0.1f};
    bvh.refit(mesh);
    const BruteForce<WatertightKernel, float> oracle(mesh);
    const auto rays = test::make_random_rays(12, 3000);
    for (std::size_t i = 0; i < rays.size(); ++i)
        expect_same_hit(bvh.intersect(rays[i]), oracle.intersect(rays[i]), i);
    TriangleMesh other = mesh;
    other.triangles.pop_back();
    EXPECT_THROW(bvh.refit(other), std::invalid_argument);
}

// A triangle degenerate at build time is not in the tree; once it can be hit, refit must not
// keep a tree without it (the moved mesh's oracle hits it). Triangles that become degenerate,
// or stay so, keep the tree.
TEST(Bvh, RefitRebuildsWhenATriangleLeftOutCanBeHit) {
    for (std::uint64_t seed = 0; seed < 6; ++seed) {
        TriangleMesh mesh = test::make_random_triangles(100 + seed, 400);
        const float nan = std::numeric_limits<float>::quiet_NaN();
        // Collapse every 7th triangle to a point or a segment, or give it a NaN corner.
        std::vector<std::array<Vec3, 3>> saved;
        for (std::size_t i = 0; i < mesh.triangle_count(); i += 7) {
            const auto& t = mesh.triangles[i];
            saved.push_back(mesh.corners(i));
            switch (i % 3) {
            case 0:
                mesh.vertices[t[1]] = mesh.vertices[t[2]] = mesh.vertices[t[0]];
                break;
            case 1:
                mesh.vertices[t[2]] = (mesh.vertices[t[0]] + mesh.vertices[t[1]]) * 0.5f;
                break;
            default:
                mesh.vertices[t[1]].y = nan;
                break;
            }
        }
        BvhBuildConfig cfg;
        cfg.quality = seed % 2 ? BuildQuality::High : BuildQuality::Medium;
        cfg.max_leaf_size = 4;
        const Bvh built = Bvh::build(mesh, cfg);
        const std::vector<Ray> rays = test::make_random_rays(200 + seed, 2000);

        // Moving only the hittable triangles keeps the tree.
        TriangleMesh moved = mesh;
        for (std::size_t i = 0; i < moved.triangle_count(); ++i)
            if (i % 7 != 0)
                for (std::uint32_t v : moved.triangles[i])
                    moved.vertices[v] = moved.vertices[v] * 0.9f;
        Bvh kept = built;
        EXPECT_EQ(kept.refit(moved), Bvh::RefitResult::Refitted);
        EXPECT_EQ(kept.stats().nodes, built.stats().nodes);

        // Restoring some of the left-out ones (and collapsing others) rebuilds.
        std::size_t k = 0;
        for (std::size_t i = 0; i < moved.triangle_count(); i += 7, ++k) {
            const auto& t = moved.triangles[i];
            if (k % 2 == 0)
                for (int c = 0; c < 3; ++c)
                    moved.vertices[t[c]] = saved[k][c];
        }
        for (std::size_t i = 3; i < moved.triangle_count(); i += 11) {
            const auto& t = moved.triangles[i];
            moved.vertices[t[1]] = moved.vertices[t[0]];
        }
        const std::vector<Hit> want = oracle_hits(BruteForce<WatertightKernel, float>(moved), rays);
        for (bool via_file : {false, true}) {
            Bvh bvh = built;
            if (via_file) { // a loaded BVH does not know what its build left out
                const std::string path = TT_BINARY_DIR "/refit_left_out.bvh";
                ASSERT_TRUE(built.save(path));
                auto back = Bvh::load(path, mesh);
                ASSERT_TRUE(back) << back.error().to_string();
                bvh = std::move(*back);
            }
            bvh.set_simd_path(SimdPath::Scalar);
            EXPECT_EQ(bvh.refit(moved), Bvh::RefitResult::Rebuilt);
            EXPECT_EQ(bvh.simd_path(), SimdPath::Scalar) << "the rebuild keeps the chosen path";
            // Refitting the same mesh again keeps the new tree.
            EXPECT_EQ(bvh.refit(moved), Bvh::RefitResult::Refitted);
            expect_every_path_matches(bvh, rays, want);
        }
    }
}

// Saved BVH files store hash_bytes values (the mesh's and the payload's): changing the function
// would turn every saved file into a "damaged" or "another mesh" one, so the values are pinned
// (on little-endian machines, where the words read are these). Every bit of the input counts,
// the tail bytes too.
TEST(Bvh, FileHashesArePinnedAndSeeEveryBit) {
    std::uint8_t buf[100];
    for (int i = 0; i < 100; ++i)
        buf[i] = static_cast<std::uint8_t>(i * 7 + 3);
    TriangleMesh mesh;
    mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    if constexpr (std::endian::native == std::endian::little) {
        EXPECT_EQ(hash_bytes(buf, sizeof buf), 0xa94b1317ce5bc846ull);
        EXPECT_EQ(Bvh::mesh_hash(mesh), 0x0de083d442f152f2ull);
    }
    const std::uint64_t h = hash_bytes(buf, sizeof buf);
    std::set<std::uint64_t> seen{h};
    for (std::size_t bit = 0; bit < 8 * sizeof buf; ++bit) {
        buf[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
        seen.insert(hash_bytes(buf, sizeof buf));
        buf[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    }
    EXPECT_EQ(seen.size(), 1 + 8 * sizeof buf) << "two single-bit flips gave one hash";
    // Two flips in words 0 and 4, which share a lane: a plain FNV step (xor, multiply) carries a
    // difference only upwards, so there such pairs cancelled or collided.
    for (int a = 0; a < 64; ++a)
        for (int b = 0; b < 64; ++b) {
            buf[a / 8] ^= static_cast<std::uint8_t>(1u << (a % 8));
            buf[32 + b / 8] ^= static_cast<std::uint8_t>(1u << (b % 8));
            seen.insert(hash_bytes(buf, sizeof buf));
            buf[a / 8] ^= static_cast<std::uint8_t>(1u << (a % 8));
            buf[32 + b / 8] ^= static_cast<std::uint8_t>(1u << (b % 8));
        }
    EXPECT_EQ(seen.size(), 1 + 8 * sizeof buf + 64 * 64) << "two-bit flips in one lane collided";
    for (std::size_t n = 0; n < sizeof buf; ++n) // every length differs from the next
        EXPECT_NE(hash_bytes(buf, n), hash_bytes(buf, n + 1)) << n;
}

TEST(Bvh, SaveAndLoadRoundTripAndRejectOtherMeshes) {
    const std::string dir = TT_BINARY_DIR "/bvh_io_test";
    std::filesystem::create_directories(dir);
    const TriangleMesh mesh = test::make_random_triangles(21, 500);
    const Bvh bvh = Bvh::build(mesh);
    ASSERT_TRUE(bvh.save(dir + "/a.bvh"));
    const auto back = Bvh::load(dir + "/a.bvh", mesh);
    ASSERT_TRUE(back) << back.error().to_string();
    for (const Ray& r : test::make_random_rays(22, 1000))
        expect_same_hit(back->intersect(r), bvh.intersect(r), 0);
    TriangleMesh moved = mesh;
    moved.vertices[0].x += 1e-3f;
    const auto mismatch = Bvh::load(dir + "/a.bvh", moved);
    ASSERT_FALSE(mismatch);
    EXPECT_NE(mismatch.error().message.find("another mesh"), std::string::npos);
    // Corrupt files are refused, never trusted.
    auto bytes = read_file(dir + "/a.bvh");
    ASSERT_TRUE(bytes);
    std::vector<std::uint8_t> cut(bytes->begin(), bytes->end() - 10);
    ASSERT_TRUE(write_file_atomically(dir + "/cut.bvh", cut));
    EXPECT_FALSE(Bvh::load(dir + "/cut.bvh", mesh));
    std::vector<std::uint8_t> bad(bytes->begin(), bytes->end());
    bad[0] = 'X';
    ASSERT_TRUE(write_file_atomically(dir + "/bad.bvh", bad));
    EXPECT_NE(Bvh::load(dir + "/bad.bvh", mesh).error().message.find("magic"), std::string::npos);
    // One flipped bit in a vertex or a box passes every structural check but would give wrong
    // hits: the payload's checksum refuses it.
    constexpr std::size_t kHeader = 64, kHashAt = 56;
    for (const std::size_t at : {kHeader + 5, bytes->size() - 100}) {
        std::vector<std::uint8_t> flipped(bytes->begin(), bytes->end());
        flipped[at] ^= 0x04;
        ASSERT_TRUE(write_file_atomically(dir + "/flipped.bvh", flipped));
        const auto damaged = Bvh::load(dir + "/flipped.bvh", mesh);
        ASSERT_FALSE(damaged);
        EXPECT_NE(damaged.error().message.find("damaged"), std::string::npos);
    }
    std::vector<std::uint8_t> old_version(bytes->begin(), bytes->end());
    for (const std::uint8_t v : {1, 2}) { // version 2 held node indices, not offsets
        old_version[8] = v;
        ASSERT_TRUE(write_file_atomically(dir + "/old.bvh", old_version));
        EXPECT_NE(Bvh::load(dir + "/old.bvh", mesh)
                      .error()
                      .message.find("version " + std::to_string(v) + ", expected 3"),
                  std::string::npos);
    }
    // The structural checks, on files whose checksum is made to match (as a crafted file's
    // would be): traversal must never read out of bounds.
    auto rehashed = [&](std::vector<std::uint8_t> b) {
        const std::uint64_t h = hash_bytes(b.data() + kHeader, b.size() - kHeader);
        std::memcpy(b.data() + kHashAt, &h, sizeof h);
        return b;
    };
    std::vector<std::uint8_t> ref(bytes->begin(), bytes->end());
    const std::size_t child0 = kHeader + offsetof(Bvh8Node, child);
    ref[child0] = 0x7f; // node index far beyond the array
    ref[child0 + 1] = ref[child0 + 2] = 0x7f;
    ref[child0 + 3] = 0x00;
    ASSERT_TRUE(write_file_atomically(dir + "/ref.bvh", rehashed(ref)));
    const auto bad_ref = Bvh::load(dir + "/ref.bvh", mesh);
    ASSERT_FALSE(bad_ref);
    EXPECT_NE(bad_ref.error().message.find("bad child reference"), std::string::npos);
    // An inner reference that is not a whole node's offset (NodeRef::inner), though its node
    // index is in range, would make the walks read boxes straddling two nodes.
    int inner_slot = -1;
    for (int i = 0; i < 8 && inner_slot < 0; ++i)
        if (!bvh.nodes()[0].child[i].empty() && !bvh.nodes()[0].child[i].is_leaf())
            inner_slot = i;
    ASSERT_GE(inner_slot, 0) << "the test mesh's root has no inner child";
    std::vector<std::uint8_t> skewed(bytes->begin(), bytes->end());
    const std::uint32_t skew = bvh.nodes()[0].child[inner_slot].bits + 1;
    std::memcpy(skewed.data() + child0 + 4 * static_cast<std::size_t>(inner_slot), &skew, 4);
    ASSERT_TRUE(write_file_atomically(dir + "/skewed.bvh", rehashed(skewed)));
    const auto skewed_ref = Bvh::load(dir + "/skewed.bvh", mesh);
    ASSERT_FALSE(skewed_ref);
    EXPECT_NE(skewed_ref.error().message.find("bad child reference"), std::string::npos);
    // An empty child slot must have the empty box: a ray entering it would follow the empty
    // reference (its bits read as a leaf far beyond the packets).
    std::vector<std::uint8_t> empty(bytes->begin(), bytes->end());
    for (int k = 0; k < 4; ++k)
        empty[child0 + static_cast<std::size_t>(k)] = 0xff;
    ASSERT_TRUE(write_file_atomically(dir + "/empty.bvh", rehashed(empty)));
    const auto refused = Bvh::load(dir + "/empty.bvh", mesh);
    ASSERT_FALSE(refused);
    EXPECT_NE(refused.error().message.find("empty child"), std::string::npos);
}

TEST(Bvh, BuildReportsProgressAndCanBeCancelled) {
    const TriangleMesh mesh = test::make_random_triangles(31, 20000);
    BvhBuildConfig cfg;
    float last = 0;
    cfg.progress = [&](float f) {
        EXPECT_GE(f, last);
        last = f;
        return true;
    };
    Bvh::build(mesh, cfg);
    EXPECT_EQ(last, 1.0f);
    cfg.progress = [](float f) { return f < 0.3f; };
    EXPECT_THROW(Bvh::build(mesh, cfg), BuildCancelled);
}

TEST(Scene, BatchResultsDoNotDependOnThreadCount) {
    const Scene scene(test::make_random_triangles(41, 2000));
    const auto rays = test::make_random_rays(42, 20000);
    std::vector<Hit> one(rays.size()), many(rays.size());
    with_thread_limit(1, [&] { scene.intersect(rays, one); });
    scene.intersect(rays, many);
    for (std::size_t i = 0; i < rays.size(); ++i)
        expect_same_hit(many[i], one[i], i);
    std::vector<std::uint8_t> occ(rays.size());
    scene.occluded(rays, occ);
    for (std::size_t i = 0; i < rays.size(); ++i)
        EXPECT_EQ(occ[i] != 0, one[i].found());
    // Coherent shadow rays go through packets and streams whose make-up depends on where a
    // chunk starts: the any-hit each ray returns must still not depend on the thread count.
    const Camera cam(Camera::frame(scene.mesh().bounds(), 256, 256));
    const auto shadow = make_secondary_rays(scene, make_primary_rays(cam), RaySetKind::Shadow);
    std::vector<Hit> any1(shadow.size()), any2(shadow.size());
    with_thread_limit(1, [&] { scene.intersect(shadow, any1, Query::AnyHit); });
    with_thread_limit(2, [&] { scene.intersect(shadow, any2, Query::AnyHit); });
    std::size_t found = 0;
    for (std::size_t i = 0; i < shadow.size(); ++i) {
        ASSERT_EQ(any1[i].prim, any2[i].prim) << "ray " << i;
        found += any1[i].found();
    }
    EXPECT_GT(found, 0u);
    std::vector<Hit> wrong(3);
    EXPECT_THROW(scene.intersect(rays, wrong), std::invalid_argument);
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

TEST(Bvh, BatchPacketsMatchSingleRaysOnCoherentRays) {
    // Camera and shadow rays are coherent, so the batch API traces most of them as 8-ray
    // packets; closest hits must equal the single-ray ones bit for bit, any-hit must agree.
    TriangleMesh mesh = test::make_icosphere(4);
    test::append_mesh(mesh, test::make_random_triangles(3, 500));
    const Scene scene(mesh);
    Bvh bvh = Bvh::build(mesh);
    const Camera cam(Camera::frame(mesh.bounds(), 96, 64));
    std::vector<Ray> primary = make_primary_rays(cam);
    const std::vector<Ray> shadow = make_secondary_rays(scene, primary, RaySetKind::Shadow);
    for (std::size_t i = 0; i < primary.size(); i += 13) // finite segments break no packet
        primary[i].t_max = 2.0f;
    const BruteForce<WatertightKernel, float> oracle(mesh);
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (const std::vector<Ray>* set :
             {static_cast<const std::vector<Ray>*>(&primary), &shadow}) {
            std::vector<Hit> closest(set->size()), any(set->size());
            bvh.intersect(*set, closest, Query::Closest);
            bvh.intersect(*set, any, Query::AnyHit);
            for (std::size_t i = 0; i < set->size(); ++i) {
                SCOPED_TRACE(std::string(to_string(p)) + " ray " + std::to_string(i));
                expect_same_hit(closest[i], oracle.intersect((*set)[i]), i);
                ASSERT_EQ(any[i].found(), closest[i].found());
                if (any[i].found()) {
                    EXPECT_GE(any[i].t, (*set)[i].t_min);
                    EXPECT_LE(any[i].t, (*set)[i].t_max);
                }
            }
        }
    }
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

TEST(Scene, BvhCacheIsBuiltThenLoadedAndNeverUsedForAnotherMesh) {
    const std::string path = TT_BINARY_DIR "/scene_cache_test.bvh";
    std::filesystem::remove(path);
    SceneOptions opt;
    opt.bvh_cache = path;
    const TriangleMesh mesh = test::make_random_triangles(51, 800);
    const Scene built(mesh, opt);
    EXPECT_EQ(built.bvh_cache_status(), "built and saved");
    const Scene loaded(mesh, opt);
    EXPECT_EQ(loaded.bvh_cache_status(), "loaded");
    for (const Ray& r : test::make_random_rays(52, 500))
        expect_same_hit(loaded.intersect(r), built.intersect(r), 0);
    const Scene other(test::make_random_triangles(53, 800), opt);
    EXPECT_NE(other.bvh_cache_status().find("another mesh"), std::string::npos)
        << other.bvh_cache_status();
    SceneOptions unwritable = opt;
    unwritable.bvh_cache = TT_BINARY_DIR "/no/such/dir/x.bvh";
    const Scene fallback(mesh, unwritable);
    EXPECT_NE(fallback.bvh_cache_status().find("not saved"), std::string::npos);
    EXPECT_EQ(fallback.intersect(test::make_random_rays(54, 1)[0]).prim,
              built.intersect(test::make_random_rays(54, 1)[0]).prim);
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

TEST(Bvh, GroupedBatchesMatchSingleRaysAndTheOracle) {
    // Large coherent batches go through 16-ray groups on the AVX-512 path: frustum walks for
    // narrow beams (fine camera rays), packet walks that hand their last rays to single-ray
    // walks for wide ones (coarse camera, shadow rays); incoherent ones (diffuse bounces,
    // random rays) through octant streams on both SIMD paths. Mixed in: invalid rays,
    // t_min < 0, finite segments, a zero direction. Every path must give the single-ray hits,
    // any-hit ones included.
    TriangleMesh mesh = test::make_icosphere(4);
    test::append_mesh(mesh, test::make_random_triangles(7, 400));
    const Scene scene(mesh);
    Bvh bvh = Bvh::build(mesh);
    Bvh reference = Bvh::build(mesh);
    reference.set_simd_path(SimdPath::Scalar);
    std::vector<std::vector<Ray>> sets;
    for (int res : {48, 400}) {
        const Camera cam(Camera::frame(mesh.bounds(), res, res));
        sets.push_back(make_primary_rays(cam));
        sets.push_back(make_secondary_rays(scene, sets.back(), RaySetKind::Shadow));
    }
    sets.push_back(make_secondary_rays(scene, sets[2], RaySetKind::Diffuse));
    sets.push_back(test::make_random_rays(8, 20000));
    { // From inside the sphere: every ray of every group hits.
        CameraDesc desc;
        desc.eye = {0.05f, 0.02f, 0.01f};
        desc.target = {0, 0, 1};
        desc.width = desc.height = 200;
        sets.push_back(make_primary_rays(Camera(desc)));
    }
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (auto& set : sets)
        for (std::size_t i = 0; i < set.size(); i += 97) {
            switch ((i / 97) % 5) {
            case 0:
                set[i].dir.x = nan;
                break;
            case 1:
                set[i].t_min = -1.0f;
                break;
            case 2:
                set[i].t_max = 0.5f * set[i].t_max;
                break;
            case 3:
                set[i].dir = {0, 0, 0};
                break;
            default:
                set[i].t_max = 1e-3f;
            }
        }
    const BruteForce<WatertightKernel, float> oracle(mesh);
    for (SimdPath p : supported_paths()) {
        bvh.set_simd_path(p);
        for (std::size_t s = 0; s < sets.size(); ++s) {
            const std::vector<Ray>& set = sets[s];
            std::vector<Hit> closest(set.size()), any(set.size());
            bvh.intersect(set, closest, Query::Closest);
            bvh.intersect(set, any, Query::AnyHit);
            std::size_t found = 0;
            for (std::size_t i = 0; i < set.size(); ++i) {
                SCOPED_TRACE(std::string(to_string(p)) + " set " + std::to_string(s) + " ray " +
                             std::to_string(i));
                expect_same_hit(closest[i], reference.intersect(set[i]), i);
                if (i % 61 == 0)
                    expect_same_hit(closest[i], oracle.intersect(set[i]), i);
                // Any-hit groups, packets and streams take children in the single-ray walk's
                // order, so they stop at the same first hit.
                expect_same_hit(any[i], reference.intersect(set[i], Query::AnyHit), i);
                ASSERT_EQ(any[i].found(), closest[i].found());
                if (any[i].found()) {
                    ++found;
                    EXPECT_GE(any[i].t, set[i].t_min);
                    EXPECT_LE(any[i].t, set[i].t_max);
                    const Ray at{set[i].org, any[i].t, set[i].dir, any[i].t};
                    EXPECT_TRUE(reference.intersect(at).found()) << "a genuine hit at that t";
                }
            }
            EXPECT_GT(found, set.size() / 20);
        }
    }
}

} // namespace
} // namespace tritrace

namespace tritrace {
namespace {

/// Long thin triangles across the cube, crossing each other: spatial splits pay off here.
TriangleMesh long_slivers(std::uint64_t seed, std::size_t count) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    TriangleMesh m;
    for (std::size_t i = 0; i < count; ++i) {
        const Vec3 a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)};
        const Vec3 side{0.02f * u(rng), 0.02f * u(rng), 0.02f * u(rng)};
        const auto base = static_cast<std::uint32_t>(m.vertices.size());
        m.vertices.insert(m.vertices.end(), {a, b, a + side});
        m.triangles.push_back({base, base + 1, base + 2});
    }
    return m;
}

/// `bvh` over `mesh` (slivers around the closed `sphere`, scaled by 0.4) against the oracle on
/// every path, watertight through the sphere, after a refit and after a save and load: what
/// every build that splits references must keep. Moves `mesh`'s vertices.
void expect_split_build_exact(Bvh& bvh, TriangleMesh& mesh, const TriangleMesh& sphere,
                              const std::string& file) {
    const BruteForce<WatertightKernel, float> oracle(mesh);
    std::vector<Ray> rays = test::make_random_rays(6, 4000);
    for (std::size_t i = 0; i < 200; ++i) // from inside the sphere: through the split planes
        rays[i].org = rays[i].org * 0.05f;
    std::vector<Hit> batch(rays.size());
    for (SimdPath p : supported_paths()) {
        SCOPED_TRACE(std::string(to_string(p)));
        bvh.set_simd_path(p);
        bvh.intersect(rays, batch);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            const Hit want = oracle.intersect(rays[i]);
            expect_same_hit(bvh.intersect(rays[i]), want, i);
            expect_same_hit(batch[i], want, i);
            EXPECT_EQ(bvh.occluded(rays[i]), oracle.occluded(rays[i])) << "ray " << i;
        }
        // No leak through the vertices and edges of the closed sphere inside the slivers.
        std::size_t leaks = 0;
        test::for_each_vertex_and_edge_midpoint(sphere, [&](const Vec3& target) {
            Ray r;
            r.org = {0.01f, -0.004f, 0.002f};
            r.dir = target * 0.4f - r.org;
            r.t_max = 1.0f + 1e-3f; // to the sphere, not the slivers beyond
            leaks += bvh.intersect(r).found() ? 0 : 1;
        });
        EXPECT_EQ(leaks, 0u);
    }
    // Refit keeps the split references exact (their boxes become the whole triangles').
    for (Vec3& v : mesh.vertices)
        v = v * 1.25f + Vec3{0.1f, 0.0f, -0.2f};
    bvh.refit(mesh);
    const BruteForce<WatertightKernel, float> moved(mesh);
    for (std::size_t i = 0; i < rays.size(); i += 3)
        expect_same_hit(bvh.intersect(rays[i]), moved.intersect(rays[i]), i);
    // Save and load round trip.
    const std::string path = TT_BINARY_DIR "/" + file;
    ASSERT_TRUE(bvh.save(path));
    auto loaded = Bvh::load(path, mesh);
    ASSERT_TRUE(loaded);
    for (std::size_t i = 0; i < rays.size(); i += 7)
        expect_same_hit(loaded->intersect(rays[i]), moved.intersect(rays[i]), i);
}

/// Long slivers around a closed sphere of radius 0.4 (for expect_split_build_exact).
struct SliverScene {
    TriangleMesh mesh, sphere;
};
SliverScene slivers_around_sphere() {
    SliverScene s{long_slivers(5, 400), test::make_icosphere(3)};
    test::append_mesh(s.mesh, s.sphere, 0.4f);
    return s;
}

/// `split`, a build of `mesh` that splits references, stores more references than triangles,
/// at most `budget` more, and its SAH cost is 5% below Medium's with object splits only.
void expect_useful_splits(const Bvh& split, const TriangleMesh& mesh, std::size_t budget) {
    BvhBuildConfig objects;
    objects.presplit_budget = 0;
    const BvhStats ss = split.stats(), os = Bvh::build(mesh, objects).stats();
    EXPECT_GT(ss.triangles, mesh.triangle_count()) << "some triangles are split";
    EXPECT_LE(ss.triangles, mesh.triangle_count() + budget) << "within the budget";
    EXPECT_EQ(os.triangles, mesh.triangle_count());
    EXPECT_LT(ss.sah_cost, 0.95 * os.sah_cost);
}

TEST(Bvh, SpatialSplitsDuplicateReferencesAndStayExact) {
    // (Named references, not a structured binding: clang 14's lambdas cannot capture those.)
    SliverScene scene = slivers_around_sphere();
    TriangleMesh& mesh = scene.mesh;
    const TriangleMesh& sphere = scene.sphere;
    BvhBuildConfig high;
    high.quality = BuildQuality::High;
    Bvh bvh = Bvh::build(mesh, high);
    expect_useful_splits(bvh, mesh, mesh.triangle_count() / 4); // the 25% budget
    expect_split_build_exact(bvh, mesh, sphere, "spatial_split_test.bvh");
}

TEST(Bvh, PresplitsCutLongSliversWithinTheBudgetAndStayExact) {
    // (Named references, not a structured binding: clang 14's lambdas cannot capture those.)
    SliverScene scene = slivers_around_sphere();
    TriangleMesh& mesh = scene.mesh;
    const TriangleMesh& sphere = scene.sphere;
    Bvh bvh = Bvh::build(mesh); // Medium, pre-splitting by default
    const auto budget = static_cast<std::size_t>(double(BvhBuildConfig{}.presplit_budget) *
                                                 double(mesh.triangle_count())); // the default
    expect_useful_splits(bvh, mesh, budget);
    // The same build whatever the thread count.
    std::optional<Bvh> one;
    with_thread_limit(1, [&] { one.emplace(Bvh::build(mesh)); });
    ASSERT_EQ(one->packets().size(), bvh.packets().size());
    for (std::size_t i = 0; i < bvh.packets().size(); ++i)
        for (int lane = 0; lane < 4; ++lane)
            ASSERT_EQ(one->packets()[i].prim[lane], bvh.packets()[i].prim[lane]);
    // Well-shaped triangles are never cut.
    EXPECT_EQ(Bvh::build(sphere).stats().triangles, sphere.triangle_count());
    expect_split_build_exact(bvh, mesh, sphere, "presplit_test.bvh");
}

TEST(Scene, AllHitsAndContainmentCountSplitTrianglesOnce) {
    TriangleMesh mesh = long_slivers(8, 300);
    const TriangleMesh sphere = test::make_icosphere(3);
    test::append_mesh(mesh, sphere, 0.5f);
    SceneOptions high;
    high.bvh_quality = BuildQuality::High;
    SceneOptions brute;
    brute.accel = AccelKind::BruteForce;
    const Scene a(mesh, high), b(mesh, brute);
    ASSERT_GT(a.bvh()->stats().triangles, mesh.triangle_count());
    const auto rays = test::make_random_rays(9, 500);
    std::size_t crossings = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
        std::vector<Hit> x, y;
        a.intersect_all(rays[i], x);
        b.intersect_all(rays[i], y);
        ASSERT_EQ(x.size(), y.size()) << "ray " << i;
        for (std::size_t k = 0; k < x.size(); ++k)
            EXPECT_EQ(x[k].prim, y[k].prim) << "ray " << i;
        crossings += x.size();
    }
    EXPECT_GT(crossings, rays.size() / 2);
    for (float r : {0.0f, 0.2f, 0.45f, 0.55f, 0.9f}) {
        const Vec3 p{r * 0.6f, r * -0.5f, r * 0.62f};
        EXPECT_EQ(a.contains(p), b.contains(p)) << r; // the slivers are open: compare only
    }
}

} // namespace
} // namespace tritrace

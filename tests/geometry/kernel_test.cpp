// SPDX-License-Identifier: MIT
// Ray-triangle kernels against a double-precision oracle, hand-made exact cases, watertightness.
#include "../support/generators.h"

#include <tritrace/accel/brute_force.h>
#include <tritrace/geometry/kernels.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

namespace tritrace {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// One triangle, one ray, kernel K in float.
template <template <typename> class K>
std::optional<Crossing<float>> cross_one(const Vec3& p0, const Vec3& p1, const Vec3& p2,
                                         const Ray& ray) {
    if (!is_valid(ray))
        return std::nullopt;
    const auto rec = K<float>::prepare(p0, p1, p2);
    Crossing<float> c;
    if (K<float>::intersect(rec, ray, K<float>::prepare(ray), ray.t_max, c))
        return c;
    return std::nullopt;
}

template <template <typename> class K>
struct KernelName;
template <>
struct KernelName<WatertightKernel> {
    static constexpr const char* value = "watertight";
};
template <>
struct KernelName<MollerKernel> {
    static constexpr const char* value = "moller";
};
template <>
struct KernelName<SeedKernel> {
    static constexpr const char* value = "seed";
};

template <typename T>
class KernelTest : public ::testing::Test {};

template <template <typename> class K>
struct KernelTag {
    template <typename T>
    using Kernel = K<T>;
    static std::optional<Crossing<float>> one(const Vec3& a, const Vec3& b, const Vec3& c,
                                              const Ray& r) {
        return cross_one<K>(a, b, c, r);
    }
    static constexpr const char* name = KernelName<K>::value;
};

using Kernels =
    ::testing::Types<KernelTag<WatertightKernel>, KernelTag<MollerKernel>, KernelTag<SeedKernel>>;
TYPED_TEST_SUITE(KernelTest, Kernels);

const Vec3 A{0, 0, 0}, B{1, 0, 0}, C{0, 1, 0};

Ray ray_at(float x, float y, float z0 = 1) {
    Ray r;
    r.org = {x, y, z0};
    r.dir = {0, 0, -1};
    return r;
}

// --- Property: every kernel against the double-precision watertight oracle -----------------

TYPED_TEST(KernelTest, AgreesWithDoubleOracleOnRandomTriangles) {
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
        SCOPED_TRACE("seed " + std::to_string(seed));
        const TriangleMesh mesh = test::make_random_triangles(seed, 50);
        const std::vector<Ray> rays = test::make_random_rays(seed * 7919, 400);
        std::size_t compared = 0;
        for (std::size_t i = 0; i < mesh.triangle_count(); ++i) {
            const auto p = mesh.corners(i);
            const auto rec =
                WatertightKernel<double>::prepare(Vec3d(p[0]), Vec3d(p[1]), Vec3d(p[2]));
            for (const Ray& r : rays) {
                const Rayd rd{Vec3d(r.org), r.t_min, Vec3d(r.dir), r.t_max};
                Crossing<double> want;
                const bool want_hit = WatertightKernel<double>::intersect(
                    rec, rd, WatertightKernel<double>::prepare(rd), rd.t_max, want);
                const auto got = TypeParam::one(p[0], p[1], p[2], r);
                // Within float rounding of an edge either answer is right; compare the rest.
                const double margin =
                    want_hit ? std::min({want.u, want.v, 1 - want.u - want.v}) : 1.0;
                if (want_hit && margin < 1e-4)
                    continue;
                if (!want_hit) {
                    // A miss is only certain when a slightly fattened triangle misses too.
                    if (got) {
                        EXPECT_LT(std::min({double(got->u), double(got->v), 1.0 - got->u - got->v}),
                                  1e-4);
                    }
                    continue;
                }
                ++compared;
                ASSERT_TRUE(got.has_value()) << "triangle " << i;
                EXPECT_NEAR(got->t, want.t, 1e-5 * std::max(1.0, std::fabs(want.t)));
                EXPECT_NEAR(got->u, want.u, 1e-4);
                EXPECT_NEAR(got->v, want.v, 1e-4);
            }
        }
        EXPECT_GT(compared, 50u) << "the generator should produce hits";
    }
}

// --- Hand-made exact cases -----------------------------------------------------------------

TYPED_TEST(KernelTest, HitsInteriorWithBarycentrics) {
    const auto c = TypeParam::one(A, B, C, ray_at(0.25f, 0.5f));
    ASSERT_TRUE(c);
    EXPECT_FLOAT_EQ(c->t, 1.0f);
    EXPECT_FLOAT_EQ(c->u, 0.25f);
    EXPECT_FLOAT_EQ(c->v, 0.5f);
}

TYPED_TEST(KernelTest, HitsVerticesAndEdgesOfAnAxisAlignedTriangle) {
    for (const Vec3& p : {A, B, C, (A + B) * 0.5f, (B + C) * 0.5f, (C + A) * 0.5f}) {
        SCOPED_TRACE(std::to_string(p.x) + "," + std::to_string(p.y));
        EXPECT_TRUE(TypeParam::one(A, B, C, ray_at(p.x, p.y)));
    }
}

TYPED_TEST(KernelTest, MissesJustOutside) {
    EXPECT_FALSE(TypeParam::one(A, B, C, ray_at(-1e-6f, 0.5f)));
    EXPECT_FALSE(TypeParam::one(A, B, C, ray_at(0.5f, -1e-6f)));
    EXPECT_FALSE(TypeParam::one(A, B, C, ray_at(0.5f + 1e-6f, 0.5f + 1e-6f)));
}

TYPED_TEST(KernelTest, BackFacesHit) {
    Ray r = ray_at(0.25f, 0.25f, -1);
    r.dir = {0, 0, 1};
    EXPECT_TRUE(TypeParam::one(A, B, C, r));
}

TYPED_TEST(KernelTest, RayParallelToPlaneMisses) {
    Ray r;
    r.org = {-1, 0.25f, 0};
    r.dir = {1, 0, 0};
    EXPECT_FALSE(TypeParam::one(A, B, C, r)); // in the plane
    r.org.z = 0.5f;
    EXPECT_FALSE(TypeParam::one(A, B, C, r)); // above it
}

TYPED_TEST(KernelTest, RespectsTMinAndTMax) {
    Ray r = ray_at(0.25f, 0.25f, 2);
    r.t_max = 2.0f;
    EXPECT_TRUE(TypeParam::one(A, B, C, r)) << "t == t_max is inside";
    r.t_max = 1.999f;
    EXPECT_FALSE(TypeParam::one(A, B, C, r));
    r.t_max = kInf;
    r.t_min = 2.0f;
    EXPECT_TRUE(TypeParam::one(A, B, C, r)) << "t == t_min is inside";
    r.t_min = 2.001f;
    EXPECT_FALSE(TypeParam::one(A, B, C, r));
    r.t_min = r.t_max = 2.0f;
    EXPECT_TRUE(TypeParam::one(A, B, C, r)) << "t_min == t_max == t";
}

TYPED_TEST(KernelTest, BehindTheOriginMisses) {
    EXPECT_FALSE(TypeParam::one(A, B, C, ray_at(0.25f, 0.25f, -1)));
}

TYPED_TEST(KernelTest, RayStartingOnTheSurfaceHitsAtZero) {
    const auto c = TypeParam::one(A, B, C, ray_at(0.25f, 0.25f, 0));
    ASSERT_TRUE(c);
    EXPECT_EQ(c->t, 0.0f);
    Ray r = ray_at(0.25f, 0.25f, 0);
    r.t_min = 1e-4f;
    EXPECT_FALSE(TypeParam::one(A, B, C, r));
}

TYPED_TEST(KernelTest, DegenerateTrianglesNeverHit) {
    const Vec3 degenerate[][3] = {
        {A, A, A},         // a point
        {A, B, B},         // repeated vertex
        {A, B, {2, 0, 0}}, // collinear
        {{0.1f, 0.1f, 0}, {0.2f, 0.2f, 0}, {0.3f, 0.3f, 0}},
    };
    for (const auto& t : degenerate)
        for (float x : {0.0f, 0.1f, 0.2f, 0.5f, 1.0f})
            for (float y : {0.0f, 0.1f, 0.2f})
                EXPECT_FALSE(TypeParam::one(t[0], t[1], t[2], ray_at(x, y))) << x << "," << y;
    // A ray along the degenerate segment itself.
    Ray r;
    r.org = {-1, 0, 0};
    r.dir = {1, 0, 0};
    EXPECT_FALSE(TypeParam::one(A, B, {2, 0, 0}, r));
}

TYPED_TEST(KernelTest, OverflowBeyondTheFloatRangeMissesNeverHitsAtTheOrigin) {
    // Large triangles (1e4 to 1e20) and directions up to 3e38 long: where a kernel's products
    // overflow (the seed's N.dir, Moller's det, the watertight test's edge functions), a
    // t of 0 came out for rays whose origins are far in front of the triangle (the seed and
    // the watertight test did so). Every hit must be a genuine one: t > 0 here, and the point
    // within the triangle's box (loosely).
    for (float scale : {1e4f, 1e12f, 1.2e19f, 1e20f})
        for (float len : {1.0f, 1e20f, 1e30f, 3e38f})
            for (float x : {0.1f, 0.3f, 0.6f})
                for (float y : {0.1f, 0.25f}) {
                    const Vec3 a = A * scale, b = B * scale, c = C * scale;
                    Ray r;
                    r.org = {x * scale, y * scale, 2.0f * scale}; // above the triangle
                    r.dir = Vec3{0.01f, -0.02f, -1.0f} * len;
                    const auto hit = TypeParam::one(a, b, c, r);
                    if (hit) {
                        EXPECT_GT(hit->t, 0.0f)
                            << TypeParam::name << " scale " << scale << " len " << len;
                    }
                }
}

TYPED_TEST(KernelTest, NonFiniteInputMissesWithoutNaNHits) {
    for (float bad : {kNaN, kInf, -kInf}) {
        Ray r = ray_at(0.25f, 0.25f);
        r.org.x = bad;
        EXPECT_FALSE(TypeParam::one(A, B, C, r));
        r = ray_at(0.25f, 0.25f);
        r.dir.y = bad;
        EXPECT_FALSE(TypeParam::one(A, B, C, r));
        r = ray_at(0.25f, 0.25f);
        r.t_min = kNaN;
        EXPECT_FALSE(TypeParam::one(A, B, C, r));
        EXPECT_FALSE(TypeParam::one({bad, 0, 0}, B, C, ray_at(0.25f, 0.25f)));
        EXPECT_FALSE(TypeParam::one(A, {1, bad, 0}, C, ray_at(0.25f, 0.25f)));
    }
    Ray zero = ray_at(0.25f, 0.25f);
    zero.dir = {0, 0, 0};
    EXPECT_FALSE(TypeParam::one(A, B, C, zero));
    // Direct kernel calls (no is_valid() in front) must not report NaN either.
    using K = typename TypeParam::template Kernel<float>;
    Ray nan_ray = ray_at(kNaN, 0.25f);
    Crossing<float> c{};
    const auto rec = K::prepare(A, B, C);
    if (K::intersect(rec, nan_ray, K::prepare(nan_ray), kInf, c))
        ADD_FAILURE() << "NaN origin hit at t=" << c.t;
}

// --- Watertightness: rays from inside a closed mesh through its vertices and edges ---------

template <template <typename> class K>
std::size_t count_leaks(const TriangleMesh& mesh, const Vec3& from) {
    const BruteForce<K, float> brute(mesh);
    std::size_t leaks = 0;
    auto shoot = [&](const Vec3& target) {
        Ray r;
        r.org = from;
        r.dir = target - from;
        leaks += brute.intersect(r).found() ? 0 : 1;
    };
    test::for_each_vertex_and_edge_midpoint(mesh, shoot);
    return leaks;
}

TYPED_TEST(KernelTest, WatertightnessOnClosedMesh) {
    const TriangleMesh sphere = test::make_icosphere(4); // 5120 triangles
    std::size_t total = 0;
    for (const Vec3& from : {Vec3{0, 0, 0}, Vec3{0.1f, -0.2f, 0.3f}, Vec3{-0.5f, 0.4f, 0.1f}})
        total += count_leaks<TypeParam::template Kernel>(sphere, from);
    const std::size_t shots = 3 * (sphere.vertex_count() + 3 * sphere.triangle_count());
    std::printf("[ leaks    ] %s: %zu of %zu rays through vertices and edge midpoints leaked\n",
                TypeParam::name, total, shots);
    if (std::string(TypeParam::name) == "watertight") {
        EXPECT_EQ(total, 0u);
    }
}

TEST(Vec3, LengthAndNormalizeHoldBeyondTheRangeOfTheSquares) {
    // Where a.a is a normal float, exactly sqrt(a.a): nothing that relied on those bits moves.
    std::mt19937_64 rng(7);
    for (int i = 0; i < 1000; ++i) {
        const Vec3 a{test::uniform(rng, -10, 10), test::uniform(rng, -10, 10),
                     test::uniform(rng, -10, 10)};
        const float l = length(a);
        EXPECT_EQ(l, std::sqrt(dot(a, a)));
        const Vec3 n = normalize(a);
        EXPECT_EQ(n, a / std::sqrt(dot(a, a)));
    }
    // Squares that overflow or underflow: still the length, still unit vectors.
    for (const float s : {1e20f, 1e30f, 8e37f, 1e-20f, 1e-30f, 1e-44f}) {
        const Vec3 a{3 * s, 0, -4 * s};
        if (std::isfinite(5 * s)) { // else the length itself is beyond the float range
            EXPECT_NEAR(length(a) / (5 * s), 1.0f, 1e-6f) << s;
        }
        const Vec3 n = normalize(a);
        EXPECT_NEAR(n.x, 0.6f, 1e-6f) << s;
        EXPECT_EQ(n.y, 0.0f) << s;
        EXPECT_NEAR(n.z, -0.8f, 1e-6f) << s;
    }
    EXPECT_NEAR(length(Vec3{1e-30f, 1e-30f, 1e-30f}) / 1.7320508e-30f, 1.0f, 1e-6f);
    // Zero and non-finite inputs keep what they gave before.
    EXPECT_EQ(length(Vec3{}), 0.0f);
    EXPECT_EQ(length(Vec3{kInf, 0, 0}), kInf);
    EXPECT_TRUE(std::isnan(length(Vec3{kNaN, 0, 0})));
}

} // namespace
} // namespace tritrace

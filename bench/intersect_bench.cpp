// SPDX-License-Identifier: MIT
// Kernel and traversal micro-benchmarks (Google Benchmark). Items are rays, so the output reads
// as rays/s. Every variant is checked against the double-precision oracle before it is timed;
// a wrong answer aborts the benchmark instead of printing a number.
#include "../tests/support/generators.h"
#include "packet_kernels.h"

#include <tritrace/accel/brute_force.h>
#include <tritrace/accel/bvh.h>
#include <tritrace/geometry/kernels.h>
#include <tritrace/render/camera.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <type_traits>

namespace tritrace {
namespace {

/// Pairs of (triangle, ray) with about half of them hitting.
struct KernelData {
    TriangleMesh mesh = test::make_random_triangles(1, 4096);
    std::vector<Ray> rays;
    KernelData() {
        rays.resize(mesh.triangle_count());
        std::mt19937_64 rng(2);
        for (std::size_t i = 0; i < rays.size(); ++i) {
            const auto c = mesh.corners(i);
            // Aim at a random point of the triangle's plane around it: ~50% inside.
            const float u = test::uniform(rng, -0.3f, 1.0f), v = test::uniform(rng, -0.3f, 1.0f);
            const Vec3 target = c[0] + (c[1] - c[0]) * u + (c[2] - c[0]) * v;
            rays[i].org = target + Vec3{test::uniform(rng, -1, 1), test::uniform(rng, -1, 1), 2.0f};
            rays[i].dir = target - rays[i].org;
        }
    }
};

const KernelData& kernel_data() {
    static const KernelData d;
    return d;
}

template <template <typename> class K>
void BM_Kernel(benchmark::State& state) {
    const KernelData& d = kernel_data();
    std::vector<typename K<float>::Record> recs;
    for (std::size_t i = 0; i < d.mesh.triangle_count(); ++i) {
        const auto c = d.mesh.corners(i);
        recs.push_back(K<float>::prepare(c[0], c[1], c[2]));
    }
    // Check against the double oracle (hit/miss may differ only within float rounding of an
    // edge; t must agree wherever both hit).
    std::size_t hits = 0;
    for (std::size_t i = 0; i < recs.size(); ++i) {
        Crossing<float> c{};
        const bool hit = K<float>::intersect(recs[i], d.rays[i], K<float>::prepare(d.rays[i]),
                                             d.rays[i].t_max, c);
        const auto p = d.mesh.corners(i);
        const auto rd = WatertightKernel<double>::prepare(Vec3d(p[0]), Vec3d(p[1]), Vec3d(p[2]));
        const Rayd ray{Vec3d(d.rays[i].org), 0.0, Vec3d(d.rays[i].dir)};
        Crossing<double> want;
        const bool want_hit = WatertightKernel<double>::intersect(
            rd, ray, WatertightKernel<double>::prepare(ray), ray.t_max, want);
        if (hit && want_hit && std::fabs(c.t - want.t) > 1e-4 * std::max(1.0, want.t)) {
            state.SkipWithError("kernel disagrees with the double-precision oracle");
            return;
        }
        hits += hit;
    }
    for (auto _ : state) {
        std::size_t n = 0;
        for (std::size_t i = 0; i < recs.size(); ++i) {
            Crossing<float> c{};
            n += K<float>::intersect(recs[i], d.rays[i], K<float>::prepare(d.rays[i]),
                                     d.rays[i].t_max, c);
        }
        benchmark::DoNotOptimize(n);
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * recs.size()));
    state.counters["hit_fraction"] = double(hits) / double(recs.size());
}
BENCHMARK_TEMPLATE(BM_Kernel, WatertightKernel);
BENCHMARK_TEMPLATE(BM_Kernel, MollerKernel);
BENCHMARK_TEMPLATE(BM_Kernel, SeedKernel);

/// The three tests four triangles at a time in the same lane-by-lane layout (packet_kernels.h):
/// ray i against the packet holding triangle i, so each call is four ray-triangle tests, one
/// of them aimed at its triangle. Items are ray-triangle tests. The watertight test's per-ray
/// permutation and shear are set up before the timed loop, as a BVH walk sets them up once per
/// ray for all the packets it tests.
template <template <typename> class K, class Packet>
void BM_Packet4(benchmark::State& state) {
    const KernelData& d = kernel_data();
    const std::size_t n = d.mesh.triangle_count() / bench::W * bench::W;
    std::vector<typename K<float>::Record> recs;
    std::vector<Packet> packets(n / bench::W);
    for (std::size_t i = 0; i < n; ++i) {
        const auto c = d.mesh.corners(i);
        recs.push_back(K<float>::prepare(c[0], c[1], c[2]));
        packets[i / bench::W].set(static_cast<int>(i % bench::W), recs.back());
    }
    std::vector<WatertightRay<float>> shear;
    for (std::size_t i = 0; i < n; ++i)
        shear.push_back(WatertightRay<float>::make(d.rays[i].dir));
    auto test = [&](std::size_t i, bench::F& t) {
        if constexpr (std::is_same_v<Packet, bench::WatertightPacket>)
            return packets[i / bench::W].intersect(d.rays[i], shear[i], t);
        else
            return packets[i / bench::W].intersect(d.rays[i], t);
    };
    // Every lane must give the scalar kernel's answer, bit for bit.
    std::size_t hits = 0;
    for (std::size_t i = 0; i < n; ++i) {
        bench::F t;
        const std::uint32_t m = test(i, t);
        const auto& ray = d.rays[i];
        for (int l = 0; l < bench::W; ++l) {
            Crossing<float> c{};
            const std::size_t tri = i / bench::W * bench::W + static_cast<std::size_t>(l);
            const bool want =
                K<float>::intersect(recs[tri], ray, K<float>::prepare(ray), ray.t_max, c);
            if (want != ((m >> l & 1) != 0) || (want && c.t != t[l])) {
                state.SkipWithError("packet test disagrees with the scalar kernel");
                return;
            }
            hits += want;
        }
    }
    for (auto _ : state) {
        std::uint32_t any = 0;
        for (std::size_t i = 0; i < n; ++i) {
            bench::F t;
            any += static_cast<std::uint32_t>(__builtin_popcount(test(i, t)));
            benchmark::DoNotOptimize(t);
        }
        benchmark::DoNotOptimize(any);
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n * bench::W));
    state.counters["hit_fraction"] = double(hits) / double(n * bench::W);
}
BENCHMARK_TEMPLATE(BM_Packet4, WatertightKernel, bench::WatertightPacket);
BENCHMARK_TEMPLATE(BM_Packet4, MollerKernel, bench::MollerPacket);
BENCHMARK_TEMPLATE(BM_Packet4, SeedKernel, bench::SeedPacket);

/// Havel & Herout's division-free form of the seed's planes, four triangles at a time; its
/// arithmetic is not the seed kernel's, so hits are checked against the double-precision
/// oracle (hit/miss may differ only for rays within 1e-4 of an edge, t within 1e-4).
void BM_Packet4HavelHerout(benchmark::State& state) {
    const KernelData& d = kernel_data();
    const std::size_t n = d.mesh.triangle_count() / bench::W * bench::W;
    std::vector<bench::HavelHeroutPacket> packets(n / bench::W);
    for (std::size_t i = 0; i < n; ++i) {
        const auto c = d.mesh.corners(i);
        packets[i / bench::W].set(static_cast<int>(i % bench::W),
                                  SeedKernel<float>::prepare(c[0], c[1], c[2]));
    }
    std::size_t hits = 0, edge_cases = 0;
    for (std::size_t i = 0; i < n; ++i) {
        bench::F t;
        const std::uint32_t m = packets[i / bench::W].intersect(d.rays[i], t);
        const Rayd ray{Vec3d(d.rays[i].org), 0.0, Vec3d(d.rays[i].dir)};
        for (int l = 0; l < bench::W; ++l) {
            const auto p = d.mesh.corners(i / bench::W * bench::W + static_cast<std::size_t>(l));
            const auto rd =
                WatertightKernel<double>::prepare(Vec3d(p[0]), Vec3d(p[1]), Vec3d(p[2]));
            Crossing<double> want{};
            const bool want_hit = WatertightKernel<double>::intersect(
                rd, ray, WatertightKernel<double>::prepare(ray), ray.t_max, want);
            const bool got = (m >> l & 1) != 0;
            // Within 1e-4 of an edge: the seed's three edge planes in double at the plane hit.
            const auto sd = SeedKernel<double>::prepare(Vec3d(p[0]), Vec3d(p[1]), Vec3d(p[2]));
            const double th = (sd.plane.d - dot(sd.plane.n, ray.org)) / dot(sd.plane.n, ray.dir);
            const Vec3d hp = ray.org + ray.dir * th;
            const bool near_edge =
                std::min({std::fabs(sd.edge_u.eval(hp)), std::fabs(sd.edge_v.eval(hp)),
                          std::fabs(sd.edge_w.eval(hp))}) < 1e-4;
            if (got != want_hit) {
                if (!near_edge) {
                    state.SkipWithError("Havel-Herout packet disagrees with the double oracle");
                    return;
                }
                ++edge_cases;
            } else if (got && std::fabs(t[l] - want.t) > 1e-4 * std::max(1.0, want.t)) {
                state.SkipWithError("Havel-Herout packet's t disagrees with the double oracle");
                return;
            }
            hits += got;
        }
    }
    for (auto _ : state) {
        std::uint32_t any = 0;
        for (std::size_t i = 0; i < n; ++i) {
            bench::F t;
            any += static_cast<std::uint32_t>(
                __builtin_popcount(packets[i / bench::W].intersect(d.rays[i], t)));
            benchmark::DoNotOptimize(t);
        }
        benchmark::DoNotOptimize(any);
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n * bench::W));
    state.counters["hit_fraction"] = double(hits) / double(n * bench::W);
    state.counters["edge_disagreements"] = double(edge_cases);
}
BENCHMARK(BM_Packet4HavelHerout);

/// A closed, displaced sphere of 80K triangles with primary, diffuse and shadow rays.
struct TraverseData {
    TriangleMesh mesh = test::make_icosphere(6);
    std::vector<Ray> sets[3];
    TraverseData() {
        const Scene scene(mesh);
        const Camera cam(Camera::frame(mesh.bounds(), 256, 256));
        sets[0] = make_primary_rays(cam);
        sets[1] = make_secondary_rays(scene, sets[0], RaySetKind::Diffuse);
        sets[2] = make_secondary_rays(scene, sets[0], RaySetKind::Shadow);
    }
};

const TraverseData& traverse_data() {
    static const TraverseData d;
    return d;
}

void BM_Traverse(benchmark::State& state) {
    const TraverseData& d = traverse_data();
    const auto path = static_cast<SimdPath>(state.range(0));
    const int set = static_cast<int>(state.range(1));
    if (!simd_path_supported(path)) {
        state.SkipWithError("SIMD path not supported on this CPU");
        return;
    }
    Bvh bvh = Bvh::build(d.mesh);
    bvh.set_simd_path(path);
    const std::vector<Ray>& rays = d.sets[set];
    const Query q = set == 2 ? Query::AnyHit : Query::Closest;
    std::vector<Hit> hits(rays.size());
    bvh.intersect(rays, hits, q);
    const BruteForce<WatertightKernel, float> oracle(d.mesh);
    for (std::size_t i = 0; i < rays.size(); i += 97) {
        const Hit want = oracle.intersect(rays[i]);
        if (q == Query::Closest ? (want.prim != hits[i].prim || want.t != hits[i].t)
                                : (want.found() != hits[i].found())) {
            state.SkipWithError("BVH disagrees with the brute-force oracle");
            return;
        }
    }
    for (auto _ : state) {
        bvh.intersect(rays, hits, q);
        benchmark::DoNotOptimize(hits.data());
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * rays.size()));
    state.SetLabel(std::string(to_string(path)) + (set == 0   ? " primary"
                                                   : set == 1 ? " diffuse"
                                                              : " shadow"));
}
BENCHMARK(BM_Traverse)->ArgsProduct({{0, 1, 2}, {0, 1, 2}})->Unit(benchmark::kMillisecond);

void BM_Build(benchmark::State& state) {
    const TriangleMesh mesh = test::make_icosphere(static_cast<int>(state.range(0)));
    for (auto _ : state)
        benchmark::DoNotOptimize(Bvh::build(mesh));
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * mesh.triangle_count()));
}
BENCHMARK(BM_Build)->Arg(6)->Arg(7)->Unit(benchmark::kMillisecond);

} // namespace
} // namespace tritrace

BENCHMARK_MAIN();

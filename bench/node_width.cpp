// SPDX-License-Identifier: MIT
// node_width: the measurement behind the BVH's 8-wide nodes (issue 3: "wide nodes, 4- or
// 8-wide, chosen by measurement"; docs/benchmarks.md, "Node width").
//
// Each scene's BVH is built twice from the same binary SAH tree: collapsed to at most 4 children
// per node (BvhBuildConfig::max_children), then copied into 112-byte 4-wide nodes, and to at most
// 8 (the library's 224-byte nodes). The same single rays (the benchmark's primary, diffuse and
// shadow sets) then go through one walk, written once as a template, that differs between the
// two only in its box test: four boxes in SSE registers or eight in AVX registers. Everything
// else is shared: the set-up, the stack (children pushed far to near by an insertion sort), the
// watertight test of the library's 4-triangle packets (the same operations, so the hits are
// checked bit for bit against Bvh::intersect before timing). Where the CPU has AVX-512, a third
// tree goes through the same walk: 16-wide nodes (448 bytes) made from the 8-wide tree by opening
// the largest children while they fit (node_width16.cpp), with one 512-bit box test. The
// library's own walk (tuned for 8-wide nodes) is timed beside them for scale.
//
// Usage: node_width [--repeat N] scene.obj...   (one thread; needs AVX2)
#include "node_width.h"

#include <tritrace/accel/bvh.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <fmt/core.h>
#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using namespace tritrace;
using namespace tritrace::bench;

/// Four children: bounds[8 * axis + i] child i's lower bound, bounds[8 * axis + 4 + i] its upper.
struct alignas(16) Bvh4Node {
    float bounds[24];
    NodeRef child[4];
};
static_assert(sizeof(Bvh4Node) == 112);

/// The 8-wide nodes of a tree built with max_children = 4, as 4-wide nodes (same indices).
std::vector<Bvh4Node> to_4_wide(const Bvh& bvh) {
    std::vector<Bvh4Node> out(bvh.nodes().size());
    for (std::size_t n = 0; n < out.size(); ++n) {
        const Bvh8Node& src = bvh.nodes()[n];
        for (int i = 4; i < 8; ++i)
            if (!src.child[i].empty())
                throw std::runtime_error("node_width: a node has more than 4 children");
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 4; ++i) {
                out[n].bounds[8 * k + i] = src.lo(k, i);
                out[n].bounds[8 * k + 4 + i] = src.hi(k, i);
            }
        for (int i = 0; i < 4; ++i)
            out[n].child[i] = src.child[i];
    }
    return out;
}

/// The box tests: bit i set when child i's box overlaps [t_min, t_max], dist[i] its entry.
struct Boxes4 {
    using Node = Bvh4Node;
    static constexpr int kWidth = 4;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[4]) {
        __m128 t_near = _mm_set1_ps(s.t_min), t_far = _mm_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 8 * k + 4 * s.sign[k]; // the near planes
            const float* hi = n.bounds + 8 * k + 4 - 4 * s.sign[k];
            const __m128 o = _mm_set1_ps(s.org[k]);
            t_near = _mm_max_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(lo), o), _mm_set1_ps(s.inv_near[k])), t_near);
            t_far = _mm_min_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(hi), o), _mm_set1_ps(s.inv_far[k])), t_far);
        }
        _mm_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm_movemask_ps(_mm_cmple_ps(t_near, t_far)));
    }
};

struct Boxes8 {
    using Node = Bvh8Node;
    static constexpr int kWidth = 8;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[8]) {
        __m256 t_near = _mm256_set1_ps(s.t_min), t_far = _mm256_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 16 * k + 8 * s.sign[k];
            const float* hi = n.bounds + 16 * k + 8 - 8 * s.sign[k];
            const __m256 o = _mm256_set1_ps(s.org[k]);
            t_near = _mm256_max_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(lo), o), _mm256_set1_ps(s.inv_near[k])),
                t_near);
            t_far = _mm256_min_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(hi), o), _mm256_set1_ps(s.inv_far[k])),
                t_far);
        }
        _mm256_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ)));
    }
};

/// The three trees of one scene.
struct Trees {
    const Bvh& b4;
    std::vector<Bvh4Node> nodes4;
    const Bvh& b8;
    std::shared_ptr<const Wide16> w16; // null without AVX-512

    template <bool Count>
    Hit trace(int width, const Ray& r, Query q, Counts* c) const {
        const bool any = q == Query::AnyHit;
        const TriPacket4* p4 = b4.packets().data();
        const TriPacket4* p8 = b8.packets().data();
        switch (width) {
        case 4:
            return any ? walk<Boxes4, true, Count>(nodes4.data(), p4, b4.root(), r, c)
                       : walk<Boxes4, false, Count>(nodes4.data(), p4, b4.root(), r, c);
        case 8:
            return any ? walk<Boxes8, true, Count>(b8.nodes().data(), p8, b8.root(), r, c)
                       : walk<Boxes8, false, Count>(b8.nodes().data(), p8, b8.root(), r, c);
        default:
            return trace_16(*w16, b8, r, q, Count ? c : nullptr);
        }
    }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

int run(int argc, char** argv) {
    int repeat = 5;
    std::vector<std::string> scenes;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
            repeat = std::max(1, std::atoi(argv[++i]));
        else
            scenes.emplace_back(argv[i]);
    }
    if (scenes.empty()) {
        fmt::print(stderr, "usage: node_width [--repeat N] scene.obj...\n");
        return 2;
    }
    if (!__builtin_cpu_supports("avx2")) {
        fmt::print(stderr, "node_width: needs a CPU with AVX2\n");
        return 2;
    }
    const bool wide16 = __builtin_cpu_supports("avx512f");
    std::vector<int> widths{4, 8};
    if (wide16)
        widths.push_back(16);
    fmt::print("| scene | set | nodes / ray {0} | packets / ray {0} | Mrays/s {0} | 8 / 4 |{1} "
               "library walk |\n|---|---|---:|---:|---:|---:|{2}---:|\n",
               wide16 ? "4 / 8 / 16" : "4 / 8", wide16 ? " 16 / 8 |" : "", wide16 ? "---:|" : "");
    for (const std::string& path : scenes) {
        auto mesh = load_mesh(path);
        if (!mesh) {
            fmt::print(stderr, "node_width: {}\n", mesh.error().to_string());
            return 1;
        }
        BvhBuildConfig c4;
        c4.max_children = 4;
        const Bvh b4 = Bvh::build(*mesh, c4), b8 = Bvh::build(*mesh);
        const Trees trees{b4, to_4_wide(b4), b8, wide16 ? make_16_wide(b8) : nullptr};
        const double tris = static_cast<double>(mesh->triangle_count());
        fmt::print(stderr, "{}: node bytes per triangle: 4-wide {:.1f}, 8-wide {:.1f}{}\n", path,
                   trees.nodes4.size() * sizeof(Bvh4Node) / tris,
                   b8.nodes().size() * sizeof(Bvh8Node) / tris,
                   wide16 ? fmt::format(", 16-wide {:.1f}", node_count(*trees.w16) * 448 / tris)
                          : "");
        const Scene scene(*mesh);
        const Camera camera(Camera::frame(mesh->bounds(), 1024, 1024));
        const std::vector<Ray> primary = make_primary_rays(camera);
        const std::string name = path.substr(path.find_last_of('/') + 1);
        for (RaySetKind kind : {RaySetKind::Primary, RaySetKind::Diffuse, RaySetKind::Shadow}) {
            const std::vector<Ray> rays =
                kind == RaySetKind::Primary ? primary : make_secondary_rays(scene, primary, kind);
            const Query q = kind == RaySetKind::Shadow ? Query::AnyHit : Query::Closest;
            // The hits first: every width gives the library's, bit for bit (any-hit: whether).
            std::vector<Counts> counts(widths.size());
            for (std::size_t i = 0; i < rays.size(); ++i) {
                const Hit want = b8.intersect(rays[i], q);
                for (std::size_t w = 0; w < widths.size(); ++w) {
                    const Hit got = trees.trace<true>(widths[w], rays[i], q, &counts[w]);
                    const bool same = q == Query::AnyHit
                                          ? got.found() == want.found()
                                          : std::memcmp(&got, &want, sizeof got) == 0;
                    if (!same) {
                        fmt::print(stderr, "node_width: {} ray {}: the {}-wide walk differs\n",
                                   name, i, widths[w]);
                        return 1;
                    }
                }
            }
            std::vector<std::vector<double>> rate(widths.size() + 1);
            std::vector<Hit> sink(rays.size());
            for (int rep = 0; rep < repeat; ++rep) { // the walks take turns
                for (std::size_t w = 0; w <= widths.size(); ++w) {
                    const auto t0 = std::chrono::steady_clock::now();
                    if (w < widths.size())
                        for (std::size_t i = 0; i < rays.size(); ++i)
                            sink[i] = trees.trace<false>(widths[w], rays[i], q, nullptr);
                    else // the library's walk
                        for (std::size_t i = 0; i < rays.size(); ++i)
                            sink[i] = b8.intersect(rays[i], q);
                    rate[w].push_back(rays.size() / seconds_since(t0) / 1e6);
                }
            }
            const double per = 1.0 / static_cast<double>(rays.size());
            std::string nodes, packets, mrays;
            std::vector<double> m;
            for (std::size_t w = 0; w < widths.size(); ++w) {
                const char* sep = w ? " / " : "";
                nodes += fmt::format("{}{:.1f}", sep, counts[w].nodes * per);
                packets += fmt::format("{}{:.1f}", sep, counts[w].packets * per);
                m.push_back(median(rate[w]));
                mrays += fmt::format("{}{:.2f}", sep, m.back());
            }
            fmt::print("| {} | {} | {} | {} | {} | {:.2f} |{} {:.2f} |\n", name, to_string(kind),
                       nodes, packets, mrays, m[1] / m[0],
                       wide16 ? fmt::format(" {:.2f} |", m[2] / m[1]) : "",
                       median(rate[widths.size()]));
            std::fflush(stdout);
        }
    }
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        fmt::print(stderr, "node_width: {}\n", e.what());
        return 1;
    }
}

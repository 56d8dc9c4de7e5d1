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
// library's own walk (tuned for 8-wide nodes) is timed beside them for scale, and the 8-wide walk
// once more with leaves that store each of their (at most 8) vertices once, and once with its
// nodes' boxes quantised to 8 bits per plane (128-byte nodes). The walk is
// node_width_walk.h; node_width8.cpp (AVX2) and node_width16.cpp (AVX-512F) instantiate it, and
// this driver, built for any x86-64, calls each through one function per ray, as the library's.
//
// Usage: node_width [--repeat N] [--size PIXELS] scene.obj...   (one thread; needs AVX2;
// --size: the camera's width and height, 1024 by default). Exits 1 when a walk's hits differ.
#include "node_width.h"

#include <tritrace/accel/bvh.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/ray_sets.h>
#include <tritrace/scene/scene.h>

#include <fmt/core.h>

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

/// The walks compared: 4-, 8- and 16-wide nodes with packet leaves, and 8-wide nodes with the
/// indexed leaves.
enum Walk { k4 = 4, k8 = 8, k16 = 16, k8Indexed = 81, k8Quantized = 82 };

/// The trees of one scene.
struct Trees {
    const Bvh& b4;
    std::shared_ptr<const Wide4> w4;
    const Bvh& b8;
    std::shared_ptr<const WideIndexed> indexed;
    std::shared_ptr<const Wide16> w16; // null without AVX-512
    std::shared_ptr<const Quantized8> quantized;

    Hit trace(int walk, const Ray& r, Query q, Counts* c) const {
        switch (walk) {
        case k4:
            return trace_4(*w4, b4, r, q, c);
        case k8:
            return trace_8(b8, r, q, c);
        case k8Indexed:
            return trace_8_indexed(*indexed, b8, r, q, c);
        case k8Quantized:
            return trace_8_quantized(*quantized, b8, r, q, c);
        default:
            return trace_16(*w16, b8, r, q, c);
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

constexpr int kSkipped = 77; // ctest's SKIP_RETURN_CODE (bench/CMakeLists.txt)

int run(int argc, char** argv) {
    int repeat = 5, size = 1024;
    std::vector<std::string> scenes;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
            repeat = std::max(1, std::atoi(argv[++i]));
        else if (!std::strcmp(argv[i], "--size") && i + 1 < argc)
            size = std::clamp(std::atoi(argv[++i]), 1, 65536);
        else
            scenes.emplace_back(argv[i]);
    }
    if (scenes.empty()) {
        fmt::print(stderr, "usage: node_width [--repeat N] [--size PIXELS] scene.obj...\n");
        return 2;
    }
    if (!__builtin_cpu_supports("avx2")) {
        fmt::print(stderr, "node_width: needs a CPU with AVX2 (skipped)\n");
        return kSkipped;
    }
    const bool wide16 = __builtin_cpu_supports("avx512f");
    std::vector<int> widths{k4, k8};
    if (wide16)
        widths.push_back(k16);
    widths.push_back(k8Indexed);
    widths.push_back(k8Quantized);
    const int i16 = wide16 ? 2 : -1, iidx = static_cast<int>(widths.size()) - 2, iq = iidx + 1;
    fmt::print("| scene | set | nodes / ray {0} | packets / ray {0} | Mrays/s {0} | 8 / 4 |{1} "
               "8, indexed leaves: Mrays/s | against packets | 8, quantised nodes: nodes / ray | "
               "Mrays/s | against float nodes | library walk |\n"
               "|---|---|---:|---:|---:|---:|{2}---:|---:|---:|---:|---:|---:|\n",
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
        const Trees trees{b4,
                          make_4_wide(b4),
                          b8,
                          make_indexed_leaves(b8),
                          wide16 ? make_16_wide(b8) : nullptr,
                          make_quantized_8(b8)};
        const double tris = static_cast<double>(mesh->triangle_count());
        fmt::print(stderr,
                   "{}: node bytes per triangle: 4-wide {:.1f}, 8-wide {:.1f}{}, 8-wide "
                   "quantised {:.1f}\n",
                   path, node_bytes(*trees.w4) / tris, b8.nodes().size() * sizeof(Bvh8Node) / tris,
                   wide16 ? fmt::format(", 16-wide {:.1f}", node_bytes(*trees.w16) / tris) : "",
                   node_bytes(*trees.quantized) / tris);
        fmt::print(stderr, "{}: {} of {} leaves in the indexed form\n", path,
                   indexed_count(*trees.indexed), leaf_count(*trees.indexed));
        const Scene scene(*mesh);
        const Camera camera(Camera::frame(mesh->bounds(), size, size));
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
                    const Hit got = trees.trace(widths[w], rays[i], q, &counts[w]);
                    const bool same = q == Query::AnyHit
                                          ? got.found() == want.found()
                                          : std::memcmp(&got, &want, sizeof got) == 0;
                    if (!same) {
                        fmt::print(stderr, "node_width: {} ray {}: walk {} differs\n", name, i,
                                   widths[w]);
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
                            sink[i] = trees.trace(widths[w], rays[i], q, nullptr);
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
                m.push_back(median(rate[w]));
                if (static_cast<int>(w) >= iidx)
                    continue;
                const char* sep = w ? " / " : "";
                nodes += fmt::format("{}{:.1f}", sep, counts[w].nodes * per);
                packets += fmt::format("{}{:.1f}", sep, counts[w].packets * per);
                mrays += fmt::format("{}{:.2f}", sep, m.back());
            }
            fmt::print("| {} | {} | {} | {} | {} | {:.2f} |{} {:.2f} | {:.2f} | {:.1f} | {:.2f} | "
                       "{:.2f} | {:.2f} |\n",
                       name, to_string(kind), nodes, packets, mrays, m[1] / m[0],
                       i16 >= 0 ? fmt::format(" {:.2f} |", m[i16] / m[1]) : "", m[iidx],
                       m[iidx] / m[1], counts[iq].nodes * per, m[iq], m[iq] / m[1],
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

// SPDX-License-Identifier: MIT
// Two builds of tritrace in one process (bench/ab.sh makes them): each is a shared object of
// bench/ab_shim.cpp, loaded with its own copy of the library. Both trace the same scenes and
// rays in alternating turns, so that a drift of the machine's speed (this project's VM drifts
// by up to 40% between minutes, and between processes started a second apart) reaches both
// alike; the result is the median of the per-turn ratios B/A. Hits are compared first.
#include <CLI/CLI.hpp>
#include <dlfcn.h>
#include <fmt/core.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace {

using LoadFn = void* (*)(const char*, int, double*);
using FreeFn = void (*)(void*);
using RaysFn = std::size_t (*)(void*, int);
using TraceFn = double (*)(void*, int, int, unsigned, std::size_t, std::uint64_t*);
using BuildFn = double (*)(void*, unsigned);

struct Build {
    std::string path;
    void* handle = nullptr;
    LoadFn load = nullptr;
    FreeFn free = nullptr;
    RaysFn rays = nullptr;
    TraceFn trace = nullptr;
    BuildFn build = nullptr;
};

/// Opens `path` with its own symbols (RTLD_LOCAL; the shim is linked -Bsymbolic, so each copy
/// of the library calls its own code). Throws with dlerror()'s text on failure.
Build open_build(const std::string& path) {
    Build b;
    b.path = path;
    b.handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!b.handle)
        throw std::runtime_error(fmt::format("cannot load {}: {}", path, dlerror()));
    auto sym = [&](const char* name) {
        void* p = dlsym(b.handle, name);
        if (!p)
            throw std::runtime_error(
                fmt::format("{} has no {} (not built from ab_shim.cpp?)", path, name));
        return p;
    };
    b.load = reinterpret_cast<LoadFn>(sym("tt_ab_load"));
    b.free = reinterpret_cast<FreeFn>(sym("tt_ab_free"));
    b.rays = reinterpret_cast<RaysFn>(sym("tt_ab_rays"));
    b.trace = reinterpret_cast<TraceFn>(sym("tt_ab_trace"));
    b.build = reinterpret_cast<BuildFn>(sym("tt_ab_build"));
    return b;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string base_name(const std::string& path) {
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? path : path.substr(slash + 1);
}

/// Per-round seconds of the two builds taking turns (A first in even rounds, B in odd), and
/// the medians and range of the ratios.
struct Turns {
    std::vector<double> seconds[2];
    double ratio = 0, lo = 0, hi = 0; ///< of A's seconds over B's (B's speed-up)
};

template <class Run> // Run(k): seconds of build k's turn
Turns take_turns(int rounds, Run&& run) {
    Turns t;
    std::vector<double> ratio;
    for (int r = 0; r < rounds; ++r) {
        double s[2];
        for (int turn = 0; turn < 2; ++turn) {
            const int k = (r + turn) % 2;
            s[k] = run(k);
        }
        for (int k = 0; k < 2; ++k)
            t.seconds[k].push_back(s[k]);
        ratio.push_back(s[0] / s[1]);
    }
    const auto [lo, hi] = std::minmax_element(ratio.begin(), ratio.end());
    t.lo = *lo;
    t.hi = *hi;
    t.ratio = median(ratio);
    return t;
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"Times two builds of tritrace (shared objects of bench/ab_shim.cpp) in one "
                 "process, taking turns; prints Mrays/s of each and the median ratio B/A"};
    std::string path_a, path_b;
    std::vector<std::string> scenes;
    int rounds = 9;
    unsigned threads = 1;
    bool batch = false;
    int width = 1024;
    std::size_t stride = 1;
    bool allow_different = false;
    int build_rounds = 0;
    std::vector<std::string> set_names{"primary", "diffuse", "shadow"};
    app.add_option("A", path_a, "The baseline build (a shared object)")->required();
    app.add_option("B", path_b, "The build to compare (a shared object)")->required();
    app.add_option("scenes", scenes, "Scene files")->required();
    app.add_option("--rounds", rounds, "Turns of each build per ray set")
        ->check(CLI::Range(1, 1000));
    app.add_option("--threads", threads, "Threads for both")->check(CLI::Range(1u, 1024u));
    app.add_flag("--batch", batch, "Time the batch API (chunks of 1024 rays), not single rays");
    app.add_option("--width", width, "Camera resolution (width x width primary rays)")
        ->check(CLI::Range(1, 8192));
    app.add_option("--stride", stride, "Trace every K-th ray only (for slow scenes)")
        ->check(CLI::Range(std::size_t(1), std::size_t(1) << 20));
    app.add_option("--sets", set_names, "Ray sets to time (none: builds only)")
        ->delimiter(',')
        ->check(CLI::IsMember({"primary", "diffuse", "shadow", "none"}));
    app.add_option("--build-rounds", build_rounds,
                   "Also time this many builds of each, taking turns (the builder's A/B)")
        ->check(CLI::Range(0, 1000));
    app.add_flag("--allow-different-hits", allow_different,
                 "Time the builds even when their hits differ (a change of the test itself)");
    CLI11_PARSE(app, argc, argv);

    try {
        const Build builds[2] = {open_build(path_a), open_build(path_b)};
        fmt::print("A = {}\nB = {}\n{} rounds, {} thread(s), {} API; Mrays/s: median of A, of B, "
                   "and of the per-round ratios B/A (min..max)\n",
                   path_a, path_b, rounds, threads, batch ? "batch" : "single-ray");
        bool differ = false;
        for (const std::string& scene : scenes) {
            void* bench[2];
            double build_ms[2];
            for (int k = 0; k < 2; ++k) {
                bench[k] = builds[k].load(scene.c_str(), width, &build_ms[k]);
                if (!bench[k])
                    return 1;
            }
            fmt::print("{} (build {:.1f} / {:.1f} ms)\n", base_name(scene), build_ms[0],
                       build_ms[1]);
            if (build_rounds > 0) {
                // As a time ratio B/A, the inverse of Turns::ratio.
                const Turns t = take_turns(
                    build_rounds, [&](int k) { return builds[k].build(bench[k], threads); });
                fmt::print("  {:<8} {:9.1f} {:9.1f}   B/A {:.3f} ({:.3f}..{:.3f}) ms, time ratio\n",
                           "build", median(t.seconds[0]) * 1e3, median(t.seconds[1]) * 1e3,
                           1 / t.ratio, 1 / t.hi, 1 / t.lo);
            }
            for (const std::string& name : set_names) {
                if (name == "none")
                    continue;
                const int set = name == "primary" ? 0 : name == "diffuse" ? 1 : 2;
                const std::size_t n = (builds[0].rays(bench[0], set) + stride - 1) / stride;
                if (n != (builds[1].rays(bench[1], set) + stride - 1) / stride) {
                    fmt::print(stderr, "  {}: the builds made different ray sets\n", name);
                    return 1;
                }
                std::uint64_t digest[2];
                for (int k = 0; k < 2; ++k) // warm-up turn, and the hits to compare
                    builds[k].trace(bench[k], set, batch, threads, stride, &digest[k]);
                if (digest[0] != digest[1]) {
                    fmt::print(stderr, "  {}: the builds' hits differ\n", name);
                    differ = true;
                    if (!allow_different)
                        continue;
                }
                const Turns t = take_turns(rounds, [&](int k) {
                    return builds[k].trace(bench[k], set, batch, threads, stride, &digest[k]);
                });
                auto rate = [&](int k) { return double(n) / median(t.seconds[k]) * 1e-6; };
                fmt::print("  {:<8} {:9.3f} {:9.3f}   B/A {:.3f} ({:.3f}..{:.3f})\n", name, rate(0),
                           rate(1), t.ratio, t.lo, t.hi);
                std::fflush(stdout);
            }
            for (int k = 0; k < 2; ++k)
                builds[k].free(bench[k]);
        }
        return differ && !allow_different ? 3 : 0;
    } catch (const std::exception& e) {
        fmt::print(stderr, "ab_driver: {}\n", e.what());
        return 1;
    }
}

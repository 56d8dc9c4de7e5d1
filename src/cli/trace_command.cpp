// SPDX-License-Identifier: MIT
// `tritrace trace`: batch queries from a .rays file into a .hits file, with timings.
#include "commands.h"
#include "scene_setup.h"

#include <tritrace/core/file.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/ray_file.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <vector>

namespace tritrace::cli {

void print_trace_summary(const TraceArgs& a, const LoadedScene& loaded, std::span<const Hit> hits,
                         double trace_ms, int ranks) {
    const Scene& scene = *loaded.scene;
    const auto found =
        std::count_if(hits.begin(), hits.end(), [](const Hit& h) { return h.found(); });
    const unsigned threads = a.accel.threads ? a.accel.threads : hardware_threads();
    const nlohmann::json report_line = {
        {"triangles", scene.mesh().triangle_count()},
        {"rays", hits.size()},
        {"hits", found},
        {"query", a.occlusion ? "occlusion" : "closest"},
        {"accel", a.accel.accel},
        {"kernel", a.accel.kernel},
        {"threads", threads},
        {"ranks", ranks},
        {"repeat", a.repeat},
        {"load_ms", loaded.load_ms},
        {"build_ms", scene.build_ms()},
        {"trace_ms", trace_ms},
        {"mrays_per_s", trace_ms > 0 ? double(hits.size()) / (trace_ms * 1e3) : 0.0},
        {"accel_bytes", scene.accel_memory_bytes()},
        {"bytes_per_triangle",
         scene.mesh().triangle_count()
             ? double(scene.accel_memory_bytes()) / double(scene.mesh().triangle_count())
             : 0.0}};
    fmt::print("{}\n", report_line.dump());
}

int run_trace(const TraceArgs& a) {
    // Before the load, the build and the queries: a .hits file that could not be created.
    if (auto ok = check_output_directory(a.output); !ok)
        return refuse_output(a.output, ok.error());
    auto rays = read_rays(a.rays, a.accel.max_input_bytes());
    if (!rays)
        return report(rays.error());
    auto loaded = load_scene(a.scene, a.accel);
    if (!loaded)
        return report(loaded.error());
    const Scene& scene = *loaded->scene;

    std::vector<Hit> hits(rays->size());
    std::vector<double> times;
    const Query q = a.occlusion ? Query::AnyHit : Query::Closest;
    with_thread_limit(a.accel.threads, [&] {
        for (int k = 0; k < a.repeat; ++k) {
            Timer timer;
            scene.intersect(*rays, hits, q);
            times.push_back(timer.elapsed_ms());
        }
    });
    std::sort(times.begin(), times.end());
    const double median = times.size() % 2
                              ? times[times.size() / 2]
                              : 0.5 * (times[times.size() / 2 - 1] + times[times.size() / 2]);
    if (auto w = write_hits(a.output, hits); !w)
        return report(w.error());
    print_trace_summary(a, *loaded, hits, median, 1);
    return 0;
}

} // namespace tritrace::cli

// SPDX-License-Identifier: MIT
// `tritrace render`: load, build, render with the headlight shader, write atomically.
#include "commands.h"
#include "scene_setup.h"

#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/render/headlight.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <atomic>
#include <csignal>

namespace tritrace::cli {

namespace {
std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) {
    g_interrupted = true;
}
} // namespace

int run_render(const RenderArgs& a) {
    auto loaded = load_scene(a.scene, a.accel);
    if (!loaded)
        return report(loaded.error());
    const Scene& scene = *loaded->scene;

    const std::optional<Camera> camera = make_camera(scene, a.camera);
    if (!camera)
        return kExitUsage;

    const bool show_progress = !a.quiet && ::isatty(STDERR_FILENO);
    HeadlightOptions opt;
    if (show_progress)
        opt.progress = [](float f) { fmt::print(stderr, "\rrendering {:3.0f}%", 100.0f * f); };
    opt.cancelled = [] { return g_interrupted.load(std::memory_order_relaxed); };
    auto previous = std::signal(SIGINT, on_sigint);

    Image image;
    Timer timer;
    bool complete = false;
    with_thread_limit(a.accel.threads,
                      [&] { complete = render_headlight(scene, *camera, image, opt); });
    const double render_ms = timer.elapsed_ms();
    std::signal(SIGINT, previous);
    if (show_progress)
        fmt::print(stderr, "\n");
    if (!complete) {
        fmt::print(stderr, "tritrace: interrupted; {} left unchanged\n", a.output);
        return kExitInterrupted;
    }
    if (auto w = write_image(a.output, image); !w)
        return report(w.error());
    const double rays = double(a.camera.width) * a.camera.height;
    const nlohmann::json report_line = {{"triangles", scene.mesh().triangle_count()},
                                        {"width", a.camera.width},
                                        {"height", a.camera.height},
                                        {"load_ms", loaded->load_ms},
                                        {"build_ms", scene.build_ms()},
                                        {"render_ms", render_ms},
                                        {"mrays_per_s", rays / (render_ms * 1e3)},
                                        {"accel", a.accel.accel},
                                        {"kernel", a.accel.kernel},
                                        {"output", a.output}};
    fmt::print("{}\n", report_line.dump());
    return 0;
}

} // namespace tritrace::cli

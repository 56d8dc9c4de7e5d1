// SPDX-License-Identifier: MIT
// `tritrace render`: load the scene, build, render with the chosen integrator, write atomically.
#include "commands.h"
#include "render_job.h"
#include "scene_setup.h"

#include <tritrace/core/file.h>
#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/render_options.h>
#include <tritrace/render/renderer.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <filesystem>

namespace tritrace::cli {

namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) {
    g_interrupted = true;
}

/// The command line's options; those not given stay unset so the scene file can set them.
RenderOptions options_from(const RenderArgs& a) {
    RenderOptions o;
    o.width = a.camera.width;
    o.height = a.camera.height;
    if (a.given("--fov"))
        o.fov = a.camera.fov;
    o.eye = a.camera.eye;
    o.target = a.camera.target;
    o.up = a.camera.up;
    o.integrator = a.integrator;
    if (a.given("--spp"))
        o.spp = a.spp;
    o.time = a.time;
    o.max_depth = a.max_depth;
    o.filter = a.filter;
    o.filter_radius = a.filter_radius;
    o.tonemap = a.tonemap;
    o.exposure = a.exposure;
    o.seed = a.seed;
    o.clamp = a.clamp;
    o.aov = a.aov;
    return o;
}

/// Progress on stderr: a bar redrawn in place on a terminal, a line per 10% otherwise.
class ProgressPrinter {
public:
    ProgressPrinter(bool enabled, bool tty)
        : enabled_(enabled)
        , tty_(tty) {}
    void update(const RenderProgress& p) {
        if (!enabled_)
            return;
        const double mrays = p.seconds > 0 ? double(p.rays) / p.seconds / 1e6 : 0;
        const double eta = p.fraction > 0 ? p.seconds * (1 - p.fraction) / p.fraction : 0;
        if (tty_) {
            if (p.seconds - last_ < 0.1 && p.fraction < 1)
                return;
            last_ = p.seconds;
            constexpr int width = 30;
            const int filled = int(std::clamp(p.fraction, 0.0, 1.0) * width);
            fmt::print(stderr, "\r[{}{}] {:3.0f}%  {} spp  {:6.2f} Mrays/s  ETA {:4.0f}s ",
                       std::string(std::size_t(filled), '#'),
                       std::string(std::size_t(width - filled), ' '), 100 * p.fraction,
                       p.samples_done, mrays, eta);
            drawn_ = true;
        } else {
            const int decile = int(std::floor(p.fraction * 10 + 1e-9));
            if (decile <= printed_)
                return;
            printed_ = decile;
            fmt::print(stderr,
                       "tritrace: render {:3d}% ({} spp done, {:.2f} Mrays/s, {:.0f}s left)\n",
                       10 * decile, p.samples_done, mrays, eta);
        }
    }
    void finish() {
        if (drawn_)
            fmt::print(stderr, "\n");
    }

private:
    bool enabled_, tty_;
    double last_ = -1;
    int printed_ = 0;
    bool drawn_ = false;
};

/// AOV images for 8-bit files: normals mapped to [0, 1], depth and heat normalised.
Image displayable_aov(const std::string& name, const Image& img) {
    Image out = img;
    if (name == "normal") {
        for (Vec3& p : out.pixels)
            p = (p + Vec3{1, 1, 1}) * 0.5f;
    } else if (name == "depth" || name == "heat") {
        float hi = 0;
        for (const Vec3& p : img.pixels)
            hi = std::max(hi, p.x);
        for (Vec3& p : out.pixels) {
            const float v = hi > 0 ? p.x / hi : 0;
            if (name == "depth") {
                p = Vec3{1, 1, 1} * (v > 0 ? 1 - 0.85f * v : 0.0f);
            } else { // heat: blue -> green -> yellow -> red
                const float r = std::clamp(2 * v - 0.5f, 0.0f, 1.0f),
                            g = std::clamp(v < 0.6f ? 2 * v : 2.2f - 2 * v, 0.0f, 1.0f),
                            b = std::clamp(1 - 2.5f * v, 0.0f, 1.0f);
                p = {r, g, b};
            }
        }
    }
    return out;
}

} // namespace

int prepare_render(const RenderArgs& args, PreparedRender& job, bool verbose) {
    const RenderArgs& a = args;
    // Before loading and rendering, which may take hours: an output that cannot be written.
    // (Under MPI only rank 0 writes, so only its directory must exist: `verbose` is rank 0.)
    if (auto ok = check_image_path(a.output, verbose); !ok)
        return refuse_output(a.output, ok.error());
    Timer load_timer;
    std::string settings;
    auto desc = load_scene_desc(a.scene, LoadLimits{a.accel.max_input_bytes()}, &settings);
    if (!desc)
        return report(desc.error());
    job.ro = options_from(a);
    if (auto e = apply_scene_settings(settings, a.scene, job.ro, [&](const std::string& key) {
            std::string flag = "--" + key;
            std::replace(flag.begin(), flag.end(), '_', '-');
            return a.given(flag);
        }))
        return report(*e);
    job.load_ms = load_timer.elapsed_ms();
    const SceneOptions opt = scene_options(a.accel);
    std::optional<Error> build_error;
    with_thread_limit(a.accel.threads, [&] {
        auto built = RenderScene::build(*desc, opt);
        if (built)
            job.rs.emplace(std::move(*built));
        else
            build_error = built.error();
    });
    if (build_error) {
        build_error->path = a.scene;
        return report(*build_error);
    }
    if (verbose) {
        for (const std::string& w : job.rs->warnings())
            fmt::print(stderr, "tritrace: warning: {}\n", w);
        if (job.rs->default_lighting() && job.ro.integrator != "headlight" && !a.quiet)
            fmt::print(stderr,
                       "tritrace: note: the scene has no lights; using a default sky and sun\n");
        if (!opt.bvh_cache.empty() && !job.rs->geometry().bvh_cache_status().empty())
            fmt::print(stderr, "tritrace: BVH cache {}: {}\n", opt.bvh_cache,
                       job.rs->geometry().bvh_cache_status());
    }
    try {
        job.camera.emplace(make_camera(*job.rs, job.ro));
    } catch (const std::invalid_argument& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        return kExitUsage;
    }
    job.st = make_settings(job.ro);
    return 0;
}

int write_render(const RenderArgs& a, const PreparedRender& job, const RenderResult& result,
                 bool interrupted, int ranks) {
    const RenderOptions& ro = job.ro;
    const RenderSettings& st = job.st;
    const Camera& cam = *job.camera;
    const std::string ext = lower_extension(a.output);
    const bool display = ext == ".png" || ext == ".ppm";
    const ToneMap tm = parse_tonemap(ro.tonemap).value_or(ToneMap::Aces);
    Image out;
    if (display) // 8-bit: exposure and the tone curve (the headlight shader's values are final)
        out = st.integrator != Integrator::Headlight ? tone_map(result.color, tm, ro.exposure)
                                                     : result.color;
    else { // float formats: exposure only, no curve, no clamp
        out = result.color;
        const float s = std::exp2(ro.exposure);
        for (Vec3& p : out.pixels)
            p = p * s;
    }
    if (auto w = write_image(a.output, out); !w)
        return report(w.error());
    std::vector<std::string> written;
    const std::filesystem::path base = std::filesystem::path(a.output);
    for (const auto& [name, img] : {std::pair<std::string, const Image*>{"albedo", &result.albedo},
                                    {"normal", &result.normal},
                                    {"depth", &result.depth},
                                    {"heat", &result.heat}}) {
        if (img->pixels.empty())
            continue;
        std::filesystem::path p = base;
        p.replace_filename(base.stem().string() + "." + name + base.extension().string());
        if (auto w = write_image(p.string(), display ? displayable_aov(name, *img) : *img); !w)
            return report(w.error());
        written.push_back(p.string());
    }
    const double pixels = double(cam.width()) * cam.height();
    const nlohmann::json report_line = {
        {"triangles", job.rs->geometry().mesh().triangle_count()},
        {"width", cam.width()},
        {"height", cam.height()},
        {"integrator", ro.integrator},
        {"spp", result.samples},
        {"lights", job.rs->light_count()},
        {"load_ms", job.load_ms},
        {"build_ms", job.rs->geometry().build_ms()},
        {"render_ms", result.seconds * 1e3},
        {"rays", result.rays},
        {"mrays_per_s", result.seconds > 0 ? double(result.rays) / result.seconds / 1e6 : 0.0},
        {"msamples_per_s",
         result.seconds > 0 ? pixels * result.samples / result.seconds / 1e6 : 0.0},
        {"accel", a.accel.accel},
        {"kernel", a.accel.kernel},
        {"ranks", ranks},
        {"complete", !interrupted},
        {"output", a.output},
        {"aov_outputs", written}};
    fmt::print("{}\n", report_line.dump());
    if (interrupted) {
        fmt::print(stderr,
                   "tritrace: interrupted; wrote the image so far ({} spp in every pixel, {} of {} "
                   "pixels started)\n",
                   result.samples, result.pixels_rendered, std::size_t(pixels));
        return kExitInterrupted;
    }
    return 0;
}

ProgressFn make_progress_printer(bool quiet) {
    auto printer = std::make_shared<ProgressPrinter>(!quiet, ::isatty(STDERR_FILENO) != 0);
    return {[printer](const RenderProgress& p) { printer->update(p); },
            [printer] { printer->finish(); }};
}

int run_render(const RenderArgs& a) {
    PreparedRender job;
    if (int code = prepare_render(a, job, true))
        return code;
    RenderSettings st = job.st;
    ProgressFn progress = make_progress_printer(a.quiet);
    st.progress = progress.update;
    st.cancelled = [] { return g_interrupted.load(std::memory_order_relaxed); };
    g_interrupted = false;
    auto previous = std::signal(SIGINT, on_sigint);
    RenderResult result;
    with_thread_limit(a.accel.threads, [&] { result = render(*job.rs, *job.camera, st); });
    std::signal(SIGINT, previous);
    progress.finish();
    const bool interrupted = g_interrupted.load();
    if (interrupted && result.pixels_rendered == 0) {
        fmt::print(stderr, "tritrace: interrupted before any pixel was done; {} left unchanged\n",
                   a.output);
        return kExitInterrupted;
    }
    return write_render(a, job, result, interrupted, 1);
}

} // namespace tritrace::cli

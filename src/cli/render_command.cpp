// SPDX-License-Identifier: MIT
// `tritrace render`: load the scene, build, render with the chosen integrator, write atomically.
#include "commands.h"

#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/scene_io.h>
#include <tritrace/render/renderer.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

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

std::string lower_ext(const std::string& path) {
    std::string e = std::filesystem::path(path).extension().string();
    for (char& c : e)
        c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

/// Applies the scene file's "render" object where the command line left an option unset.
std::optional<Error> apply_file_settings(const std::string& json_text, const std::string& path,
                                         RenderArgs& a) {
    if (json_text.empty())
        return std::nullopt;
    const auto j = nlohmann::json::parse(json_text);
    auto fail = [&](const std::string& key, const std::string& msg) {
        return Error{path, 0, 0, "render." + key + ": " + msg};
    };
    static const char* known[] = {"width",     "height",     "spp",    "time",
                                  "max_depth", "integrator", "filter", "filter_radius",
                                  "tonemap",   "exposure",   "seed",   "aov"};
    for (auto it = j.begin(); it != j.end(); ++it)
        if (std::none_of(std::begin(known), std::end(known),
                         [&](const char* k) { return it.key() == k; }))
            return fail(it.key(), "unknown setting");
    auto integer = [&](const char* key, const char* flag, int lo, int hi,
                       int& out) -> std::optional<Error> {
        if (!j.contains(key) || a.given(flag))
            return std::nullopt;
        if (!j[key].is_number_integer() || j[key].get<long long>() < lo ||
            j[key].get<long long>() > hi)
            return fail(key, "expected an integer in [" + std::to_string(lo) + ", " +
                                 std::to_string(hi) + "]");
        out = j[key].get<int>();
        return std::nullopt;
    };
    auto real = [&](const char* key, const char* flag, double lo, double hi,
                    auto& out) -> std::optional<Error> {
        if (!j.contains(key) || a.given(flag))
            return std::nullopt;
        if (!j[key].is_number() || !(j[key].get<double>() >= lo && j[key].get<double>() <= hi))
            return fail(key, "expected a number in [" + fmt::format("{}", lo) + ", " +
                                 fmt::format("{}", hi) + "]");
        out = static_cast<std::decay_t<decltype(out)>>(j[key].get<double>());
        return std::nullopt;
    };
    auto name = [&](const char* key, const char* flag, std::initializer_list<const char*> ok,
                    std::string& out) -> std::optional<Error> {
        if (!j.contains(key) || a.given(flag))
            return std::nullopt;
        if (!j[key].is_string() || std::none_of(ok.begin(), ok.end(), [&](const char* o) {
                return j[key].get<std::string>() == o;
            })) {
            std::string list;
            for (const char* o : ok)
                list += std::string(list.empty() ? "" : ", ") + o;
            return fail(key, "expected one of " + list);
        }
        out = j[key].get<std::string>();
        return std::nullopt;
    };
    for (auto e :
         {integer("width", "--width", 1, 65536, a.camera.width),
          integer("height", "--height", 1, 65536, a.camera.height),
          integer("spp", "--spp", 1, 1 << 20, a.spp),
          integer("max_depth", "--max-depth", 1, 1024, a.max_depth),
          real("time", "--time", 0.0, 1e7, a.time),
          real("filter_radius", "--filter-radius", 0.1, 8.0, a.filter_radius),
          real("exposure", "--exposure", -32.0, 32.0, a.exposure),
          name("integrator", "--integrator", {"path", "preview", "headlight"}, a.integrator),
          name("filter", "--filter", {"gaussian", "box"}, a.filter),
          name("tonemap", "--tonemap", {"aces", "filmic", "linear"}, a.tonemap)})
        if (e)
            return e;
    if (j.contains("seed") && !a.given("--seed")) {
        if (!j["seed"].is_number_unsigned())
            return fail("seed", "expected a non-negative integer");
        a.seed = j["seed"].get<std::uint64_t>();
    }
    if (j.contains("aov") && !a.given("--aov")) {
        if (!j["aov"].is_array())
            return fail("aov", "expected an array of names");
        for (const auto& v : j["aov"]) {
            if (!v.is_string() || (v != "albedo" && v != "normal" && v != "depth" && v != "heat"))
                return fail("aov", "expected albedo, normal, depth or heat");
            a.aov.push_back(v.get<std::string>());
        }
    }
    return std::nullopt;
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

int run_render(const RenderArgs& args) {
    RenderArgs a = args;
    Timer load_timer;
    std::string settings;
    auto desc = load_scene_desc(a.scene, LoadLimits{a.accel.max_input_bytes()}, &settings);
    if (!desc)
        return report(desc.error());
    if (auto e = apply_file_settings(settings, a.scene, a))
        return report(*e);
    const double load_ms = load_timer.elapsed_ms();
    SceneOptions opt;
    opt.accel = parse_accel_kind(a.accel.accel).value_or(AccelKind::Bvh);
    opt.kernel = parse_kernel_kind(a.accel.kernel).value_or(KernelKind::Watertight);
    opt.bvh_cache = a.accel.bvh_cache;
    std::optional<RenderScene> rs;
    std::optional<Error> build_error;
    with_thread_limit(a.accel.threads, [&] {
        auto built = RenderScene::build(*desc, opt);
        if (built)
            rs.emplace(std::move(*built));
        else
            build_error = built.error();
    });
    if (build_error) {
        build_error->path = a.scene;
        return report(*build_error);
    }
    for (const std::string& w : rs->warnings())
        fmt::print(stderr, "tritrace: warning: {}\n", w);
    if (rs->default_lighting() && a.integrator != "headlight" && !a.quiet)
        fmt::print(stderr,
                   "tritrace: note: the scene has no lights; using a default sky and sun\n");
    if (!opt.bvh_cache.empty() && !rs->geometry().bvh_cache_status().empty())
        fmt::print(stderr, "tritrace: BVH cache {}: {}\n", opt.bvh_cache,
                   rs->geometry().bvh_cache_status());

    // Camera: framed from the bounds, then the scene file's camera, then the command line.
    float fov = a.camera.fov;
    const auto& spec = rs->camera_spec();
    if (spec && spec->fov_y_degrees && !a.given("--fov"))
        fov = std::clamp(*spec->fov_y_degrees, 0.01f, 179.9f);
    CameraDesc cd =
        Camera::frame(rs->geometry().mesh().bounds(), a.camera.width, a.camera.height, fov);
    if (spec) {
        if (spec->eye)
            cd.eye = *spec->eye;
        if (spec->target)
            cd.target = *spec->target;
        if (spec->up)
            cd.up = *spec->up;
    }
    if (a.camera.eye)
        cd.eye = *a.camera.eye;
    if (a.camera.target)
        cd.target = *a.camera.target;
    if (a.camera.up)
        cd.up = *a.camera.up;
    std::optional<Camera> camera;
    try {
        camera.emplace(cd);
    } catch (const std::invalid_argument& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        return kExitUsage;
    }

    RenderSettings st;
    st.integrator = parse_integrator(a.integrator).value_or(Integrator::Path);
    st.spp = a.spp;
    if (st.integrator == Integrator::Preview && !a.given("--spp") &&
        settings.find("\"spp\"") == std::string::npos)
        st.spp = 16;
    st.time_budget_s = a.time;
    st.max_depth = a.max_depth;
    st.filter = parse_filter(a.filter).value_or(PixelFilter::Gaussian);
    st.filter_radius = a.filter_radius;
    st.seed = a.seed;
    for (const std::string& v : a.aov) {
        st.aov_albedo |= v == "albedo";
        st.aov_normal |= v == "normal";
        st.aov_depth |= v == "depth";
        st.aov_heat |= v == "heat";
    }
    ProgressPrinter printer(!a.quiet, ::isatty(STDERR_FILENO) != 0);
    st.progress = [&](const RenderProgress& p) { printer.update(p); };
    st.cancelled = [] { return g_interrupted.load(std::memory_order_relaxed); };
    g_interrupted = false;
    auto previous = std::signal(SIGINT, on_sigint);
    RenderResult result;
    with_thread_limit(a.accel.threads, [&] { result = render(*rs, *camera, st); });
    std::signal(SIGINT, previous);
    printer.finish();
    const bool interrupted = g_interrupted.load();
    if (interrupted && result.pixels_rendered == 0) {
        fmt::print(stderr, "tritrace: interrupted before any pixel was done; {} left unchanged\n",
                   a.output);
        return kExitInterrupted;
    }

    const std::string ext = lower_ext(a.output);
    const bool display = ext == ".png" || ext == ".ppm";
    const ToneMap tm = parse_tonemap(a.tonemap).value_or(ToneMap::Aces);
    const Image out = display && st.integrator != Integrator::Headlight
                          ? tone_map(result.color, tm, a.exposure)
                      : display ? result.color
                                : tone_map(result.color, ToneMap::Linear, 0);
    Image linear_out;
    if (!display) { // float formats: exposure only, no curve, no clamp
        linear_out = result.color;
        const float s = std::exp2(a.exposure);
        for (Vec3& p : linear_out.pixels)
            p = p * s;
    }
    if (auto w = write_image(a.output, display ? out : linear_out); !w)
        return report(w.error());
    std::vector<std::string> written{a.output};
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
    const double pixels = double(camera->width()) * camera->height();
    const nlohmann::json report_line = {
        {"triangles", rs->geometry().mesh().triangle_count()},
        {"width", camera->width()},
        {"height", camera->height()},
        {"integrator", a.integrator},
        {"spp", result.samples},
        {"lights", rs->light_count()},
        {"load_ms", load_ms},
        {"build_ms", rs->geometry().build_ms()},
        {"render_ms", result.seconds * 1e3},
        {"rays", result.rays},
        {"mrays_per_s", result.seconds > 0 ? double(result.rays) / result.seconds / 1e6 : 0.0},
        {"msamples_per_s",
         result.seconds > 0 ? pixels * result.samples / result.seconds / 1e6 : 0.0},
        {"accel", a.accel.accel},
        {"kernel", a.accel.kernel},
        {"complete", !interrupted},
        {"output", a.output},
        {"aov_outputs", std::vector<std::string>(written.begin() + 1, written.end())}};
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

} // namespace tritrace::cli

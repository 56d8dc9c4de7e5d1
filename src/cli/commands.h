// SPDX-License-Identifier: MIT
// Private: the subcommands' arguments, option registration and entry points.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/math/vec3.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace tritrace::cli {

inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitInterrupted = 130;

struct AccelArgs {
    std::string accel = "bvh";
    std::string kernel = "watertight";
    unsigned threads = 0;               ///< 0 = all hardware threads
    std::string bvh_cache;              ///< --bvh-cache FILE
    std::string bvh_quality = "medium"; ///< --bvh-quality fast|medium|high
    std::size_t max_input_mb = 16384;   ///< --max-input-mb: larger scene or ray files are refused
    double mpi_timeout = 600;           ///< --mpi-timeout: seconds a rank may stay silent under MPI

    std::size_t max_input_bytes() const { return max_input_mb << 20; }
};

/// The camera options shared by `render` and `rays`; unset ones are framed from the scene.
struct CameraArgs {
    int width = 512, height = 512;
    std::optional<Vec3> eye, target, up;
    float fov = 45.0f;
};

struct RenderArgs {
    std::string scene, output;
    CameraArgs camera;
    bool quiet = false;
    AccelArgs accel;
    std::string integrator = "path";
    int spp = 64;
    double time = 0;
    int max_depth = 8;
    std::string filter = "gaussian";
    float filter_radius = 1.5f;
    std::string tonemap = "aces";
    float exposure = 0;
    std::uint64_t seed = 0;
    float clamp = 0;
    std::vector<std::string> aov;
    /// Whether an option was given on the command line (it then overrides the scene file).
    std::function<bool(const std::string&)> given = [](const std::string&) { return false; };
};

struct TraceArgs {
    std::string scene, rays, output;
    bool occlusion = false;
    int repeat = 1;
    AccelArgs accel;
};

struct RaysArgs {
    std::string scene, output;
    std::string kind = "primary";
    CameraArgs camera{1024, 1024, {}, {}, {}, 45.0f};
    std::uint64_t seed = 1;
    std::optional<Vec3> light;
    AccelArgs accel;
};

struct InfoArgs {
    std::string scene;
    bool json = false;
    std::size_t max_input_mb = 16384;
};

void add_render_options(CLI::App& app, RenderArgs& args);
void add_trace_options(CLI::App& app, TraceArgs& args);
void add_info_options(CLI::App& app, InfoArgs& args);
void add_rays_options(CLI::App& app, RaysArgs& args);

int run_render(const RenderArgs& args);
int run_trace(const TraceArgs& args);
int run_info(const InfoArgs& args);
int run_rays(const RaysArgs& args);

/// Prints "tritrace: error: <error>" to stderr and returns kExitFailure.
int report(const Error& error);
/// An output given with -o that cannot be written: prints "tritrace: error: -o PATH: <why>" and
/// returns kExitUsage.
int refuse_output(const std::string& path, const Error& why);

} // namespace tritrace::cli

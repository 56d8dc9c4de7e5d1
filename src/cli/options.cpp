// SPDX-License-Identifier: MIT
// Option registration shared by the subcommands, with validators for vectors and names.
#include "commands.h"

#include <tritrace/geometry/kernels.h>
#include <tritrace/scene/scene.h>

#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <charconv>
#include <cmath>

namespace tritrace::cli {

namespace {

/// Parses "x,y,z" into a finite vector.
bool parse_vec3(const std::string& s, Vec3& out) {
    const char* p = s.data();
    const char* end = s.data() + s.size();
    for (int k = 0; k < 3; ++k) {
        if (p < end && *p == '+')
            ++p;
        float v;
        const auto r = std::from_chars(p, end, v);
        if (r.ec != std::errc() || !std::isfinite(v))
            return false;
        out[k] = v;
        p = r.ptr;
        if (k < 2) {
            if (p >= end || *p != ',')
                return false;
            ++p;
        }
    }
    return p == end;
}

void add_vec3_option(CLI::App& app, const std::string& name, std::optional<Vec3>& target,
                     const std::string& help) {
    app.add_option_function<std::string>(
           name,
           [&target, name](const std::string& s) {
               Vec3 v;
               if (!parse_vec3(s, v))
                   throw CLI::ValidationError(
                       name, "expected x,y,z with three finite numbers, got '" + s + "'");
               target = v;
           },
           help)
        ->type_name("X,Y,Z");
}

void add_max_input_option(CLI::App& app, std::size_t& mb) {
    app.add_option("--max-input-mb", mb,
                   "Refuse scene and ray files larger than this many MiB (before reading them)")
        ->check(CLI::Range(std::size_t(1), std::size_t(1) << 24))
        ->capture_default_str();
}

void add_accel_options(CLI::App& app, AccelArgs& a) {
    app.add_option("--accel", a.accel, "Acceleration structure: bvh or brute (the oracle)")
        ->check(CLI::IsMember({"bvh", "brute"}))
        ->capture_default_str();
    app.add_option("--kernel", a.kernel, "Ray-triangle test: watertight, moller or seed")
        ->check(CLI::IsMember({"watertight", "moller", "seed"}))
        ->capture_default_str();
    app.add_option("--threads", a.threads, "Worker threads (0 = all hardware threads)")
        ->check(CLI::Range(0u, 4096u))
        ->capture_default_str();
    app.add_option("--bvh-quality", a.bvh_quality,
                   "BVH build: fast (8 bins), medium (16 bins) or high (64 bins and spatial "
                   "splits: slower to build, faster on scenes of long or overlapping triangles)")
        ->check(CLI::IsMember({"fast", "medium", "high"}))
        ->capture_default_str();
    app.add_option("--bvh-cache", a.bvh_cache,
                   "Load the BVH from FILE if it was built for this scene, else build and save it "
                   "there")
        ->type_name("FILE");
    add_max_input_option(app, a.max_input_mb);
    app.add_option("--mpi-timeout", a.mpi_timeout,
                   "Under mpirun: seconds any rank may take to load or stay silent before the "
                   "job is stopped")
        ->check(CLI::Range(1.0, 1e6))
        ->capture_default_str();
}

void add_camera_options(CLI::App& app, CameraArgs& c, const char* what) {
    app.add_option("--width", c.width, std::string(what) + " width in pixels")
        ->check(CLI::Range(1, 65536))
        ->capture_default_str();
    app.add_option("--height", c.height, std::string(what) + " height in pixels")
        ->check(CLI::Range(1, 65536))
        ->capture_default_str();
    add_vec3_option(app, "--eye", c.eye, "Camera position (default: framed from the scene bounds)");
    add_vec3_option(app, "--target", c.target, "Point the camera looks at (default: scene centre)");
    add_vec3_option(app, "--up", c.up, "Up direction (default: 0,1,0)");
    app.add_option("--fov", c.fov, "Vertical field of view in degrees")
        ->check(CLI::Range(0.01f, 179.9f))
        ->capture_default_str();
}

} // namespace

void add_render_options(CLI::App& app, RenderArgs& a) {
    app.add_option("scene", a.scene, "Scene file (.obj, .gltf, .glb, .ply, .stl or .json)")
        ->required();
    app.add_option("-o,--output", a.output,
                   "Output image: .png or .ppm (tone-mapped sRGB), .exr or .pfm (linear float)")
        ->required();
    add_camera_options(app, a.camera, "Image");
    app.add_option("--integrator", a.integrator,
                   "path (path tracing with MIS), preview (direct light and shadows) or "
                   "headlight (the seed's shader)")
        ->check(CLI::IsMember({"path", "preview", "headlight"}))
        ->capture_default_str();
    app.add_option("--spp", a.spp, "Samples per pixel (with --time: at most this many)")
        ->check(CLI::Range(1, 1 << 20))
        ->capture_default_str();
    app.add_option("--time", a.time, "Time budget in seconds: stop after the pass that crosses it")
        ->check(CLI::Range(0.0, 1e7));
    app.add_option("--max-depth", a.max_depth, "Most bounces a path takes (1 = direct light)")
        ->check(CLI::Range(1, 1024))
        ->capture_default_str();
    app.add_option("--filter", a.filter, "Pixel filter: gaussian or box")
        ->check(CLI::IsMember({"gaussian", "box"}))
        ->capture_default_str();
    app.add_option("--filter-radius", a.filter_radius, "Gaussian filter radius in pixels")
        ->check(CLI::Range(0.1f, 8.0f))
        ->capture_default_str();
    app.add_option("--tonemap", a.tonemap, "aces, filmic or linear (for .png/.ppm)")
        ->check(CLI::IsMember({"aces", "filmic", "linear"}))
        ->capture_default_str();
    app.add_option("--exposure", a.exposure, "Exposure in stops (EV), applied to every output")
        ->check(CLI::Range(-32.0f, 32.0f))
        ->capture_default_str();
    app.add_option("--seed", a.seed, "Random seed (the image is the same for any thread count)")
        ->capture_default_str();
    app.add_option("--clamp", a.clamp,
                   "Limit each sample's radiance to this (removes fireflies; biased); 0 = off")
        ->check(CLI::Range(0.0f, 3.4e38f))
        ->capture_default_str();
    app.add_option("--aov", a.aov,
                   "Extra outputs beside the image: albedo, normal, depth, heat (BVH nodes + "
                   "triangle packets per pixel); comma-separated")
        ->delimiter(',')
        ->check(CLI::IsMember({"albedo", "normal", "depth", "heat"}));
    app.add_flag("-q,--quiet", a.quiet, "No progress output");
    add_accel_options(app, a.accel);
}

void add_trace_options(CLI::App& app, TraceArgs& a) {
    app.add_option("scene", a.scene, "Scene file (.obj, .gltf, .glb, .ply, .stl or .json)")
        ->required();
    app.add_option("rays", a.rays, "Ray file (.rays, see docs/formats.md)")->required();
    app.add_option("-o,--output", a.output, "Hit file to write (.hits)")->required();
    app.add_flag("--occlusion", a.occlusion, "Any-hit queries: is anything hit in [t_min, t_max]?");
    app.add_option("--repeat", a.repeat, "Trace K times and report the median time")
        ->check(CLI::Range(1, 1000))
        ->capture_default_str();
    add_accel_options(app, a.accel);
}

void add_info_options(CLI::App& app, InfoArgs& a) {
    app.add_option("scene", a.scene, "Scene file (.obj, .gltf, .glb, .ply, .stl or .json)")
        ->required();
    app.add_flag("--json", a.json, "Print one JSON object instead of text");
    add_max_input_option(app, a.max_input_mb);
}

void add_rays_options(CLI::App& app, RaysArgs& a) {
    app.add_option("scene", a.scene, "Scene file (.obj, .gltf, .glb, .ply, .stl or .json)")
        ->required();
    app.add_option("-o,--output", a.output, "Ray file to write (.rays)")->required();
    app.add_option(
           "--kind", a.kind,
           "primary: one ray per pixel; diffuse: a cosine-weighted bounce from each primary "
           "hit; shadow: from each primary hit to a point light")
        ->check(CLI::IsMember({"primary", "diffuse", "shadow"}))
        ->capture_default_str();
    add_camera_options(app, a.camera, "Camera");
    app.add_option("--seed", a.seed, "Seed for diffuse directions")->capture_default_str();
    add_vec3_option(app, "--light", a.light,
                    "Point light for shadow rays (default: above the scene)");
    add_accel_options(app, a.accel);
}

int report(const Error& error) {
    fmt::print(stderr, "tritrace: error: {}\n", error.to_string());
    return kExitFailure;
}

int refuse_output(const std::string& path, const Error& why) {
    fmt::print(stderr, "tritrace: error: -o {}: {}\n", path, why.message);
    return kExitUsage;
}

} // namespace tritrace::cli

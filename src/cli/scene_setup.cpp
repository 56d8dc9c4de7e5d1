// SPDX-License-Identifier: MIT
// Scene loading for the subcommands.
#include "scene_setup.h"

#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/render/render_options.h>

#include <fmt/core.h>

namespace tritrace::cli {

SceneOptions scene_options(const AccelArgs& accel) {
    SceneOptions opt; // the values were checked by the option parser
    opt.accel = parse_accel_kind(accel.accel).value_or(AccelKind::Bvh);
    opt.kernel = parse_kernel_kind(accel.kernel).value_or(KernelKind::Watertight);
    opt.bvh_cache = accel.bvh_cache;
    opt.bvh_quality = parse_build_quality(accel.bvh_quality).value_or(BuildQuality::Medium);
    return opt;
}

Expected<LoadedScene> load_scene(const std::string& path, const AccelArgs& accel) {
    const SceneOptions opt = scene_options(accel);
    Timer timer;
    auto mesh = load_mesh(path, LoadLimits{accel.max_input_bytes()});
    if (!mesh)
        return mesh.error();
    LoadedScene out;
    out.load_ms = timer.elapsed_ms();
    with_thread_limit(accel.threads,
                      [&] { out.scene = std::make_unique<Scene>(std::move(*mesh), opt); });
    if (!opt.bvh_cache.empty()) {
        const std::string& status = out.scene->bvh_cache_status();
        if (status.empty())
            fmt::print(stderr, "tritrace: warning: --bvh-cache applies to --accel bvh with the "
                               "watertight kernel only; ignored\n");
        else
            fmt::print(stderr, "tritrace: BVH cache {}: {}\n", opt.bvh_cache, status);
    }
    return out;
}

std::optional<Camera> make_camera(const Scene& scene, const CameraArgs& a) {
    RenderOptions opt;
    opt.width = a.width;
    opt.height = a.height;
    opt.fov = a.fov;
    opt.eye = a.eye;
    opt.target = a.target;
    opt.up = a.up;
    try {
        return tritrace::make_camera(scene.mesh().bounds(), std::nullopt, opt);
    } catch (const std::invalid_argument& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        return std::nullopt;
    }
}

} // namespace tritrace::cli

// SPDX-License-Identifier: MIT
// Scene loading for the subcommands.
#include "scene_setup.h"

#include <tritrace/core/parallel.h>
#include <tritrace/core/timer.h>
#include <tritrace/io/mesh_io.h>

#include <fmt/core.h>

namespace tritrace::cli {

Expected<LoadedScene> load_scene(const std::string& path, const AccelArgs& accel) {
    SceneOptions opt;
    opt.accel = parse_accel_kind(accel.accel).value_or(AccelKind::Bvh);
    opt.kernel = parse_kernel_kind(accel.kernel).value_or(KernelKind::Watertight);
    Timer timer;
    auto mesh = load_mesh(path);
    if (!mesh)
        return mesh.error();
    LoadedScene out;
    out.load_ms = timer.elapsed_ms();
    with_thread_limit(accel.threads,
                      [&] { out.scene = std::make_unique<Scene>(std::move(*mesh), opt); });
    return out;
}

std::optional<Camera> make_camera(const Scene& scene, const CameraArgs& a) {
    CameraDesc desc = Camera::frame(scene.mesh().bounds(), a.width, a.height, a.fov);
    if (a.eye)
        desc.eye = *a.eye;
    if (a.target)
        desc.target = *a.target;
    if (a.up)
        desc.up = *a.up;
    try {
        return Camera(desc);
    } catch (const std::invalid_argument& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        return std::nullopt;
    }
}

} // namespace tritrace::cli

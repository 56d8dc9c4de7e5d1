// SPDX-License-Identifier: MIT
// Private: load a scene file and build it with the accelerator the options name.
#pragma once

#include "commands.h"

#include <tritrace/render/camera.h>
#include <tritrace/scene/scene.h>

#include <memory>
#include <span>

namespace tritrace::cli {

struct LoadedScene {
    std::unique_ptr<Scene> scene;
    double load_ms = 0;
};

/// The SceneOptions that the accelerator options name.
SceneOptions scene_options(const AccelArgs& accel);

/// Loads the mesh (errors name file and line) and builds the accelerator.
Expected<LoadedScene> load_scene(const std::string& path, const AccelArgs& accel);

/// The camera the options describe, framed from the scene where they leave it open. On an
/// unusable camera (eye == target, up along the view, ...) prints the error and returns nullopt:
/// the caller exits with kExitUsage.
std::optional<Camera> make_camera(const Scene& scene, const CameraArgs& args);

/// The JSON summary line of `tritrace trace` (one process or rank 0 of an MPI job).
void print_trace_summary(const TraceArgs& a, const LoadedScene& loaded, std::span<const Hit> hits,
                         double trace_ms, int ranks);

} // namespace tritrace::cli

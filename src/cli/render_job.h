// SPDX-License-Identifier: MIT
// Private: the steps of `tritrace render`, shared by the single-process and MPI drivers.
#pragma once

#include "commands.h"

#include <tritrace/render/render_options.h>
#include <tritrace/render/renderer.h>

#include <functional>
#include <optional>

namespace tritrace::cli {

struct PreparedRender {
    RenderOptions ro;
    std::optional<RenderScene> rs;
    std::optional<Camera> camera;
    RenderSettings st; ///< without callbacks
    double load_ms = 0;
};

/// Loads the scene, applies the file's settings under the command line's, builds, and places
/// the camera. Returns 0, or the exit code after printing the error. `verbose`: warnings too.
int prepare_render(const RenderArgs& args, PreparedRender& job, bool verbose);

/// Writes the image, the AOVs and the JSON summary line; returns the exit code.
int write_render(const RenderArgs& args, const PreparedRender& job, const RenderResult& result,
                 bool interrupted, int ranks);

/// The progress display on stderr (bar on a terminal, lines otherwise, nothing when quiet).
struct ProgressFn {
    std::function<void(const RenderProgress&)> update;
    std::function<void()> finish;
};
ProgressFn make_progress_printer(bool quiet);

} // namespace tritrace::cli

// SPDX-License-Identifier: MIT
// RenderOptions: every setting of a render job by name, as the CLI, the JSON scene format's
// "render" object and the Python module spell them, with one place that applies them.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/render/renderer.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace tritrace {

struct RenderOptions {
    int width = 512, height = 512;
    std::optional<float> fov;            ///< vertical, degrees (default: the scene's, or 45)
    std::optional<Vec3> eye, target, up; ///< default: the scene's camera, or framed
    std::string integrator = "path";     ///< path, preview or headlight
    std::optional<int> spp;              ///< default 64 (preview 16, headlight 1)
    double time = 0;                     ///< seconds; 0 = no budget
    int max_depth = 8;
    std::string filter = "gaussian";
    float filter_radius = 1.5f;
    std::string tonemap = "aces";
    float exposure = 0;
    std::uint64_t seed = 0;
    float clamp = 0;              ///< per-sample radiance limit, 0 = off
    std::vector<std::string> aov; ///< albedo, normal, depth, heat

    /// Sets `key` (one of the names above; "aov" takes a comma-separated list) from text,
    /// checking its range. The error names the key.
    std::optional<std::string> set(const std::string& key, const std::string& value);
};

/// Applies a scene file's "render" object (JSON text, as load_scene_desc returns it) to
/// `opt`, skipping the keys `keep` says were already set by the caller (command-line flags
/// win over the file). Unknown keys and bad values are errors naming `path` and the key.
std::optional<Error> apply_scene_settings(const std::string& json_text, const std::string& path,
                                          RenderOptions& opt,
                                          const std::function<bool(const std::string&)>& keep);

/// The camera: framed from `bounds`, then `spec` (a scene file's camera), then `opt`.
/// Throws std::invalid_argument for an unusable camera (eye == target, ...) or one of more
/// than 2^28 pixels.
Camera make_camera(const Aabb& bounds, const std::optional<CameraSpec>& spec,
                   const RenderOptions& opt);
/// The same for a render scene: its bounds and its file's camera.
Camera make_camera(const RenderScene& scene, const RenderOptions& opt);

/// The renderer's settings (callbacks unset).
RenderSettings make_settings(const RenderOptions& opt);

} // namespace tritrace

// SPDX-License-Identifier: MIT
// `tritrace rays`: primary, diffuse-bounce or shadow ray sets as a .rays file.
#include "commands.h"
#include "scene_setup.h"

#include <tritrace/core/parallel.h>
#include <tritrace/io/ray_file.h>
#include <tritrace/render/ray_sets.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

namespace tritrace::cli {

int run_rays(const RaysArgs& a) {
    auto loaded = load_scene(a.scene, a.accel);
    if (!loaded)
        return report(loaded.error());
    const Scene& scene = *loaded->scene;
    const std::optional<Camera> camera = make_camera(scene, a.camera);
    if (!camera)
        return kExitUsage;
    const RaySetKind kind = parse_ray_set_kind(a.kind).value_or(RaySetKind::Primary);
    std::vector<Ray> rays = make_primary_rays(*camera);
    if (kind != RaySetKind::Primary)
        with_thread_limit(a.accel.threads,
                          [&] { rays = make_secondary_rays(scene, rays, kind, a.seed, a.light); });
    if (auto w = write_rays(a.output, rays); !w)
        return report(w.error());
    const nlohmann::json line = {{"rays", rays.size()}, {"kind", a.kind}, {"output", a.output}};
    fmt::print("{}\n", line.dump());
    return 0;
}

} // namespace tritrace::cli

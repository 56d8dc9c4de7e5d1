// SPDX-License-Identifier: MIT
// `tritrace info`: counts, bounds and load time of a scene file.
#include "commands.h"

#include <tritrace/core/timer.h>
#include <tritrace/io/mesh_io.h>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

namespace tritrace::cli {

int run_info(const InfoArgs& a) {
    Timer timer;
    auto mesh = load_mesh(a.scene, LoadLimits{a.max_input_mb << 20});
    if (!mesh)
        return report(mesh.error());
    const double load_ms = timer.elapsed_ms();
    const Aabb b = mesh->bounds();
    const std::size_t degenerate = mesh->degenerate_count();
    if (a.json) {
        const nlohmann::json j = {{"file", a.scene},
                                  {"triangles", mesh->triangle_count()},
                                  {"vertices", mesh->vertex_count()},
                                  {"degenerate", degenerate},
                                  {"bounds_min", {b.lo.x, b.lo.y, b.lo.z}},
                                  {"bounds_max", {b.hi.x, b.hi.y, b.hi.z}},
                                  {"load_ms", load_ms}};
        fmt::print("{}\n", j.dump());
    } else {
        fmt::print("file:        {}\ntriangles:   {}\nvertices:    {}\ndegenerate:  {}\n"
                   "bounds min:  {} {} {}\nbounds max:  {} {} {}\nload time:   {:.1f} ms\n",
                   a.scene, mesh->triangle_count(), mesh->vertex_count(), degenerate, b.lo.x,
                   b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z, load_ms);
    }
    return 0;
}

} // namespace tritrace::cli

// SPDX-License-Identifier: MIT
// The `tritrace` command-line tool: option parsing and dispatch to the subcommands.
#include "commands.h"

#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <cstdio>

int main(int argc, char** argv) {
    using namespace tritrace::cli;
    CLI::App app{"tritrace: ray-triangle intersection, batch ray queries and rendering"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "tritrace 0.1.0");

    RenderArgs render;
    CLI::App* render_cmd = app.add_subcommand(
        "render", "Render a scene (OBJ+MTL, glTF, PLY, STL or a JSON scene) to an image");
    add_render_options(*render_cmd, render);

    TraceArgs trace;
    CLI::App* trace_cmd =
        app.add_subcommand("trace", "Answer a batch of rays from a .rays file into a .hits file");
    add_trace_options(*trace_cmd, trace);

    RaysArgs rays;
    CLI::App* rays_cmd = app.add_subcommand(
        "rays", "Write a benchmark ray set (primary, diffuse or shadow) for a scene");
    add_rays_options(*rays_cmd, rays);

    InfoArgs info;
    CLI::App* info_cmd = app.add_subcommand("info", "Print statistics about a scene file");
    add_info_options(*info_cmd, info);

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        fmt::print(stderr, "Run 'tritrace --help' (or 'tritrace SUBCOMMAND --help') for usage.\n");
        return kExitUsage;
    }
    try {
        if (render_cmd->parsed()) {
            render.given = [render_cmd](const std::string& name) {
                return render_cmd->count(name) > 0;
            };
            return run_render(render);
        }
        if (trace_cmd->parsed())
            return run_trace(trace);
        if (rays_cmd->parsed())
            return run_rays(rays);
        if (info_cmd->parsed())
            return run_info(info);
    } catch (const std::exception& e) {
        fmt::print(stderr, "tritrace: error: {}\n", e.what());
        return kExitFailure;
    }
    return kExitUsage;
}

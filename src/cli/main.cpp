// SPDX-License-Identifier: MIT
// The `tritrace` command-line tool: option parsing and dispatch to the subcommands.
#include "commands.h"
#if defined(TT_HAVE_MPI)
#include "mpi_driver.h"
#endif

#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <cstdio>
#include <optional>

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
    // (A scene file's "render" keys are looked up here too; CLI11 throws on names it does not
    // know, which then fail as unknown settings, naming the file.)
    render.given = [render_cmd](const std::string& name) {
        try {
            return render_cmd->count(name) > 0;
        } catch (const CLI::OptionNotFound&) {
            return false;
        }
    };
#if defined(TT_HAVE_MPI)
    // Under mpirun with more than one rank, render and trace share the work across ranks.
    std::optional<mpi::Session> session;
    if (mpi::launched_by_mpi() && (render_cmd->parsed() || trace_cmd->parsed())) {
        session.emplace(&argc, &argv);
        if (session->size() > 1) {
            try {
                return render_cmd->parsed()
                           ? mpi::run_render(*session, render, render.accel.mpi_timeout)
                           : mpi::run_trace(*session, trace, trace.accel.mpi_timeout);
            } catch (const std::exception& e) {
                fmt::print(stderr, "tritrace: rank {}: error: {}\n", session->rank(), e.what());
                return kExitFailure;
            }
        }
    }
#endif
    try {
        if (render_cmd->parsed())
            return run_render(render);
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

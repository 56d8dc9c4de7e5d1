// SPDX-License-Identifier: MIT
// The renderer: a unidirectional path tracer with next-event estimation and multiple
// importance sampling, a direct-light preview, and the seed's headlight shader, over image
// tiles rendered in parallel with the BVH's batch queries. The image depends only on the
// settings (not on the thread count), because every pixel sample has its own random stream.
#pragma once

#include <tritrace/render/camera.h>
#include <tritrace/render/image.h>
#include <tritrace/render/render_scene.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace tritrace {

enum class Integrator { Path, Preview, Headlight };
enum class PixelFilter { Box, Gaussian };
enum class ToneMap { Aces, Filmic, Linear };

std::optional<Integrator> parse_integrator(std::string_view s) noexcept;
std::optional<PixelFilter> parse_filter(std::string_view s) noexcept;
std::optional<ToneMap> parse_tonemap(std::string_view s) noexcept;

struct RenderProgress {
    double fraction = 0;    ///< of the whole job (samples, or time with a time budget)
    int samples_done = 0;   ///< complete passes: every pixel has this many samples
    std::uint64_t rays = 0; ///< rays traced so far (camera, bounce and shadow rays)
    double seconds = 0;
};

struct RenderSettings {
    Integrator integrator = Integrator::Path;
    int spp = 64;             ///< samples per pixel (with a time budget: at most this many)
    double time_budget_s = 0; ///< > 0: stop after the pass that crosses this many seconds
    int max_depth = 8;        ///< path segments (1 = direct light only)
    PixelFilter filter = PixelFilter::Gaussian;
    float filter_radius = 1.5f; ///< pixels (Gaussian: sigma = radius / 3; box: half-width 0.5)
    std::uint64_t seed = 0;
    /// > 0: each sample's radiance is scaled down so no channel exceeds this (removes
    /// fireflies from caustic paths, at the price of some energy: biased). 0 = off.
    float clamp = 0;
    int tile_size = 16;
    bool aov_albedo = false, aov_normal = false, aov_depth = false, aov_heat = false;
    /// Called after each tile, from one thread at a time.
    std::function<void(const RenderProgress&)> progress;
    /// Polled between tiles; true stops the render (the passes done so far are kept).
    std::function<bool()> cancelled;
};

struct RenderResult {
    Image color;                       ///< linear radiance, the mean of each pixel's samples
    Image albedo, normal, depth, heat; ///< filled when asked for
    int samples = 0; ///< samples per pixel in `color` (a partial pass is not counted)
    std::size_t pixels_rendered = 0; ///< pixels with at least one sample
    bool complete = true;            ///< false when cancelled before the requested samples
    std::uint64_t rays = 0;
    double seconds = 0;
};

/// Renders `scene` through `camera`. Cancelled before the first pass completed, `color` holds
/// the pixels of the tiles that did finish (black elsewhere) and samples is 0.
RenderResult render(const RenderScene& scene, const Camera& camera, const RenderSettings& settings);

/// One tile of the image, rendered with every sample: per-pixel sums (3 per pixel, row-major
/// in the tile) and sample counts, for distributing a render over processes (MPI).
struct TileData {
    std::uint32_t tile = 0;
    std::vector<double> color, albedo, normal; ///< albedo/normal only with those AOVs
    std::vector<std::uint32_t> count;
    std::uint64_t rays = 0;
};
/// How many tiles the image has (settings.tile_size squares, row-major).
std::size_t tile_count(const Camera& camera, const RenderSettings& settings);
/// Renders all samples of tile `tile` on the calling thread (no time budget, no callbacks).
TileData render_tile(const RenderScene& scene, const Camera& camera, const RenderSettings& settings,
                     std::size_t tile);
/// The image from every tile: bit-identical to render() with the same settings.
RenderResult assemble_tiles(const RenderScene& scene, const Camera& camera,
                            const RenderSettings& settings, const std::vector<TileData>& tiles);

/// Exposure (2^ev) and a tone curve: the display image for 8-bit formats. Linear clamps.
Image tone_map(const Image& linear, ToneMap op, float exposure_ev);

} // namespace tritrace

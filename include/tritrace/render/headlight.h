// SPDX-License-Identifier: MIT
// The seed's renderer: one ray per pixel, Lambert shading under a light at the eye.
#pragma once

#include <tritrace/render/camera.h>
#include <tritrace/render/image.h>
#include <tritrace/scene/scene.h>

#include <functional>

namespace tritrace {

struct HeadlightOptions {
    Vec3 surface{0.8f, 0.75f, 0.7f};      ///< linear albedo of every surface
    Vec3 background{0.10f, 0.12f, 0.16f}; ///< linear colour where rays miss
    float ambient = 0.1f;                 ///< light that reaches surfaces facing away
    /// Called now and then with the fraction of rows done, from one thread at a time.
    std::function<void(float)> progress;
    /// Polled between rows; returning true stops the render early (the image is then partial).
    std::function<bool()> cancelled;
};

/// Traces one ray through each pixel centre and shades the closest hit by |cos| between the
/// geometric normal and the ray (two-sided), plus ambient. Rows are rendered in parallel; the
/// image is the same for any thread count. Returns false when cancelled.
bool render_headlight(const Scene& scene, const Camera& camera, Image& image,
                      const HeadlightOptions& options = {});

} // namespace tritrace

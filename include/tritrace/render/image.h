// SPDX-License-Identifier: MIT
// Image: linear RGB float pixels, and writers for PNG, PPM, PFM and EXR.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/math/vec3.h>

#include <string>
#include <vector>

namespace tritrace {

/// Row-major linear RGB, row 0 at the top.
struct Image {
    int width = 0;
    int height = 0;
    std::vector<Vec3> pixels;

    Image() = default;
    Image(int w, int h)
        : width(w)
        , height(h)
        , pixels(static_cast<std::size_t>(w) * h) {}
    Vec3& at(int x, int y) { return pixels[static_cast<std::size_t>(y) * width + x]; }
    const Vec3& at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

/// Writes the image, choosing the format by extension: .png (8-bit sRGB), .ppm (binary P6, 8-bit
/// sRGB), .pfm (32-bit float, linear) or .exr (32-bit float RGB, linear, ZIP-compressed,
/// through OpenEXR). Values are written as given (tone mapping is the caller's). The file is
/// written atomically.
Expected<void> write_image(const std::string& path, const Image& image);

/// What write_image would refuse about `path` before any pixel exists: an extension it cannot
/// write, or (with `directory`) a directory that is missing or not a directory. For checking an
/// output path before a long render; writing can still fail later (permissions, a full disk).
Expected<void> check_image_path(const std::string& path, bool directory = true);

/// Reads a .pfm or .ppm written by write_image (used by tests to compare with goldens); PPM
/// pixels are converted back from sRGB.
Expected<Image> read_image(const std::string& path);

/// sRGB transfer function of a linear value, clamped to [0, 1].
float linear_to_srgb(float x) noexcept;
float srgb_to_linear(float x) noexcept;

} // namespace tritrace

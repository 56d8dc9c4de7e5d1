// SPDX-License-Identifier: MIT
// Texture: an RGBA float image looked up with bilinear filtering and a wrap mode.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/io/scene_desc.h>
#include <tritrace/render/image.h>

#include <array>
#include <string>
#include <vector>

namespace tritrace {

using Rgba = std::array<float, 4>;

class Texture {
public:
    /// Decodes `desc` (its in-memory bytes, or else its file): PNG, JPEG, BMP, TGA and other
    /// 8/16-bit formats through stb_image (sRGB-decoded when desc.srgb), Radiance .hdr and
    /// OpenEXR .exr as linear floats.
    static Expected<Texture> load(const TextureDesc& desc);
    /// A w x h texture from linear pixels (row 0 at the top).
    static Texture from_pixels(int w, int h, std::vector<Rgba> texels,
                               TextureDesc::Wrap wrap = TextureDesc::Wrap::Repeat);

    /// Bilinear lookup at (u, v) with v up (v = 0 is the bottom row, as OBJ and MTL have it).
    Rgba sample(float u, float v) const noexcept;
    /// The texel (x, y), row 0 at the top, wrapped.
    const Rgba& texel(int x, int y) const noexcept;
    int width() const noexcept { return w_; }
    int height() const noexcept { return h_; }
    Vec3 average_rgb() const noexcept;

private:
    int w_ = 0, h_ = 0;
    std::vector<Rgba> texels_;
    TextureDesc::Wrap wrap_ = TextureDesc::Wrap::Repeat;
};

/// Reads a float image (.hdr, .exr, .pfm) for environment maps.
Expected<Image> read_float_image(const std::string& path);

} // namespace tritrace

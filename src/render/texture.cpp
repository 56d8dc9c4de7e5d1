// SPDX-License-Identifier: MIT
// Texture decoding (stb_image; OpenEXR for .exr) and filtered lookup.
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STBI_FAILURE_USERMSG
#include "exr_io.h"

#include <tritrace/core/file.h>
#include <tritrace/render/texture.h>

#include <stb/stb_image.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

namespace tritrace {

namespace {

bool is_exr(const unsigned char* b, std::size_t n) {
    return n >= 4 && b[0] == 0x76 && b[1] == 0x2f && b[2] == 0x31 && b[3] == 0x01;
}

} // namespace

Texture Texture::from_pixels(int w, int h, std::vector<Rgba> texels, TextureDesc::Wrap wrap) {
    Texture t;
    t.w_ = w;
    t.h_ = h;
    t.texels_ = std::move(texels);
    t.wrap_ = wrap;
    return t;
}

Expected<Texture> Texture::load(const TextureDesc& desc) {
    std::vector<unsigned char> owned;
    const std::vector<unsigned char>* bytes = &desc.encoded;
    if (desc.encoded.empty()) {
        auto file = read_file(desc.path, std::size_t(1) << 31);
        if (!file)
            return file.error();
        owned.assign(file->begin(), file->end());
        bytes = &owned;
    }
    if (bytes->empty())
        return Error{desc.path, 0, 0, "empty image"};
    if (is_exr(bytes->data(), bytes->size())) {
        auto img = detail::decode_exr(*bytes, desc.path);
        if (!img)
            return img.error();
        std::vector<Rgba> px(img->pixels.size());
        for (std::size_t i = 0; i < px.size(); ++i)
            px[i] = {img->pixels[i].x, img->pixels[i].y, img->pixels[i].z, 1.0f};
        return from_pixels(img->width, img->height, std::move(px), desc.wrap);
    }
    int w = 0, h = 0, n = 0;
    const auto len = int(std::min<std::size_t>(bytes->size(), 0x7fffffff));
    std::vector<Rgba> px;
    if (stbi_is_hdr_from_memory(bytes->data(), len)) {
        float* data = stbi_loadf_from_memory(bytes->data(), len, &w, &h, &n, 4);
        if (!data)
            return Error{desc.path, 0, 0,
                         std::string("cannot decode image: ") + stbi_failure_reason()};
        px.resize(std::size_t(w) * std::size_t(h));
        std::memcpy(px.data(), data, px.size() * sizeof(Rgba));
        stbi_image_free(data);
    } else {
        const bool sixteen = stbi_is_16_bit_from_memory(bytes->data(), len);
        if (sixteen) {
            stbi_us* data = stbi_load_16_from_memory(bytes->data(), len, &w, &h, &n, 4);
            if (!data)
                return Error{desc.path, 0, 0,
                             std::string("cannot decode image: ") + stbi_failure_reason()};
            px.resize(std::size_t(w) * std::size_t(h));
            for (std::size_t i = 0; i < px.size(); ++i)
                for (int c = 0; c < 4; ++c) {
                    const float x = data[4 * i + std::size_t(c)] / 65535.0f;
                    px[i][std::size_t(c)] = desc.srgb && c < 3 ? srgb_to_linear(x) : x;
                }
            stbi_image_free(data);
        } else {
            stbi_uc* data = stbi_load_from_memory(bytes->data(), len, &w, &h, &n, 4);
            if (!data)
                return Error{desc.path, 0, 0,
                             std::string("cannot decode image: ") + stbi_failure_reason()};
            float lut[256];
            for (int i = 0; i < 256; ++i)
                lut[i] = desc.srgb ? srgb_to_linear(i / 255.0f) : i / 255.0f;
            px.resize(std::size_t(w) * std::size_t(h));
            for (std::size_t i = 0; i < px.size(); ++i)
                px[i] = {lut[data[4 * i]], lut[data[4 * i + 1]], lut[data[4 * i + 2]],
                         data[4 * i + 3] / 255.0f};
            stbi_image_free(data);
        }
    }
    if (w <= 0 || h <= 0)
        return Error{desc.path, 0, 0, "image has no pixels"};
    return from_pixels(w, h, std::move(px), desc.wrap);
}

const Rgba& Texture::texel(int x, int y) const noexcept {
    auto wrap = [&](int i, int n) {
        switch (wrap_) {
        case TextureDesc::Wrap::Clamp:
            return std::clamp(i, 0, n - 1);
        case TextureDesc::Wrap::Mirror: {
            const int period = 2 * n;
            int m = ((i % period) + period) % period;
            return m < n ? m : period - 1 - m;
        }
        case TextureDesc::Wrap::Repeat:
            break;
        }
        return ((i % n) + n) % n;
    };
    return texels_[std::size_t(wrap(y, h_)) * std::size_t(w_) + std::size_t(wrap(x, w_))];
}

Rgba Texture::sample(float u, float v) const noexcept {
    if (texels_.empty())
        return {1, 1, 1, 1};
    if (!std::isfinite(u) || !std::isfinite(v))
        u = v = 0;
    // Keep the coordinates small so the float-to-int steps stay exact (repeat is periodic).
    if (wrap_ == TextureDesc::Wrap::Repeat) {
        u -= std::floor(u);
        v -= std::floor(v);
    }
    const float x = std::clamp(u * float(w_) - 0.5f, -1e6f, 1e6f);
    const float y = std::clamp((1.0f - v) * float(h_) - 0.5f, -1e6f, 1e6f);
    const float fx = std::floor(x), fy = std::floor(y);
    const int x0 = int(fx), y0 = int(fy);
    const float ax = x - fx, ay = y - fy;
    const Rgba &a = texel(x0, y0), &b = texel(x0 + 1, y0), &c = texel(x0, y0 + 1),
               &d = texel(x0 + 1, y0 + 1);
    Rgba out;
    for (std::size_t k = 0; k < 4; ++k)
        out[k] = (a[k] * (1 - ax) + b[k] * ax) * (1 - ay) + (c[k] * (1 - ax) + d[k] * ax) * ay;
    return out;
}

Vec3 Texture::average_rgb() const noexcept {
    double s[3] = {0, 0, 0};
    for (const Rgba& t : texels_)
        for (int k = 0; k < 3; ++k)
            s[k] += t[std::size_t(k)];
    const double n = std::max<std::size_t>(1, texels_.size());
    return {float(s[0] / n), float(s[1] / n), float(s[2] / n)};
}

Expected<Image> read_float_image(const std::string& path) {
    const std::string ext = lower_extension(path);
    if (ext == ".pfm")
        return read_image(path);
    TextureDesc d;
    d.path = path;
    d.srgb = false;
    auto t = Texture::load(d);
    if (!t)
        return t.error();
    Image img(t->width(), t->height());
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const Rgba& p = t->texel(x, y);
            img.at(x, y) = {p[0], p[1], p[2]};
        }
    return img;
}

} // namespace tritrace

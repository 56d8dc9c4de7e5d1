// SPDX-License-Identifier: MIT
// Image encoders (PNG through stb_image_write, PPM and PFM by hand) and the PFM/PPM reader.
#include <tritrace/core/file.h>
#include <tritrace/render/image.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string_view>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#include "exr_io.h"

#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop

namespace tritrace {

float linear_to_srgb(float x) noexcept {
    if (!(x > 0.0f))
        return 0.0f;
    if (x >= 1.0f)
        return 1.0f;
    return x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.0f / 2.4f) - 0.055f;
}

float srgb_to_linear(float x) noexcept {
    return x <= 0.04045f ? x / 12.92f : std::pow((x + 0.055f) / 1.055f, 2.4f);
}

namespace {

std::vector<std::uint8_t> to_srgb8(const Image& img) {
    std::vector<std::uint8_t> out(img.pixels.size() * 3);
    for (std::size_t i = 0; i < img.pixels.size(); ++i)
        for (int k = 0; k < 3; ++k)
            out[3 * i + k] =
                static_cast<std::uint8_t>(std::lround(linear_to_srgb(img.pixels[i][k]) * 255.0f));
    return out;
}

void append(std::vector<std::uint8_t>& buf, std::string_view s) {
    buf.insert(buf.end(), s.begin(), s.end());
}

} // namespace

namespace {
Error unknown_format(const std::string& path, const std::string& ext) {
    return Error{path, 0, 0,
                 "unknown image format '" + ext + "' (expected .png, .ppm, .pfm or .exr)"};
}
} // namespace

Expected<void> write_image(const std::string& path, const Image& img) {
    if (img.width <= 0 || img.height <= 0 ||
        img.pixels.size() != std::size_t(img.width) * img.height)
        return Error{path, 0, 0, "image has no pixels"};
    const std::string ext = lower_extension(path);
    std::vector<std::uint8_t> buf;
    if (ext == ".png") {
        const std::vector<std::uint8_t> px = to_srgb8(img);
        auto sink = [](void* ctx, void* data, int size) {
            auto* b = static_cast<std::vector<std::uint8_t>*>(ctx);
            b->insert(b->end(), static_cast<std::uint8_t*>(data),
                      static_cast<std::uint8_t*>(data) + size);
        };
        if (!stbi_write_png_to_func(sink, &buf, img.width, img.height, 3, px.data(), img.width * 3))
            return Error{path, 0, 0, "PNG encoding failed"};
    } else if (ext == ".ppm") {
        append(buf,
               "P6\n" + std::to_string(img.width) + " " + std::to_string(img.height) + "\n255\n");
        const std::vector<std::uint8_t> px = to_srgb8(img);
        buf.insert(buf.end(), px.begin(), px.end());
    } else if (ext == ".pfm") {
        // PFM: rows bottom to top; a negative scale means little-endian floats.
        append(buf,
               "PF\n" + std::to_string(img.width) + " " + std::to_string(img.height) + "\n-1.0\n");
        for (int y = img.height - 1; y >= 0; --y)
            for (int x = 0; x < img.width; ++x) {
                const Vec3& p = img.at(x, y);
                const float rgb[3] = {p.x, p.y, p.z};
                const auto* b = reinterpret_cast<const std::uint8_t*>(rgb);
                buf.insert(buf.end(), b, b + sizeof rgb);
            }
    } else if (ext == ".exr") {
        auto exr = detail::encode_exr(img, path);
        if (!exr)
            return exr.error();
        buf.assign(exr->begin(), exr->end());
    } else {
        return unknown_format(path, ext);
    }
    return write_file_atomically(path, buf);
}

Expected<void> check_image_path(const std::string& path, bool directory) {
    const std::string ext = lower_extension(path);
    if (ext != ".png" && ext != ".ppm" && ext != ".pfm" && ext != ".exr")
        return unknown_format(path, ext);
    if (!directory)
        return {};
    return check_output_directory(path);
}

Expected<Image> read_image(const std::string& path) {
    auto bytes = read_file(path);
    if (!bytes)
        return bytes.error();
    const std::string_view s(bytes->data(), bytes->size());
    // Header: magic, width, height, max/scale, each separated by one whitespace run.
    std::size_t pos = 0;
    auto token = [&]() {
        while (pos < s.size() && std::isspace(static_cast<unsigned char>(s[pos])))
            ++pos;
        const std::size_t b = pos;
        while (pos < s.size() && !std::isspace(static_cast<unsigned char>(s[pos])))
            ++pos;
        return std::string(s.substr(b, pos - b));
    };
    const std::string magic = token();
    if (magic != "PF" && magic != "P6")
        return Error{path, 0, 0, "not a PFM (PF) or PPM (P6) image"};
    int w = 0, h = 0;
    try {
        w = std::stoi(token());
        h = std::stoi(token());
        (void)std::stod(token());
    } catch (...) {
        return Error{path, 0, 0, "bad image header"};
    }
    ++pos; // the single whitespace byte before the pixels
    const std::size_t px_bytes = magic == "PF" ? 12 : 3;
    if (w <= 0 || h <= 0 || pos > s.size() || (s.size() - pos) / px_bytes / w < std::size_t(h))
        return Error{path, 0, 0, "image is truncated"};
    Image img(w, h);
    for (int row = 0; row < h; ++row)
        for (int x = 0; x < w; ++x) {
            const char* p = s.data() + pos + (std::size_t(row) * w + x) * px_bytes;
            if (magic == "PF") {
                float rgb[3];
                std::memcpy(rgb, p, sizeof rgb);
                img.at(x, h - 1 - row) = {rgb[0], rgb[1], rgb[2]};
            } else {
                Vec3 c;
                for (int k = 0; k < 3; ++k)
                    c[k] = srgb_to_linear(static_cast<std::uint8_t>(p[k]) / 255.0f);
                img.at(x, row) = c;
            }
        }
    return img;
}

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Private: OpenEXR encode/decode through memory streams (so writes can stay atomic).
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/render/image.h>

#include <string>
#include <vector>

namespace tritrace::detail {

/// Float RGB EXR (ZIP-compressed) as bytes; extra single-channel layers are named channels.
Expected<std::vector<char>> encode_exr(const Image& rgb, const std::string& path);
/// The R, G, B channels of an EXR (missing ones read as 0; Y-only images become grey).
Expected<Image> decode_exr(const std::vector<unsigned char>& bytes, const std::string& path);

} // namespace tritrace::detail

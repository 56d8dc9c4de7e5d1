// SPDX-License-Identifier: MIT
// The binary .rays and .hits batch formats (docs/formats.md).
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/ray.h>

#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tritrace {

/// .rays: magic "TTRAYS01", uint64 count, then count records of 8 little-endian float32
/// (org xyz, t_min, dir xyz, t_max). Errors: wrong magic, a count that disagrees with the file
/// size (checked before allocating). Rays are returned as stored, even NaN ones (queries miss).
Expected<std::vector<Ray>> parse_rays(std::string_view bytes, const std::string& path = "<rays>");
/// Files larger than `max_bytes` are refused before they are read.
Expected<std::vector<Ray>> read_rays(const std::string& path,
                                     std::size_t max_bytes = std::size_t(16) << 30);
/// Writes atomically: a failure leaves any existing file untouched.
Expected<void> write_rays(const std::string& path, std::span<const Ray> rays);

/// .hits: magic "TTHITS01", uint64 count, then count records of float32 t, u, v and uint32
/// prim (0xFFFFFFFF with t = +inf, u = v = 0 for a miss).
Expected<std::vector<Hit>> parse_hits(std::string_view bytes, const std::string& path = "<hits>");
Expected<std::vector<Hit>> read_hits(const std::string& path);
Expected<void> write_hits(const std::string& path, std::span<const Hit> hits);

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Whole-file reads and atomic writes: outputs appear complete or not at all.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/core/memory.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace tritrace {

/// Reads a whole file. Errors (missing, unreadable, a directory, larger than `max_bytes`) name
/// the path.
Expected<LargeVector<char>> read_file(const std::string& path,
                                      std::size_t max_bytes = std::size_t(1) << 40);

/// The file name's extension, lower-cased, with its dot ("scene.OBJ" -> ".obj"; "" if none).
/// How every loader and writer picks a format.
std::string lower_extension(const std::string& path);

/// Writes `bytes` to a temporary file beside `path`, flushes it to disk and renames it over
/// `path`. On any failure the temporary is removed and an existing `path` is left untouched.
Expected<void> write_file_atomically(const std::string& path, std::span<const std::uint8_t> bytes);

/// Fails when write_file_atomically could not create `path` at all: its directory is missing or
/// not a directory. For refusing an output before long work; the write can still fail later
/// (permissions, a full disk).
Expected<void> check_output_directory(const std::string& path);

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Mesh loaders: Wavefront OBJ and PLY into a TriangleMesh, with errors naming file and line.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/geometry/mesh.h>

#include <string>
#include <string_view>

namespace tritrace {

/// Limits that keep a hostile file from exhausting memory.
struct LoadLimits {
    std::size_t max_file_bytes = std::size_t(16) << 30; ///< larger files are refused
};

/// Parses Wavefront OBJ text. Reads `v` (x y z, optional w or r g b) and `f` statements;
/// corners may be `a`, `a/b`, `a//c` or `a/b/c` and only `a` is used. Negative indices count
/// back from the last vertex read so far. Polygons are fan-triangulated as (v0, vi, vi+1), and
/// triangle ids follow creation order. Other statements (vt, vn, o, g, s, usemtl, mtllib, l, ...)
/// are skipped. Errors (the first one, with its line): a bad or non-finite number, a missing
/// coordinate, an index of 0 or beyond the vertices read so far, a face with fewer than three
/// corners, binary data (a NUL byte), no triangles at all. No partial mesh is returned.
Expected<TriangleMesh> parse_obj(std::string_view text, const std::string& path = "<obj>");

/// Parses PLY (ascii, binary_little_endian, binary_big_endian; format 1.0). The `vertex`
/// element's x, y, z properties (any scalar type) and the `face` element's `vertex_indices` or
/// `vertex_index` list (any count and index type) are used, other elements and properties are
/// skipped. Faces are fan-triangulated like OBJ polygons. Errors name the line for the header
/// and ascii data, and the byte offset for binary data; counts that cannot fit in the file are
/// rejected before anything is allocated.
Expected<TriangleMesh> parse_ply(std::string_view bytes, const std::string& path = "<ply>");

/// Loads a mesh file, choosing the parser by extension (.obj or .ply, any case).
Expected<TriangleMesh> load_mesh(const std::string& path, const LoadLimits& limits = {});

} // namespace tritrace

// SPDX-License-Identifier: MIT
// Scene-file loaders for rendering: OBJ + MTL, glTF 2.0, PLY with colours, STL and tritrace's
// JSON scene format (docs/scene-format.md), all into a SceneDesc.
#pragma once

#include <tritrace/core/error.h>
#include <tritrace/io/mesh_io.h>
#include <tritrace/io/scene_desc.h>

#include <string>
#include <string_view>
#include <vector>

namespace tritrace {

/// OBJ with its attributes: `vt`, `vn`, `v x y z r g b` colours, `usemtl` and `mtllib` (MTL files
/// relative to the OBJ's folder; a missing one is a warning, a malformed one an error naming
/// the MTL file and line). Geometry errors are those of parse_obj().
Expected<SceneDesc> parse_obj_scene(std::string_view text, const std::string& path,
                                    const LoadLimits& limits = {});

/// Parses MTL text, appending its materials (and the textures they name, relative to the MTL's
/// folder) to `scene`; returns the ids of the materials added. Reads newmtl, Kd, Ks, Ke, Ns, Ni,
/// d, Tr, illum, map_Kd, map_Ke, norm / map_Bump (as a normal map), Pr, Pm; unknown statements
/// are skipped.
Expected<std::vector<std::uint32_t>> parse_mtl(std::string_view text, const std::string& path,
                                               SceneDesc& scene);

/// STL, binary or ASCII (told apart by size and content, not by the "solid" prefix alone).
Expected<SceneDesc> parse_stl(std::string_view bytes, const std::string& path);

/// PLY with per-vertex colours (red/green/blue, 8-bit or float) and normals (nx/ny/nz) where
/// the file has them.
Expected<SceneDesc> parse_ply_scene(std::string_view bytes, const std::string& path);

/// glTF 2.0, .gltf (with external or data: buffers and images) or .glb.
Expected<SceneDesc> load_gltf(const std::string& path, const LoadLimits& limits = {});
/// The same from bytes in memory (`binary`: GLB); external files resolve next to `path`.
Expected<SceneDesc> parse_gltf(std::string_view bytes, const std::string& path, bool binary);

/// A JSON scene file: camera, lights, environment, materials and mesh instances (which may be
/// any of the formats above), see docs/scene-format.md. `settings` receives the file's
/// "render" object as JSON text (empty when absent) for the renderer to apply.
Expected<SceneDesc> load_json_scene(const std::string& path, const LoadLimits& limits,
                                    std::string* settings);
/// The same from JSON text; the objects' files are read relative to `path`'s folder.
Expected<SceneDesc> parse_json_scene(std::string_view text, const std::string& path,
                                     const LoadLimits& limits, std::string* settings);

/// Any of the above, chosen by extension (.obj .ply .stl .gltf .glb .json, any case).
Expected<SceneDesc> load_scene_desc(const std::string& path, const LoadLimits& limits = {},
                                    std::string* settings = nullptr);

/// Material id meaning "the renderer's default material" in a flattened mesh.
inline constexpr std::uint32_t kDefaultMaterial = 0xFFFFFFFFu;

/// Every instance's triangles in one mesh, transformed (positions by the instance transform,
/// normals by its inverse transpose), with a material id per triangle (kDefaultMaterial where
/// none applies) and per-corner attributes wherever any mesh has them (NaN normals mark corners
/// without one). Triangle ids follow instance order, then each mesh's own order.
MeshDesc flatten(const SceneDesc& scene);

} // namespace tritrace

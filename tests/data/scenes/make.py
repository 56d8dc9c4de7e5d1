#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Writes the small scene files the loader tests read (run from this folder; the outputs are
committed, so this only needs re-running when a test's expectations change)."""
import base64
import json
import struct
import zlib


def png(path, w, h, rgba):
    raw = b"".join(b"\0" + bytes(rgba[y * w * 4:(y + 1) * w * 4]) for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    open(path, "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# 2x2 texture: red, green / blue, white (top row first)
png("checker.png", 2, 2, [255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 128])

open("materials.mtl", "w").write("""# test materials
newmtl matte
Kd 0.5 0.25 0.125
newmtl shiny
Kd 0.2 0.2 0.2
Ks 0.5 0.5 0.5
Ns 100
illum 2
newmtl glass
Kd 0.9 0.9 0.9
Ni 1.33
Tf 0.9 1 0.9
illum 7
newmtl lamp
Kd 0 0 0
Ke 4 3 2
newmtl mirror
Ks 0.9 0.8 0.7
illum 5
newmtl textured
Kd 1 1 1
map_Kd -bm 1 checker.png
newmtl missing_texture
Kd 0.3 0.3 0.3
map_Kd no_such_file.png
newmtl cutout
Kd 1 1 1
d 0.25
""")

open("quads.obj", "w").write("""# a quad per material, with uvs and normals
mtllib materials.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
f 1 2 3
usemtl matte
f 1/1/1 2/2/1 3/3/1 4/4/1
usemtl shiny
f 1//1 2//1 3//1
usemtl glass
f 1 2 3
usemtl lamp
f 1 2 3
usemtl mirror
f 1 2 3
usemtl textured
f 1/1 2/2 3/3
usemtl missing_texture
f 1 2 3
usemtl cutout
f 1 2 3
usemtl undefined_here
f 1 2 3
""")

tri = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
tri2 = [(1, 0, 0), (1, 1, 0), (0, 1, 0)]
open("two.stl", "w").write("solid two\n" + "".join(
    "facet normal 0 0 1\n outer loop\n" + "".join(f"  vertex {x} {y} {z}\n" for x, y, z in t) + " endloop\nendfacet\n"
    for t in (tri, tri2)) + "endsolid two\n")
with open("two_binary.stl", "wb") as f:
    f.write(b"solid but actually binary".ljust(80, b" ") + struct.pack("<I", 2))
    for t in (tri, tri2):
        f.write(struct.pack("<3f", 0, 0, 1) + b"".join(struct.pack("<3f", *v) for v in t) + b"\0\0")

open("colored.ply", "w").write("""ply
format ascii 1.0
element vertex 3
property float x
property float y
property float z
property float nx
property float ny
property float nz
property uchar red
property uchar green
property uchar blue
element face 1
property list uchar int vertex_indices
end_header
0 0 0 0 0 1 255 0 0
1 0 0 0 0 1 0 255 0
0 1 0 0 0 1 0 0 255
3 0 1 2
""")

# glTF: one triangle mesh used by two nodes (one translated, one under a scaled parent),
# a camera, a point light, a material with a base colour factor and emission strength.
pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
nrm = struct.pack("<9f", 0, 0, 1, 0, 0, 1, 0, 0, 1)
uv = struct.pack("<6f", 0, 0, 1, 0, 0, 1)
idx = struct.pack("<3H", 0, 1, 2) + b"\0\0"
blob = pos + nrm + uv + idx
gltf = {
    "asset": {"version": "2.0"},
    "scene": 0,
    "scenes": [{"nodes": [0, 1, 3, 4]}],
    "nodes": [
        {"mesh": 0, "translation": [10, 0, 0]},
        {"scale": [2, 2, 2], "children": [2]},
        {"mesh": 0},
        {"camera": 0, "translation": [0, 0, 5]},
        {"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0, 3, 0]},
    ],
    "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                                                "indices": 3, "material": 0}]}],
    "materials": [{"name": "orange", "pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0, 1],
                                                               "metallicFactor": 0.25, "roughnessFactor": 0.75},
                   "emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 3}}}],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}],
    "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_emissive_strength"],
    "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 1, 1], "intensity": 683}]}},
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"},
    ],
    "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": 36},
        {"buffer": 0, "byteOffset": 36, "byteLength": 36},
        {"buffer": 0, "byteOffset": 72, "byteLength": 24},
        {"buffer": 0, "byteOffset": 96, "byteLength": 6},
    ],
    "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
}
open("triangle.gltf", "w").write(json.dumps(gltf, indent=1))
# The same as .glb: the buffer in the BIN chunk.
g2 = json.loads(json.dumps(gltf))
g2["buffers"] = [{"byteLength": len(blob)}]
js = json.dumps(g2).encode()
js += b" " * (-len(js) % 4)
binc = blob + b"\0" * (-len(blob) % 4)
body = struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(binc), b"BIN\0") + binc
open("triangle.glb", "wb").write(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)

# The triangle again with an embedded PNG base-colour texture (a bufferView image) and a sampler.
g3 = json.loads(json.dumps(gltf))
tex = open("checker.png", "rb").read()
blob3 = blob + tex + b"\0" * (-len(tex) % 4)
g3["buffers"] = [{"byteLength": len(blob3), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob3).decode()}]
g3["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(tex)})
g3["images"] = [{"bufferView": 4, "mimeType": "image/png"}]
g3["samplers"] = [{"wrapS": 33071, "wrapT": 33071}]
g3["textures"] = [{"source": 0, "sampler": 0}]
g3["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
open("textured.gltf", "w").write(json.dumps(g3, indent=1))

# A triangle strip with quantized (unsigned short) positions and a sparse accessor moving
# vertex 3 to (2, 2, 0): the KHR_mesh_quantization / sparse paths real exporters use.
qpos = struct.pack("<12H", 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0)
sp_idx = struct.pack("<H", 3) + b"\0\0"
sp_val = struct.pack("<3H", 2, 2, 0) + b"\0\0"
blob4 = qpos + sp_idx + sp_val
strip = {
    "asset": {"version": "2.0"},
    "extensionsUsed": ["KHR_mesh_quantization"], "extensionsRequired": ["KHR_mesh_quantization"],
    "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
    "meshes": [{"name": "strip", "primitives": [{"attributes": {"POSITION": 0}, "mode": 5}]}],
    "accessors": [{"bufferView": 0, "componentType": 5123, "count": 4, "type": "VEC3",
                   "min": [0, 0, 0], "max": [2, 2, 0],
                   "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5123},
                              "values": {"bufferView": 2}}}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 24},
                    {"buffer": 0, "byteOffset": 24, "byteLength": 2},
                    {"buffer": 0, "byteOffset": 28, "byteLength": 6}],
    "buffers": [{"byteLength": len(blob4), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob4).decode()}],
}
open("strip_sparse.gltf", "w").write(json.dumps(strip, indent=1))

json.dump({
    "camera": {"eye": [0, 1, 6], "target": [0, 0.5, 0], "fov": 35},
    "environment": {"color": [0.1, 0.2, 0.3], "strength": 2},
    "lights": [{"type": "spot", "position": [0, 4, 0], "direction": [0, -1, 0], "intensity": 20,
                "inner_cone": 20, "outer_cone": 30}],
    "materials": {"red": {"base_color": [0.8, 0.1, 0.1], "roughness": 0.3}},
    "objects": [
        {"file": "two.stl", "material": "red", "translate": [0, 0, 1], "scale": 2},
        {"file": "quads.obj", "rotate": [0, 1, 0, 90]},
        {"file": "triangle.gltf", "material": {"base_color": [0, 0, 1], "emission": [1, 1, 1], "emission_strength": 2}},
    ],
    "render": {"width": 64, "height": 48, "spp": 4, "integrator": "preview", "tonemap": "filmic"},
}, open("scene.json", "w"), indent=1)

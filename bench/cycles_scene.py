# SPDX-License-Identifier: MIT
"""Blender-side half of bench/compare_cycles.py: imports an OBJ scene into an empty Blender,
matches tritrace's camera, materials and settings, renders with Cycles on the CPU and prints
the render time. Run by compare_cycles.py as
    blender -b --factory-startup --python bench/cycles_scene.py -- OBJ OUT.png W H SPP DEPTH THREADS EYE TARGET FOV
"""
import json
import math
import sys
import time

import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:]
obj, out, w, h, spp, depth, threads = argv[0], argv[1], *map(int, argv[2:7])
eye, target, fov = Vector(json.loads(argv[7])), Vector(json.loads(argv[8])), float(argv[9])

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=obj, forward_axis="NEGATIVE_Z", up_axis="Y")
scene = bpy.context.scene

# Materials as tritrace reads the MTL: Kd -> diffuse colour, Ke -> emission (radiance).
for mat in bpy.data.materials:
    nodes = mat.node_tree.nodes
    bsdf = nodes.get("Principled BSDF")
    if bsdf is None:
        continue
    emit = bsdf.inputs["Emission"].default_value
    strength = bsdf.inputs["Emission Strength"].default_value
    for node in list(nodes):
        if node.type != "OUTPUT_MATERIAL":
            nodes.remove(node)
    output = nodes[0]
    if max(emit[:3]) * strength > 0:
        e = nodes.new("ShaderNodeEmission")
        e.inputs["Color"].default_value = (*emit[:3], 1)
        e.inputs["Strength"].default_value = strength
        mat.node_tree.links.new(e.outputs[0], output.inputs[0])
    else:
        d = nodes.new("ShaderNodeBsdfDiffuse")
        d.inputs["Color"].default_value = mat.diffuse_color
        mat.node_tree.links.new(d.outputs[0], output.inputs[0])

# The camera: same eye, target and vertical field of view. Blender is Z-up; the importer
# turned the OBJ's Y-up into Z-up, so convert the points the same way.
def to_blender(v):
    return Vector((v.x, -v.z, v.y))
cam_data = bpy.data.cameras.new("cam")
cam_data.sensor_fit = "VERTICAL"
cam_data.angle_y = math.radians(fov)
cam = bpy.data.objects.new("cam", cam_data)
scene.collection.objects.link(cam)
cam.location = to_blender(eye)
cam.rotation_euler = (to_blender(target) - to_blender(eye)).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam

scene.world = bpy.data.worlds.new("black")
scene.world.color = (0, 0, 0)
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = spp
scene.cycles.use_adaptive_sampling = False
scene.cycles.use_denoising = False
scene.cycles.max_bounces = depth
scene.cycles.diffuse_bounces = depth
scene.cycles.glossy_bounces = depth
scene.cycles.transmission_bounces = depth
scene.cycles.caustics_reflective = True
scene.cycles.caustics_refractive = True
scene.cycles.filter_width = 1.5
scene.render.threads_mode = "FIXED"
scene.render.threads = threads
scene.render.resolution_x, scene.render.resolution_y = w, h
scene.render.resolution_percentage = 100
scene.render.image_settings.file_format = "PNG"
scene.render.filepath = out
scene.view_settings.view_transform = "Standard"
t0 = time.perf_counter()
bpy.ops.render.render(write_still=True)
print("CYCLES_RENDER_SECONDS", time.perf_counter() - t0)

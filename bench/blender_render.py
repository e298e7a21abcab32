"""Render a volskel .glb in Blender, posed by hand or at a frame of its clip (Cycles, CPU):

    blender -b -P bench/blender_render.py -- RIG.glb OUT.png pose            # elbows, a knee, the head turned
    blender -b -P bench/blender_render.py -- ANIMATED.glb OUT.png frame 30 0  # a clip's frame, camera in front

The pose turns the profile's LeftLowerArm 80° and RightLowerArm 60° (the elbows), RightUpperArm
-50°, LeftLowerLeg -60° (the knee) and Head 35° about the bones' own axes; the mesh is Blender's
own deformation of the imported skin (docs/motion.md, "Checked in the clients").
"""
import math
import sys

import bpy
import numpy as np
from mathutils import Vector

np.bool = bool  # Blender 3.4's glTF importer on numpy >= 1.24
argv = sys.argv[sys.argv.index("--") + 1:]
src, out, mode = argv[0], argv[1], argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
scene = bpy.context.scene
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
mesh = next(o for o in bpy.data.objects if o.type == "MESH")
if mode == "pose":
    if arm.animation_data:
        arm.animation_data.action = None
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    turns = {"LeftLowerArm": ("X", 80), "RightUpperArm": ("X", -50), "LeftLowerLeg": ("X", -60), "Head": ("Y", 35),
             "RightLowerArm": ("Z", 60)}
    for name, (axis, deg) in turns.items():
        pb = arm.pose.bones.get(name)
        if pb is None:
            print("no bone", name)
            continue
        pb.rotation_mode = "XYZ"
        pb.rotation_euler["XYZ".index(axis)] = math.radians(deg)
    bpy.ops.object.mode_set(mode="OBJECT")
else:
    scene.frame_set(int(argv[3]))
bpy.context.view_layer.update()
dg = bpy.context.evaluated_depsgraph_get()
ev = mesh.evaluated_get(dg)
pts = [ev.matrix_world @ v.co for v in ev.to_mesh().vertices]
lo = Vector([min(p[i] for p in pts) for i in range(3)]); hi = Vector([max(p[i] for p in pts) for i in range(3)])
c, size = (lo + hi) / 2, max(hi - lo)
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam")); scene.collection.objects.link(cam); scene.camera = cam
# glTF +y up becomes Blender +z up; the character faces -y in Blender (glTF +z front)
cam.location = c + Vector((float(argv[4]) if len(argv) > 4 else 0.9 * size, -2.2 * size, 0.35 * size))
cam.rotation_euler = (c - cam.location).to_track_quat("-Z", "Y").to_euler()
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN")); sun.data.energy = 3.0
sun.rotation_euler = (math.radians(50), 0, math.radians(30)); scene.collection.objects.link(sun)
world = bpy.data.worlds.new("w"); scene.world = world; world.color = (0.8, 0.8, 0.85)
arm.show_in_front = True; arm.data.display_type = "STICK"
scene.render.engine = "CYCLES"; scene.cycles.samples = 24; scene.cycles.device = "CPU"; scene.cycles.use_denoising = False; scene.cycles.samples = 32
scene.render.resolution_x, scene.render.resolution_y = 420, 520
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
print("rendered", out)

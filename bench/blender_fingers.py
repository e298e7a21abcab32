"""Bend every finger joint of a volskel .glb in Blender and measure what moves (Blender's own
deformation of the imported skin): per finger joint, how far the vertices it should move go,
and whether anything outside that hand moves.

    volskel predict human.obj -o human.glb --detail --granularity 0.011
    blender -b -P bench/blender_fingers.py -- human.glb [fist.png]

Each of the profile's finger joints (LeftIndexProximal ... RightLittleDistal, the thumb's three)
is turned 45° about its bone's own X axis alone; printed: the largest vertex displacement (% of
the character's height) and the share of the mesh's vertices that move more than 0.1% (and 1%) of height,
and, as a leak check, the largest displacement of a vertex on the other side of the body. With a
PNG path, the left hand is rendered close up (Cycles, CPU) at rest (``*_rest.png``) and with
every finger joint curled 50°.
"""
import math
import sys

import bpy
import numpy as np
from mathutils import Vector

np.bool = bool  # Blender 3.4's glTF importer on numpy >= 1.24
argv = sys.argv[sys.argv.index("--") + 1:]
src = argv[0]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
scene = bpy.context.scene
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
mesh = next(o for o in bpy.data.objects if o.type == "MESH")
if arm.animation_data:
    arm.animation_data.action = None
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode="POSE")


def positions() -> np.ndarray:
    bpy.context.view_layer.update()
    ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
    m = ev.to_mesh()
    out = np.array([tuple(ev.matrix_world @ v.co) for v in m.vertices])
    ev.to_mesh_clear()
    return out


rest = positions()
height = float(np.ptp(rest[:, 2]))  # glTF +y up is Blender +z
x_mid = float(np.median(rest[:, 0]))
fingers = [b for b in arm.pose.bones if any(f in b.name for f in ("Thumb", "Index", "Middle", "Ring", "Little"))
           and not b.name.endswith("_end")]
print(f"{len(fingers)} finger joints; height {height:.3f}")
dead = 0
for pb in fingers:
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (math.radians(45), 0, 0)
    moved = np.linalg.norm(positions() - rest, axis=1) / height * 100
    pb.rotation_euler = (0, 0, 0)
    # glTF's +x, the character's left, stays Blender's +x (the character faces -y): the other
    # side's vertices must not move
    left = pb.name.startswith("Left")
    other = rest[:, 0] < x_mid if left else rest[:, 0] > x_mid
    dead += moved.max() < 0.1
    print(f"{pb.name:24s} max {moved.max():5.2f}%  moved {np.mean(moved > 0.1) * 100:5.2f}% of vertices "
          f"({np.mean(moved > 1) * 100:5.2f}% by > 1%)  "
          f"other side max {moved[other].max():5.2f}%")
print(f"dead finger joints: {dead} of {len(fingers)}")
if len(argv) > 1:  # the left hand close up, at rest (OUT_rest.png) and every finger curled (OUT)
    bpy.ops.object.mode_set(mode="OBJECT")
    hand = arm.matrix_world @ arm.pose.bones["LeftHand"].head
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam")); scene.collection.objects.link(cam); scene.camera = cam
    cam.location = hand + Vector((0.2 * height, -0.16 * height, 0.0))  # outside the left hand, in front
    cam.rotation_euler = (hand + Vector((0, 0, -0.04 * height)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN")); sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(50), 0, math.radians(30)); scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("w"); scene.world = world; world.color = (0.8, 0.8, 0.85)
    scene.render.engine = "CYCLES"; scene.cycles.device = "CPU"; scene.cycles.use_denoising = False; scene.cycles.samples = 32
    scene.render.resolution_x, scene.render.resolution_y = 360, 420
    for curl, path in ((0, argv[1].replace(".png", "_rest.png")), (50, argv[1])):
        for pb in fingers:
            pb.rotation_mode = "XYZ"
            pb.rotation_euler = (math.radians(curl), 0, 0)
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        print("rendered", path)

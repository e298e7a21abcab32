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
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, str(Path(__file__).resolve().parent))
from blender_rig import add_camera, import_rig, render, script_args, world_positions  # noqa: E402

argv = script_args()
scene, arm, mesh = import_rig(argv[0], posing=True)
rest = world_positions(mesh)
height = float(np.ptp(rest[:, 2]))  # glTF +y up is Blender +z
x_mid = float(np.median(rest[:, 0]))
fingers = [b for b in arm.pose.bones if any(f in b.name for f in ("Thumb", "Index", "Middle", "Ring", "Little"))
           and not b.name.endswith("_end")]
print(f"{len(fingers)} finger joints; height {height:.3f}")
dead = 0
for pb in fingers:
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (math.radians(45), 0, 0)
    moved = np.linalg.norm(world_positions(mesh) - rest, axis=1) / height * 100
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
    # outside the left hand, in front
    add_camera(scene, hand + Vector((0.2 * height, -0.16 * height, 0.0)), hand + Vector((0, 0, -0.04 * height)))
    for curl, path in ((0, argv[1].replace(".png", "_rest.png")), (50, argv[1])):
        for pb in fingers:
            pb.rotation_mode = "XYZ"
            pb.rotation_euler = (math.radians(curl), 0, 0)
        render(scene, path, (360, 420))

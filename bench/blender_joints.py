"""Turn every joint of a volskel .glb alone in Blender and list the dead ones (Blender's own
deformation of the imported skin), then optionally render a pose:

    blender -b -P bench/blender_joints.py -- RIG.glb
    blender -b -P bench/blender_joints.py -- RIG.glb OUT.png l_leg_front_2:X:-40 tail_1:Y:40 ...

Each joint that is not an end marker (``*_end``) is turned 30° about its bone's own X axis, and
again about Z; printed per joint: the largest vertex displacement (% of the mesh's longest side)
and the share of the vertices that move more than 1% of it. A joint is dead when no vertex moves
more than 0.1% either way: rotating it in an animation moves nothing. With a PNG path, the rig is
rendered (Cycles, CPU) with the given turns (NAME:AXIS:DEGREES, about the bone's own axes).
"""
import math
import sys
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, str(Path(__file__).resolve().parent))
from blender_rig import add_camera, import_rig, render, script_args, turn_bones, world_positions  # noqa: E402

argv = script_args()
scene, arm, mesh = import_rig(argv[0], posing=True)


rest = world_positions(mesh)
size = float(np.ptp(rest, axis=0).max())
joints = [b for b in arm.pose.bones if not b.name.endswith("_end")]
dead = []
for pb in joints:
    pb.rotation_mode = "XYZ"
    moved = np.zeros(len(rest))
    for axis in (0, 2):
        turn = [0.0, 0.0, 0.0]
        turn[axis] = math.radians(30)
        pb.rotation_euler = turn
        moved = np.maximum(moved, np.linalg.norm(world_positions(mesh) - rest, axis=1) / size * 100)
    pb.rotation_euler = (0, 0, 0)
    if moved.max() < 0.1:
        dead.append(pb.name)
    print(f"{pb.name:28s} max {moved.max():6.2f}%  moved > 1%: {np.mean(moved > 1) * 100:6.2f}% of vertices")
print(f"dead joints: {len(dead)} of {len(joints)} {dead}")
if len(argv) > 1:
    turn_bones(arm, {name: (axis, float(deg)) for name, axis, deg in (spec.split(":") for spec in argv[2:])})
    bpy.ops.object.mode_set(mode="OBJECT")
    pts = world_positions(mesh)
    lo, hi = Vector(pts.min(axis=0)), Vector(pts.max(axis=0))
    c, extent = (lo + hi) / 2, max(hi - lo)
    # glTF +y up is Blender +z up, the character faces -y: a three-quarter view from its left front
    add_camera(scene, c + Vector((1.4 * extent, -1.9 * extent, 0.6 * extent)), c)
    arm.show_in_front = True
    arm.data.display_type = "STICK"
    render(scene, argv[1], (520, 420))

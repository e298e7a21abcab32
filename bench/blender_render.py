"""Render a volskel .glb in Blender, posed by hand or at a frame of its clip (Cycles, CPU):

    blender -b -P bench/blender_render.py -- RIG.glb OUT.png pose            # elbows, a knee, the head turned
    blender -b -P bench/blender_render.py -- RIG.glb OUT.png pose forearm.L:X:50,forearm.R:Z:50  # bones by name
    blender -b -P bench/blender_render.py -- ANIMATED.glb OUT.png frame 30 0  # a clip's frame, camera in front

The pose turns the profile's LeftLowerArm 80° and RightLowerArm 60° (the elbows), RightUpperArm
-50°, LeftLowerLeg -60° (the knee) and Head 35° about the bones' own axes (or the turns given as
BONE:AXIS:DEGREES, for a rig with other names); the mesh is Blender's
own deformation of the imported skin (docs/motion.md, "Checked in the clients").
"""
import sys
from pathlib import Path

import bpy
from mathutils import Vector

sys.path.insert(0, str(Path(__file__).resolve().parent))
from blender_rig import add_camera, import_rig, render, script_args, turn_bones, world_positions  # noqa: E402

argv = script_args()
src, out, mode = argv[0], argv[1], argv[2]
scene, arm, mesh = import_rig(src, posing=mode == "pose")
if mode == "pose":
    turns = {"LeftLowerArm": ("X", 80), "RightUpperArm": ("X", -50), "LeftLowerLeg": ("X", -60), "Head": ("Y", 35),
             "RightLowerArm": ("Z", 60)}
    if len(argv) > 3:
        turns = {bone: (axis, float(deg)) for bone, axis, deg in (t.rsplit(":", 2) for t in argv[3].split(","))}
    turn_bones(arm, turns)
    bpy.ops.object.mode_set(mode="OBJECT")
else:
    scene.frame_set(int(argv[3]))
pts = world_positions(mesh)
lo, hi = Vector(pts.min(axis=0)), Vector(pts.max(axis=0))
c, size = (lo + hi) / 2, max(hi - lo)
# glTF +y up becomes Blender +z up; the character faces -y in Blender (glTF +z front)
add_camera(scene, c + Vector((float(argv[4]) if mode == "frame" and len(argv) > 4 else 0.9 * size, -2.2 * size, 0.35 * size)), c)
arm.show_in_front = True
arm.data.display_type = "STICK"
render(scene, out, (420, 520))

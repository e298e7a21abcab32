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

import bpy
import numpy as np
from mathutils import Vector

np.bool = bool  # Blender 3.4's glTF importer on numpy >= 1.24
argv = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=argv[0])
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
    out = np.empty(len(m.vertices) * 3)
    m.vertices.foreach_get("co", out)
    ev.to_mesh_clear()
    return out.reshape(-1, 3)  # object space: the displacements are what matter


rest = positions()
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
        moved = np.maximum(moved, np.linalg.norm(positions() - rest, axis=1) / size * 100)
    pb.rotation_euler = (0, 0, 0)
    if moved.max() < 0.1:
        dead.append(pb.name)
    print(f"{pb.name:28s} max {moved.max():6.2f}%  moved > 1%: {np.mean(moved > 1) * 100:6.2f}% of vertices")
print(f"dead joints: {len(dead)} of {len(joints)} {dead}")
if len(argv) > 1:
    for spec in argv[2:]:
        name, axis, deg = spec.split(":")
        pb = arm.pose.bones.get(name)
        if pb is None:
            print("no bone", name)
            continue
        pb.rotation_mode = "XYZ"
        pb.rotation_euler["XYZ".index(axis)] = math.radians(float(deg))
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.update()
    ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
    pts = [ev.matrix_world @ v.co for v in ev.to_mesh().vertices]
    lo = Vector([min(p[i] for p in pts) for i in range(3)])
    hi = Vector([max(p[i] for p in pts) for i in range(3)])
    c, extent = (lo + hi) / 2, max(hi - lo)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam")); scene.collection.objects.link(cam); scene.camera = cam
    # glTF +y up is Blender +z up, the character faces -y: a three-quarter view from its left front
    cam.location = c + Vector((1.4 * extent, -1.9 * extent, 0.6 * extent))
    cam.rotation_euler = (c - cam.location).to_track_quat("-Z", "Y").to_euler()
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN")); sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(50), 0, math.radians(30)); scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("w"); scene.world = world; world.color = (0.8, 0.8, 0.85)
    arm.show_in_front = True; arm.data.display_type = "STICK"
    scene.render.engine = "CYCLES"; scene.cycles.device = "CPU"; scene.cycles.use_denoising = False
    scene.cycles.samples = 32
    scene.render.resolution_x, scene.render.resolution_y = 520, 420
    scene.render.filepath = argv[1]
    bpy.ops.render.render(write_still=True)
    print("rendered", argv[1])

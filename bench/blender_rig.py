"""What the bench/blender_*.py scripts share, inside Blender's own Python: the script's arguments,
a volskel .glb imported into an empty scene, its deformed vertices, and a lit Cycles render.
Each script puts this folder on ``sys.path`` to import it (Blender runs ``-P`` scripts by path)."""
import math
import sys

import bpy
import numpy as np

np.bool = bool  # Blender 3.4's glTF importer on numpy >= 1.24


def script_args() -> list[str]:
    """The arguments after ``--`` on Blender's command line."""
    return sys.argv[sys.argv.index("--") + 1:]


def import_rig(path: str, posing: bool = False):
    """(scene, armature object, mesh object) of the .glb at ``path``, imported into an empty
    scene. ``posing``: its clip taken off and the armature in pose mode, for turning bones."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    mesh = next(o for o in bpy.data.objects if o.type == "MESH")
    if posing:
        if arm.animation_data:
            arm.animation_data.action = None
        bpy.context.view_layer.objects.active = arm
        bpy.ops.object.mode_set(mode="POSE")
    return bpy.context.scene, arm, mesh


def world_positions(mesh) -> np.ndarray:
    """(V,3) the mesh's vertices as Blender deforms them now, in world space."""
    bpy.context.view_layer.update()
    ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
    m = ev.to_mesh()
    co = np.empty(len(m.vertices) * 3)
    m.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    M = np.array(ev.matrix_world)
    return co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]


def render(scene, path: str, resolution: tuple[int, int], samples: int = 32) -> None:
    """Render the scene's camera to ``path`` (PNG) in Cycles on the CPU, under a sun and a light
    grey sky (set up on the first render of the scene, kept for the next)."""
    if scene.world is None:
        sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
        sun.data.energy = 3.0
        sun.rotation_euler = (math.radians(50), 0, math.radians(30))
        scene.collection.objects.link(sun)
        scene.world = bpy.data.worlds.new("w")
        scene.world.color = (0.8, 0.8, 0.85)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.use_denoising = False
    scene.cycles.samples = samples
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    print("rendered", path)


def add_camera(scene, location, target):
    """A camera at ``location`` looking at ``target`` (mathutils Vectors), the scene's camera."""
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = location
    cam.rotation_euler = (target - location).to_track_quat("-Z", "Y").to_euler()
    return cam


def turn_bones(arm, turns: dict) -> None:
    """Turn each bone named in ``turns`` ({name: (axis "X"/"Y"/"Z", degrees)}) about its own axis;
    a name the rig lacks is reported, not an error."""
    for name, (axis, deg) in turns.items():
        pb = arm.pose.bones.get(name)
        if pb is None:
            print("no bone", name)
            continue
        pb.rotation_mode = "XYZ"
        pb.rotation_euler["XYZ".index(axis)] = math.radians(deg)

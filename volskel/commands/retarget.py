"""``volskel retarget RIG MOTION -o OUT.glb``: a humanoid rig playing a motion (a BVH file or
volskel's own walk), and ``volskel motion walk -o walk.bvh``: that walk as a file."""

from __future__ import annotations

from pathlib import Path


def rigged(path: str, args, timer):
    """(vertices, faces, skinned skeleton) of a rig file, or of a mesh rigged here first."""
    from ..errors import NoSkinError
    from ..io.mesh import ASSIMP_FORMATS, load_mesh
    from ..io.rigs import read_skinned

    if Path(path).suffix.lower() in (".glb", ".gltf") + ASSIMP_FORMATS:
        try:
            with timer("load"):
                vertices, faces, skel = read_skinned(path)
            if skel.weights is not None:
                return vertices, faces, skel
        except NoSkinError:
            pass
    from ..model.runtime import Predictor
    from ..pipeline import predict_skeleton, settings_for
    from ..skin import skin_mesh

    with timer("load"):
        mesh = load_mesh(path, max_faces=args.max_faces)
    with timer("model"):
        predictor = Predictor(args.weights)
    pred = predict_skeleton(mesh, predictor, args.granularity, settings_for(predictor), args.up, args.front, timer)
    with timer("skinning"):
        skel = skin_mesh(mesh, pred.skeleton, pred.features)
    return mesh.vertices, mesh.faces, skel


def cmd_retarget(args) -> int:
    from ..errors import InputError
    from ..io.rigs import write_rig
    from ..motion import load_motion
    from ..motion.retarget import character_axes, humanoid_joints, retarget
    from ..util import Timer, check_targets, shown

    if Path(args.output).suffix.lower() not in (".glb", ".bvh"):
        raise InputError(f"retarget writes a .glb (the rig with its clip) or a .bvh, not {shown(args.output)}")
    check_targets([args.output], inputs=[args.rig] + ([args.motion] if Path(args.motion).exists() else []))
    timer = Timer()
    with timer("motion"):
        motion = load_motion(args.motion)
    vertices, faces, skel = rigged(args.rig, args, timer)
    with timer("retarget"):
        animation = retarget(skel, motion)
    with timer("write"):
        write_rig(args.output, skel, vertices, faces, name=Path(args.rig).stem,
                  character=character_axes(skel.positions, humanoid_joints(skel)), animation=animation)
    print(f"{Path(args.rig).name}: {len(animation)} frames of {shown(args.motion)} on {len(skel)} joints -> "
          f"{args.output}")
    if args.verbose:
        timer.report()
    return 0


def cmd_motion(args) -> int:
    from ..errors import InputError
    from ..io.bvh import write_bvh_motion
    from ..motion.walk import walk
    from ..util import check_targets, shown

    if Path(args.output).suffix.lower() != ".bvh":
        raise InputError(f"a motion is written as .bvh, not {shown(args.output)}")
    check_targets([args.output])
    motion = walk(seconds=args.seconds, speed=args.speed)
    write_bvh_motion(motion, args.output)
    print(f"walk: {len(motion.motion)} frames at {1 / motion.frame_time:g} fps -> {args.output}")
    return 0


def register(sub, common) -> None:
    from ..defaults import DEFAULT_GRANULARITY
    from ..util import number_in
    from .features import add_mesh_options

    p = sub.add_parser("retarget", parents=[common], help="make a humanoid rig play a motion (BVH or the built-in walk)",
                       description="Retarget a motion onto a humanoid rig by its joints' names (volskel's, Mixamo's, "
                                   "CMU's and common BVH names), compensating the rest-pose difference bone by bone "
                                   "and scaling the root motion by leg length; write a .glb with the clip (Blender, "
                                   "Godot, three.js play it) or a .bvh of the rig's skeleton.")
    p.add_argument("rig", help="a skinned .glb/.gltf/.fbx rig, or a mesh to rig first")
    p.add_argument("motion", help="a .bvh file, or 'walk' (volskel's own procedural walk)")
    p.add_argument("-o", "--output", required=True, help=".glb (the rig with the clip) or .bvh")
    p.add_argument("--granularity", type=number_in(0.0, 1.0, lo_open=False), default=DEFAULT_GRANULARITY,
                   help="when RIG is a mesh: the skeleton detail (see volskel predict)")
    p.add_argument("--weights", help="when RIG is a mesh: the model (default: the shipped one)")
    add_mesh_options(p)
    p.set_defaults(func=cmd_retarget)

    m = sub.add_parser("motion", parents=[common], help="write volskel's procedural walk as a BVH file",
                       description="Write volskel's own procedural walk (a 1.7 m humanoid in T-pose with Mixamo-style "
                                   "names, feet planted during each stance) as BVH.")
    m.add_argument("name", choices=["walk"])
    m.add_argument("-o", "--output", required=True, help="the .bvh to write")
    m.add_argument("--seconds", type=number_in(0.1, 600.0), default=2.0, help="length in seconds (default 2)")
    m.add_argument("--speed", type=number_in(10.0, 200.0), default=80.0, help="walking speed in cm/s (default 80)")
    m.set_defaults(func=cmd_motion)

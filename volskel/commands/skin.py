"""``volskel skin MESH RIG -o OUT.glb``: geodesic skin weights for a given skeleton."""

from __future__ import annotations

from pathlib import Path


#: Peak memory of the geodesic binding per voxel of its grid, per joint that moves vertices
#: (measured: 89 MB at 32³ and 128 MB at 96³ for one bone), with room to spare.
SKIN_BYTES_PER_VOXEL = 64


def cmd_skin(args) -> int:
    from ..errors import InputError
    from ..io.gltf import write_glb
    from ..io.mesh import load_mesh
    from ..io.rigs import read_skeleton, write_rig
    from ..skin import SkinSettings, skin_mesh
    from ..util import Timer, check_grid_fits, check_targets, shown

    if Path(args.output).suffix.lower() not in (".glb", ".txt"):
        raise InputError(f"skin writes a .glb (skinned) or a .txt (RigNet with skin lines), not {shown(args.output)}")
    check_targets([args.output], inputs=[args.mesh, args.rig])
    check_grid_fits(args.grid, SKIN_BYTES_PER_VOXEL)
    timer = Timer()
    with timer("load"):
        mesh = load_mesh(args.mesh, max_faces=args.max_faces)
        skel = read_skeleton(args.rig)  # in the mesh's own frame
    with timer("skinning"):
        skinned = skin_mesh(mesh, skel, settings=SkinSettings(grid=args.grid, falloff=args.falloff))
    with timer("write"):
        if args.output.lower().endswith(".glb"):
            write_glb(args.output, mesh.vertices, mesh.faces, skinned)
        else:
            write_rig(args.output, skinned, mesh.vertices, mesh.faces)
    print(f"skinned {len(mesh.vertices)} vertices to {len(skinned)} joints -> {args.output}")
    if args.verbose:
        timer.report()
    return 0


def register(sub, common) -> None:
    from ..util import int_in, number_in
    from .features import add_mesh_options

    p = sub.add_parser("skin", parents=[common], help="skin a mesh to a given skeleton (geodesic voxel binding)",
                       description="Compute skin weights for a skeleton (RigNet .txt, .bvh or .glb, in the mesh's "
                                   "frame, e.g. edited by hand) and write a skinned .glb (or .txt with skin lines).")
    p.add_argument("mesh")
    p.add_argument("rig")
    p.add_argument("-o", "--output", required=True, help=".glb (skinned) or .txt (RigNet with skin lines)")
    p.add_argument("--grid", type=int_in(16, 1024), default=56,
                   help="voxels per side of the binding grid, 16..1024 (default 56)")
    p.add_argument("--falloff", type=number_in(0.0, 32.0), default=6.0,
                   help="weight = (distance / the nearest joint's)^-falloff, in (0, 32]: higher is sharper (default 6)")
    add_mesh_options(p, frame=False)
    p.set_defaults(func=cmd_skin)

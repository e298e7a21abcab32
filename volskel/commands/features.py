"""``volskel features MESH -o OUT.npz``: the 5-channel volumetric representation."""

from __future__ import annotations

import argparse
from pathlib import Path


def grid_size(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None
    if n < 16 or n % 8:
        raise argparse.ArgumentTypeError(f"must be a multiple of 8, at least 16, got {value}")
    return n


def add_mesh_options(p, frame: bool = True) -> None:
    """--max-faces and (with ``frame``) --up and --front, shared by the commands that read a mesh."""
    from ..defaults import AXES, DEFAULT_MAX_FACES

    if frame:
        p.add_argument("--up", default="+y", choices=list(AXES), help="the input's up axis (default +y)")
        p.add_argument("--front", default="+z", choices=list(AXES), help="the axis the character faces (default +z)")
    p.add_argument("--max-faces", type=int, default=DEFAULT_MAX_FACES, metavar="N",
                   help=f"refuse meshes with more faces (default {DEFAULT_MAX_FACES:,})")


#: Peak memory of compute_features per voxel of its grid (measured: 160 MB at 64³, 522 MB at 128³,
#: a 21k-vertex mesh), with room to spare.
FEATURE_BYTES_PER_VOXEL = 256


def cmd_features(args) -> int:
    from ..errors import InputError
    from ..features import compute_features
    from ..io.mesh import load_mesh
    from ..util import Timer, atomic_paths, check_grid_fits, check_targets, shown

    timer = Timer()
    out = Path(args.output) if args.output else Path(args.mesh).with_suffix(".features.npz")
    if out.suffix.lower() != ".npz":
        raise InputError(f"features are written as .npz, not {shown(out)}: name the output *.npz")
    if args.png and Path(args.png).suffix.lower() != ".png":
        raise InputError(f"--png writes a PNG, not {shown(args.png)}: name it *.png")
    targets = check_targets([out] + ([args.png] if args.png else []), inputs=[args.mesh])
    check_grid_fits(args.grid, FEATURE_BYTES_PER_VOXEL)
    with timer("load"):
        mesh = load_mesh(args.mesh, max_faces=args.max_faces)
    feats = compute_features(mesh, grid=args.grid, up=args.up, front=args.front)
    timer.seconds.update(feats.seconds)
    with timer("write"), atomic_paths(targets) as temporary:  # both files or neither
        feats.save(temporary[0])
        if args.png:
            from ..viz import save_feature_slices

            save_feature_slices(feats, temporary[1])
    print(f"wrote {out} ({args.grid}³ grid, {int(feats.mask.sum())} mask voxels, voxel {feats.grid.voxel_size:.5f})"
          + (f" and {args.png}" if args.png else ""))
    if args.verbose:
        timer.report()
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("features", parents=[common], help="compute the 5-channel volumetric features of a mesh",
                       description="Compute the 5-channel N³ features (sdf, k1, k2, shape diameter, vertex density) "
                                   "and the interior+surface mask of a mesh, written as an .npz.")
    p.add_argument("mesh", help="input mesh (obj ply stl off glb gltf; fbx dae x ... with assimp)")
    p.add_argument("-o", "--output", help="output .npz (default: MESH.features.npz)")
    p.add_argument("--grid", type=grid_size, default=88, help="voxels per side (default 88, the paper's)")
    p.add_argument("--png", help="also write a PNG of each channel's mid cross-sections")
    add_mesh_options(p)
    p.set_defaults(func=cmd_features)

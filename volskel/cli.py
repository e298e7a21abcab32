"""The ``volskel`` command: a thin argparse layer over the library's stages.

Every user-facing failure is a :class:`volskel.errors.VolskelError`, printed on one line with
exit code 2; outputs are written atomically, so a failed run leaves no partial file.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__
from .errors import InputError, VolskelError


def _add_mesh_args(p: argparse.ArgumentParser) -> None:
    from .io.mesh import DEFAULT_MAX_FACES
    from .io.normalize import AXES

    p.add_argument("--up", default="+y", choices=list(AXES), help="the input's up axis (default +y)")
    p.add_argument("--front", default="+z", choices=list(AXES), help="the axis the character faces (default +z)")
    p.add_argument("--max-faces", type=int, default=DEFAULT_MAX_FACES, metavar="N",
                   help=f"refuse meshes with more faces (default {DEFAULT_MAX_FACES:,})")


def _grid_arg(value: str) -> int:
    n = int(value)
    if n < 16 or n % 8:
        raise argparse.ArgumentTypeError("grid must be a multiple of 8, at least 16")
    return n


# ---------------------------------------------------------------------------- features
def cmd_features(args) -> int:
    from .features import compute_features
    from .io.mesh import load_mesh
    from .util import Timer

    timer = Timer()
    with timer("load"):
        mesh = load_mesh(args.mesh, max_faces=args.max_faces)
    feats = compute_features(mesh, grid=args.grid, up=args.up, front=args.front)
    timer.seconds.update(feats.seconds)
    out = Path(args.output) if args.output else Path(args.mesh).with_suffix(".features.npz")
    with timer("write"):
        feats.save(out)
        if args.png:
            from .viz import save_feature_slices

            save_feature_slices(feats, args.png)
    print(f"wrote {out} ({args.grid}³ grid, {int(feats.mask.sum())} mask voxels, voxel {feats.grid.voxel_size:.5f})"
          + (f" and {args.png}" if args.png else ""))
    if args.verbose:
        timer.report()
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="volskel",
        description="Animation skeletons for 3D character meshes (volumetric networks, Xu et al. 3DV 2019).")
    parser.add_argument("--version", action="version", version=f"volskel {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", help="print the time of each stage")
    common.add_argument("--debug", action="store_true", help="show full tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("features", parents=[common], help="compute the 5-channel volumetric features of a mesh",
                       description="Compute the 5-channel N³ features (sdf, k1, k2, shape diameter, vertex density) "
                                   "and the interior+surface mask of a mesh, written as an .npz.")
    p.add_argument("mesh", help="input mesh (obj ply stl off glb gltf; fbx dae x ... with assimp)")
    p.add_argument("-o", "--output", help="output .npz (default: MESH.features.npz)")
    p.add_argument("--grid", type=_grid_arg, default=88, help="voxels per side (default 88, the paper's)")
    p.add_argument("--png", help="also write a PNG of each channel's mid cross-sections")
    _add_mesh_args(p)
    p.set_defaults(func=cmd_features)

    _register_more(sub, common)
    return parser


def _register_more(sub, common) -> None:
    """Subcommands defined in their own modules (kept out of this file to keep it thin)."""
    from . import commands

    for register in commands.REGISTRY:
        register(sub, common)


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    t0 = time.perf_counter()
    try:
        code = args.func(args)
    except VolskelError as exc:
        print(f"volskel: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("volskel: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("volskel: error: out of memory (try a smaller --grid)", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line unless --debug, never a traceback by default
        if getattr(args, "debug", False):
            raise
        print(f"volskel: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(rerun with --debug for details)", file=sys.stderr)
        return 1
    if getattr(args, "verbose", False):
        print(f"volskel {args.command}: {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return code or 0


__all__ = ["main", "InputError"]

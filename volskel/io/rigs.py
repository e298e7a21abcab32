"""One entry point for every rig format: read by extension, write by extension."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..rig import Animation, Skeleton
from .mesh import ASSIMP_FORMATS

RIG_WRITE_FORMATS = {".txt": "RigNet text", ".glb": "skinned glTF binary", ".bvh": "BVH"}


def read_skeleton(path: str | os.PathLike) -> Skeleton:
    """A skeleton from .txt (RigNet), .bvh, .glb/.gltf or an assimp format with bones."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    ext = path.suffix.lower()
    if ext == ".txt":
        from .rignet import read_rignet

        return read_rignet(path)
    if ext == ".bvh":
        from .bvh import read_bvh

        return read_bvh(path)
    return read_skinned(path)[2]


def read_skinned(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, Skeleton]:
    """(vertices (V,3), faces (F,3), skeleton with (V,J) weights) from a skinned glTF/GLB or an
    assimp format (FBX, DAE, X, ...)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".glb", ".gltf"):
        from .gltf import read_gltf_rig

        return read_gltf_rig(path)
    if ext in ASSIMP_FORMATS:
        from .assimp_rig import read_assimp_rig

        return read_assimp_rig(path)
    raise InputError(f"unknown rig format '{ext}' for {path.name} (skinned: glb gltf {' '.join(e[1:] for e in ASSIMP_FORMATS)})")


def write_rig(path: str | os.PathLike, skeleton: Skeleton, vertices: np.ndarray | None = None,
              faces: np.ndarray | None = None, name: str = "character", character: np.ndarray | None = None,
              animation: Animation | None = None) -> None:
    """Write a rig by the extension of ``path``: .txt, .bvh, or .glb (needs the mesh; ``character``
    (3,3), rows the character's left, up and front axes, orients its bones, see
    :func:`volskel.io.gltf.gltf_document`). ``animation``: a motion of the skeleton, written
    into a .glb (a clip) or a .bvh (its frames); a .txt has no place for one."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".txt":
        from .rignet import write_rignet

        write_rignet(skeleton, path)
    elif ext == ".bvh":
        from .bvh import animation_bvh, write_bvh, write_bvh_motion

        if animation is None:
            write_bvh(skeleton, path)
        else:
            write_bvh_motion(animation_bvh(skeleton, animation), path)
    elif ext == ".glb":
        if vertices is None or faces is None:
            raise InputError("writing a .glb rig needs the mesh")
        from .gltf import write_glb

        write_glb(path, vertices, faces, skeleton, name=name, character=character, animation=animation)
    else:
        raise InputError(f"unknown rig format '{ext}' (write: {' '.join(RIG_WRITE_FORMATS)})")

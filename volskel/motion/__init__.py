"""Motions for rigs: a procedural walk of volskel's own, and retargeting onto a humanoid rig."""

from __future__ import annotations

from ..errors import InputError

#: Motions volskel makes itself, by the name a command accepts instead of a BVH file.
BUILTIN = ("walk",)


def load_motion(name_or_path: str):
    """A :class:`volskel.io.bvh.BVHMotion`: a built-in motion by name (:data:`BUILTIN`) or a
    ``.bvh`` file."""
    if name_or_path == "walk":
        from .walk import walk

        return walk()
    from pathlib import Path

    from ..io.bvh import read_bvh_motion
    from ..util import shown

    if Path(name_or_path).suffix.lower() != ".bvh":
        raise InputError(f"a motion is a .bvh file or one of: {', '.join(BUILTIN)} (not {shown(name_or_path)})")
    return read_bvh_motion(name_or_path)

"""BVH (Biovision hierarchy): the rest-pose joint hierarchy with offsets and one frame of motion.

Every joint becomes a BVH JOINT (the root the ROOT); a leaf joint ends in a zero-length End Site.
On reading, zero-length End Sites are dropped and longer ones become joints ``<parent>_end``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..rig import Skeleton
from ..util import write_text_atomic


def format_bvh(skel: Skeleton, precision: int = 12, frame_time: float = 1 / 30) -> str:
    skel.validate()
    lines: list[str] = ["HIERARCHY"]
    kids = [list(skel.children(j)) for j in range(len(skel))]
    n_channels = 0

    def emit(j: int, depth: int) -> None:
        nonlocal n_channels
        pad = "  " * depth
        p = skel.parents[j]
        off = skel.positions[j] - (skel.positions[p] if p >= 0 else 0.0)
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {skel.names[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.{precision}g} {off[1]:.{precision}g} {off[2]:.{precision}g}")
        if p < 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
            n_channels += 6
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
            n_channels += 3
        for c in kids[j]:
            emit(int(c), depth + 1)
        if not kids[j]:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.0 0.0 0.0", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(skel.root, 0)
    lines += ["MOTION", "Frames: 1", f"Frame Time: {frame_time:.6f}", " ".join(["0.0"] * n_channels)]
    return "\n".join(lines) + "\n"


def write_bvh(skel: Skeleton, path: str | os.PathLike) -> None:
    write_text_atomic(path, format_bvh(skel))


def parse_bvh(text: str, source: str = "bvh") -> Skeleton:
    """The rest-pose skeleton of a BVH file (offsets only; the motion section is ignored)."""
    tok = text.replace("{", " { ").replace("}", " } ").split()
    names, pos, parents = [], [], []
    stack: list[int] = []  # joint index per open brace; -2 marks an End Site
    i = 0
    pending: tuple[str, str] | None = None
    try:
        while i < len(tok):
            t = tok[i]
            if t in ("ROOT", "JOINT"):
                pending = (t, tok[i + 1])
                i += 2
            elif t == "End":
                pending = ("End", "Site")
                i += 2
            elif t == "{":
                kind, name = pending
                parent = next((s for s in reversed(stack) if s >= 0), -1)
                if kind == "End":
                    stack.append(-2 - parent)  # remember the parent of the end site
                else:
                    names.append(name)
                    parents.append(parent)
                    pos.append(np.zeros(3))
                    stack.append(len(names) - 1)
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                off = np.array([float(x) for x in tok[i + 1:i + 4]])
                top = stack[-1]
                if top >= 0:
                    p = parents[top]
                    pos[top] = off + (pos[p] if p >= 0 else 0.0)
                elif np.linalg.norm(off) > 1e-9:
                    p = -2 - top
                    names.append(f"{names[p]}_end")
                    parents.append(p)
                    pos.append(pos[p] + off)
                i += 4
            elif t == "CHANNELS":
                i += 2 + int(tok[i + 1])
            elif t == "MOTION":
                break
            else:
                i += 1
    except (ValueError, IndexError, TypeError) as exc:
        raise InputError(f"{source}: malformed BVH hierarchy ({exc})") from None
    if stack:
        raise InputError(f"{source}: truncated BVH ({len(stack)} joint(s) not closed)")
    if pos and not np.isfinite(np.array(pos)).all():
        raise InputError(f"{source}: BVH offsets contain NaN or Inf")
    if not names:
        raise InputError(f"{source}: no joints in the BVH hierarchy")
    return Skeleton(names, np.array(pos), np.array(parents)).validate()


def read_bvh(path: str | os.PathLike) -> Skeleton:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    return parse_bvh(path.read_text(errors="replace"), path.name)

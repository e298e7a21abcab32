"""BVH (Biovision hierarchy): the rest-pose joint hierarchy with offsets and one frame of motion.

Every joint becomes a BVH JOINT (the root the ROOT); a leaf joint ends in a zero-length End Site.
The one frame is the rest pose: the root's position channels hold its rest position (as
Blender's exporter writes them and its importer, like three.js's, reads them: the root's channels
are its absolute position), every rotation is zero. On reading, zero-length End Sites are dropped
and longer ones become joints ``<parent>_end``; :func:`read_bvh_motion` plays the frames.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..rig import Animation, Skeleton
from ..util import shown, write_text_atomic


def _channels(skel: Skeleton) -> list[list[str]]:
    """volskel's channels: the root's position and every joint's rotation, Z X Y (Rz·Rx·Ry)."""
    rotation = ["Zrotation", "Xrotation", "Yrotation"]
    return [(["Xposition", "Yposition", "Zposition"] if skel.parents[j] < 0 else []) + rotation
            for j in range(len(skel))]


def _offsets(skel: Skeleton) -> np.ndarray:
    return skel.positions - np.where((skel.parents >= 0)[:, None], skel.positions[np.maximum(skel.parents, 0)], 0.0)


def format_bvh(skel: Skeleton, precision: int = 12, frame_time: float = 1 / 30) -> str:
    """The rest pose as a BVH file of one frame: the root's position channels at its rest
    position, every rotation 0."""
    skel.validate()
    row = np.zeros((1, sum(len(c) for c in _channels(skel))))
    start = sum(len(c) for c in _channels(skel)[: skel.root])
    row[0, start:start + 3] = skel.positions[skel.root]
    return format_bvh_motion(BVHMotion(skel, _offsets(skel), _channels(skel), row, frame_time), precision)


def write_bvh(skel: Skeleton, path: str | os.PathLike) -> None:
    write_text_atomic(path, format_bvh(skel))


def format_bvh_motion(motion: "BVHMotion", precision: int = 6) -> str:
    """A BVH file of a whole :class:`BVHMotion` (its hierarchy, channels and frames); joints made
    from End Sites (no channels, no children) are written as End Sites again."""
    skel = motion.skeleton
    kids = [list(skel.children(j)) for j in range(len(skel))]
    site = [not motion.channels[j] and not kids[j] for j in range(len(skel))]
    lines: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        off = " ".join(f"{x:.{precision}g}" for x in motion.offsets[j])
        if site[j]:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {off}", f"{pad}}}"])
            return
        lines.extend([f"{pad}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {skel.names[j]}", f"{pad}{{",
                      f"{pad}  OFFSET {off}",
                      f"{pad}  CHANNELS {len(motion.channels[j])} {' '.join(motion.channels[j])}"])
        for c in kids[j]:
            emit(int(c), depth + 1)
        if not kids[j]:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.0 0.0 0.0", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(skel.root, 0)
    # the frames' columns go in the file's joint order, which need not be the skeleton's
    start = np.cumsum([0] + [len(c) for c in motion.channels])
    columns = np.concatenate([np.arange(start[j], start[j + 1]) for j in skel.depth_first()]).astype(np.int64)
    lines += ["MOTION", f"Frames: {len(motion.motion)}", f"Frame Time: {motion.frame_time:.9g}"]
    lines += [" ".join(f"{x:.{precision}g}" for x in row) for row in motion.motion[:, columns]]
    return "\n".join(lines) + "\n"


def animation_bvh(skel: Skeleton, animation: Animation) -> "BVHMotion":
    """A :class:`BVHMotion` of ``skel`` playing ``animation``: BVH's rest pose is the rig's, its
    joint frames the rig's axes, so a joint's channels are its local rotation as it is."""
    skel.validate()
    euler = Rotation.from_matrix(np.asarray(animation.local_rotations).reshape(-1, 3, 3)).as_euler("ZXY", degrees=True)
    euler = euler.reshape(len(animation), len(skel), 3)
    columns = [np.c_[skel.positions[j] + animation.root_translation, euler[:, j]] if skel.parents[j] < 0
               else euler[:, j] for j in range(len(skel))]
    return BVHMotion(skel, _offsets(skel), _channels(skel), np.concatenate(columns, axis=1), float(animation.frame_time))


def write_bvh_motion(motion: "BVHMotion", path: str | os.PathLike) -> None:
    write_text_atomic(path, format_bvh_motion(motion))


@dataclass
class BVHMotion:
    """A BVH file's hierarchy and frames.

    skeleton: the rest pose (offsets only). offsets: (J,3) each joint's offset from its parent
    (the root's from the origin). channels: per joint its channel names in file order (empty
    for joints made from End Sites). motion: (F,C) the frames' channel values, in file order.
    frame_time: seconds per frame.
    """

    skeleton: Skeleton
    offsets: np.ndarray
    channels: list[list[str]]
    motion: np.ndarray
    frame_time: float

    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """(F,J,3,3) every joint's world rotation and (F,J,3) its position in every frame:
        rotations in each joint's channel order (intrinsic, ``Zrotation Xrotation Yrotation`` =
        Rz·Rx·Ry), the root's position channels its absolute position (the offset where it has
        none). At the rest pose (all channels zero) every world rotation is the identity."""
        skel, F = self.skeleton, len(self.motion)
        J = len(skel)
        start = np.cumsum([0] + [len(c) for c in self.channels])
        rot = np.tile(np.eye(3), (F, J, 1, 1))
        trans = np.tile(self.offsets[None], (F, 1, 1))
        for j, names in enumerate(self.channels):
            for k, name in enumerate(names):
                value = self.motion[:, start[j] + k]
                axis = name[0].lower()
                if name.endswith("position"):
                    trans[:, j, "xyz".index(axis)] = value
                else:
                    rot[:, j] = rot[:, j] @ Rotation.from_euler(axis, value[:, None], degrees=True).as_matrix()
        world_rot = np.zeros((F, J, 3, 3))
        world_pos = np.zeros((F, J, 3))
        for j in skel.depth_first():
            p = skel.parents[j]
            if p < 0:
                world_rot[:, j], world_pos[:, j] = rot[:, j], trans[:, j]
            else:
                world_pos[:, j] = world_pos[:, p] + np.einsum("fab,fb->fa", world_rot[:, p], trans[:, j])
                world_rot[:, j] = world_rot[:, p] @ rot[:, j]
        return world_rot, world_pos

    def joint_positions(self) -> np.ndarray:
        """(F,J,3) every joint's position in every frame (see :meth:`world_transforms`)."""
        return self.world_transforms()[1]


def parse_bvh_motion(text: str, source: str = "bvh") -> BVHMotion:
    """The hierarchy and motion of a BVH file (see :class:`BVHMotion`)."""
    tok = text.replace("{", " { ").replace("}", " } ").split()
    names, offsets, parents, channels = [], [], [], []
    stack: list[int] = []  # joint index per open brace; -2 - parent marks an End Site
    i = 0
    pending: tuple[str, str] | None = None
    motion, frame_time = np.zeros((0, 0)), 1 / 30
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
                    offsets.append(np.zeros(3))
                    channels.append([])
                    stack.append(len(names) - 1)
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                off = np.array([float(x) for x in tok[i + 1:i + 4]])
                top = stack[-1]
                if top >= 0:
                    offsets[top] = off
                elif np.linalg.norm(off) > 1e-9:
                    p = -2 - top
                    names.append(f"{names[p]}_end")
                    parents.append(p)
                    offsets.append(off)
                    channels.append([])
                i += 4
            elif t == "CHANNELS":
                n = int(tok[i + 1])
                channels[stack[-1]] = tok[i + 2:i + 2 + n]
                i += 2 + n
            elif t == "MOTION":
                break
            else:
                i += 1
        if stack:
            raise InputError(f"{source}: truncated BVH ({len(stack)} joint(s) not closed)")
        if "Frames:" in tok[i:]:
            k = tok.index("Frames:", i)
            frames = int(tok[k + 1])
            k = tok.index("Time:", k) if "Time:" in tok[k:] else k + 1
            frame_time = float(tok[k + 1])
            width = sum(len(c) for c in channels)
            values = np.array([float(x) for x in tok[k + 2:k + 2 + frames * width]])
            if len(values) != frames * width:
                raise InputError(f"{source}: truncated BVH motion ({len(values)} of {frames * width} values)")
            motion = values.reshape(frames, width)
    except (ValueError, IndexError, TypeError) as exc:
        raise InputError(f"{source}: malformed BVH ({exc})") from None
    offsets = np.array(offsets) if offsets else np.zeros((0, 3))
    if not np.isfinite(offsets).all() or not np.isfinite(motion).all():
        raise InputError(f"{source}: BVH offsets or motion contain NaN or Inf")
    if not names:
        raise InputError(f"{source}: no joints in the BVH hierarchy")
    pos = np.zeros_like(offsets)
    for j, p in enumerate(parents):  # parents come before their children in a BVH file
        pos[j] = offsets[j] + (pos[p] if p >= 0 else 0.0)
    skel = Skeleton(names, pos, np.array(parents)).validate()
    return BVHMotion(skel, offsets, channels, motion, frame_time)


def parse_bvh(text: str, source: str = "bvh") -> Skeleton:
    """The rest-pose skeleton of a BVH file (offsets only; the motion is not played)."""
    return parse_bvh_motion(text, source).skeleton


def read_bvh_motion(path: str | os.PathLike) -> BVHMotion:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {shown(path)}")
    return parse_bvh_motion(path.read_text(errors="replace"), path.name)


def read_bvh(path: str | os.PathLike) -> Skeleton:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {shown(path)}")
    return parse_bvh(path.read_text(errors="replace"), path.name)

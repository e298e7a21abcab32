"""A creature under construction: joints, the primitives of its smooth skin, and rigid parts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from ...arrays import unit_vectors
from .sdf import Primitive


def frame_along(direction, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(3,3) rows: unit axes with the first along ``direction``."""
    x = unit_vectors(direction)
    u = np.asarray(up, float)
    if abs(x @ unit_vectors(u)) > 0.95:
        u = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    z = unit_vectors(np.cross(x, u))
    y = np.cross(z, x)
    return np.stack([x, y, z])


@dataclass
class Part:
    """A separate mesh component (eye, plate, tooth, robot panel) moving rigidly with ``owner``."""

    mesh: trimesh.Trimesh
    owner: int


@dataclass
class Creature:
    rng: np.random.Generator
    names: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    parents: list = field(default_factory=list)
    prims: list = field(default_factory=list)
    parts: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    hard: bool = False  # robots: no smooth skin, every primitive a rigid box part

    # ------------------------------------------------------------------ joints
    def joint(self, name: str, pos, parent: int | None = None) -> int:
        self.names.append(name)
        self.positions.append(np.asarray(pos, dtype=np.float64))
        self.parents.append(-1 if parent is None else parent)
        return len(self.names) - 1

    def pos(self, j: int) -> np.ndarray:
        return self.positions[j]

    def chain(self, prefix: str, parent: int | None, points, radii, link: bool = True, names=None) -> list[int]:
        """Joints at ``points`` (K,3), each the child of the previous (the first of ``parent``),
        skinned by round cones with ``radii`` (K,). ``link`` also skins parent -> first joint."""
        points = np.asarray(points, dtype=np.float64)
        radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(points),))
        out, prev = [], parent
        for i, p in enumerate(points):
            name = names[i] if names else f"{prefix}_{i + 1:02d}"
            j = self.joint(name, p, prev)
            if prev is not None and (i > 0 or link):
                r_prev = radii[i - 1] if i > 0 else radii[0]
                self.cone(prev, j, r_prev, radii[i])
            out.append(j)
            prev = j
        return out

    # ------------------------------------------------------------------ skin primitives
    def cone(self, j0: int, j1: int, r0: float, r1: float, owner: int | None = None) -> None:
        """A round cone along the bone j0 -> j1, carried by j0 (the joint that rotates it)."""
        self.cone_at(self.pos(j0), self.pos(j1), r0, r1, j0 if owner is None else owner)

    def cone_at(self, a, b, r0: float, r1: float, owner: int) -> None:
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = np.linalg.norm(b - a)
        # a round cone needs |r0 - r1| < length; clamp the smaller radius
        if abs(r0 - r1) >= length * 0.98:
            if r0 > r1:
                r1 = r0 - 0.98 * length
            else:
                r0 = r1 - 0.98 * length
        if self.hard:
            self.box_along(a, b, 2 * max(r0, r1), owner)
            return
        self.prims.append(Primitive("cone", (a, b, max(r0, 1e-4), max(r1, 1e-4)), owner))

    def ellipsoid(self, center, radii, owner: int, axes=None) -> None:
        axes = np.eye(3) if axes is None else np.asarray(axes, float)
        if self.hard:
            self.part(trimesh.creation.box(extents=2 * np.asarray(radii)), owner, center, axes)
            return
        self.prims.append(Primitive("ellipsoid", (np.asarray(center, float), np.asarray(radii, float), axes), owner))

    # ------------------------------------------------------------------ rigid parts
    def part(self, mesh: trimesh.Trimesh, owner: int, center=None, axes=None) -> None:
        m = mesh.copy()
        T = np.eye(4)
        if axes is not None:
            T[:3, :3] = np.asarray(axes, float).T
        if center is not None:
            T[:3, 3] = center
        m.apply_transform(T)
        self.parts.append(Part(m, owner))

    def box_along(self, a, b, width: float, owner: int) -> None:
        """A box from a to b (a robot limb panel), slightly overlapping both ends."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = np.linalg.norm(b - a)
        depth = width * self.rng.uniform(0.7, 1.1)
        box = trimesh.creation.box(extents=[length + 0.6 * width, width, depth])
        self.part(box, owner, (a + b) / 2, frame_along(b - a))
        ball = trimesh.creation.icosphere(1, radius=0.55 * width)
        self.part(ball, owner, a)

    def eyes(self, head: int, center, spacing: float, radius: float, forward=(0, 0, 1)) -> None:
        f = unit_vectors(forward)
        side = unit_vectors(np.cross([0, 1, 0], f)) if abs(f[1]) < 0.9 else np.array([1.0, 0, 0])
        for s in (-1, 1):
            eye = trimesh.creation.icosphere(2, radius=radius)
            self.part(eye, head, np.asarray(center, float) + s * spacing * side)

    def skeleton_arrays(self):
        return list(self.names), np.array(self.positions), np.array(self.parents, dtype=np.int64)

"""Signed distances of the primitives creatures are made of, and their smooth union on a grid.

Vectorized over points; formulas after Inigo Quilez's distance-function notes (round cone,
ellipsoid bound, rounded box). No library offers these on numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def round_cone(p: np.ndarray, a: np.ndarray, b: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """(P,) distance to the round cone from sphere (a, r1) to sphere (b, r2); exact."""
    ba = b - a
    l2 = float(ba @ ba)
    if l2 < 1e-18:
        return np.linalg.norm(p - a, axis=1) - max(r1, r2)
    rr = r1 - r2
    a2 = l2 - rr * rr
    if a2 <= 0:  # one sphere contains the other
        return np.minimum(np.linalg.norm(p - a, axis=1) - r1, np.linalg.norm(p - b, axis=1) - r2)
    il2 = 1.0 / l2
    pa = p - a
    y = pa @ ba
    z = y - l2
    q = pa * l2 - np.outer(y, ba)
    x2 = np.einsum("ij,ij->i", q, q)
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d_cap_b = np.sqrt(x2 + z2) * il2 - r2
    d_cap_a = np.sqrt(x2 + y2) * il2 - r1
    d_side = (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - r1
    return np.where(np.sign(z) * a2 * z2 > k, d_cap_b, np.where(np.sign(y) * a2 * y2 < k, d_cap_a, d_side))


def ellipsoid(p: np.ndarray, center: np.ndarray, radii: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(P,) approximate distance to an ellipsoid; ``axes`` (3,3) rows are its unit axes."""
    q = (p - center) @ axes.T
    k0 = np.linalg.norm(q / radii, axis=1)
    k1 = np.linalg.norm(q / (radii * radii), axis=1)
    return np.where(k1 > 1e-12, k0 * (k0 - 1.0) / np.maximum(k1, 1e-12), -radii.min())


@dataclass
class Primitive:
    """kind: 'cone' (a, b, r1, r2) or 'ellipsoid' (center, radii, axes); owner: the joint whose
    skin weight it carries."""

    kind: str
    params: tuple
    owner: int

    def distance(self, p: np.ndarray) -> np.ndarray:
        if self.kind == "cone":
            return round_cone(p, *self.params)
        return ellipsoid(p, *self.params)

    def thickened(self, min_radius: float) -> "Primitive":
        """A copy whose radii are at least ``min_radius``."""
        if self.kind == "cone":
            a, b, r1, r2 = self.params
            return Primitive("cone", (a, b, max(r1, min_radius), max(r2, min_radius)), self.owner)
        c, radii, axes = self.params
        return Primitive("ellipsoid", (c, np.maximum(radii, min_radius), axes), self.owner)

    def bounds(self) -> np.ndarray:
        """(2,3) axis-aligned box containing the primitive."""
        if self.kind == "cone":
            a, b, r1, r2 = self.params
            r = max(r1, r2)
            return np.stack([np.minimum(a, b) - r, np.maximum(a, b) + r])
        c, radii, axes = self.params
        ext = np.abs(axes.T) @ radii
        return np.stack([c - ext, c + ext])


def smooth_union_grid(prims: list[Primitive], origin: np.ndarray, h: float, shape: tuple, k: float) -> np.ndarray:
    """(nx,ny,nz) float32 smooth union -k log Σ exp(-d_i / k) of the primitives on a grid (cell
    centres origin + h·index). Each primitive is evaluated only inside its bounding box padded by
    8k, where exp(-d/k) stops mattering; far cells get +8k."""
    total = np.zeros(shape, dtype=np.float64)
    pad = 8.0 * k
    for prim in prims:
        lo, hi = prim.bounds()
        i0 = np.maximum(np.floor((lo - pad - origin) / h).astype(int), 0)
        i1 = np.minimum(np.ceil((hi + pad - origin) / h).astype(int) + 1, shape)
        if np.any(i1 <= i0):
            continue
        axes = [origin[d] + h * np.arange(i0[d], i1[d]) for d in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        d = prim.distance(pts).reshape(tuple(i1 - i0))
        total[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]] += np.exp(np.minimum(-d / k, 60.0))
    with np.errstate(divide="ignore"):
        out = -k * np.log(total)
    return np.minimum(out, pad).astype(np.float32)

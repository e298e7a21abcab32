"""Symmetrizing maps and joints across a bilateral plane."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from ..features.grid import Grid
from ..features.symmetry import SymmetryPlane


def reflect_volume(volume: np.ndarray, grid: Grid, plane: SymmetryPlane) -> np.ndarray:
    """(N,N,N) ``volume`` mirrored across ``plane`` (trilinear resampling, 0 outside the grid)."""
    c = plane.reflect(grid.centers())
    vox = grid.to_voxel(c).T
    return map_coordinates(volume, vox, order=1, mode="constant", cval=0.0).reshape(volume.shape).astype(volume.dtype)


def symmetrize_volume(volume: np.ndarray, grid: Grid, plane: SymmetryPlane) -> np.ndarray:
    """Average of a volume and its mirror image."""
    return 0.5 * (volume + reflect_volume(volume, grid, plane))


def mirror_joints(half: np.ndarray, plane: SymmetryPlane, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Complete joints found on one side of the plane into an exactly mirrored set.

    ``half`` (K,3) canonical joints on the plane's positive side (or near it); a joint within
    ``tolerance`` (canonical units) of the plane is snapped onto it, every other one gets its
    mirror image. Returns (J,3) positions and (J,) the index of each joint's mirror (itself on the plane).
    """
    p = np.asarray(half, dtype=np.float64).reshape(-1, 3)
    side = plane.side(p)
    on = np.abs(side) < tolerance
    p = p.copy()
    p[on] -= side[on, None] * plane.normal
    off = np.flatnonzero(~on)
    twins = plane.reflect(p[off])
    positions = np.concatenate([p, twins])
    mirror = np.arange(len(positions))
    mirror[off] = len(p) + np.arange(len(off))
    mirror[len(p):] = off
    return positions, mirror

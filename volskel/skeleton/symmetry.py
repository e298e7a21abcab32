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


def mirror_joints(positions: np.ndarray, plane: SymmetryPlane, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Make mirrored joint pairs exactly mirrored and put near-plane joints on the plane.

    positions (J,3) canonical; ``tolerance`` in canonical units. Returns new positions and (J,)
    the index of each joint's mirror (itself when on the plane or unpaired). Pairs are mutual
    nearest neighbours of each other's reflection within ``tolerance``.
    """
    p = np.asarray(positions, dtype=np.float64).copy()
    J = len(p)
    mirror = np.arange(J)
    side = plane.side(p)
    on_plane = np.abs(side) < 0.5 * tolerance
    refl = plane.reflect(p)
    d = np.linalg.norm(refl[:, None] - p[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    nearest = d.argmin(axis=1)
    for j in range(J):
        k = nearest[j]
        if on_plane[j] or on_plane[k] or nearest[k] != j or d[j, k] > tolerance or j > k:
            continue
        mirror[j], mirror[k] = k, j
        avg = 0.5 * (p[j] + refl[k])
        p[j], p[k] = avg, plane.reflect(avg[None])[0]
    p[on_plane] -= side[on_plane, None] * plane.normal
    return p, mirror

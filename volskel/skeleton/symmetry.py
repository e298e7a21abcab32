"""Symmetrizing maps and joints across a bilateral plane."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from ..features.grid import Grid
from ..features.symmetry import SymmetryPlane
from .nms import soft_nms


def mirrored_voxels(grid: Grid, plane: SymmetryPlane) -> np.ndarray:
    """(3, N³) continuous voxel coordinates of every voxel centre's mirror image across ``plane``."""
    return grid.to_voxel(plane.reflect(grid.centers())).T


def reflect_volume(volume: np.ndarray, grid: Grid, plane: SymmetryPlane, mirrored: np.ndarray | None = None
                   ) -> np.ndarray:
    """(N,N,N) ``volume`` mirrored across ``plane`` (trilinear resampling, 0 outside the grid);
    ``mirrored``: :func:`mirrored_voxels` of the grid and plane, when already at hand."""
    vox = mirrored_voxels(grid, plane) if mirrored is None else mirrored
    return map_coordinates(volume, vox, order=1, mode="constant", cval=0.0).reshape(volume.shape).astype(volume.dtype)


def symmetrize_volumes(grid: Grid, plane: SymmetryPlane, *volumes: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each volume averaged with its mirror image (the mirror's coordinates computed once: 16 ms
    at 48³, 76 ms at 88³)."""
    mirrored = mirrored_voxels(grid, plane)
    return tuple(0.5 * (v + reflect_volume(v, grid, plane, mirrored)) for v in volumes)


def is_mirror_image(points: np.ndarray, plane: SymmetryPlane, tolerance: float) -> bool:
    """Whether (P,3) canonical ``points`` are their own mirror image across ``plane``: each one's
    reflection lies within ``tolerance`` of one of them (itself, on the plane)."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return bool(not len(p) or (cKDTree(p).query(plane.reflect(p))[0] <= tolerance).all())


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


def valley_across_plane(volume: np.ndarray, grid: Grid, plane: SymmetryPlane, side: np.ndarray,
                        band: float) -> np.ndarray:
    """(N,N,N) bool: the voxels within ``band`` (canonical units) of the plane (``side`` (N,N,N):
    each voxel centre's signed distance to it) where a symmetric ``volume`` rises one voxel away
    from the plane, both measured on the normal through the voxel's projection onto it: the plane
    runs between two mirrored peaks there, not through one."""
    near = np.flatnonzero(np.abs(side) < band)
    on = grid.centers(near) - side.ravel()[near, None] * plane.normal
    at = map_coordinates(volume, grid.to_voxel(on).T, order=1)
    off = map_coordinates(volume, grid.to_voxel(on + grid.voxel_size * plane.normal).T, order=1)
    out = np.zeros(volume.size, bool)
    out[near] = off > at
    return out.reshape(volume.shape)


def symmetric_soft_nms(prob: np.ndarray, grid: Grid, plane: SymmetryPlane, sigma: float, threshold: float,
                       max_joints: int, on_plane: float) -> np.ndarray:
    """(K,3) joints (continuous voxel coordinates) of a symmetric (N,N,N) ``prob``, to be completed
    by :func:`mirror_joints`: soft-NMS (``sigma`` voxels) of the plane's positive side and the
    voxels within 0.75 voxel beyond it, so that pairs are exact and a peak on the plane gives one
    joint, not two half a voxel either side. ``on_plane`` (voxels): a joint this near the plane is
    one joint on it (``mirror_joints``' snap). A voxel that near the plane where the map rises away
    from it is never taken: the peaks of a close mirrored pair (a quadruped's front-leg tops, 4
    voxels apart at 48³) meet there, and the search, which finds only the pair's twin on its own
    side, decays that voxel too little."""
    side = plane.side(grid.centers()).reshape(grid.shape)
    half = np.where(side >= -0.75 * grid.voxel_size, prob, 0.0)
    return soft_nms(half, sigma, threshold, max_joints,
                    allowed=~valley_across_plane(prob, grid, plane, side, on_plane * grid.voxel_size),
                    mirror=lambda v: grid.to_voxel(plane.reflect(grid.to_canonical(v))), on_plane=on_plane)

"""Training targets: joint and bone heat maps, the loss mask, and the granularity value."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..eval.metrics import sample_bones
from ..features.grid import Grid
from ..parallel import cpu_budget
from ..rig import Skeleton

#: Gaussian width of the target maps, in voxels.
TARGET_SIGMA = 1.5
#: Percentile of the local shape diameter near the bones that defines a character's granularity.
GRANULARITY_PERCENTILE = 5.0


def _gaussian_of_distance(grid: Grid, points: np.ndarray, sigma_vox: float) -> np.ndarray:
    """(N,N,N) float32 max over points of exp(-d²/2σ²) = exp(-min d²/2σ²), d in voxels."""
    out = np.zeros(grid.size**3, dtype=np.float32)
    coords = grid.to_voxel(points)
    reach = 3.5 * sigma_vox
    lo = np.maximum(np.floor(coords.min(axis=0) - reach).astype(int), 0)
    hi = np.minimum(np.ceil(coords.max(axis=0) + reach).astype(int) + 1, grid.size)
    axes = [np.arange(lo[d], hi[d]) for d in range(3)]
    ijk = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d, _ = cKDTree(coords).query(ijk, distance_upper_bound=reach, workers=cpu_budget())
    near = np.isfinite(d)
    flat = np.ravel_multi_index(ijk[near].T, grid.shape)
    out[flat] = np.exp(-0.5 * (d[near] / sigma_vox) ** 2)
    return out.reshape(grid.shape)


def joint_map(grid: Grid, skel: Skeleton, sigma_vox: float = TARGET_SIGMA) -> np.ndarray:
    """(N,N,N) float32 target: a Gaussian at each joint (canonical positions), max-aggregated."""
    return _gaussian_of_distance(grid, skel.positions, sigma_vox)


def bone_map(grid: Grid, skel: Skeleton, sigma_vox: float = TARGET_SIGMA) -> np.ndarray:
    """(N,N,N) float32 target: Gaussians at samples every 0.25 voxel along each bone, max-aggregated."""
    return _gaussian_of_distance(grid, sample_bones(skel, 0.25 * grid.voxel_size), sigma_vox)


def granularity(skel: Skeleton, diameter_points: np.ndarray, diameter_values: np.ndarray,
                step: float, percentile: float = GRANULARITY_PERCENTILE) -> float:
    """The paper's granularity: the ``percentile``-th percentile of the local shape diameter of
    the surface points nearest to the bones (canonical units). (P,3) points carry (P,) diameters;
    the bones are sampled every ``step``."""
    ok = np.isfinite(diameter_values)
    if not ok.any():
        return float("nan")
    _, idx = cKDTree(diameter_points[ok]).query(sample_bones(skel, step))
    return float(np.percentile(diameter_values[ok][np.unique(idx)], percentile))


def rig_granularity(feats, skel: Skeleton) -> float:
    """The granularity of ``skel`` (input frame, as the mesh of ``feats``, a ``features.Features``)
    measured on the features' shape diameter, bones sampled every half voxel."""
    canon = skel.with_positions(feats.normalization.to_canonical(skel.positions))
    return granularity(canon, feats.diameter_points, feats.diameter_values, 0.5 * feats.grid.voxel_size)

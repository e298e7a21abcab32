"""The detail stage's training samples: cubes around the ends of a rig's limbs (hands, feet,
head, tail and ear tips; ``skeleton.detail.detail_centers``), each with the rig's joint and bone
targets inside. Prediction places the cubes at the coarse skeleton's leaves, training at the
reference rig's, jittered.
"""

from __future__ import annotations

import numpy as np

from ..rig import Skeleton, kept_ancestors
from ..skeleton.detail import DETAIL_SIDE, detail_centers, within
from .targets import TARGET_SIGMA, bone_map, joint_map


def inside_cube(skel: Skeleton, grid) -> Skeleton:
    """The joints of ``skel`` (canonical) inside the cube ``grid``, each parented to its nearest
    ancestor inside (roots of the pieces -1): the reference a cube's prediction is scored against."""
    vox = grid.to_voxel(skel.positions)
    keep = np.all((vox >= -0.5) & (vox <= grid.size - 0.5), axis=1)
    index = np.full(len(skel), -1)
    index[keep] = np.arange(int(keep.sum()))
    up = kept_ancestors(skel.parents, keep)[keep]
    parents = np.where(up >= 0, index[np.maximum(up, 0)], -1)
    return Skeleton([skel.names[j] for j in np.flatnonzero(keep)], skel.positions[keep], np.array(parents, int))


def cube_sample(cube, rig: Skeleton, sigma: float = TARGET_SIGMA) -> dict:
    """Targets of one cube (``features.Features`` from :func:`crop_features`) for one rig
    (canonical): the arrays a shard stores, with the rig's joints inside the cube."""
    inner = inside_cube(rig, cube.grid)
    return {"joints": np.round(joint_map(cube.grid, rig, sigma) * 255).astype(np.uint8),
            "bones": np.round(bone_map(cube.grid, rig, sigma) * 255).astype(np.uint8),
            "positions": inner.positions.astype(np.float32), "parents": inner.parents.astype(np.int32)}


def jittered_centers(rig: Skeleton, rng: np.random.Generator, side: float = DETAIL_SIDE,
                     jitter: float = 0.2, bounds: np.ndarray | None = None) -> np.ndarray:
    """Training cube centres of a rig (canonical): :func:`detail_centers`, each moved by up to
    ``jitter``·``side`` along each axis, so that the network sees the hand anywhere a coarse
    skeleton's leaf may put the cube; with the mesh's (2,3) ``bounds``, kept within them as at
    prediction (``skeleton.detail.within``)."""
    centers = detail_centers(rig.positions, rig.parents, side)
    centers = centers + rng.uniform(-jitter, jitter, centers.shape) * side
    return within(centers, bounds, side) if bounds is not None else centers

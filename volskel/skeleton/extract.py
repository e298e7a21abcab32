"""``extract_skeleton``: symmetrize, soft-NMS the joints, MST the bones, name the joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..features.grid import Grid
from ..features.symmetry import SymmetryPlane
from ..rig import Skeleton
from .bones import edge_cost_matrix, prim_tree
from .naming import name_joints
from .nms import soft_nms
from .symmetry import mirror_joints, symmetrize_volume


@dataclass
class ExtractionSettings:
    """sigma: soft-NMS Gaussian width in voxels at an 88³ grid (scaled by N/88); threshold: stop
    when no voxel of the joint map exceeds it; symmetrize: use the detected plane when the shape
    is symmetric; mst: 'bone' (the paper) or 'euclidean' (the joints-only ablation)."""

    sigma: float = 4.5
    threshold: float = 0.013
    symmetrize: bool = True
    mst: str = "bone"
    max_joints: int = 200


def extract_skeleton(joint_prob: np.ndarray, bone_prob: np.ndarray, mask: np.ndarray, grid: Grid,
                     plane: SymmetryPlane | None = None, settings: ExtractionSettings | None = None) -> Skeleton:
    """A Skeleton in canonical coordinates from (N,N,N) joint and bone probabilities.

    Maps are zeroed outside ``mask`` (the network is not trained there). With a symmetric
    ``plane`` the maps are averaged with their mirror images and mirrored joint pairs are made
    exactly mirrored. The root is the joint nearest the centroid of the shape's voxels.
    """
    s = settings or ExtractionSettings()
    jp = np.where(mask, joint_prob, 0.0)
    bp = np.where(mask, bone_prob, 0.0)
    symmetric = s.symmetrize and plane is not None and plane.symmetric
    if symmetric:
        jp = symmetrize_volume(jp, grid, plane)
        bp = symmetrize_volume(bp, grid, plane)
    sigma = s.sigma * grid.size / 88.0
    if symmetric:
        # joints are found on one half (the plane's voxels included) and mirrored, so pairs are
        # exact and a peak on the plane gives one joint, not two half a voxel either side
        side = plane.side(grid.centers()).reshape(grid.shape)
        half = np.where(side >= -0.75 * grid.voxel_size, jp, 0.0)
        vox = soft_nms(half, sigma, s.threshold, (s.max_joints + 1) // 2)
    else:
        vox = soft_nms(jp, sigma, s.threshold, s.max_joints)
    if len(vox) == 0:  # nothing above threshold: one joint at the most probable voxel
        vox = np.array(np.unravel_index(int(np.argmax(jp)), jp.shape), dtype=np.float64)[None]
    pos = grid.to_canonical(vox)
    mirror = np.arange(len(pos))
    if symmetric:
        pos, mirror = mirror_joints(pos, plane, tolerance=max(0.5 * sigma, 1.0) * grid.voxel_size)
        vox = grid.to_voxel(pos)
    centroid = grid.to_canonical(np.argwhere(mask).mean(axis=0)[None])[0] if mask.any() else pos.mean(0)
    root = int(np.argmin(np.linalg.norm(pos - centroid, axis=1)))
    if s.mst == "euclidean":
        w = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    else:
        w = edge_cost_matrix(vox, bp, mask)
        # ties (e.g. two bones through the same outside voxels) go to the shorter bone
        w = w + 1e-6 * np.linalg.norm(vox[:, None] - vox[None], axis=-1)
    parents = prim_tree(w, root)
    side = plane.side(pos) if plane is not None else pos[:, 0]
    names = name_joints(pos, parents, side, mirror if symmetric else None, side_tolerance=0.5 * grid.voxel_size)
    return depth_first_order(Skeleton(names, pos, parents)).validate()


def depth_first_order(skel: Skeleton) -> Skeleton:
    """The same skeleton with joints renumbered depth-first from the root, children by name."""
    kids = [sorted(np.flatnonzero(skel.parents == j), key=lambda c: skel.names[c]) for j in range(len(skel))]
    order, stack = [], [skel.root]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    new = np.empty(len(skel), dtype=np.int64)
    new[order] = np.arange(len(order))
    parents = np.array([new[skel.parents[j]] if skel.parents[j] >= 0 else -1 for j in order])
    return Skeleton([skel.names[j] for j in order], skel.positions[order], parents,
                    skel.weights[:, order] if skel.weights is not None else None)

"""Turning a game's bind-pose skeleton into a dataset rig: joints dropped with their skin and
children handed on, joints far outside the mesh, and the leaf bones' ends that formats storing
only each bone's head leave out (SuperTuxKart's .spm, OGRE's .skeleton)."""

from __future__ import annotations

import numpy as np

from ..rig import reroot_forest

#: A leaf bone's end is added only when it lies this far (× the character's size) from its head.
LEAF_END_MIN = 0.02


def far_outside(points: np.ndarray, verts: np.ndarray, faces: np.ndarray, distance: float) -> np.ndarray:
    """(P,) bool: outside the mesh and further than ``distance`` from its surface."""
    import igl

    from ..features.sdf import inside_mesh

    d2 = igl.point_mesh_squared_distance(points, verts, faces)[0]
    return ~inside_mesh(points, verts, faces) & (np.sqrt(d2) > distance)


def drop_joints(keep: np.ndarray, joints: np.ndarray, parents: np.ndarray, weights: np.ndarray):
    """The joints where ``keep``: children re-linked to the nearest kept ancestor, a dropped
    joint's skin weight moved to it (to the nearest kept joint when it has none), the forest
    joined into one tree at nearest joints."""
    ancestor = np.arange(len(joints))  # each joint's nearest kept ancestor-or-self, -1 if none
    for j in np.flatnonzero(~keep):
        a = parents[j]
        while a >= 0 and not keep[a]:
            a = parents[a]
        ancestor[j] = a
    kept = np.flatnonzero(keep)
    target = np.where(ancestor >= 0, ancestor,
                      kept[np.argmin(np.linalg.norm(joints[kept][None] - joints[:, None], axis=-1), axis=1)])
    new = np.cumsum(keep) - 1
    par = np.array([ancestor[p] if p >= 0 else -1 for p in parents])
    par = np.where(par >= 0, new[np.maximum(par, 0)], -1)[keep]
    W = np.zeros((len(weights), len(kept)))
    np.add.at(W.T, new[target], weights.T)
    par = reroot_forest(par, joints[keep])
    return joints[keep], par, W


def add_leaf_ends(verts, faces, joints, parents, weights, names):
    """Add the end of every leaf bone (a head, a hand, a foot, a tail tip) that lies inside the
    mesh. The format stores only each bone's head; a rigid part weighted to a leaf spans from the
    head to about twice its centroid (a rod's centroid is its midpoint), so the end is put there.
    Returns joints, parents, weights (zero columns for the ends) and the ends' names."""
    from ..features.sdf import inside_mesh

    leaves = np.flatnonzero(np.bincount(parents[parents >= 0], minlength=len(joints)) == 0)
    ends, owners = [], []
    for j in leaves:
        w = weights[:, j]
        if w.sum() <= 0:
            continue
        centroid = (verts * w[:, None]).sum(axis=0) / w.sum()
        ends.append(joints[j] + 2.0 * (centroid - joints[j]))
        owners.append(j)
    size = float(np.ptp(verts, axis=0).max())
    if not ends:
        return joints, parents, weights, []
    ends, owners = np.array(ends), np.array(owners)
    ok = inside_mesh(ends, verts, faces) & (np.linalg.norm(ends - joints[owners], axis=1) > LEAF_END_MIN * size)
    ends, owners = ends[ok], owners[ok]
    joints = np.vstack([joints, ends])
    parents = np.concatenate([parents, owners])
    weights = np.hstack([weights, np.zeros((len(weights), len(ends)))])
    return joints, parents, weights, [f"{names[j]}_end" for j in owners]

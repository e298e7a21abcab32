"""The detail stage's cubes on a skeleton, and their trees grafted onto the coarse one.

A cube sits past each leaf joint along the leaf's bone, so that whether a leaf is at the wrist (a
coarse rig) or at a fingertip (a fine one) the hand lies inside; leaves close together (the five
fingertips of a hand) share one cube. Inside each cube (a hand, a foot, a head) the cube's joints
replace the coarse ones.

A coarse joint goes when it and everything below it lie in the cube's inner box (the cube less a
band at its faces, where the cube's network sees too little around it); the joints it hung from
are the entries. The cube's joints in the inner box, less those on top of a coarse joint that
stays, hang from the nearest entry, each piece re-rooted at its joint nearest that entry; a cube
with fewer joints there than it would replace leaves the coarse tree as it is.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

from ..features.grid import Grid
from ..rig import kept_ancestors

#: Edge of a detail cube, canonical units (the character's longest side is 1): a human's hand,
#: foot or head with room around it.
DETAIL_SIDE = 0.2
#: A cube's centre lies this share of its edge past its leaf, along the leaf's bone.
LEAF_SHIFT = 0.25
#: Leaves whose cube centres are closer than this share of the edge share one cube.
MERGE_SHARE = 0.5
#: At most this many cubes per character in training (the ones furthest from the joints' centroid)...
MAX_CUBES = 8
#: ... and at prediction, where each costs time: a humanoid's hands, feet and head, a quadruped's
#: feet, head and tail.
PREDICT_CUBES = 6
#: A cube reaches past the mesh's bounding box by at most this share of its edge (a foot's cube,
#: pushed on down its leg, stops at the floor).
OVERHANG = 0.125


def detail_centers(positions: np.ndarray, parents: np.ndarray, side: float = DETAIL_SIDE,
                   shift: float = LEAF_SHIFT, merge: float = MERGE_SHARE, max_cubes: int = MAX_CUBES,
                   bounds: np.ndarray | None = None) -> np.ndarray:
    """(C,3) centres of the detail cubes of a skeleton with (J,3) ``positions`` (canonical) and
    (J,) ``parents``: each leaf moved ``shift``·``side`` on along its bone, those within
    ``merge``·``side`` of one another (single linkage) averaged; the ``max_cubes`` furthest from
    the joints' centroid, in order of their first leaf. ``bounds``: the mesh's (2,3) bounding box,
    which each cube then overhangs by at most :data:`OVERHANG` of its edge (:func:`within`)."""
    positions = np.asarray(positions, np.float64)
    parents = np.asarray(parents)
    leaves = np.setdiff1d(np.flatnonzero(parents >= 0), parents[parents >= 0])
    if len(leaves) == 0:
        return np.zeros((0, 3))
    # along the limb rather than the last bone: the direction from the first ancestor half an
    # edge away (a last bone may point back, as when a wrist hangs from a joint in the hand)
    base = parents[leaves].copy()
    for i, leaf in enumerate(leaves):
        while parents[base[i]] >= 0 and np.linalg.norm(positions[leaf] - positions[base[i]]) < 0.5 * side:
            base[i] = parents[base[i]]
    bone = positions[leaves] - positions[base]
    length = np.linalg.norm(bone, axis=1, keepdims=True)
    step = np.divide(bone, length, out=np.zeros_like(bone), where=length > 0)
    ends = positions[leaves] + shift * side * step
    label = (fcluster(linkage(ends, "single"), merge * side, "distance") if len(ends) > 1
             else np.ones(1, int))
    groups = [np.flatnonzero(label == k) for k in np.unique(label)]
    groups.sort(key=lambda g: g[0])
    centers = np.stack([ends[g].mean(axis=0) for g in groups])
    if len(centers) > max_cubes:  # the extremities: furthest from the body's middle
        far = np.linalg.norm(centers - positions.mean(axis=0), axis=1)
        centers = centers[np.sort(np.argsort(-far, kind="stable")[:max_cubes])]
    return within(centers, bounds, side) if bounds is not None else centers


def within(centers: np.ndarray, bounds: np.ndarray, side: float) -> np.ndarray:
    """(C,3) cube centres moved so that each cube of edge ``side`` overhangs the (2,3) box
    ``bounds`` by at most :data:`OVERHANG` of its edge (centred on an axis the box is too thin for)."""
    lo = bounds[0] + (0.5 - OVERHANG) * side
    hi = bounds[1] - (0.5 - OVERHANG) * side
    mid = 0.5 * (bounds[0] + bounds[1])
    return np.where(lo <= hi, np.clip(centers, np.minimum(lo, hi), np.maximum(lo, hi)), mid)


#: Voxels of a cube's faces whose joints are left to the coarse tree.
INNER_MARGIN = 2


def in_inner_box(points: np.ndarray, grid: Grid, margin: float = INNER_MARGIN) -> np.ndarray:
    """(P,) bool: (P,3) canonical points at least ``margin`` voxels inside the cube ``grid``."""
    vox = grid.to_voxel(points)
    return np.all((vox >= margin - 0.5) & (vox <= grid.size - 0.5 - margin), axis=1)


def subtree_inside(parents: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """(J,) bool: joints that are ``inside`` with every descendant inside too."""
    J = len(parents)
    ok = inside.copy()
    depth = np.zeros(J, int)
    for j in range(J):  # depth by walking up: trees of tens of joints
        p = parents[j]
        while p >= 0:
            depth[j] += 1
            p = parents[p]
    for j in np.argsort(-depth, kind="stable"):  # children before their parents
        if parents[j] >= 0 and not ok[j]:
            ok[parents[j]] = False
    return ok


def _reroot(parents: np.ndarray, members: np.ndarray, root: int) -> dict:
    """{joint: parent} of the tree of ``members`` (a connected piece of ``parents``) re-hung from ``root``."""
    nbrs = {int(m): [] for m in members}
    for m in members:
        p = int(parents[m])
        if p >= 0 and p in nbrs:
            nbrs[int(m)].append(p)
            nbrs[p].append(int(m))
    out, stack = {int(root): -1}, [int(root)]
    while stack:
        j = stack.pop()
        for k in nbrs[j]:
            if k not in out:
                out[k] = j
                stack.append(k)
    return out


def graft(positions: np.ndarray, parents: np.ndarray, grid: Grid, cube_positions: np.ndarray,
          cube_parents: np.ndarray, merge: float, margin: float = INNER_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """(J',3) positions and (J',) parents of the coarse tree ((J,3) ``positions``, (J,)
    ``parents``, canonical) with the cube ``grid``'s tree ((K,3) ``cube_positions``, (K,)
    ``cube_parents``, roots -1) in place of the coarse joints inside it. ``merge``: a cube joint
    nearer than this (canonical units) to a coarse joint that stays is that joint. Unchanged when
    no coarse subtree lies wholly inside the inner box, or the cube has fewer joints there than
    the coarse joints it would replace (the stage adds detail; it never takes it away)."""
    positions, parents = np.asarray(positions, np.float64), np.asarray(parents, np.int64)
    gone = subtree_inside(parents, in_inner_box(positions, grid, margin)) & (parents >= 0)
    keep_cube = in_inner_box(cube_positions, grid, margin)
    if not gone.any() or not keep_cube.any():
        return positions, parents
    entries = np.unique(parents[gone & ~gone[np.maximum(parents, 0)]])
    stay = np.flatnonzero(~gone)
    # the cube's joints on top of a staying coarse joint are that joint
    near = np.linalg.norm(cube_positions[:, None] - positions[stay][None], axis=-1).min(axis=1) < merge
    keep_cube &= ~near
    if keep_cube.sum() < gone.sum():  # the cube adds detail or leaves the coarse tree as it is
        return positions, parents
    # the cube's tree on the joints kept, each joint hung from its nearest kept ancestor
    kept = np.flatnonzero(keep_cube)
    up = kept_ancestors(cube_parents, keep_cube)
    # pieces: kept joints grouped by their top (climbed all at once, a level a step)
    top = kept.copy()
    while (up[top] >= 0).any():
        top = np.where(up[top] >= 0, up[top], top)
    new_index = {int(j): len(stay) + i for i, j in enumerate(kept)}
    old_index = np.full(len(positions), -1)
    old_index[stay] = np.arange(len(stay))
    out_pos = np.concatenate([positions[stay], cube_positions[kept]])
    out_par = np.concatenate([np.where(parents[stay] >= 0, old_index[np.maximum(parents[stay], 0)], -1),
                              np.full(len(kept), -1)])
    for t in np.unique(top):
        members = kept[top == t]
        d = np.linalg.norm(cube_positions[members][:, None] - positions[entries][None], axis=-1)
        m, e = np.unravel_index(np.argmin(d), d.shape)
        for j, p in _reroot(up, members, members[m]).items():
            out_par[new_index[j]] = old_index[entries[e]] if p < 0 else new_index[p]
    return out_pos, out_par


def mirror_index(points: np.ndarray, plane, tolerance: float) -> np.ndarray:
    """(P,) the index of each of (P,3) ``points``' mirror image across ``plane`` among them: the
    nearest point to its reflection when that is within ``tolerance`` and the match is mutual;
    itself otherwise (a point on the plane, or one without a twin)."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, np.float64)
    d, k = cKDTree(points).query(plane.reflect(points))
    own = np.arange(len(points))
    return np.where((d < tolerance) & (k[k] == own), k, own)

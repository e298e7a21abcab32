"""Turning a game's bind-pose skeleton into a dataset rig: joints dropped with their skin and
children handed on, joints far outside the mesh, and the leaf bones' ends that formats storing
only each bone's head leave out (SuperTuxKart's .spm, OGRE's .skeleton)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..rig import Skeleton, reroot_forest, unique_names

#: A leaf bone's end is added only when it lies this far (× the character's size) from its head.
LEAF_END_MIN = 0.02
#: A joint deforms the character when it carries at least this share of the character's skin weight.
MIN_WEIGHT_SHARE = 1e-3
#: A joint further than this (× the character's size) outside its mesh is dropped.
FAR_OUTSIDE = 0.03


def finish_rig(verts: np.ndarray, faces: np.ndarray, joints: np.ndarray, parents: np.ndarray,
               weights: np.ndarray, names: list[str], keep: np.ndarray):
    """The rig of a game's bind pose from its (V,3) vertices, (F,3) faces and (J,3) joints with
    (J,) parents, (V,J) weights and names, keeping the joints where ``keep``: those joints
    dropped (:func:`drop_joints`), then the joints :data:`FAR_OUTSIDE` the mesh, the weights
    renormalized, the leaf bones' ends added (:func:`add_leaf_ends`), the faces wound outward.
    Returns ((F,3) faces, Skeleton with its weights, the dropped joints' names, whether the
    faces were flipped), or None when every kept joint lies far outside the mesh."""
    import trimesh

    joints, parents, weights = drop_joints(keep, joints, parents, weights)
    kept = [n for n, k in zip(names, keep) if k]
    dropped = [n for n, k in zip(names, keep) if not k]
    # a joint well outside the mesh moves a part that is not there (an IK target on a kart's
    # steering wheel): its children and skin go to its nearest kept ancestor
    outside = far_outside(joints, verts, faces, FAR_OUTSIDE * float(np.ptp(verts, axis=0).max()))
    if outside.all():
        return None
    joints, parents, weights = drop_joints(~outside, joints, parents, weights)
    dropped += [n for n, o in zip(kept, outside) if o]
    kept = [n for n, o in zip(kept, outside) if not o]
    weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-300)
    joints, parents, weights, end_names = add_leaf_ends(verts, faces, joints, parents, weights, kept)
    flipped = bool(trimesh.Trimesh(verts, faces, process=False).volume < 0)
    if flipped:
        faces = faces[:, ::-1]
    skel = Skeleton(unique_names([n.replace(" ", "_") for n in kept + end_names]), joints, parents,
                    sp.csr_matrix(weights)).validate()
    return np.ascontiguousarray(faces), skel, dropped, flipped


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

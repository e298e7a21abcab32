"""Coarser rigs of one character: the same mesh rigged at fewer levels of detail.

The paper's granularity (``data.targets.granularity``) belongs to a rig on its mesh: the 5th
percentile of the shape diameter where its bones run. A network can only learn it as a control
if it sees one shape rigged at several levels, each with its own value, and if a level's value
says which parts it rigs. So a coarser level drops the thin extremities by measured thickness:
at factor f, every tip-ward run of bones thinner than f × the full rig's granularity (a bone's
thickness: the median shape diameter of the surface points nearest to it). Whatever is left
runs through parts at least about f × g thick, so its granularity rises with f: over the 1,191
shard variants of 600 training creatures, level 1 (f = 1.3) raised it by a median 1.32×
(10th-90th percentile 1.10-1.61×) and level 2 (f = 2) by 1.91× (1.52-2.31×)
(``docs/granularity.md``). The first rule, by joint names (digits and chain tips), moved it by a
median 1.07×: the network saw one shape with almost one g and different joint counts. A level
that would keep fewer than ``MIN_KEPT`` of the joints (a worm is one thin part) is left out: the
control should thin a rig, not erase it.
"""

from __future__ import annotations

import numpy as np

#: Thickness thresholds of the coarser levels, in units of the full rig's granularity.
LEVEL_FACTORS = (1.3, 2.0)
#: The number of levels ``detail_levels`` returns at most: the full rig and the coarser ones.
LEVELS = 1 + len(LEVEL_FACTORS)
#: The least share of the full rig's joints a coarser level keeps.
MIN_KEPT = 0.4


def detail_levels(skel, points: np.ndarray, values: np.ndarray, step: float) -> list[np.ndarray]:
    """(J,) bool masks of the joints to drop, one per level from the full rig (all False) to the
    coarsest. ``skel`` and the (P,3) surface ``points`` with their (P,) shape ``values``
    (diameters, NaN where unknown) share a frame; bones are sampled every ``step``. A level that
    drops nothing more than the one before, or keeps fewer than ``MIN_KEPT`` of the joints, is
    left out, so the list has 1 to ``LEVELS`` masks, each dropping strictly more than the last."""
    from ..targets import granularity

    ok = np.isfinite(values)
    masks = [np.zeros(len(skel), dtype=bool)]
    if not ok.any() or len(skel) < 2:
        return masks
    g = granularity(skel, points, values, step)
    thickness = bone_diameters(skel, points[ok], values[ok], step)
    for factor in LEVEL_FACTORS:
        drop = thin_tips(skel.parents, thickness < factor * g)
        if drop.sum() > masks[-1].sum() and (~drop).sum() >= MIN_KEPT * len(skel):
            masks.append(drop)
    return masks


def bone_diameters(skel, points: np.ndarray, values: np.ndarray, step: float) -> np.ndarray:
    """(J,) the (lower) median shape diameter of the surface points nearest to the bone into each
    joint, sampled every ``step`` (the root: inf). ``points`` (P,3), ``values`` (P,) finite diameters, in
    the skeleton's frame."""
    from scipy.spatial import cKDTree

    child = np.flatnonzero(skel.parents >= 0)
    a, b = skel.positions[skel.parents[child]], skel.positions[child]
    n = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int), 1) + 1
    bone = np.repeat(np.arange(len(child)), n)
    t = np.arange(len(bone)) - np.repeat(np.cumsum(n) - n, n)
    samples = a[bone] + (t / (n[bone] - 1))[:, None] * (b - a)[bone]
    _, idx = cKDTree(points).query(samples)
    out = np.full(len(skel), np.inf)
    order = np.lexsort((values[idx], bone))  # per bone, its samples' diameters in increasing order
    start = np.cumsum(n) - n
    out[child] = values[idx][order][start + (n - 1) // 2]
    return out


def thin_tips(parents: np.ndarray, thin: np.ndarray) -> np.ndarray:
    """(J,) bool: the joints whose own bone and every bone below them are thin (``thin`` (J,)
    bool): the tip-ward suffixes of thin parts, never the root. A thick part beyond a thin one (a
    head beyond a thin neck) keeps the thin bones leading to it."""
    parents = np.asarray(parents)
    J = len(parents)
    depth = np.zeros(J, dtype=int)
    for _ in range(J):  # depth by relaxation: J passes at most (a chain), no loop over voxels
        new = np.where(parents >= 0, depth[np.maximum(parents, 0)] + 1, 0)
        if (new == depth).all():
            break
        depth = new
    gone = thin & (parents >= 0)
    has_kept_child = np.zeros(J, dtype=bool)
    for j in np.argsort(-depth, kind="stable"):  # children before parents
        if not gone[j]:
            if parents[j] >= 0:
                has_kept_child[parents[j]] = True
        elif has_kept_child[j]:
            gone[j] = False
            has_kept_child[parents[j]] = True
    return gone

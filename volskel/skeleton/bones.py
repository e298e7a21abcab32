"""Bones: minimum spanning tree over joints with costs integrated along the bone probability map."""

from __future__ import annotations

import numpy as np

#: Cost of a voxel outside the shape (per voxel crossed).
OUTSIDE_COST = 1e5
_EPS = 1e-6


def voxel_costs(bone_prob: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N,N,N) per-voxel cost: −log P_bone inside the shape, OUTSIDE_COST outside."""
    c = -np.log(np.clip(bone_prob, _EPS, 1.0))
    return np.where(mask, c, OUTSIDE_COST)


def segment_costs(a: np.ndarray, b: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """(S,) sum of ``cost`` over the voxels each segment a[s] -> b[s] crosses (continuous voxel
    coordinates, voxel centres at integers).

    Exact grid traversal (as Amanatides & Woo), vectorized over segments: the parameters where a
    segment crosses voxel faces (half-integer planes) along each axis are merged and sorted; each
    interval between consecutive crossings lies in one voxel, found from its midpoint.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = np.array(cost.shape)
    d = b - a
    S = len(a)
    lo = np.floor(np.minimum(a, b) + 0.5)  # first face plane index above the lower end
    hi = np.floor(np.maximum(a, b) + 0.5)
    span = (hi - lo).astype(int)  # faces crossed per axis
    m = int(span.max(initial=0))
    ts = [np.zeros((S, 1)), np.ones((S, 1))]
    if m > 0:
        k = np.arange(1, m + 1)
        for ax in range(3):
            planes = lo[:, ax:ax + 1] + k[None] - 0.5  # (S,m) face coordinates
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (planes - a[:, ax:ax + 1]) / d[:, ax:ax + 1]
            t[(k[None] > span[:, ax:ax + 1]) | ~np.isfinite(t)] = np.nan
            ts.append(t)
    t = np.sort(np.concatenate(ts, axis=1), axis=1)  # NaNs sort last
    mid = 0.5 * (t[:, 1:] + t[:, :-1])
    valid = np.isfinite(mid) & (t[:, 1:] - t[:, :-1] > 1e-12)
    pts = a[:, None] + np.where(valid, mid, 0.0)[..., None] * d[:, None]
    idx = np.clip(np.rint(pts).astype(int), 0, n - 1)
    c = cost[idx[..., 0], idx[..., 1], idx[..., 2]]
    return np.where(valid, c, 0.0).sum(axis=1)


def edge_cost_matrix(joints: np.ndarray, bone_prob: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(J,J) symmetric cost of a bone between every pair of joints (voxel coordinates)."""
    J = len(joints)
    i, j = np.triu_indices(J, k=1)
    cost = voxel_costs(bone_prob, mask)
    w = np.zeros((J, J))
    if len(i):
        w[i, j] = w[j, i] = segment_costs(joints[i], joints[j], cost)
    return w


def prim_tree(weights: np.ndarray, root: int) -> np.ndarray:
    """(J,) parent of each joint in Prim's minimum spanning tree of the complete graph with
    (J,J) edge ``weights``, grown from ``root`` (parent -1)."""
    J = len(weights)
    parent = np.full(J, -1, dtype=np.int64)
    in_tree = np.zeros(J, bool)
    in_tree[root] = True
    best = weights[root].copy()
    best_from = np.full(J, root)
    for _ in range(J - 1):
        cand = np.where(in_tree, np.inf, best)
        k = int(np.argmin(cand))
        parent[k] = best_from[k]
        in_tree[k] = True
        closer = weights[k] < best
        best = np.where(closer, weights[k], best)
        best_from = np.where(closer, k, best_from)
    return parent

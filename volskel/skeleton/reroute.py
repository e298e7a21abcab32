"""Bones that leave the body are bent back into it: joints are inserted where the body's path
between their two joints turns.

The spanning tree can only join the joints it is given. When the network misses a joint where a
part turns (the pelvis of a sitting character, whose legs stick out in front), the cheapest bone
between the two groups runs straight through the air. The body still joins them: the shortest
path between the two joints through the shape's voxels, weighted by −log P_bone so that it follows
the bone map, goes round through the missing joint. The path is simplified into a polyline
(Douglas–Peucker) until each piece is mostly inside, and its corners become the new joints.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..features.grid import Grid, neighbour_pairs
from .bones import outside_lengths, voxel_costs

#: A bone is bent when more than this share of its length is outside the mesh (the bad-bones
#: threshold of the evaluation).
OUTSIDE_SHARE = 0.25
#: ... and only when the body's path leaves the straight bone by at least this many voxels.
MIN_BEND = 1.5
#: Levels of splitting per bone (at most 2^levels - 1 new joints).
MAX_DEPTH = 2

def _voxel_graph(mask: np.ndarray, cost: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """26-connected graph over the (N,N,N) ``mask`` voxels: a step costs its length × (0.1 + the
    mean ``cost`` of its two voxels). Returns the graph, the (V,3) voxels of its nodes and the
    (N,N,N) node index of each voxel (-1 off the mask)."""
    vox, pairs, step = neighbour_pairs(mask)
    node = np.full(mask.shape, -1, np.int64)
    node[tuple(vox.T)] = np.arange(len(vox))
    c = cost[tuple(vox.T)]
    w = step * (0.1 + 0.5 * (c[pairs[:, 0]] + c[pairs[:, 1]]))
    r, k = pairs.T
    graph = sp.coo_matrix((np.r_[w, w], (np.r_[r, k], np.r_[k, r])), shape=(len(vox), len(vox))).tocsr()
    return graph, vox, node


def bend_outside_bones(pos: np.ndarray, parents: np.ndarray, mirror: np.ndarray, outside: np.ndarray,
                       bone_prob: np.ndarray, mask: np.ndarray, grid: Grid, surface: np.ndarray | None, inside_fn,
                       plane=None):
    """Insert joints into each bone more than OUTSIDE_SHARE outside the mesh at the corners of the
    shape's path between its two joints (:func:`_corners`); a bone whose ends the shape's voxels
    do not join, or whose path bends less than MIN_BEND voxels away from it, stays as it is.

    pos (J,3) canonical joints, parents (J,), outside (J,J) voxels of each bone's length outside
    the mesh (as :func:`.bones.bone_tree` returns it: exact for the tree's bones), mirror (J,) twins (itself on the plane; with a
    symmetric ``plane`` a bone and its mirror are bent alike, by mirrored joints). ``inside_fn``:
    canonical (P,3) -> (P,) bool. Returns (pos, parents, mirror) with the new joints appended.
    """
    child = np.flatnonzero(parents >= 0)
    if not len(child):
        return pos, parents, mirror
    vox = grid.to_voxel(pos)
    a, b = vox[parents[child]], vox[child]
    length = np.linalg.norm(b - a, axis=1)
    bad = np.flatnonzero(outside[parents[child], child] > OUTSIDE_SHARE * np.maximum(length, 1e-9))
    if not len(bad):
        return pos, parents, mirror
    symmetric = plane is not None
    if symmetric:  # one of each mirrored pair of bones: the one whose child is on the + side (or the plane)
        bad = bad[plane.side(pos[child[bad]]) >= -1e-9]
    graph, voxels, node = _voxel_graph(mask, voxel_costs(bone_prob, mask))
    ends = np.clip(np.rint(np.stack([a[bad], b[bad]], axis=1)).astype(np.int64), 0, grid.size - 1)
    src, dst = node[tuple(ends[:, 0].T)], node[tuple(ends[:, 1].T)]
    ok = (src >= 0) & (dst >= 0)
    if not ok.any():
        return pos, parents, mirror
    _, pred = dijkstra(graph, indices=src[ok], return_predecessors=True)
    pos, parents, mirror = pos.copy(), parents.copy(), mirror.copy()
    for row, k in enumerate(np.flatnonzero(ok)):
        path, n = [], dst[k]
        while n >= 0 and n != src[k]:
            path.append(n)
            n = pred[row, n]
        if n < 0 or len(path) < 2:
            continue  # the body does not join them: the bone stays as it is
        p = np.vstack([a[bad[k]], voxels[np.array(path[::-1][:-1])].astype(np.float64), b[bad[k]]])
        inside = inside_fn(grid.to_canonical(p))
        c = child[bad[k]]
        twin_c = mirror[c]
        # new joints from the parent's end towards the child, each inserted above the child
        for new in grid.to_canonical(_corners(p, inside, mask, surface, inside_fn, grid)):
            if symmetric and twin_c == c:  # then its parent is on the plane too: bent on it
                new = new - plane.side(new[None])[0] * plane.normal
            pos, parents, mirror = _insert(pos, parents, mirror, c, new)
            if symmetric and twin_c != c:
                pos, parents, mirror = _insert(pos, parents, mirror, twin_c, plane.reflect(new[None])[0])
                mirror[-1], mirror[-2] = len(pos) - 2, len(pos) - 1
    return pos, parents, mirror


def _corners(path: np.ndarray, inside: np.ndarray, mask, surface, inside_fn, grid, depth: int = MAX_DEPTH) -> np.ndarray:
    """(K,3) voxel points of ``path`` (P,3, its ends the bone's joints) where it must bend so that
    every piece is at most OUTSIDE_SHARE outside: Douglas–Peucker, splitting at the inside path
    voxel furthest from the chord while a piece is too far outside (at most ``depth`` levels)."""
    a, b = path[0], path[-1]
    length = np.linalg.norm(b - a)
    if depth == 0 or len(path) < 3:
        return np.zeros((0, 3))
    if outside_lengths(a[None], b[None], mask, surface, inside_fn, grid.to_canonical)[0] <= OUTSIDE_SHARE * max(length, 1e-9):
        return np.zeros((0, 3))
    d = b - a
    t = np.clip((path - a) @ d / max(d @ d, 1e-12), 0, 1)
    off = np.where(inside, np.linalg.norm(path - (a + t[:, None] * d), axis=1), -1.0)
    off[[0, -1]] = -1.0
    k = int(np.argmax(off))
    if off[k] < MIN_BEND:
        return np.zeros((0, 3))
    left = _corners(path[:k + 1], inside[:k + 1], mask, surface, inside_fn, grid, depth - 1)
    right = _corners(path[k:], inside[k:], mask, surface, inside_fn, grid, depth - 1)
    return np.vstack([left, path[k][None], right])


def _insert(pos, parents, mirror, child: int, at: np.ndarray):
    """A new joint at ``at`` between ``child`` and its parent (its own mirror for now)."""
    J = len(pos)
    parents = np.append(parents, parents[child])
    parents[child] = J
    return np.vstack([pos, at]), parents, np.append(mirror, J)

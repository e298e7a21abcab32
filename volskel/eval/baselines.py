"""Baseline skeletonizers, each turned into a joint tree the same way.

- ``mcf``: a mean-curvature-flow curve skeleton (skeletor's ``by_mean_curvature``, after
  Tagliasacchi et al. 2012, the algorithm behind CGAL's mesh skeletonization);
- ``thinning``: 3D voxel thinning of the interior voxels (scikit-image ``skeletonize``, Lee 1994);
- ``volskel-euclidean``: the paper's ablation, volskel's joints with a Euclidean MST (see eval.runner).

A curve skeleton is a graph of many nodes; :func:`curve_to_skeleton` keeps its branch points and
ends, adds joints along long branches every ``spacing``, and spans them with a tree.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

from ..rig import Skeleton

#: Joints along a branch: one every this fraction of the model's size.
BRANCH_SPACING = 0.12
#: Spurs (leaf branches) shorter than this fraction of the size are dropped.
MIN_SPUR = 0.04


def curve_to_skeleton(nodes: np.ndarray, edges: np.ndarray, size: float, spacing: float = BRANCH_SPACING,
                      min_spur: float = MIN_SPUR) -> Skeleton:
    """A joint tree from a curve-skeleton graph: (K,3) nodes, (E,2) edges, ``size`` the model's
    longest side. Joints: branch points, ends, and points every ``spacing`` × size along
    branches; bones follow the graph (its minimum spanning tree, so cycles are cut); root: the
    joint nearest the centroid of the nodes."""
    nodes = np.asarray(nodes, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    K = len(nodes)
    if K == 0:
        raise ValueError("empty curve skeleton")
    length = np.linalg.norm(nodes[edges[:, 0]] - nodes[edges[:, 1]], axis=1) + 1e-12
    G = sp.coo_matrix((length, (edges[:, 0], edges[:, 1])), shape=(K, K)).tocsr()
    G = G.maximum(G.T)
    # keep the biggest connected piece
    _, lab = connected_components(G, directed=False)
    big = np.bincount(lab).argmax()
    T = minimum_spanning_tree(G).tocsr()
    T = T.maximum(T.T)
    keep = lab == big
    T = T[keep][:, keep]
    pts = nodes[keep]
    adj = [list(T.indices[T.indptr[i]:T.indptr[i + 1]]) for i in range(len(pts))]
    deg = np.array([len(a) for a in adj])
    if len(pts) == 1 or deg.max() == 0:
        return Skeleton(["joint_01"], pts[:1], [-1])
    # walk branches between key nodes (degree != 2)
    key = deg != 2
    if not key.any():
        key[0] = True
    branches, seen = [], set()
    for s in np.flatnonzero(key):
        for n in adj[s]:
            if (s, n) in seen:
                continue
            path = [s, n]
            while not key[path[-1]]:
                a, b = path[-2], path[-1]
                path.append(adj[b][0] if adj[b][0] != a else adj[b][1])
            seen.add((path[-1], path[-2]))
            seen.add((s, n))
            branches.append(path)
    # drop short spurs ending in a leaf (noise of the curve skeleton)
    def blen(p):
        return float(np.linalg.norm(np.diff(pts[p], axis=0), axis=1).sum())

    spur = [b for b in branches if (deg[b[0]] == 1 or deg[b[-1]] == 1) and blen(b) < min_spur * size]
    if len(spur) < len(branches):
        branches = [b for b in branches if b not in spur]
    joint_nodes, bone_pairs = {}, []

    def jid(i):
        if i not in joint_nodes:
            joint_nodes[i] = len(joint_nodes)
        return joint_nodes[i]

    for b in branches:
        cum = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts[b], axis=0), axis=1))]
        n_mid = max(int(np.ceil(cum[-1] / (spacing * size) - 1e-9)) - 1, 0)  # bones no longer than spacing
        marks = [b[0]] + [b[int(np.argmin(np.abs(cum - t)))] for t in np.linspace(0, cum[-1], n_mid + 2)[1:-1]] + [b[-1]]
        marks = [m for k, m in enumerate(marks) if k == 0 or m != marks[k - 1]]
        for a, c in zip(marks[:-1], marks[1:]):
            bone_pairs.append((jid(a), jid(c)))
    if not bone_pairs:
        return Skeleton(["joint_01"], pts[:1], [-1])
    order = sorted(joint_nodes, key=joint_nodes.get)
    P = pts[order]
    J = len(P)
    e = np.array(bone_pairs)
    w = np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1) + 1e-9
    A = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(J, J)).tocsr()
    A = minimum_spanning_tree(A.maximum(A.T))
    A = A.maximum(A.T).tocsr()
    root = int(np.argmin(np.linalg.norm(P - pts.mean(axis=0), axis=1)))
    parents = np.full(J, -1, dtype=np.int64)
    seen_j = {root}
    stack = [root]
    while stack:
        j = stack.pop()
        for k in A.indices[A.indptr[j]:A.indptr[j + 1]]:
            if k not in seen_j:
                seen_j.add(k)
                parents[k] = j
                stack.append(k)
    # components the MST could not reach (disconnected joint sets) hang from their nearest joint
    from ..rig import reroot_forest

    parents = reroot_forest(parents, P)
    return Skeleton([f"joint_{i + 1:02d}" for i in range(J)], P, parents).validate()


def mcf_skeleton(vertices: np.ndarray, faces: np.ndarray) -> Skeleton:
    """Mean-curvature-flow curve skeleton (skeletor) -> joint tree, in the mesh's frame."""
    import skeletor as sk
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=True)
    mesh = sk.pre.fix_mesh(mesh, remove_disconnected=10, inplace=False)
    size = float(np.ptp(mesh.vertices, axis=0).max())
    skel = sk.skeletonize.by_mean_curvature(mesh, time_lim=60, progress=False)
    return curve_to_skeleton(np.asarray(skel.vertices), np.asarray(skel.edges), size)


def thinning_skeleton(vertices: np.ndarray, faces: np.ndarray, grid: int = 88) -> Skeleton:
    """3D thinning of the interior voxels (winding number) -> joint tree, in the mesh's frame."""
    from skimage.morphology import skeletonize

    from ..features.grid import grid_for_bounds, neighbour_pairs
    from ..features.sdf import solid_voxels

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    g = grid_for_bounds(np.stack([v.min(0), v.max(0)]), grid)
    solid = solid_voxels(v, f, g)
    thin = skeletonize(solid)
    if not thin.any():
        # scikit-image's 3D thinning can delete a whole blob of even thickness (scikit-image
        # issues #3757, #6513): thinning it one voxel thinner along each axis changes the parity
        odd = solid & np.roll(solid, 1, 0) & np.roll(solid, 1, 1) & np.roll(solid, 1, 2)
        thin = skeletonize(odd)
    if not thin.any():
        raise ValueError("thinning left no voxels")
    ijk, edges, _ = neighbour_pairs(thin)
    return curve_to_skeleton(g.to_canonical(ijk), edges, float(np.ptp(v, axis=0).max()))

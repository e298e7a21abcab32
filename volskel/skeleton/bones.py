"""Bones: minimum spanning tree over joints with costs integrated along the bone probability map.

A candidate bone costs the paper's −Σ log P_bone over the voxels it crosses plus a penalty per
unit of its length outside the mesh. The outside length is measured on sub-voxel samples: a
sample in a voxel of neither interior nor surface is outside; one in a surface voxel asks the
exact mesh (|winding number| < 0.5), so a bone across the gap between two legs that touch at the
grid's resolution is outside too. The penalty dominates every in-shape cost, so the tree
first minimizes its length in the air: separate parts (a hat, loose eyes, a kart) still hang on
by the bone with the least length outside.
"""

from __future__ import annotations

import numpy as np

#: Cost per voxel of bone length outside the mesh: above any tree of in-shape bones (at most
#: 200 joints × a grid diagonal of voxels × −log 1e-6 ≈ 3e5), so ~1/30 voxel in the air costs more.
OUTSIDE_COST_PER_VOXEL = 1e7
#: Sub-voxel samples per voxel of length for the outside test.
SAMPLES_PER_VOXEL = 4
#: Bones per joint costed against the mesh before the first tree (:func:`bone_tree`).
SEEDS_PER_JOINT = 3
_EPS = 1e-6


def voxel_costs(bone_prob: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N,N,N) per-voxel cost −log P_bone (P taken as 0 outside the mask)."""
    return -np.log(np.clip(np.where(mask, bone_prob, 0.0), _EPS, 1.0))


def outside_lengths(a: np.ndarray, b: np.ndarray, mask: np.ndarray, surface: np.ndarray | None = None,
                    inside_fn=None, to_canonical=None) -> np.ndarray:
    """(S,) length (voxels) of each segment a[s] -> b[s] (continuous voxel coordinates) outside
    the shape, from SAMPLES_PER_VOXEL midpoint samples per voxel of length.

    A sample in a voxel outside ``mask`` is outside. With ``inside_fn`` (canonical (P,3) -> (P,)
    bool) and ``to_canonical`` (voxel -> canonical coordinates), a sample in a ``surface`` voxel
    (or any mask voxel when ``surface`` is None) is outside when the mesh says so; interior voxels
    are inside throughout.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(np.ceil(length * SAMPLES_PER_VOXEL).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(a)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    t = (k + 0.5) / n[seg]
    pts = a[seg] + t[:, None] * (b - a)[seg]
    idx = np.clip(np.rint(pts).astype(np.int64), 0, np.array(mask.shape) - 1)
    outside = ~mask[idx[:, 0], idx[:, 1], idx[:, 2]]
    if inside_fn is not None:
        ask = ~outside if surface is None else (~outside & surface[idx[:, 0], idx[:, 1], idx[:, 2]])
        if ask.any():
            outside[ask] = ~inside_fn(to_canonical(pts[ask]))
    count = np.bincount(seg, weights=outside.astype(np.float64), minlength=len(a))
    return count / n * length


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


def edge_cost_matrix(joints: np.ndarray, bone_prob: np.ndarray, mask: np.ndarray, surface: np.ndarray | None = None,
                     inside_fn=None, to_canonical=None) -> tuple[np.ndarray, np.ndarray]:
    """(J,J) symmetric cost of a bone between every pair of joints (voxel coordinates):
    −Σ log P_bone over the voxels crossed + OUTSIDE_COST_PER_VOXEL × the length outside; and
    (J,J) that outside length in voxels. Arguments as in :func:`outside_lengths`."""
    J = len(joints)
    i, j = np.triu_indices(J, k=1)
    w = np.zeros((J, J))
    out = np.zeros((J, J))
    if len(i):
        out[i, j] = out[j, i] = outside_lengths(joints[i], joints[j], mask, surface, inside_fn, to_canonical)
        w[i, j] = w[j, i] = segment_costs(joints[i], joints[j], voxel_costs(bone_prob, mask)) \
            + OUTSIDE_COST_PER_VOXEL * out[i, j]
    return w, out


def bone_tree(joints: np.ndarray, bone_prob: np.ndarray, mask: np.ndarray, grow, surface: np.ndarray | None = None,
              inside_fn=None, to_canonical=None, mirror: np.ndarray | None = None,
              seeds_per_joint: int = SEEDS_PER_JOINT) -> tuple[np.ndarray, np.ndarray]:
    """(J,) parents of the tree ``grow`` ((J,J) costs -> (J,) parents: :func:`prim_tree` or
    :func:`symmetric_tree`) picks on the costs of :func:`edge_cost_matrix`, asking the mesh only
    about the bones that can matter.

    The exact test only ever adds outside length, so the mask-only cost is a lower bound on every
    bone's cost. Each joint's ``seeds_per_joint`` cheapest bones (by that bound) and the tree's
    bones are costed exactly, and the tree is grown again until all its bones are exact: then no
    other tree is cheaper, since each costs at least its bound. Each stage of ``grow`` is a
    minimum spanning tree (Prim from the plane's tree is one over the contracted graph), so the
    argument holds per stage and the tree is the one full costing gives (up to exact ties). A
    bone's ``mirror`` image (``mirror`` (J,) joint twins) is costed with it, because
    :func:`symmetric_tree` averages the two. With ``inside_fn`` None, the mask-only costs.
    Also returns (J,J) the outside lengths (voxels) it used: exact for the tree's bones.
    """
    J = len(joints)
    # ties (e.g. two bones through the same outside voxels) go to the shorter bone
    tie = 1e-6 * np.linalg.norm(joints[:, None] - joints[None], axis=-1)
    in_shape, out = np.zeros((J, J)), np.zeros((J, J))
    i, j = np.triu_indices(J, k=1)
    if len(i):
        in_shape[i, j] = in_shape[j, i] = segment_costs(joints[i], joints[j], voxel_costs(bone_prob, mask))
        out[i, j] = out[j, i] = outside_lengths(joints[i], joints[j], mask)
    w = in_shape + OUTSIDE_COST_PER_VOXEL * out + tie
    if inside_fn is None or J < 2:
        return grow(w), out
    exact = np.eye(J, dtype=bool)
    mirror = np.arange(J) if mirror is None else mirror
    order = np.argsort(w + np.where(exact, np.inf, 0.0), axis=1)[:, :min(seeds_per_joint, J - 1)]
    ask = np.zeros((J, J), bool)
    ask[np.repeat(np.arange(J), order.shape[1]), order.ravel()] = True
    while True:
        ask |= ask.T
        ask |= ask[np.ix_(mirror, mirror)]
        a, b = np.nonzero(np.triu(ask & ~exact, k=1))
        if len(a):
            out[a, b] = out[b, a] = outside_lengths(joints[a], joints[b], mask, surface, inside_fn, to_canonical)
            exact[a, b] = exact[b, a] = True
            w = in_shape + OUTSIDE_COST_PER_VOXEL * out + tie
        parents = grow(w)
        child = np.flatnonzero(parents >= 0)
        ask = np.zeros((J, J), bool)
        ask[child, parents[child]] = True
        if (exact | ~ask).all():
            return parents, out


def prim_tree(weights: np.ndarray, root: int, allowed: np.ndarray | None = None,
              parent: np.ndarray | None = None) -> np.ndarray:
    """(J,) parent of each joint in Prim's minimum spanning tree of the complete graph with
    (J,J) edge ``weights``, grown from ``root`` (parent -1).

    ``allowed`` (J,) bool restricts the tree to those joints (the others keep parent -1);
    ``parent`` (J,) continues an existing tree: joints with a parent, and the root, are in it.
    """
    J = len(weights)
    allowed = np.ones(J, bool) if allowed is None else allowed.copy()
    parent = np.full(J, -1, dtype=np.int64) if parent is None else parent.copy()
    in_tree = parent >= 0
    in_tree[root] = True
    members = np.flatnonzero(in_tree)
    sub = weights[members]
    best_i = np.argmin(sub, axis=0)
    best = sub[best_i, np.arange(J)]
    best_from = members[best_i]
    for _ in range(int((allowed & ~in_tree).sum())):
        cand = np.where(in_tree | ~allowed, np.inf, best)
        k = int(np.argmin(cand))
        parent[k] = best_from[k]
        in_tree[k] = True
        closer = weights[k] < best
        best = np.where(closer, weights[k], best)
        best_from = np.where(closer, k, best_from)
    return parent


def symmetric_tree(weights: np.ndarray, root: int, mirror: np.ndarray, side: np.ndarray) -> np.ndarray:
    """(J,) parents of a spanning tree that is its own mirror image: every bone's mirror is a bone.

    ``mirror`` (J,) is each joint's mirror twin (itself on the plane), ``side`` (J,) its signed
    distance to the plane. The joints on the plane are joined first among themselves (a tree that
    is its own mirror cannot join them through a side joint), then the joints of the positive
    side are added by Prim's rule, and the other side copies them: parent(m(j)) = m(parent(j)).
    The cost of a bone is the mean of its own and its mirror's, so the choice never depends on
    which side was searched. Without joints on the plane, the root (then on one side) is joined
    to its twin, a bone that is its own mirror image, and the root's side grows from both.
    """
    J = len(weights)
    centre = mirror == np.arange(J)
    if J < 2 or (not centre[root] and centre.any()):
        return prim_tree(weights, root)
    w = 0.5 * (weights + weights[np.ix_(mirror, mirror)])
    if centre[root]:
        parent = prim_tree(w, root, allowed=centre)
        grown = side > 0
    else:
        parent = np.full(J, -1, dtype=np.int64)
        parent[mirror[root]] = root
        grown = side * side[root] > 0
    parent = prim_tree(w, root, allowed=centre | grown, parent=parent)
    other = np.flatnonzero(~centre & ~grown & (np.arange(J) != mirror[root]))
    parent[other] = mirror[parent[mirror[other]]]
    return parent

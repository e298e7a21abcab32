"""The skeleton data model shared by every stage: joints, their tree, optional skin weights."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .errors import InputError

_NAME_OK = re.compile(r"^\S+$")
#: Evenly spaced samples per bone (both joints included) where a bone's share outside its mesh is
#: measured (the evaluation's ``bone_out`` and ``bad_bones``, the extraction's snapped tips).
BONE_OUT_SAMPLES = 24
#: A bone is bad when more than this share of its samples lies outside the mesh.
BAD_BONE_OUTSIDE = 0.25


@dataclass
class Skeleton:
    """A rooted joint tree.

    names: J unique joint names without whitespace.
    positions: (J,3) float64 joint positions (rest pose), in the frame of the mesh they rig.
    parents: (J,) int64 parent index per joint, -1 for the one root.
    weights: optional (V,J) scipy.sparse CSR skin weights, rows summing to 1 for skinned vertices.
    """

    names: list[str]
    positions: np.ndarray
    parents: np.ndarray
    weights: sp.csr_matrix | None = field(default=None, repr=False)

    def __post_init__(self):
        self.names = [str(n) for n in self.names]
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        if self.weights is not None:
            self.weights = sp.csr_matrix(self.weights, dtype=np.float64)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def root(self) -> int:
        return int(np.flatnonzero(self.parents < 0)[0])

    @property
    def bones(self) -> np.ndarray:
        """(B,2) int64 (parent, child) index pairs, one per non-root joint."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[child], child], axis=1)

    def children(self, j: int) -> np.ndarray:
        return np.flatnonzero(self.parents == j)

    def depth_first(self) -> list[int]:
        """Joint indices in depth-first order from the root, children in index order."""
        order, stack = [], [self.root]
        kids = {j: [] for j in range(len(self))}
        for c in np.flatnonzero(self.parents >= 0):
            kids[int(self.parents[c])].append(int(c))
        while stack:
            j = stack.pop()
            order.append(j)
            stack.extend(reversed(kids[j]))
        return order

    def validate(self) -> "Skeleton":
        """Raise InputError unless: at least one joint, one root, a tree (every joint reaches the
        root, no cycles), finite coordinates, unique names without whitespace, weights of shape
        (V, J) that are non-negative. Returns self."""
        J = len(self.names)
        if J == 0:
            raise InputError("skeleton has no joints")
        if self.positions.shape != (J, 3) or self.parents.shape != (J,):
            raise InputError(f"skeleton arrays disagree: {J} names, positions {self.positions.shape}, parents {self.parents.shape}")
        if not np.isfinite(self.positions).all():
            raise InputError("skeleton has NaN or Inf joint coordinates")
        bad = [n for n in self.names if not _NAME_OK.match(n)]
        if bad:
            raise InputError(f"joint name {bad[0]!r} is empty or contains whitespace")
        if len(set(self.names)) != J:
            dup = next(n for n in self.names if self.names.count(n) > 1)
            raise InputError(f"joint name {dup!r} is used twice")
        roots = np.flatnonzero(self.parents < 0)
        if len(roots) != 1:
            raise InputError(f"skeleton must have exactly one root, found {len(roots)}")
        if (self.parents >= J).any() or (self.parents < -1).any():
            raise InputError("skeleton parent index out of range")
        if len(self.depth_first()) != J:
            raise InputError("skeleton is not a tree (a cycle or a joint not connected to the root)")
        if self.weights is not None:
            if self.weights.shape[1] != J:
                raise InputError(f"skin weights have {self.weights.shape[1]} columns for {J} joints")
            if self.weights.nnz and self.weights.data.min() < 0:
                raise InputError("skin weights must be non-negative")
        return self

    def with_positions(self, positions: np.ndarray) -> "Skeleton":
        """A copy with new (J,3) positions (e.g. mapped to another frame)."""
        return Skeleton(list(self.names), positions, self.parents.copy(), self.weights)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def without(self, drop) -> "Skeleton":
        """A copy without the joints ``drop`` (indices or a (J,) bool mask; never the root): each
        kept joint hangs from its nearest kept ancestor, and a dropped joint's skin weight goes to
        that ancestor too. Kept joints keep their order, names and positions."""
        gone = np.zeros(len(self), dtype=bool)
        gone[np.asarray(drop)] = True
        if gone[self.root]:
            raise ValueError("cannot drop the root joint")
        anchor = np.arange(len(self))  # nearest kept ancestor-or-self of every joint
        while gone[anchor].any():
            anchor = np.where(gone[anchor], self.parents[anchor], anchor)
        keep = np.flatnonzero(~gone)
        column = -np.ones(len(self), dtype=np.int64)
        column[keep] = np.arange(len(keep))
        parents = self.parents[keep]
        parents = np.where(parents >= 0, column[anchor[np.maximum(parents, 0)]], -1)
        weights = None
        if self.weights is not None:
            to_kept = sp.csr_matrix((np.ones(len(self)), (np.arange(len(self)), column[anchor])), shape=(len(self), len(keep)))
            weights = self.weights @ to_kept
        return Skeleton([self.names[j] for j in keep], self.positions[keep], parents, weights)


@dataclass
class Animation:
    """A motion of a skeleton, frame by frame, in pose.py's convention.

    local_rotations: (F,J,3,3) each joint's rotation about its own rest position relative to its
    parent's, in the rig's (rest) axes: the world rotation of joint j is its parent's times this.
    root_translation: (F,3) how far the root has moved from its rest position, in the rig's frame.
    frame_time: seconds between frames. name: the clip's name.
    """

    local_rotations: np.ndarray
    root_translation: np.ndarray
    frame_time: float
    name: str = "motion"

    def __len__(self) -> int:
        return len(self.local_rotations)


def kept_ancestors(parents: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(J,) the nearest ancestor of each joint of the tree ``parents`` that (J,) bool ``keep``
    keeps, -1 where none does: whom a joint hangs from once the others are gone."""
    parents = np.asarray(parents, dtype=np.int64)
    up = parents.copy()
    while True:
        lost = (up >= 0) & ~keep[np.maximum(up, 0)]
        if not lost.any():
            return up
        up[lost] = parents[up[lost]]


def joint_lca(parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J,J) bool ancestors (``anc[j, m]``: m is j or above it) and (J,J) the lowest common
    ancestor of every two joints of a rooted tree given by its (J,) ``parents``."""
    parents = np.asarray(parents, dtype=np.int64)
    J = len(parents)
    climb = [np.arange(J)]  # climb[k][j]: the joint k levels above j (-1 past the root)
    while len(climb) <= J and (climb[-1] >= 0).any():
        up = climb[-1]
        climb.append(np.where(up >= 0, parents[np.maximum(up, 0)], -1))
    climb = np.stack(climb[:-1], axis=1)
    depth = (climb >= 0).sum(axis=1) - 1
    anc = np.zeros((J, J), dtype=bool)
    j, k = np.nonzero(climb >= 0)
    anc[j, climb[j, k]] = True
    shared = anc.astype(np.float64) @ anc.T.astype(np.float64)  # common ancestors: the LCA's depth + 1
    # levels to climb from j to the LCA (two trees of a forest share none: then j's own root)
    lift = np.minimum(depth[:, None] - (np.rint(shared).astype(np.int64) - 1), depth[:, None])
    return anc, climb[np.arange(J)[:, None], lift]


def reroot_forest(parents: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Make a forest of joints one tree: the root with most descendants stays the root; every
    other root (largest subtree first) is attached to its nearest joint of the growing tree.
    Returns new (J,) parents."""
    parents = np.asarray(parents, dtype=np.int64).copy()
    roots = list(np.flatnonzero(parents < 0))
    if len(roots) <= 1:
        return parents

    def subtree(r):
        members, stack = [], [r]
        while stack:
            j = stack.pop()
            members.append(j)
            stack.extend(np.flatnonzero(parents == j).tolist())
        return members

    trees = sorted(((subtree(r), r) for r in roots), key=lambda t: -len(t[0]))
    main = list(trees[0][0])
    for members, r in trees[1:]:
        parents[r] = main[int(np.argmin(np.linalg.norm(positions[main] - positions[r], axis=1)))]
        main.extend(members)
    return parents


def unique_names(names: list[str]) -> list[str]:
    """Names that satisfy :meth:`Skeleton.validate`: whitespace runs become '_', empty names
    'joint', repeats get a suffix (_2, _3, ...)."""
    out, seen = [], set()
    for n in names:
        base = "_".join(str(n).split()) or "joint"
        cand, k = base, 1
        while cand in seen:
            k += 1
            cand = f"{base}_{k}"
        seen.add(cand)
        out.append(cand)
    return out


def main_children(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(J,) the child each joint's bone points at, -1 for leaves, for (J,3) ``positions`` and
    (J,) ``parents`` of a tree.

    The main child of a branching joint is the one that best continues the bone into the joint
    (the neck, not an arm, at the chest; the middle finger at the hand); at the root, which has
    no incoming bone, the child with the largest subtree (the spine, not a leg, at the hips).
    """
    skel = Skeleton([f"j{j}" for j in range(len(parents))], positions, parents)
    J = len(skel)
    size = np.ones(J, np.int64)
    order = skel.depth_first()
    for j in reversed(order):
        if skel.parents[j] >= 0:
            size[skel.parents[j]] += size[j]
    main = np.full(J, -1, np.int64)
    for j in range(J):
        kids = skel.children(j)
        if len(kids) == 0:
            continue
        p = skel.parents[j]
        out = skel.positions[kids] - skel.positions[j]
        incoming = skel.positions[j] - skel.positions[p] if p >= 0 else np.zeros(3)
        if p >= 0 and np.linalg.norm(incoming) > 0:
            align = out @ incoming / np.maximum(np.linalg.norm(out, axis=1) * np.linalg.norm(incoming), 1e-300)
            main[j] = kids[int(np.argmax(align))]
        else:
            main[j] = kids[int(np.argmax(size[kids]))]  # first of equals: lowest index
    return main


def bone_frames(skel: Skeleton, character: np.ndarray | None = None) -> np.ndarray:
    """(J,3,3) rest-pose rotation of every joint, columns = its local X, Y, Z axes in the rig's frame.

    Y points at the main child (:func:`main_children`); a leaf continues its parent's bone; X is
    the character's left axis made perpendicular to Y (its front axis for a bone that runs
    within 25° of left-right, e.g. an arm in T-pose), so mirrored limbs get mirrored rolls and a
    chain's roll does not twist; Z = X × Y. A joint with no direction (a lone joint, a bone of zero
    length) takes its parent's frame. ``character`` (3,3): rows are the character's left, up and
    front axes in the rig's frame (identity: +x left, +y up, +z front).
    """
    character = np.eye(3) if character is None else np.asarray(character, dtype=np.float64)
    left, up, front = character
    J = len(skel)
    main = main_children(skel.positions, skel.parents)
    pos, parents = skel.positions, skel.parents
    scale = max(float(np.ptp(pos, axis=0).max()), 1e-300)
    y = np.zeros((J, 3))
    has = main >= 0
    y[has] = pos[main[has]] - pos[has]
    leaf = ~has & (parents >= 0)
    y[leaf] = pos[leaf] - pos[parents[leaf]]
    length = np.linalg.norm(y, axis=1)
    ok = length > 1e-9 * scale
    y[ok] /= length[ok, None]
    ref = np.where((np.abs(y @ left) > np.cos(np.radians(25)))[:, None], front, left)
    x = ref - (ref * y).sum(axis=1, keepdims=True) * y
    x[ok] /= np.linalg.norm(x[ok], axis=1, keepdims=True)
    frames = np.zeros((J, 3, 3))
    frames[:, :, 0], frames[:, :, 1], frames[:, :, 2] = x, y, np.cross(x, y)
    for j in skel.depth_first():  # parents before children
        if not ok[j]:
            frames[j] = frames[parents[j]] if parents[j] >= 0 else np.stack([left, up, front], axis=1)
    return frames


def segment_samples(a: np.ndarray, b: np.ndarray, samples: int = BONE_OUT_SAMPLES) -> np.ndarray:
    """(B, samples, 3) evenly spaced points on each segment from (B,3) ``a`` to (B,3) ``b``, both
    ends included."""
    t = np.linspace(0.0, 1.0, samples)
    return a[:, None] + t[None, :, None] * (b - a)[:, None]

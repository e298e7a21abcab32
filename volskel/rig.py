"""The skeleton data model shared by every stage: joints, their tree, optional skin weights."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .errors import InputError

_NAME_OK = re.compile(r"^\S+$")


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

"""Small array helpers shared by the stages."""

from __future__ import annotations

import numpy as np


def unique_rows(a: np.ndarray, return_index: bool = False, return_inverse: bool = False):
    """``np.unique(a, axis=0, ...)`` for a (N,K) array: the same rows in the same (lexicographic)
    order, first-occurrence ``index`` and (N,) ``inverse`` when asked.

    Written here because numpy's axis=0 path views each row as one structured element and sorts
    those (~25× slower than a lexsort of the columns: 0.25 s for a 42k-face mesh's edges).
    """
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"unique_rows wants a 2-D array, got shape {a.shape}")
    order = np.lexsort(a.T[::-1]) if len(a) else np.zeros(0, np.int64)  # stable: ties keep input order
    s = a[order]
    new = np.ones(len(a), bool)
    if len(a) > 1:
        new[1:] = np.any(s[1:] != s[:-1], axis=1)
    out = (s[new],)
    if return_index:
        out += (order[new],)
    if return_inverse:
        inverse = np.empty(len(a), np.int64)
        inverse[order] = np.cumsum(new) - 1
        out += (inverse,)
    return out[0] if len(out) == 1 else out


def referenced(indices: np.ndarray, n: int = 0, return_inverse: bool = False):
    """``np.unique(indices)`` for non-negative integers below ``n`` or so (a mesh's faces): the
    sorted distinct values, int64, and with ``return_inverse`` each entry's position among them
    (same shape as ``indices``).

    From a count rather than a sort: 0.5 ms against np.unique's 13 ms for a 35k-face mesh's
    faces, which every prediction asks for four times (loading, normalization, cleaning).
    """
    indices = np.asarray(indices).astype(np.int64, copy=False)  # an empty float array counts too
    used = np.bincount(indices.ravel(), minlength=n) > 0
    values = np.flatnonzero(used).astype(np.int64)
    if not return_inverse:
        return values
    return values, (np.cumsum(used, dtype=np.int64) - 1)[indices]


def normalized_rows(w: np.ndarray) -> np.ndarray:
    """(N,K) ``w`` with each row divided by its sum; rows summing to zero (or less) stay zero."""
    total = w.sum(axis=1, keepdims=True)
    return np.divide(w, total, out=np.zeros_like(w), where=total > 0)


def unit_vectors(v) -> np.ndarray:
    """(...,D) ``v`` as float64, scaled to unit length along its last axis; vectors shorter than
    1e-12 are divided by 1e-12 instead (a zero vector stays zero)."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)

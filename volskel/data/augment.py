"""Augmentation as in the paper: anisotropic scaling, and posing by random joint rotations
applied through the skin weights (linear blend skinning), mirrored joints rotated alike."""

from __future__ import annotations

import igl
import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..rig import Skeleton
from ..skin.pose import pose

#: Angle range of the random joint rotations (degrees).
POSE_ANGLES = (30.0, 50.0)
#: Per-axis scale range.
SCALE_RANGE = (0.5, 1.5)
#: Reject a posed variant when this fraction of its surface lies inside the rest of the mesh.
MAX_SELF_INTERSECTION = 0.04


def mirror_pairs(skel: Skeleton, tolerance: float = 0.02) -> np.ndarray:
    """(J,) index of each joint's mirror image across x = 0 (itself on the plane or unpaired).

    Geometric, so it works for any rig: joint j pairs with k when k lies within ``tolerance`` ×
    the skeleton's size of j mirrored, and j is the same for k."""
    p = skel.positions
    size = max(float(np.ptp(p, axis=0).max()), 1e-9)
    d, k = cKDTree(p).query(p * [-1.0, 1.0, 1.0])
    pair = np.where(d < tolerance * size, k, np.arange(len(p)))
    mutual = pair[pair] == np.arange(len(p))
    return np.where(mutual, pair, np.arange(len(p)))


def random_rotations(skel: Skeleton, rng: np.random.Generator, fraction: float = 0.35,
                     angles=POSE_ANGLES, symmetric: bool = True) -> np.ndarray:
    """(J,3,3) local rotations: a random ``fraction`` of the non-leaf joints turn by U(angles)
    degrees about a random axis; with ``symmetric``, a joint's mirror gets the mirrored rotation."""
    J = len(skel)
    R = np.tile(np.eye(3), (J, 1, 1))
    has_child = np.zeros(J, bool)
    has_child[skel.parents[skel.parents >= 0]] = True
    pair = mirror_pairs(skel) if symmetric else np.arange(J)
    M = np.diag([-1.0, 1.0, 1.0])
    done = np.zeros(J, bool)
    for j in rng.permutation(J):
        if done[j] or not has_child[j] or rng.random() > fraction:
            continue
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rot = Rotation.from_rotvec(axis * np.radians(rng.uniform(*angles))).as_matrix()
        R[j] = rot
        done[j] = True
        k = pair[j]
        if k != j:
            R[k] = M @ rot @ M  # the mirror image of the rotation
            done[k] = True
        elif symmetric:
            # a joint on the mirror plane keeps the pose symmetric only by turning about x
            sign = 1.0 if rng.random() < 0.5 else -1.0
            R[j] = Rotation.from_rotvec([sign * np.radians(rng.uniform(*angles)), 0.0, 0.0]).as_matrix()
    return R


def self_intersection(vertices: np.ndarray, faces: np.ndarray, samples: int = 3000, seed: int = 0) -> float:
    """Fraction of surface points (pushed 1% of the size outward) that lie inside the mesh by the
    generalized winding number: ~0 for a clean surface, large where parts pass through each other."""
    rng = np.random.default_rng(seed)
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    ok = area > 0
    if not ok.any():
        return 0.0
    pick = rng.choice(np.flatnonzero(ok), min(samples, int(ok.sum())), p=area[ok] / area[ok].sum())
    centers = tri[pick].mean(axis=1) + 0.01 * np.ptp(vertices, axis=0).max() * n[pick] / area[pick, None]
    wn = igl.fast_winding_number(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64), centers)
    return float(np.mean(wn > 0.5))


def random_scale(rng: np.random.Generator, lo: float = SCALE_RANGE[0], hi: float = SCALE_RANGE[1]) -> np.ndarray:
    """(3,) per-axis scale factors, each U(lo, hi)."""
    return rng.uniform(lo, hi, 3)


def augment(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton, rng: np.random.Generator,
            max_tries: int = 4) -> tuple[np.ndarray, Skeleton, dict] | None:
    """One augmented variant: random posing (if the rig has weights), then anisotropic scaling.
    Returns (vertices, skeleton, info) or None when every try self-intersects too much."""
    symmetric = bool((mirror_pairs(skel) != np.arange(len(skel))).any())
    base = self_intersection(vertices, faces)
    for attempt in range(max_tries):
        v, s = vertices, skel
        info = {"posed": False}
        if skel.weights is not None:
            R = random_rotations(skel, rng, symmetric=symmetric)
            v, s = pose(vertices, skel, R)
            inter = self_intersection(v, faces)
            if inter > base + MAX_SELF_INTERSECTION:
                continue
            info = {"posed": True, "self_intersection": round(inter, 4), "tries": attempt + 1}
        k = random_scale(rng)
        info["scale"] = [round(float(x), 4) for x in k]
        return v * k, s.with_positions(s.positions * k), info
    return None

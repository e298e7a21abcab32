"""Bilateral symmetry of a normalized mesh about a plane near x = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..parallel import cpu_budget

#: Reflected samples must land this close (canonical units, ~1 voxel at 88³) to count as matched.
MATCH_TOLERANCE = 0.012
#: Fraction of matched samples above which a mesh is called symmetric.
SYMMETRIC_SCORE = 0.8
#: The refined plane may tilt at most this far from x = 0 (degrees).
MAX_TILT_DEG = 15.0


@dataclass(frozen=True)
class SymmetryPlane:
    """The plane {p : normal · p = offset} in canonical coordinates; normal (3,) unit, close to +x.
    score: fraction of surface samples whose mirror image lies on the surface; symmetric: score
    above SYMMETRIC_SCORE."""

    normal: np.ndarray
    offset: float
    score: float
    symmetric: bool

    def reflect(self, points: np.ndarray) -> np.ndarray:
        """(P,3) points mirrored across the plane."""
        p = np.asarray(points, dtype=np.float64)
        d = p @ self.normal - self.offset
        return p - 2.0 * d[:, None] * self.normal

    def side(self, points: np.ndarray) -> np.ndarray:
        """(P,) signed distance of points to the plane (positive on the +x side)."""
        return np.asarray(points, dtype=np.float64) @ self.normal - self.offset


def detect_symmetry(points: np.ndarray, tolerance: float = MATCH_TOLERANCE, iterations: int = 8,
                    max_points: int = 20_000, seed: int = 0) -> SymmetryPlane:
    """Detect bilateral symmetry of canonical-frame surface samples (P,3) (area-uniform).

    Starts from x = 0 and refines the plane by a few closest-point iterations (midpoints of
    matched pairs lie on the plane, their differences along its normal), restricted to matches
    within 4 × tolerance and to tilts below MAX_TILT_DEG. The score is evaluated on the final plane.
    """
    rng = np.random.default_rng(seed)
    p = np.asarray(points, dtype=np.float64)
    if len(p) > max_points:
        p = p[rng.choice(len(p), max_points, replace=False)]
    tree = cKDTree(p)
    plane = SymmetryPlane(np.array([1.0, 0.0, 0.0]), 0.0, 0.0, False)
    for _ in range(iterations):
        # only matches within 4 × tolerance count: the bound lets the tree give up on far points
        # (a mirror image off the surface), the same matches in a fraction of the time
        dist, idx = tree.query(plane.reflect(p), distance_upper_bound=4 * tolerance, workers=cpu_budget())
        ok = (dist < 4 * tolerance) & (np.abs(plane.side(p)) > tolerance)
        if ok.sum() < 50:
            break
        a, b = p[ok], p[idx[ok]]
        diff = a - b
        diff *= np.sign(diff @ plane.normal)[:, None]
        normal = diff.sum(axis=0)
        normal /= np.linalg.norm(normal)
        if np.degrees(np.arccos(np.clip(normal[0], -1, 1))) > MAX_TILT_DEG:
            break
        offset = float(np.median(0.5 * (a + b) @ normal))
        plane = SymmetryPlane(normal, offset, 0.0, False)
    dist, _ = tree.query(plane.reflect(p), distance_upper_bound=tolerance, workers=cpu_budget())
    score = float(np.mean(dist < tolerance))
    return SymmetryPlane(plane.normal, plane.offset, score, score >= SYMMETRIC_SCORE)

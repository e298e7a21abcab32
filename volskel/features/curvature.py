"""Principal curvatures by quadratic patch fitting on dense surface samples.

No library fits patches to a point soup with trusted normals in a vectorized way (libigl's
``principal_curvature`` needs a manifold mesh, which soups are not), so the fit is written here.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..parallel import cpu_budget
from .surface import local_frames

#: Points fitted per patch.
PATCH_POINTS = 32
_CHUNK = 32_768


def patch_radius(voxel_size: float, mean_edge: float) -> float:
    """Patch radius (canonical units): large enough to span several triangles (a patch inside one
    flat triangle has zero curvature), at least one voxel."""
    return max(1.0 * voxel_size, 2.0 * mean_edge)


def principal_curvatures(centers: np.ndarray, center_normals: np.ndarray, points: np.ndarray,
                         normals: np.ndarray, tree: cKDTree, radius: float, k: int = PATCH_POINTS,
                         seed: int = 0) -> np.ndarray:
    """(C,2) float64 principal curvatures k1 >= k2 at (C,3) ``centers`` with outward unit normals,
    in 1/canonical units; positive where the surface is convex (a sphere of radius r: 1/r, 1/r).

    The dense (P,3) ``points`` (``tree`` is their KD-tree) are thinned at random so that about
    ``k`` of them fall within ``radius`` of a centre; each patch is the ``k`` nearest thinned
    points whose normal faces the same way (dot > 0.3, which keeps the far side of thin parts
    out), fitted in the local frame by h = a x² + b xy + c y² + d x + e y + f (weighted least
    squares, Gaussian weights). The curvatures are the eigenvalues of the shape operator of that
    height field at the origin. NaN where a patch has too few usable neighbours.
    """
    rng = np.random.default_rng(seed)
    if len(points) > 4 * k:
        probe = rng.choice(len(points), min(len(points), 2000), replace=False)
        r_k = float(np.median(tree.query(points[probe], k=k, workers=cpu_budget())[0][:, -1]))
        keep = min(1.0, (r_k / radius) ** 2)
        if keep < 0.999:
            sel = rng.random(len(points)) < keep
            if sel.sum() < k:  # the points far denser than the patch radius (a vertex far from the rest)
                sel = np.zeros(len(points), bool)
                sel[rng.choice(len(points), k, replace=False)] = True
            points, normals = points[sel], normals[sel]
            tree = cKDTree(points)
    k = min(k, len(points))
    out = np.full((len(centers), 2), np.nan)
    for s in range(0, len(centers), _CHUNK):
        sl = slice(s, s + _CHUNK)
        out[sl] = _fit_chunk(centers[sl], center_normals[sl], points, normals, tree, k)
    return out


def _fit_chunk(c, n, points, normals, tree, k):
    dist, idx = tree.query(c, k=list(range(1, k + 1)), workers=cpu_budget())  # a list keeps (C,k) even for k = 1
    t1, t2 = local_frames(n)
    # fit in units of the patch radius so that every column of the system is O(1)
    radius = np.maximum(dist[:, -1:], 1e-12)
    rel = (points[idx] - c[:, None, :]) / radius[..., None]  # (C,k,3)
    x = np.einsum("ckd,cd->ck", rel, t1)
    y = np.einsum("ckd,cd->ck", rel, t2)
    h = np.einsum("ckd,cd->ck", rel, n)
    facing = np.einsum("ckd,cd->ck", normals[idx], n) > 0.3
    w = np.exp(-2.0 * (dist / radius) ** 2) * facing
    A = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=-1)  # (C,k,6)
    Aw = A * w[..., None]
    M = np.einsum("cki,ckj->cij", Aw, A)
    rhs = np.einsum("cki,ck->ci", Aw, h)
    scale = np.einsum("cii->ci", M).max(axis=1)
    M += (1e-9 * scale + 1e-30)[:, None, None] * np.eye(6)  # ridge; empty patches stay solvable
    coef = np.linalg.solve(M, rhs[..., None])[..., 0]
    a, b, cc, d, e = coef[:, 0], coef[:, 1], coef[:, 2], coef[:, 3], coef[:, 4]
    # shape operator of the graph h(x, y): first and second fundamental forms at the origin
    E, F, G = 1 + d * d, d * e, 1 + e * e
    root = np.sqrt(1 + d * d + e * e)
    L, Mf, N = 2 * a / root, b / root, 2 * cc / root
    det_I = E * G - F * F
    mean = (E * N - 2 * F * Mf + G * L) / (2 * det_I)
    gauss = (L * N - Mf * Mf) / det_I
    disc = np.sqrt(np.maximum(mean * mean - gauss, 0.0))
    # the height grows along the outward normal, so a convex patch bends to negative h: negate
    k1, k2 = -(mean - disc) / radius[:, 0], -(mean + disc) / radius[:, 0]
    out = np.stack([k1, k2], axis=1)
    out[facing.sum(axis=1) < 8] = np.nan
    return out

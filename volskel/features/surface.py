"""Dense area-uniform point samples of the surface and the surface voxels they occupy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid

#: Samples drawn per voxel-face area of surface; a surface crosses about 1.5 voxels per
#: voxel-face of area, so this gives well over 20 samples per surface voxel on average.
SAMPLES_PER_VOXEL_AREA = 36
MAX_SAMPLES = 2_000_000


@dataclass
class SurfaceSamples:
    """points: (P,3) float64 canonical; normals: (P,3) float64 unit face normals (oriented
    outward by :func:`orient_normals`); voxel: (P,) int64 raveled index of the containing voxel."""

    points: np.ndarray
    normals: np.ndarray
    voxel: np.ndarray

    def per_voxel_mean(self, values: np.ndarray, n_voxels: int) -> tuple[np.ndarray, np.ndarray]:
        """Average (P,) ``values`` (NaN ignored) per voxel -> (n_voxels,) float64 mean (0 where no
        finite value) and (n_voxels,) int count of contributing samples."""
        ok = np.isfinite(values)
        count = np.bincount(self.voxel[ok], minlength=n_voxels)
        total = np.bincount(self.voxel[ok], weights=values[ok], minlength=n_voxels)
        return np.divide(total, count, out=np.zeros(n_voxels), where=count > 0), count


def sample_surface(vertices: np.ndarray, faces: np.ndarray, grid: Grid, seed: int = 0,
                   per_voxel_area: float = SAMPLES_PER_VOXEL_AREA, minimum: int = 20_000) -> SurfaceSamples:
    """Area-uniform random samples of the triangles (V,3)/(F,3), as many as ``per_voxel_area``
    per voxel_size² of surface area (at least ``minimum``, at most MAX_SAMPLES)."""
    rng = np.random.default_rng(seed)
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    count = int(np.clip(per_voxel_area * 0.5 * double_area.sum() / grid.voxel_size**2, minimum, MAX_SAMPLES))
    cdf = np.cumsum(double_area)
    face = np.minimum(np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right"), len(faces) - 1)
    u, v = rng.random((2, count))
    flip = u + v > 1  # fold the unit square onto the triangle: uniform barycentric samples
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[face]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    normals = cross[face] / double_area[face, None]
    return SurfaceSamples(points, normals, grid.flat_index(points))


def orient_normals(samples: SurfaceSamples, sdf: np.ndarray, grid: Grid) -> None:
    """Flip sample normals to point outward, up the gradient of the signed distance field.

    Soups have inconsistent winding, so face normals alone cannot be trusted. Where the gradient
    is ambiguous (a zero-thickness sheet, SDF positive on both sides) the face normal is kept.
    """
    from .grid import trilinear

    grad = np.stack(np.gradient(sdf.astype(np.float32)), axis=-1)
    g = trilinear(grad, grid.to_voxel(samples.points))
    dot = np.einsum("ij,ij->i", g, samples.normals)
    samples.normals[dot < -0.05] *= -1.0


def local_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two (P,3) unit tangents t1, t2 with (t1, t2, n) right-handed, for (P,3) unit normals."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normals, helper)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)  # a zero normal gives a zero frame, not NaN
    return t1, np.cross(normals, t1)


def first_per_voxel(voxel: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """Indices of up to ``k`` random samples from each occupied voxel (for costlier per-sample work)."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(voxel))
    order = order[np.argsort(voxel[order], kind="stable")]
    sorted_vox = voxel[order]
    start = np.searchsorted(sorted_vox, sorted_vox, side="left")
    rank = np.arange(len(order)) - start
    return np.sort(order[rank < k])

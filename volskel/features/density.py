"""Vertex density: a Gaussian kernel density estimate of the mesh vertices at the voxel centres."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..arrays import unique_rows
from .grid import Grid

BANDWIDTH_EDGE_MULTIPLE = 10.0


def mean_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Mean length of the unique edges of (V,3)/(F,3), canonical units."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges = unique_rows(edges)
    return float(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1).mean())


def vertex_density(vertices: np.ndarray, faces: np.ndarray, grid: Grid, edge_length: float | None = None) -> np.ndarray:
    """(N,N,N) float32 KDE of the vertices (duplicates by position merged), Gaussian bandwidth
    10 × mean edge length (``edge_length`` when the caller has it), in vertices-fraction per
    canonical unit³ (integrates to ~1).

    Computed as a trilinear splat of the vertices onto the grid followed by a separable Gaussian
    blur: the same sum as the direct KDE up to the splat's sub-voxel smoothing, in O(N³) time.
    """
    unique_v = unique_rows(np.round(vertices, 9))
    edge_length = mean_edge_length(vertices, faces) if edge_length is None else edge_length
    bandwidth = BANDWIDTH_EDGE_MULTIPLE * edge_length
    coords = grid.to_voxel(unique_v)
    base = np.floor(coords).astype(np.int64)
    frac = coords - base
    hist = np.zeros(grid.size**3)
    for corner in np.ndindex(2, 2, 2):
        idx = base + corner
        w = np.prod(np.where(corner, frac, 1 - frac), axis=1)
        ok = np.all((idx >= 0) & (idx < grid.size), axis=1)
        np.add.at(hist, np.ravel_multi_index(idx[ok].T, grid.shape), w[ok])
    sigma = bandwidth / grid.voxel_size
    dens = ndimage.gaussian_filter(hist.reshape(grid.shape), sigma=sigma, mode="constant", truncate=3.0)
    return (dens / (len(unique_v) * grid.voxel_size**3)).astype(np.float32)

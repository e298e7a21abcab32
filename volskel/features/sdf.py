"""Signed distance on the grid: sign from the generalized winding number, distance by fast marching."""

from __future__ import annotations

import igl
import igl.embree
import numpy as np
import skfmm
from scipy import ndimage
from scipy.spatial import cKDTree

from .grid import Grid

#: Voxels sampled per connected region before trusting that the whole region has one sign.
_PROBES_PER_REGION = 48
#: Offset (voxels) of the level set fast marching starts from; > sqrt(3)/2 so every surface
#: voxel's centre lies inside it and the set is never empty, even for a single triangle.
_SEED_OFFSET = 0.9


def orient_faces(vertices: np.ndarray, faces: np.ndarray, rays_total: int = 20_000) -> np.ndarray:
    """(F,3) faces re-wound so that every patch faces outward (Takayama et al. 2014, libigl).

    A flipped face counts negatively in the winding number, so a soup with random winding
    would read as outside everywhere. Vertices are merged by position first, so patches span
    the duplicated vertices of UV seams and per-face soups; each manifold patch is then turned
    towards the side from which it is less occluded (ray casting with Embree).
    """
    key = np.round(vertices / max(np.ptp(vertices, axis=0).max(), 1e-300), 7)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    merged = inverse.reshape(-1)[faces]
    flipped, _ = igl.embree.reorient_facets_raycast(np.ascontiguousarray(vertices[first], np.float64),
                                                    np.ascontiguousarray(merged, np.int64), rays_total, 10)
    out = faces.copy()
    out[flipped] = out[flipped][:, ::-1]
    return out


def winding_occupancy(vertices: np.ndarray, faces: np.ndarray, grid: Grid, surface_voxels: np.ndarray) -> np.ndarray:
    """(N,N,N) bool: voxel centres with generalized winding number > 0.5 (libigl's fast winding number).

    The winding number is robust to holes, overlapping shells and flipped faces. Away from the
    surface it changes little, so it is evaluated at every voxel near the surface, at a few
    probes of each connected region of the rest, and over a whole region only when its probes
    disagree (a region leaking through a large hole). This is ~10x cheaper than all N³ voxels.
    """
    shape = grid.shape
    near = ndimage.binary_dilation(surface_voxels, structure=np.ones((3, 3, 3), bool))
    inside = np.zeros(shape, bool)
    v, f = np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64)

    def wn(flat: np.ndarray) -> np.ndarray:
        return igl.fast_winding_number(v, f, grid.centers(flat)) > 0.5

    near_flat = np.flatnonzero(near)
    inside.flat[near_flat] = wn(near_flat)
    labels, n_regions = ndimage.label(~near)
    if n_regions == 0:
        return inside
    flat = np.flatnonzero(labels)
    region = labels.flat[flat]
    rng = np.random.default_rng(0)
    order = rng.permutation(len(flat))
    order = order[np.argsort(region[order], kind="stable")]
    start = np.searchsorted(region[order], np.arange(1, n_regions + 1))
    rank = np.arange(len(order)) - np.repeat(start, np.diff(np.append(start, len(order))))
    probe = order[rank < _PROBES_PER_REGION]
    probe_inside = wn(flat[probe])
    votes = np.bincount(region[probe], weights=probe_inside, minlength=n_regions + 1)
    n_probe = np.bincount(region[probe], minlength=n_regions + 1)
    frac = np.divide(votes, n_probe, out=np.zeros_like(votes), where=n_probe > 0)
    region_inside = frac > 0.5
    inside.flat[flat] = region_inside[region]
    mixed = np.flatnonzero((frac > 0) & (frac < 1))
    if len(mixed):
        redo = flat[np.isin(region, mixed)]
        inside.flat[redo] = wn(redo)
    return inside


def signed_distance(grid: Grid, inside: np.ndarray, surface_tree: cKDTree, surface_voxels: np.ndarray) -> np.ndarray:
    """(N,N,N) float32 signed distance in voxel units, negative inside.

    Exact distance to the dense surface samples on voxels near the surface; elsewhere fast
    marching (scikit-fmm, second order) from the level set at ``_SEED_OFFSET`` voxels around the
    surface. Marching from the unsigned distance rather than the sign change keeps open sheets
    (capes, single-sided fins) in the field, where the sign never changes.
    """
    near = ndimage.binary_dilation(surface_voxels, structure=np.ones((3, 3, 3), bool), iterations=2)
    near_flat = np.flatnonzero(near)
    exact, _ = surface_tree.query(grid.centers(near_flat), workers=-1)
    exact /= grid.voxel_size
    phi = np.full(grid.shape, 3.0)
    phi.flat[near_flat] = exact - _SEED_OFFSET
    unsigned = np.asarray(skfmm.distance(phi, dx=1.0, order=2), dtype=np.float64) + _SEED_OFFSET
    unsigned.flat[near_flat] = exact
    return np.where(inside, -unsigned, unsigned).astype(np.float32)


def solid_voxels(vertices: np.ndarray, faces: np.ndarray, grid: Grid, samples_per_voxel_area: float = 8.0) -> np.ndarray:
    """(N,N,N) bool interior + surface voxels of a soup (faces re-oriented, winding number),
    with a lighter surface sampling than the features use."""
    from .surface import sample_surface

    samples = sample_surface(vertices, faces, grid, per_voxel_area=samples_per_voxel_area)
    surface = np.zeros(grid.shape, bool)
    surface.flat[samples.voxel] = True
    return winding_occupancy(vertices, orient_faces(vertices, faces), grid, surface) | surface

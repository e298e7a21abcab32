"""Signed distance on the grid: sign from the generalized winding number, distance by fast marching."""

from __future__ import annotations

import igl
import numpy as np
import skfmm
from scipy import ndimage
from scipy.spatial import cKDTree

from ..arrays import unique_rows
from ..parallel import cpu_budget
from .grid import Grid

#: Voxels sampled per connected region before trusting that the whole region has one sign.
_PROBES_PER_REGION = 48
#: Offset (voxels) of the level set fast marching starts from; > sqrt(3)/2 so every surface
#: voxel's centre lies inside it and the set is never empty, even for a single triangle.
_SEED_OFFSET = 0.9


def orient_faces(vertices: np.ndarray, faces: np.ndarray, rays_total: int = 20_000, min_rays: int = 10,
                 seed: int = 0, scene=None) -> np.ndarray:
    """(F,3) faces re-wound so that every patch faces outward (after Takayama et al. 2014).

    A flipped face counts negatively in the winding number, so a soup with random winding
    would read as outside everywhere. Vertices are merged by position first, so patches span
    the duplicated vertices of UV seams and per-face soups; libigl's BFS makes each connected
    patch consistent, then each patch is turned towards the side from which it is less occluded:
    about ``rays_total`` rays (at least ``min_rays`` per patch) from random points of its faces
    into the hemisphere on either side, cast with Embree; the side whose rays escape more often
    is outside. Written here rather than with libigl's ``reorient_facets_raycast`` because that
    one draws its directions from an unseeded, thread-shared generator: two calls gave different
    windings, hence different features and rigs. This one is deterministic for a given ``seed``.
    ``scene``: an Embree scene of these triangles in this order, to reuse one already built (any
    winding: the rays only test whether they escape).
    """
    from .diameter import first_hits, ray_scene
    from .surface import local_frames

    extent = max(float(np.ptp(vertices, axis=0).max()), 1e-300)
    key = np.round(vertices / extent, 7)
    _, first, inverse = unique_rows(key, return_index=True, return_inverse=True)
    merged = np.ascontiguousarray(inverse.reshape(-1)[faces], np.int64)
    consistent, patch = igl.bfs_orient(merged)
    v = vertices.astype(np.float64)
    tri = v[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vm = v[first]
    cn = np.cross(vm[consistent[:, 1]] - vm[consistent[:, 0]], vm[consistent[:, 2]] - vm[consistent[:, 0]])
    bfs_flip = np.einsum("fd,fd->f", normal, cn) < 0
    area = 0.5 * np.linalg.norm(cn, axis=1)
    n_patch = int(patch.max()) + 1 if len(patch) else 0
    patch_area = np.bincount(patch, weights=area, minlength=n_patch)
    rays = np.maximum(min_rays, np.ceil(rays_total * patch_area / max(patch_area.sum(), 1e-300))).astype(np.int64)
    rng = np.random.default_rng(seed)
    # faces by area within each patch: sort faces by patch, draw uniform positions in each patch's
    # cumulative area (patches of zero area draw their faces uniformly)
    order = np.argsort(patch, kind="stable")
    w = np.where(patch_area[patch[order]] > 0, area[order], 1.0)
    cum = np.cumsum(w)
    start = np.searchsorted(patch[order], np.arange(n_patch))
    base = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
    span = np.bincount(patch[order], weights=w, minlength=n_patch)
    which = np.repeat(np.arange(n_patch), rays)
    pick = np.searchsorted(cum, base[which] + rng.random(len(which)) * span[which], side="right")
    face = order[np.clip(pick, 0, len(order) - 1)]
    r1, r2 = rng.random(len(face)), rng.random(len(face))
    flip_uv = r1 + r2 > 1
    r1, r2 = np.where(flip_uv, 1 - r1, r1), np.where(flip_uv, 1 - r2, r2)
    t = vm[consistent[face]]
    points = t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])
    n = cn[face] / np.maximum(np.linalg.norm(cn[face], axis=1, keepdims=True), 1e-300)
    t1, t2 = local_frames(n)
    phi, cos_t = 2 * np.pi * rng.random(len(face)), np.sqrt(rng.random(len(face)))  # cosine-weighted
    sin_t = np.sqrt(1 - cos_t**2)
    d = (np.cos(phi) * sin_t)[:, None] * t1 + (np.sin(phi) * sin_t)[:, None] * t2 + cos_t[:, None] * n
    eps = 1e-6 * extent
    scene = ray_scene(vertices, faces) if scene is None else scene
    front = ~np.isfinite(first_hits(scene, points + eps * n, d))
    back = ~np.isfinite(first_hits(scene, points - eps * n, -d))
    vote = np.bincount(patch[face], weights=front.astype(float) - back, minlength=n_patch)
    flipped = bfs_flip ^ (vote < 0)[patch]
    out = faces.copy()
    out[flipped] = out[flipped][:, ::-1]
    return out


class WindingNumber:
    """The generalized winding number of one triangle soup at any number of query sets:
    ``WindingNumber(vertices (V,3), faces (F,3))(points (P,3)) -> (P,) float64``.

    libigl's ``fast_winding_number(V, F, Q)`` builds its tree on every call (~0.05-0.09 s on a
    22k-face mesh, most of a call of a few hundred points); ``FastWindingNumberBVH`` keeps it and
    returns bit-identical values, so the features and every inside test of extraction share one."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.bvh = igl.FastWindingNumberBVH()
        self.bvh.init(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        if len(points) == 0:
            return np.zeros(0)
        return self.bvh.winding_number(np.ascontiguousarray(points, np.float64))


def inside_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                winding: WindingNumber | None = None) -> np.ndarray:
    """(P,) bool: |generalized winding number| >= 0.5 at (P,3) points. The absolute value makes
    the test independent of face orientation (an inside-out mesh has w = -1 inside).
    ``winding``: the soup's ``WindingNumber`` when the caller keeps one."""
    if len(points) == 0:
        return np.zeros(0, bool)
    return np.abs((winding or WindingNumber(vertices, faces))(points)) >= 0.5


def winding_occupancy(vertices: np.ndarray, faces: np.ndarray, grid: Grid, surface_voxels: np.ndarray,
                      winding: WindingNumber | None = None) -> np.ndarray:
    """(N,N,N) bool: voxel centres with generalized winding number > 0.5 (libigl's fast winding number).

    The winding number is robust to holes, overlapping shells and flipped faces. Away from the
    surface it changes little, so it is evaluated at every voxel near the surface, at a few
    probes of each connected region of the rest, and over a whole region only when its probes
    disagree (a region leaking through a large hole). This is ~10x cheaper than all N³ voxels.
    ``winding``: the soup's ``WindingNumber`` when the caller keeps one.
    """
    shape = grid.shape
    near = ndimage.binary_dilation(surface_voxels, structure=np.ones((3, 3, 3), bool))
    inside = np.zeros(shape, bool)
    winding = winding or WindingNumber(vertices, faces)

    def wn(flat: np.ndarray) -> np.ndarray:
        return winding(grid.centers(flat)) > 0.5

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


def unsigned_distance(grid: Grid, surface_tree: cKDTree, surface_voxels: np.ndarray) -> np.ndarray:
    """(N,N,N) float64 distance to the surface in voxel units (``np.where(inside, -d, d)`` is
    the features' signed distance).

    Exact distance to the dense surface samples on voxels near the surface; elsewhere fast
    marching (scikit-fmm, second order) from the level set at ``_SEED_OFFSET`` voxels around the
    surface. Marching from the unsigned distance rather than the sign change keeps open sheets
    (capes, single-sided fins) in the field, where the sign never changes; it also leaves the
    march independent of the faces' orientation, so it runs while the faces are oriented.
    """
    near = ndimage.binary_dilation(surface_voxels, structure=np.ones((3, 3, 3), bool), iterations=2)
    near_flat = np.flatnonzero(near)
    exact, _ = surface_tree.query(grid.centers(near_flat), workers=cpu_budget())
    exact /= grid.voxel_size
    phi = np.full(grid.shape, 3.0)
    phi.flat[near_flat] = exact - _SEED_OFFSET
    unsigned = np.asarray(skfmm.distance(phi, dx=1.0, order=2), dtype=np.float64) + _SEED_OFFSET
    unsigned.flat[near_flat] = exact
    return unsigned


def solid_voxels(vertices: np.ndarray, faces: np.ndarray, grid: Grid, samples_per_voxel_area: float = 8.0,
                 outward: np.ndarray | None = None, winding=None) -> np.ndarray:
    """(N,N,N) bool interior + surface voxels of a soup (winding number of the faces re-oriented,
    or of ``outward``, the same surface already wound outward), with a lighter surface sampling
    than the features use. ``winding``: (P,3) points -> (P,) winding numbers of that outward
    surface when the caller has its tree already (e.g. the features', in another frame)."""
    from .surface import sample_surface

    samples = sample_surface(vertices, faces, grid, per_voxel_area=samples_per_voxel_area)
    surface = np.zeros(grid.shape, bool)
    surface.flat[samples.voxel] = True
    if winding is None and outward is None:  # the caller's winding numbers need no faces wound outward
        outward = orient_faces(vertices, faces)
    return winding_occupancy(vertices, outward, grid, surface, winding) | surface

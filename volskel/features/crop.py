"""The 5 channels on a small cube of a mesh at a finer voxel size than its whole grid: what the
detail stage reads around a hand, a foot or a head, where a voxel of the whole grid is wider than
a finger.

The cube is cut from the features of the whole mesh (``compute_features``): the winding number and
the ray scene stay the whole mesh's, so inside/outside and the shape diameter are those of the
whole character, not of a clipped piece; only the triangles that reach the cube are sampled.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .curvature import patch_radius, principal_curvatures
from .density import BANDWIDTH_EDGE_MULTIPLE, mean_edge_length, vertex_density
from .diameter import shape_diameter
from .grid import Grid, trilinear
from .sdf import unsigned_distance, winding_occupancy
from .surface import SurfaceSamples, first_per_voxel, orient_normals, sample_surface
from .volume import Features

#: Surface samples per voxel-face area of a cube (the whole grid takes 36).
CUBE_SAMPLES_PER_VOXEL_AREA = 12
#: Voxels beyond the cube whose triangles are sampled too, so that the distance near the cube's
#: faces sees the surface just outside it.
CROP_PAD = 3


def crop_grid(center: np.ndarray, side: float, size: int) -> Grid:
    """The ``size``³ grid of edge ``side`` (canonical units) centred on (3,) ``center``."""
    voxel = float(side) / size
    return Grid(size, np.asarray(center, np.float64) - voxel * (size - 1) / 2.0, voxel)


def crop_features(feats: Features, center: np.ndarray, side: float, size: int = 32, seed: int = 0,
                  edge_length: float | None = None, triangle_bounds: tuple | None = None) -> Features:
    """Features (5,size,size,size) of the cube of edge ``side`` centred on ``center`` (canonical
    units), in the channels' units of :class:`Features` on the cube's grid (the SDF in the cube's
    voxels; the density a fraction of all the mesh's vertices, as on the whole grid).

    ``feats``: computed features of the whole mesh (they keep its vertices, faces, ray scene and
    winding number; features loaded from a file do not). ``edge_length``: the mesh's mean edge
    length, and ``triangle_bounds`` the (F,3) minima and maxima of its triangles, when the caller
    has them (once per mesh for all its cubes). The result shares the whole mesh's arrays, so the
    extraction can ask the exact mesh; its ``samples`` are the cube's.

    Sparser than the whole grid's (its samples, shape-diameter points and curvature patches per
    voxel): a cube has 4x finer voxels, and the detail stage must cost about what the whole grid does.
    """
    if feats.vertices is None:
        raise ValueError("crop_features needs features computed from a mesh, not loaded from a file")
    g = crop_grid(center, side, size)
    v, f = feats.vertices, feats.faces
    scene, winding = feats.trees()
    lo = g.origin - (CROP_PAD + 0.5) * g.voxel_size
    hi = g.origin + (size - 0.5 + CROP_PAD) * g.voxel_size
    tri_min, tri_max = triangle_bounds if triangle_bounds is not None else (v[f].min(axis=1), v[f].max(axis=1))
    reach = np.all(tri_max >= lo, axis=1) & np.all(tri_min <= hi, axis=1)
    local = f[reach]
    channels = np.zeros((5, size, size, size), np.float32)
    if len(local) == 0:  # no surface near the cube: all outside, far from everything
        channels[0] = float(size)
        return _crop(feats, channels, np.zeros(g.shape, bool), g, None)
    samples = sample_surface(v, local, g, seed=seed, per_voxel_area=CUBE_SAMPLES_PER_VOXEL_AREA, minimum=2_000)
    vox = g.to_voxel(samples.points)
    inside_cube = np.all((vox >= -0.5) & (vox < size - 0.5), axis=1)
    surface = np.zeros(g.shape, bool)
    surface.flat[samples.voxel[inside_cube]] = True
    if not surface.any():
        channels[0] = float(size)
        return _crop(feats, channels, surface, g, None)
    tree = cKDTree(samples.points)  # every sample, those just outside the cube too
    unsigned = unsigned_distance(g, tree, surface)
    inside = winding_occupancy(v, f, g, surface, winding)
    sdf = np.where(inside, -unsigned, unsigned).astype(np.float32)
    mine = SurfaceSamples(samples.points[inside_cube], samples.normals[inside_cube], samples.voxel[inside_cube])
    orient_normals(mine, sdf, g)
    edge_length = mean_edge_length(v, f) if edge_length is None else edge_length
    density = crop_density(v, f, g, edge_length)
    n_vox = size**3
    dpts = first_per_voxel(mine.voxel, 1, seed + 1)
    centers = first_per_voxel(mine.voxel, 1, seed)
    diam = shape_diameter(scene, mine.points[dpts], mine.normals[dpts], g.voxel_size, seed)
    # the patches may reach the samples just outside the cube (oriented like their neighbours
    # inside by the fit's normal test)
    curv = principal_curvatures(mine.points[centers], mine.normals[centers], samples.points, samples.normals,
                                tree, patch_radius(g.voxel_size, edge_length), seed=seed)
    sub = SurfaceSamples(mine.points[centers], mine.normals[centers], mine.voxel[centers])
    k1, _ = sub.per_voxel_mean(curv[:, 0], n_vox)
    k2, _ = sub.per_voxel_mean(curv[:, 1], n_vox)
    diameter, _ = SurfaceSamples(mine.points[dpts], mine.normals[dpts], mine.voxel[dpts]).per_voxel_mean(diam, n_vox)
    diameter[surface.ravel() & (diameter <= 0)] = g.voxel_size  # as on the whole grid: an open sheet's voxel
    channels[:] = np.stack([sdf, k1.reshape(g.shape), k2.reshape(g.shape), diameter.reshape(g.shape), density])
    return _crop(feats, channels, inside | surface, g, mine)


def cube_features(feats: Features, centers: np.ndarray, side: float, size: int, seed: int = 0) -> list:
    """The :func:`crop_features` of each (3,) centre of (C,3) ``centers``, the mesh's edge length
    and triangle bounds measured once, half of the cubes in a forked child (``parallel.Forked``)."""
    from ..parallel import Forked

    feats.trees()  # built once here, before the fork, not in each cube (nor in the child)
    edge = mean_edge_length(feats.vertices, feats.faces)
    tri = feats.vertices[feats.faces]
    bounds = (tri.min(axis=1), tri.max(axis=1))

    def one(c):
        return crop_features(feats, c, side, size, seed, edge, bounds)

    half = len(centers) // 2
    if half == 0:
        return [one(c) for c in centers]

    def channels_and_mask():
        out = np.empty((len(centers) - half, 6, size, size, size), np.float32)
        for i, c in enumerate(centers[half:]):
            cube = one(c)
            out[i, :5], out[i, 5] = cube.channels, cube.mask
        return out

    # the second half in a forked child, the first here meanwhile: the winding number and the
    # march hold the GIL, so threads would not overlap them (the child's cubes come back
    # without their surface samples, which nothing after the features reads)
    child = Forked(channels_and_mask, (len(centers) - half, 6, size, size, size), np.float32)
    mine = [one(c) for c in centers[:half]]
    theirs = [_crop(feats, t[:5].copy(), t[5] > 0.5, crop_grid(c, side, size), None)
              for t, c in zip(child.result(), centers[half:])]
    return mine + theirs


def crop_density(vertices: np.ndarray, faces: np.ndarray, grid: Grid, edge_length: float,
                 max_size: int = 64) -> np.ndarray:
    """(N,N,N) float32 vertex density (``density.vertex_density``'s units) on the cube ``grid``,
    counting the vertices outside the cube within the kernel's reach: computed on the cube padded
    by 3 bandwidths, at a voxel coarse enough for at most ``max_size``³ (the kernel is wider than
    that voxel, so the density is smooth on it), and read at the cube's voxel centres."""
    reach = 3.0 * BANDWIDTH_EDGE_MULTIPLE * edge_length
    span = grid.size * grid.voxel_size + 2 * reach
    voxel = max(grid.voxel_size, span / max_size)
    n = int(np.ceil(span / voxel))
    center = grid.origin + grid.voxel_size * (grid.size - 1) / 2.0
    padded = Grid(n, center - voxel * (n - 1) / 2.0, voxel)
    density = vertex_density(vertices, faces, padded, edge_length)
    return trilinear(density, padded.to_voxel(grid.centers())).reshape(grid.shape).astype(np.float32)


def _crop(feats: Features, channels: np.ndarray, mask: np.ndarray, grid: Grid, samples) -> Features:
    return Features(channels, mask, grid, feats.normalization, samples, None, None, {}, feats.vertices,
                    feats.faces, feats.scene, feats.source_vertex, feats.winding, None)

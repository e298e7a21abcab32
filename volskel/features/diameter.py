"""Local shape diameter (Shapira et al. 2008) by Embree ray casting (embreex)."""

from __future__ import annotations

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from .surface import local_frames

#: Half-angle of the ray cone. Shapira uses 60° (a 120° cone); on a sphere that averages chords of
#: 0.75 × 2r. A 30° half-angle keeps the estimate near the true local diameter (see CONE_BIAS).
CONE_HALF_ANGLE_DEG = 30.0
N_RAYS = 30
#: Mean chord / diameter of a sphere over the cone (uniform in solid angle): (1 + cos α) / 2.
#: Dividing by it makes the estimate exact on spheres and within ~5% on cylinders.
CONE_BIAS = (1.0 + np.cos(np.radians(CONE_HALF_ANGLE_DEG))) / 2.0


def ray_scene(vertices: np.ndarray, faces: np.ndarray) -> rtcore_scene.EmbreeScene:
    """An Embree scene of the triangles (V,3)/(F,3)."""
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(vertices[faces], dtype=np.float32))
    return scene


def first_hits(scene: rtcore_scene.EmbreeScene, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(R,) float64 distance along each unit ray to its first hit; inf where it misses."""
    res = scene.run(np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(directions, np.float32), output=1)
    t = res["tfar"].astype(np.float64)
    t[res["primID"] < 0] = np.inf
    return t


def cone_directions(n_rays: int = N_RAYS, half_angle_deg: float = CONE_HALF_ANGLE_DEG) -> np.ndarray:
    """(n_rays,3) unit directions spread evenly (Fibonacci spiral) over a cap around +z."""
    i = np.arange(n_rays) + 0.5
    cos_t = 1 - (i / n_rays) * (1 - np.cos(np.radians(half_angle_deg)))
    phi = i * np.pi * (3 - np.sqrt(5))
    sin_t = np.sqrt(1 - cos_t**2)
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)


def shape_diameter(scene, points: np.ndarray, normals: np.ndarray, voxel_size: float, seed: int = 0) -> np.ndarray:
    """(P,) float64 local shape diameter at (P,3) surface points with outward unit normals, in
    canonical units; NaN where no ray hits.

    Rays leave each point inside a cone around the inward normal; hit distances further than
    one standard deviation from their median are dropped (Shapira's outlier rule), the rest
    averaged, and the mean divided by CONE_BIAS.
    """
    rng = np.random.default_rng(seed)
    cone = cone_directions()
    t1, t2 = local_frames(-normals)
    spin = rng.random(len(points)) * 2 * np.pi  # a random twist per point, so cones do not alias
    c, s = np.cos(spin)[:, None], np.sin(spin)[:, None]
    u1, u2 = c * t1 + s * t2, -s * t1 + c * t2
    dirs = (cone[None, :, 0:1] * u1[:, None] + cone[None, :, 1:2] * u2[:, None] + cone[None, :, 2:3] * -normals[:, None])
    eps = 1e-3 * voxel_size
    origins = np.repeat(points - eps * normals, len(cone), axis=0)
    t = first_hits(scene, origins, dirs.reshape(-1, 3)).reshape(len(points), len(cone)) + eps
    t[~np.isfinite(t)] = np.nan
    with np.errstate(all="ignore"), _quiet_nan():
        med = np.nanmedian(t, axis=1, keepdims=True)
        std = np.nanstd(t, axis=1, keepdims=True)
        keep = np.abs(t - med) <= std + 1e-12
        robust = np.nanmean(np.where(keep, t, np.nan), axis=1)
    return robust / CONE_BIAS


class _quiet_nan:
    """Silence numpy's 'All-NaN slice' / 'Mean of empty slice' warnings for rows with no hits."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)

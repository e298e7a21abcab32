"""``compute_features``: the paper's 5-channel volumetric representation of a mesh."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..io.mesh import TriangleMesh, clean_soup
from ..io.normalize import Normalization, fit_normalization
from ..parallel import Beside, Forked
from ..util import Timer, atomic_path
from .curvature import patch_radius, principal_curvatures
from .density import mean_edge_length, vertex_density
from .diameter import ray_scene, shape_diameter
from .grid import Grid, grid_for_bounds
from .sdf import WindingNumber, orient_faces, unsigned_distance, winding_occupancy
from .symmetry import SymmetryPlane, detect_symmetry
from .surface import SurfaceSamples, first_per_voxel, orient_normals, sample_surface

CHANNELS = ("sdf", "k1", "k2", "diameter", "density")
#: Curvature patches fitted per surface voxel (their mean is the voxel's value).
CURVATURE_CENTERS_PER_VOXEL = 2
#: Shape-diameter ray cones cast per surface voxel.
DIAMETER_POINTS_PER_VOXEL = 3


@dataclass
class Features:
    """The volumetric representation of one mesh.

    channels: (5,N,N,N) float32, in CHANNELS order, indexed [c, x, y, z]:
        sdf       signed distance, voxel units, negative inside;
        k1, k2    principal curvatures k1 >= k2, 1/canonical units, mean over the voxel's surface; 0 off the surface;
        diameter  local shape diameter, canonical units, mean over the voxel's surface; 0 off the surface;
        density   vertex KDE, fraction of vertices per canonical unit³.
    mask: (N,N,N) bool, interior or surface voxels.
    grid: the voxel grid in the canonical frame; normalization: input frame -> canonical frame.
    samples: the dense surface samples (canonical) with outward normals, kept for later stages
        (granularity, skinning); diameter_points/diameter_values: where the shape diameter was measured.
    vertices, faces: the cleaned mesh in canonical coordinates, faces oriented outward (for the
        stages that ask the exact mesh: extraction, skinning), scene, its Embree ray scene, and
        winding, its ``sdf.WindingNumber``;
        source_vertex: (V,) int64 index of each of those vertices in the input mesh, so that
        ``source_vertex[faces]`` are the oriented faces in the input's indexing. None when loaded
        from an .npz.
    plane: the mesh's symmetry plane (``symmetry.detect_symmetry`` of the samples), when asked for.
    """

    channels: np.ndarray
    mask: np.ndarray
    grid: Grid
    normalization: Normalization
    samples: SurfaceSamples | None = None
    diameter_points: np.ndarray | None = None
    diameter_values: np.ndarray | None = None
    seconds: dict = field(default_factory=dict)
    vertices: np.ndarray | None = field(default=None, repr=False)
    faces: np.ndarray | None = field(default=None, repr=False)
    scene: object = field(default=None, repr=False)
    source_vertex: np.ndarray | None = field(default=None, repr=False)
    winding: object = field(default=None, repr=False)
    plane: SymmetryPlane | None = None

    @property
    def surface(self) -> np.ndarray:
        """(N,N,N) bool voxels that contain surface samples."""
        return self.channels[3] > 0

    def __getstate__(self) -> dict:
        # Embree's scene and libigl's tree are C objects that do not pickle: features sent to
        # another process arrive without them, and :meth:`trees` builds them again there
        return {**self.__dict__, "scene": None, "winding": None}

    def trees(self) -> tuple[object, object]:
        """The mesh's Embree ray scene and ``sdf.WindingNumber``, built here when missing (features
        that came through a pickle); (None, None) for features without a mesh (from an .npz)."""
        if self.vertices is None:
            return None, None
        if self.scene is None:
            self.scene = ray_scene(self.vertices, self.faces)
        if self.winding is None:
            self.winding = WindingNumber(self.vertices, self.faces)
        return self.scene, self.winding

    def save(self, path: str | Path) -> None:
        """Write ``features``, ``mask``, ``origin``, ``voxel_size`` (+ ``normalization``, ``channels``) to an .npz, atomically."""
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(
                    fh, features=self.channels, mask=self.mask, origin=self.grid.origin,
                    voxel_size=np.float64(self.grid.voxel_size), normalization=self.normalization.matrix(),
                    channel_names=np.array(CHANNELS))

    @classmethod
    def load(cls, path: str | Path) -> "Features":
        with np.load(path) as z:
            ch = z["features"]
            m = z["normalization"]
            scale = float(np.cbrt(np.linalg.det(m[:3, :3])))
            norm = Normalization(m[:3, :3] / scale, scale, m[:3, 3])
            return cls(ch, z["mask"], Grid(ch.shape[1], z["origin"], float(z["voxel_size"])), norm)


def compute_features(mesh: TriangleMesh, grid: int = 88, up: str = "+y", front: str = "+z",
                     normalization: Normalization | None = None, seed: int = 0, symmetry: bool = False) -> Features:
    """Normalize a (possibly soup) mesh and compute its (5,N,N,N) features on an N³ grid.

    The grid is centred on the normalized bounding box, whose longest side spans N − 8 voxels
    (a margin of GRID_MARGIN = 4 empty voxels each side). Deterministic for a given ``seed``.
    ``symmetry``: also find the symmetry plane (``Features.plane``), on the helper thread.
    """
    timer = Timer()
    with timer("normalize"):
        v_in, faces, source_vertex = clean_soup(mesh, return_source=True)
        norm = normalization or fit_normalization(v_in, faces, up, front)
        vertices = norm.to_canonical(v_in)
        g = grid_for_bounds(np.stack([vertices.min(0), vertices.max(0)]), grid)
        n_vox = g.size**3
    # with a core to spare: Embree's rays and the symmetry's tree queries release the GIL, so the
    # faces are oriented, the symmetry found and the shape diameter measured on helper threads
    # while this one samples and fits curvatures
    with Beside() as beside:
        # one Embree scene for orientation and shape diameter: a ray's hit does not depend on winding
        scene = ray_scene(vertices, faces)
        oriented = beside.submit(timer.call, "orient faces", orient_faces, vertices, faces, scene=scene)
        with timer("sample surface"):
            samples = sample_surface(vertices, faces, g, seed=seed)
            surface = np.zeros(g.shape, bool)
            surface.flat[samples.voxel] = True
            tree = cKDTree(samples.points)
        plane = beside.submit(timer.call, "symmetry", detect_symmetry, samples.points) if symmetry else None
        # the march holds the GIL, and so does libigl's winding number: the march runs in a
        # forked process meanwhile
        distance = Forked(lambda: unsigned_distance(g, tree, surface), g.shape)
        # what needs no orientation, while the faces are oriented: a face's edges are the same
        # either way round
        with timer("density"):
            edge_length = mean_edge_length(vertices, faces)
            density = vertex_density(vertices, faces, g, edge_length)
        dpts = first_per_voxel(samples.voxel, DIAMETER_POINTS_PER_VOXEL, seed + 1)
        centers = first_per_voxel(samples.voxel, CURVATURE_CENTERS_PER_VOXEL, seed)
        faces = oriented.result()
        with timer("winding number"):
            winding = WindingNumber(vertices, faces)
            inside = winding_occupancy(vertices, faces, g, surface, winding)
        with timer("distance"):
            unsigned = distance.result()
            sdf = np.where(inside, -unsigned, unsigned).astype(np.float32)
            orient_normals(samples, sdf, g)
        diam = beside.submit(timer.call, "shape diameter", shape_diameter, scene, samples.points[dpts],
                             samples.normals[dpts], g.voxel_size, seed)
        with timer("curvature"):
            radius = patch_radius(g.voxel_size, edge_length)
            curv = principal_curvatures(samples.points[centers], samples.normals[centers], samples.points,
                                        samples.normals, tree, radius, seed=seed)
            sub = SurfaceSamples(samples.points[centers], samples.normals[centers], samples.voxel[centers])
            k1, _ = sub.per_voxel_mean(curv[:, 0], n_vox)
            k2, _ = sub.per_voxel_mean(curv[:, 1], n_vox)
        diam = diam.result()
        plane = plane.result() if symmetry else None
    dsub = SurfaceSamples(samples.points[dpts], samples.normals[dpts], samples.voxel[dpts])
    diameter, _ = dsub.per_voxel_mean(diam, n_vox)
    # a surface voxel whose rays all missed (an open sheet) still marks the surface: use one voxel
    diameter[surface.ravel() & (diameter <= 0)] = g.voxel_size
    channels = np.stack([sdf, k1.reshape(g.shape), k2.reshape(g.shape), diameter.reshape(g.shape), density]).astype(np.float32)
    return Features(channels, inside | surface, g, norm, samples, samples.points[dpts], diam, timer.seconds,
                    vertices, faces, scene, source_vertex, winding, plane)

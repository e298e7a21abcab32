"""The exact mesh beside the coarse grid: inside tests and ray casts for extraction.

The network's maps are coarse (at 48³ a voxel is 2.5% of the model: two legs a voxel apart read
as one solid), but the mesh is at hand. Extraction asks it: is a point inside, where does a ray
leave the part it starts in, and which triangle does it meet first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..features.sdf import WindingNumber, inside_mesh


@dataclass
class ShapeQuery:
    """vertices (V,3) float64 and faces (F,3) int64 of the mesh in canonical coordinates (the
    frame of the grid), wound outward when they come from the features (which orient them):
    ``first_faces`` with the winding tells which side of a surface a ray meets, while ``inside``
    does not depend on it (|winding number| >= 0.5). scene, winding: the Embree scene and the
    ``features.sdf.WindingNumber`` of those triangles when they are at hand (the features built
    both); built on first use otherwise."""

    vertices: np.ndarray
    faces: np.ndarray
    scene: object = field(default=None, repr=False)
    winding: object = field(default=None, repr=False)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool for (P,3) canonical points."""
        if self.winding is None:
            self.winding = WindingNumber(self.vertices, self.faces)
        return inside_mesh(np.asarray(points, dtype=np.float64).reshape(-1, 3), self.vertices, self.faces, self.winding)

    def hits(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(R,) distance along each unit ray to the first surface it meets; inf where it misses."""
        from ..features.diameter import first_hits

        return first_hits(self._scene(), origins, directions)

    def closest(self, points: np.ndarray, within: float) -> tuple[np.ndarray, np.ndarray]:
        """(P,3) the point of the surface nearest each of (P,3) ``points`` and (P,) its distance,
        where that is within ``within``; elsewhere the point itself and inf. libigl's
        point-to-mesh distance builds its tree over the triangles it is given on every call (15 ms
        for 22k), so each point (a few tips) gets only those whose bounding box is in reach."""
        import igl

        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        near, dist = points.copy(), np.full(len(points), np.inf)
        if not len(points):
            return near, dist
        tri = self.vertices[self.faces]
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        for i, p in enumerate(points):
            faces = self.faces[np.all((hi >= p - within) & (lo <= p + within), axis=1)]
            if len(faces):
                sq, _, c = igl.point_mesh_squared_distance(p[None], self.vertices, faces)
                if sq[0] <= within * within:
                    near[i], dist[i] = c[0], np.sqrt(sq[0])
        return near, dist

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) unsigned distance from each of (P,3) canonical ``points`` to the surface: one
        libigl tree over every triangle (15 ms for 22k), for many points at once."""
        import igl

        points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        if not len(points):
            return np.zeros(0)
        return np.sqrt(igl.point_mesh_squared_distance(points, self.vertices, self.faces)[0])

    def first_faces(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(R,) int64 index into ``faces`` of the first triangle each ray meets; -1 where it misses."""
        res = self._scene().run(np.ascontiguousarray(origins, np.float32),
                                np.ascontiguousarray(directions, np.float32), output=1)
        return np.asarray(res["primID"], dtype=np.int64)

    def _scene(self):
        from ..features.diameter import ray_scene

        if self.scene is None:
            self.scene = ray_scene(self.vertices, self.faces)
        return self.scene

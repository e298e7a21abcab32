"""The exact mesh beside the coarse grid: inside tests and ray casts for extraction.

The network's maps are coarse (at 48³ a voxel is 2.5% of the model: two legs a voxel apart read
as one solid), but the mesh is at hand. Extraction asks it two things: is a point inside, and
where does a ray leave the part it starts in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..features.sdf import WindingNumber, inside_mesh


@dataclass
class ShapeQuery:
    """vertices (V,3) float64 and faces (F,3) int64 of the mesh in canonical coordinates (the
    frame of the grid). Face orientation does not matter: inside means |winding number| >= 0.5.
    scene, winding: the Embree scene and the ``features.sdf.WindingNumber`` of those triangles
    when they are at hand (the features built both); built on first use otherwise."""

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
        from ..features.diameter import first_hits, ray_scene

        if self.scene is None:
            self.scene = ray_scene(self.vertices, self.faces)
        return first_hits(self.scene, origins, directions)

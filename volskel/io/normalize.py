"""The canonical frame of the paper: +y up, +z front, longest bounding-box side 1, min y = 0,
x-z centroid (area-weighted surface centroid) at the origin.

``x_normalized = scale * (rotation @ x_input) + translation``; every output is mapped back
with :meth:`Normalization.to_input`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arrays import referenced
from ..defaults import AXES
from ..errors import InputError



def axis_vector(name: str) -> np.ndarray:
    """(3,) unit vector for '+x', '-y', ...; raises InputError for anything else."""
    if name not in AXES:
        raise InputError(f"unknown axis '{name}' (use one of {' '.join(AXES)})")
    index, sign = AXES[name]
    v = np.zeros(3)
    v[index] = sign
    return v


def frame_rotation(up: str = "+y", front: str = "+z") -> np.ndarray:
    """(3,3) proper rotation taking the input's ``up`` axis to +y and ``front`` axis to +z."""
    u, f = axis_vector(up), axis_vector(front)
    if abs(u @ f) > 0.5:
        raise InputError(f"--up {up} and --front {front} must be perpendicular axes")
    # rows are the input-frame vectors that become x, y, z: a right-handed basis (x = y × z)
    return np.stack([np.cross(u, f), u, f])


@dataclass(frozen=True)
class Normalization:
    """Similarity transform from the input frame to the canonical frame.

    rotation: (3,3) float64; scale: float; translation: (3,) float64, canonical units.
    """

    rotation: np.ndarray
    scale: float
    translation: np.ndarray

    def to_canonical(self, points: np.ndarray) -> np.ndarray:
        """(P,3) input-frame points -> (P,3) canonical (normalized) points."""
        return self.scale * (np.asarray(points, dtype=np.float64) @ self.rotation.T) + self.translation

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """(P,3) canonical points -> (P,3) input-frame points (inverse of :meth:`to_canonical`)."""
        return ((np.asarray(points, dtype=np.float64) - self.translation) / self.scale) @ self.rotation

    def matrix(self) -> np.ndarray:
        """(4,4) homogeneous matrix of :meth:`to_canonical`."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "scale": float(self.scale), "translation": self.translation.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Normalization":
        return cls(np.asarray(d["rotation"], float), float(d["scale"]), np.asarray(d["translation"], float))

    @classmethod
    def identity(cls) -> "Normalization":
        return cls(np.eye(3), 1.0, np.zeros(3))


def fit_normalization(vertices: np.ndarray, faces: np.ndarray, up: str = "+y", front: str = "+z") -> Normalization:
    """The normalization of a mesh (V,3)/(F,3): rotate by ``up``/``front``, scale the longest
    bounding-box side to 1, put min y at 0 and the area-weighted x-z centroid at the origin.

    The surface centroid (not the box centre) keeps a bilaterally symmetric body on x = 0 even
    when a prop or a raised arm makes its bounding box lopsided.
    """
    rotation = frame_rotation(up, front)
    v = np.asarray(vertices, dtype=np.float64) @ rotation.T
    used = v[referenced(faces, len(v))]
    extent = np.ptp(used, axis=0).max()
    if not extent > 0:
        raise InputError("the mesh has zero size")
    scale = 1.0 / extent
    tri = v[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centroid = (tri.mean(axis=1) * area[:, None]).sum(0) / area.sum()
    translation = -scale * np.array([centroid[0], used[:, 1].min(), centroid[2]])
    return Normalization(rotation, scale, translation)

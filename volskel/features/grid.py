"""A cubic voxel grid over the canonical frame. Arrays are indexed ``[x, y, z]``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Voxels left empty on every side of the model's bounding box (room for the SDF outside the
#: surface and for the network's 5³ receptive fields at the border).
GRID_MARGIN = 4


@dataclass(frozen=True)
class Grid:
    """size: N voxels per side; origin: (3,) canonical coordinates of the centre of voxel
    [0, 0, 0]; voxel_size: edge length of a voxel in canonical units."""

    size: int
    origin: np.ndarray
    voxel_size: float

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.size,) * 3

    def to_voxel(self, points: np.ndarray) -> np.ndarray:
        """(P,3) canonical points -> (P,3) float continuous voxel coordinates (centres at integers)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.voxel_size

    def to_canonical(self, voxel_coords: np.ndarray) -> np.ndarray:
        """(P,3) continuous voxel coordinates -> (P,3) canonical points."""
        return np.asarray(voxel_coords, dtype=np.float64) * self.voxel_size + self.origin

    def voxel_index(self, points: np.ndarray) -> np.ndarray:
        """(P,3) int64 index of the voxel containing each point, clipped to the grid."""
        return np.clip(np.rint(self.to_voxel(points)), 0, self.size - 1).astype(np.int64)

    def flat_index(self, points: np.ndarray) -> np.ndarray:
        """(P,) int64 raveled index of the voxel containing each point."""
        return np.ravel_multi_index(self.voxel_index(points).T, self.shape)

    def centers(self, flat_indices: np.ndarray | None = None) -> np.ndarray:
        """(M,3) canonical centres of the given raveled voxels (all N³ voxels when None)."""
        if flat_indices is None:
            flat_indices = np.arange(self.size**3)
        ijk = np.stack(np.unravel_index(flat_indices, self.shape), axis=1)
        return self.to_canonical(ijk)


def grid_for_bounds(bounds: np.ndarray, size: int = 88, margin: int = GRID_MARGIN) -> Grid:
    """The N³ grid centred on a (2,3) bounding box whose longest side spans ``size - 2*margin``
    voxels, leaving ``margin`` empty voxels on each side along that axis."""
    bounds = np.asarray(bounds, dtype=np.float64)
    if size <= 2 * margin + 1:
        raise ValueError(f"grid size {size} is too small for a margin of {margin} voxels")
    voxel_size = float(np.ptp(bounds, axis=0).max()) / (size - 2 * margin)
    center = bounds.mean(axis=0)
    return Grid(size, center - voxel_size * (size - 1) / 2.0, voxel_size)


def neighbour_pairs(occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 26-connected neighbours among the True voxels of (N,N,N) bool ``occupied``: (V,3)
    int64 voxel indices (``np.argwhere`` order), (E,2) int64 index pairs into them, each pair
    once, and (E,) float64 step lengths in voxels (1, √2 or √3)."""
    ijk = np.argwhere(occupied)
    index = np.full(occupied.shape, -1, dtype=np.int64)
    index[tuple(ijk.T)] = np.arange(len(ijk))
    pairs, steps = [], []
    for off in np.array(list(np.ndindex(3, 3, 3))) - 1:
        if tuple(off) <= (0, 0, 0):  # one of each ± pair: the first non-zero coordinate positive
            continue
        nb = ijk + off
        ok = np.all((nb >= 0) & (nb < np.array(occupied.shape)), axis=1)
        k = np.full(len(ijk), -1)
        k[ok] = index[tuple(nb[ok].T)]
        has = k >= 0
        pairs.append(np.stack([np.flatnonzero(has), k[has]], axis=1))
        steps.append(np.full(int(has.sum()), np.linalg.norm(off)))
    return ijk, np.concatenate(pairs), np.concatenate(steps)


def trilinear(volume: np.ndarray, voxel_coords: np.ndarray) -> np.ndarray:
    """Sample (N,N,N[,C]) ``volume`` at (P,3) continuous voxel coordinates; edges are clamped."""
    from scipy.ndimage import map_coordinates

    coords = np.asarray(voxel_coords, dtype=np.float64).T
    if volume.ndim == 3:
        return map_coordinates(volume, coords, order=1, mode="nearest")
    return np.stack([map_coordinates(volume[..., c], coords, order=1, mode="nearest") for c in range(volume.shape[-1])], -1)


def trilinear_stencil(shape: tuple[int, int, int], voxel_coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P,8) flat indices into a volume of ``shape`` and (P,8) weights (rows summing to 1) such
    that ``(volume.ravel()[index] * weight).sum(axis=1)`` is :func:`trilinear` at (P,3)
    continuous voxel coordinates, edges clamped: for sampling many volumes at the same points
    (a binding's travel times, one volume a joint), where scipy's map_coordinates recomputes the
    stencil on every call."""
    c = np.clip(np.asarray(voxel_coords, dtype=np.float64), 0, np.asarray(shape) - 1)
    lo = np.minimum(np.floor(c).astype(np.int64), np.asarray(shape) - 1)
    hi = np.minimum(lo + 1, np.asarray(shape) - 1)
    frac = c - lo
    index = np.empty((len(c), 8), np.int64)
    weight = np.empty((len(c), 8))
    for k in range(8):  # the cube's 8 corners: bit d of k picks the upper index along axis d
        bits = [(k >> d) & 1 for d in range(3)]
        ijk = [np.where(b, hi[:, d], lo[:, d]) for d, b in enumerate(bits)]
        index[:, k] = np.ravel_multi_index(ijk, shape)
        weight[:, k] = np.prod([frac[:, d] if b else 1 - frac[:, d] for d, b in enumerate(bits)], axis=0)
    return index, weight

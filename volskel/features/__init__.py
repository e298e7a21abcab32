"""The volumetric representation: a 5-channel N³ grid computed from a triangle soup."""

from .grid import Grid, grid_for_bounds
from .volume import CHANNELS, Features, compute_features
from .symmetry import SymmetryPlane, detect_symmetry

__all__ = ["Grid", "grid_for_bounds", "CHANNELS", "Features", "compute_features", "SymmetryPlane", "detect_symmetry"]

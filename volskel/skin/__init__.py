"""Skinning weights for a skeleton: geodesic voxel binding (after Dionne & de Lasa 2013)."""

from .geodesic import SkinSettings, geodesic_weights, limit_influences, skin_available, skin_mesh

__all__ = ["SkinSettings", "geodesic_weights", "limit_influences", "skin_available", "skin_mesh"]

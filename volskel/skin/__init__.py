"""Skinning weights for a skeleton (geodesic voxel binding)."""


def skin_available() -> bool:
    return False


def skin_mesh(mesh, skeleton, features=None):
    raise NotImplementedError

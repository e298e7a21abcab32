import numpy as np
import pytest
import trimesh

from conftest import as_mesh
from volskel.data.primitives import soup_humanoid
from volskel.features import detect_symmetry
from volskel.features.surface import sample_surface
from volskel.features.grid import grid_for_bounds
from volskel.io.normalize import fit_normalization


def canonical_samples(mesh):
    n = fit_normalization(mesh.vertices, mesh.faces)
    v = n.to_canonical(mesh.vertices)
    g = grid_for_bounds(np.stack([v.min(0), v.max(0)]), 64)
    return sample_surface(v, np.asarray(mesh.faces), g).points


def test_symmetric_humanoid_is_symmetric():
    plane = detect_symmetry(canonical_samples(soup_humanoid()))
    assert plane.symmetric and plane.score > 0.95
    assert abs(plane.normal[0]) > 0.999 and abs(plane.offset) < 0.005


def test_symmetry_plane_found_when_shifted_and_tilted():
    m = soup_humanoid()
    m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(6), [0, 1, 0]))
    p = canonical_samples(m)
    plane = detect_symmetry(p)
    assert plane.symmetric, plane
    assert np.degrees(np.arccos(abs(plane.normal[0]))) == pytest.approx(6.0, abs=1.0)


def test_asymmetric_shape_is_not_symmetric():
    a = trimesh.creation.box([1.0, 0.3, 0.3])
    b = trimesh.creation.box([0.2, 0.8, 0.3])
    b.apply_translation([0.4, 0.5, 0])
    c = trimesh.creation.icosphere(2, 0.2)
    c.apply_translation([-0.3, -0.3, 0.25])
    plane = detect_symmetry(canonical_samples(as_mesh(trimesh.util.concatenate([a, b, c]))))
    assert not plane.symmetric and plane.score < 0.7


def test_reflect_is_an_involution():
    from volskel.features import SymmetryPlane

    n = np.array([0.96, 0.0, 0.28])
    plane = SymmetryPlane(n / np.linalg.norm(n), 0.1, 1.0, True)
    p = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(plane.reflect(plane.reflect(p)), p, atol=1e-12)
    np.testing.assert_allclose(plane.side(plane.reflect(p)), -plane.side(p), atol=1e-12)

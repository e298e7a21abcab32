"""The 5 channels against analytic shapes."""

import numpy as np
import pytest
import trimesh

from conftest import as_mesh
from volskel.features import compute_features


def analytic_sphere_sdf(feats, center, radius):
    c = feats.grid.centers().reshape(feats.grid.shape + (3,))
    return (np.linalg.norm(c - center, axis=-1) - radius) / feats.grid.voxel_size


def test_sphere_sdf_within_half_voxel(sphere_features):
    f = sphere_features
    center = f.normalization.to_canonical(np.zeros((1, 3)))[0]
    ana = analytic_sphere_sdf(f, center, 0.5)
    # the icosphere's flat faces lie inside the true sphere by up to r(1 - cos(edge/2r)) ~ 0.003 voxels
    err = np.abs(f.channels[0] - ana)
    assert err.max() < 0.5, err.max()
    assert np.array_equal(f.channels[0] < 0, ana < 0) or np.mean((f.channels[0] < 0) != (ana < 0)) < 1e-4


def test_capsule_sdf_within_half_voxel(capsule_features):
    f = capsule_features
    a = f.normalization.to_canonical(np.array([[-0.4, 0, 0], [0.4, 0, 0]]))
    r = 0.1 * f.normalization.scale
    c = f.grid.centers()
    t = np.clip((c - a[0]) @ (a[1] - a[0]) / np.sum((a[1] - a[0]) ** 2), 0, 1)
    d = np.linalg.norm(c - (a[0] + t[:, None] * (a[1] - a[0])), axis=1) - r
    err = np.abs(f.channels[0].ravel() - d / f.grid.voxel_size)
    assert err.max() < 0.5, err.max()


def test_normalization_of_sphere(sphere_features):
    n = sphere_features.normalization
    assert n.scale == pytest.approx(0.5, rel=1e-3)
    np.testing.assert_allclose(n.to_canonical(np.zeros((1, 3)))[0], [0, 0.5, 0], atol=1e-3)


def test_sphere_curvature_is_one_over_r(sphere_features):
    f = sphere_features
    s = f.surface
    k1, k2 = f.channels[1][s], f.channels[2][s]
    assert np.all(k1 >= k2 - 1e-6)
    assert np.median(k1) == pytest.approx(2.0, rel=0.10)
    assert np.median(k2) == pytest.approx(2.0, rel=0.10)
    assert np.mean(np.abs(k1 - 2.0) < 0.2) > 0.9 and np.mean(np.abs(k2 - 2.0) < 0.2) > 0.9


def cylinder_part(f, r_canonical):
    """Surface voxels on the capsule's straight part, at least 2 radii from the caps."""
    s = f.surface
    c = f.grid.centers().reshape(f.grid.shape + (3,))
    x = f.normalization.to_input(c.reshape(-1, 3))[:, 0].reshape(f.grid.shape)
    return s & (np.abs(x) < 0.4 - 2 * 0.1)


def test_cylinder_curvature_is_one_over_r_and_zero(capsule_features):
    f = capsule_features
    r = 0.1 * f.normalization.scale
    part = cylinder_part(f, r)
    assert part.sum() > 500
    k1, k2 = f.channels[1][part], f.channels[2][part]
    assert np.median(k1) == pytest.approx(1 / r, rel=0.10)
    assert abs(np.median(k2)) < 0.10 / r
    assert np.mean(np.abs(k1 - 1 / r) < 0.15 / r) > 0.85


def test_shape_diameter_is_two_r(sphere_features, capsule_features):
    f = sphere_features
    assert np.median(f.channels[3][f.surface]) == pytest.approx(1.0, rel=0.10)
    assert np.percentile(f.channels[3][f.surface], 5) > 0.9
    f = capsule_features
    r = 0.1 * f.normalization.scale
    part = cylinder_part(f, r)
    assert np.median(f.channels[3][part]) == pytest.approx(2 * r, rel=0.10)


def test_surface_channels_zero_off_surface_and_mask(sphere_features):
    f = sphere_features
    off = ~f.surface
    assert np.all(f.channels[1:4][:, off] == 0)
    np.testing.assert_array_equal(f.mask, (f.channels[0] < 0) | f.surface)
    assert f.channels.dtype == np.float32 and f.channels.shape == (5, 88, 88, 88)


def test_surface_voxels_get_at_least_20_samples(sphere_features):
    f = sphere_features
    assert len(f.samples.points) / f.surface.sum() >= 20


def test_density_higher_where_vertices_denser():
    fine = trimesh.creation.icosphere(4, radius=0.2)
    coarse = trimesh.creation.icosphere(1, radius=0.2)
    fine.apply_translation([-0.4, 0, 0])
    coarse.apply_translation([0.4, 0, 0])
    f = compute_features(as_mesh(trimesh.util.concatenate([fine, coarse])), grid=48)
    centers = f.normalization.to_canonical(np.array([[-0.4, 0, 0], [0.4, 0, 0]]))
    idx = f.grid.voxel_index(centers)
    d = f.channels[4][tuple(idx.T)]
    assert d[0] > 3 * d[1]
    # a probability density: integrates to ~1 over the grid (mass near the border may leak out)
    assert f.channels[4].sum() * f.grid.voxel_size**3 == pytest.approx(1.0, abs=0.1)


def test_soup_keeps_sides_right():
    """Holes, an overlapping second shell, randomly flipped faces: >= 99.5% of voxels right."""
    rng = np.random.default_rng(1)
    a = trimesh.creation.icosphere(4, radius=0.5)
    keep = rng.random(len(a.faces)) > 0.05
    a = trimesh.Trimesh(a.vertices, a.faces[keep], process=False)
    b = trimesh.creation.icosphere(4, radius=0.35)
    b.apply_translation([0.45, 0.0, 0.0])
    soup = trimesh.util.concatenate([a, b])
    faces = soup.faces.copy()
    flip = rng.random(len(faces)) < 0.3
    faces[flip] = faces[flip][:, ::-1]
    f = compute_features(as_mesh(trimesh.Trimesh(soup.vertices, faces, process=False)), grid=64)
    c = f.normalization.to_input(f.grid.centers())
    truth = (np.linalg.norm(c, axis=1) < 0.5) | (np.linalg.norm(c - [0.45, 0, 0], axis=1) < 0.35)
    got = f.channels[0].ravel() < 0
    # voxels within half a voxel of the surface may fall either way
    d_surf = np.minimum(np.abs(np.linalg.norm(c, axis=1) - 0.5), np.abs(np.linalg.norm(c - [0.45, 0, 0], axis=1) - 0.35))
    far = d_surf * f.normalization.scale > 0.5 * f.grid.voxel_size
    assert np.mean(got[far] == truth[far]) >= 0.995
    assert np.mean(got == truth) >= 0.995


def test_open_sheet_gets_a_distance_field():
    """A single square sheet has no inside: the field is its unsigned distance, never NaN."""
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    f = compute_features(as_mesh(sheet), grid=32)
    sdf = f.channels[0]
    assert np.isfinite(sdf).all() and (sdf >= 0).all()
    c = f.normalization.to_input(f.grid.centers())
    inside_square = (c[:, 0] > 0) & (c[:, 0] < 1) & (c[:, 1] > 0) & (c[:, 1] < 1)
    ana = np.abs(c[:, 2]) * f.normalization.scale / f.grid.voxel_size
    assert np.abs(sdf.ravel()[inside_square] - ana[inside_square]).max() < 0.6


def test_deterministic(capsule_features):
    cap = trimesh.creation.capsule(height=0.8, radius=0.1, count=[96, 96])
    cap.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    again = compute_features(as_mesh(cap), grid=88)
    np.testing.assert_array_equal(again.channels, capsule_features.channels)


def test_features_roundtrip_npz(tmp_path, sphere_features):
    from volskel.features import Features

    p = tmp_path / "f.npz"
    sphere_features.save(p)
    g = Features.load(p)
    np.testing.assert_array_equal(g.channels, sphere_features.channels)
    np.testing.assert_array_equal(g.mask, sphere_features.mask)
    np.testing.assert_allclose(g.normalization.matrix(), sphere_features.normalization.matrix())
    with np.load(p) as z:
        assert set(z.files) >= {"features", "mask", "origin", "voxel_size"}


def test_one_winding_tree_gives_libigls_values_and_is_shared_with_extraction(capsule_features):
    """WindingNumber keeps libigl's tree: bit-identical to fast_winding_number, which rebuilds it
    per call, on query sets of any size; the features hand theirs to extraction's inside test."""
    import igl

    from volskel.features.sdf import WindingNumber
    from volskel.pipeline import shape_query

    f = capsule_features
    wn = WindingNumber(f.vertices, f.faces)
    rng = np.random.default_rng(3)
    lo, hi = f.vertices.min(0) - 0.1, f.vertices.max(0) + 0.1
    for n in (1, 300, 5000):
        q = lo + rng.random((n, 3)) * (hi - lo)
        np.testing.assert_array_equal(wn(q), igl.fast_winding_number(f.vertices, f.faces, q))
    assert wn(np.zeros((0, 3))).shape == (0,)
    shape = shape_query(f)
    assert shape.winding is f.winding is not None
    centre = 0.5 * (f.vertices.min(0) + f.vertices.max(0))
    assert shape.inside(np.stack([centre, hi + 1.0])).tolist() == [True, False]


def test_features_cross_processes_and_build_their_trees_again(capsule_features):
    """Pickled (the viewer's analysis process sends them), features leave Embree's scene and
    libigl's tree behind; ``trees`` builds them again, giving the same inside test and ray hits."""
    import pickle

    from volskel.pipeline import shape_query

    f = capsule_features
    g = pickle.loads(pickle.dumps(f))
    assert f.scene is not None and f.winding is not None and g.scene is None and g.winding is None
    np.testing.assert_array_equal(g.channels, f.channels)
    rng = np.random.default_rng(5)
    lo, hi = f.vertices.min(0) - 0.1, f.vertices.max(0) + 0.1
    q = lo + rng.random((2000, 3)) * (hi - lo)
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    theirs, ours = shape_query(f), shape_query(g)
    assert g.scene is not None and ours.winding is g.winding is not None
    inside = ours.inside(q)
    assert 0.05 < inside.mean() < 0.95
    np.testing.assert_array_equal(inside, theirs.inside(q))
    np.testing.assert_allclose(ours.hits(q, directions), theirs.hits(q, directions), rtol=1e-6)
    scene, winding = g.trees()
    assert scene is g.scene and winding is g.winding  # built once


def test_orientation_reuses_a_scene_of_any_winding():
    """orient_faces gives the same faces with its own Embree scene or with one built from the
    same triangles wound differently (compute_features shares one scene with the shape diameter)."""
    from volskel.features.diameter import ray_scene
    from volskel.features.sdf import orient_faces

    rng = np.random.default_rng(2)
    a = trimesh.creation.icosphere(3, radius=0.5)
    b = trimesh.creation.box((0.3, 0.3, 0.3))
    b.apply_translation([0.6, 0.0, 0.0])
    soup = trimesh.util.concatenate([a, b])
    faces = soup.faces.copy()
    flip = rng.random(len(faces)) < 0.4
    faces[flip] = faces[flip][:, ::-1]
    own = orient_faces(soup.vertices, faces)
    assert np.array_equal(own, orient_faces(soup.vertices, faces, scene=ray_scene(soup.vertices, soup.faces)))
    # and it is outward: the closed sphere and box get positive signed volume
    assert trimesh.Trimesh(soup.vertices, own, process=False).volume > 0


def test_a_trilinear_stencil_samples_as_trilinear_does_edges_clamped():
    """The (P,8) stencil gives scipy's trilinear values (to rounding) at points inside, on a
    voxel centre, on the last layer and outside the grid (clamped), with weights summing to 1."""
    from volskel.features.grid import trilinear, trilinear_stencil

    rng = np.random.default_rng(3)
    volume = rng.random((9, 7, 5))
    points = np.concatenate([rng.uniform(-2, [11, 9, 7], (400, 3)), [[0, 0, 0], [8, 6, 4], [3, 2, 1], [8.5, -1, 2.25]]])
    index, weight = trilinear_stencil(volume.shape, points)
    assert index.shape == weight.shape == (len(points), 8)
    np.testing.assert_allclose(weight.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose((volume.ravel()[index] * weight).sum(axis=1), trilinear(volume, points), atol=1e-12)
    assert (volume.ravel()[index] * weight).sum(axis=1)[-2] == pytest.approx(volume[3, 2, 1])

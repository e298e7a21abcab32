"""Extraction from maps rendered from known skeletons."""

import numpy as np
import pytest

from conftest import as_mesh
from volskel.data.primitives import SOUP_HUMANOID_JOINTS, soup_humanoid
from volskel.data.targets import bone_map, joint_map
from volskel.features import compute_features, detect_symmetry
from volskel.features.grid import grid_for_bounds
from volskel.rig import Skeleton
from volskel.skeleton import ExtractionSettings, extract_skeleton
from volskel.skeleton.bones import OUTSIDE_COST, prim_tree, segment_costs, voxel_costs
from volskel.skeleton.nms import soft_nms

GT_SETTINGS = ExtractionSettings(sigma=4.5, threshold=0.1)  # rendered targets are sharper than network maps


@pytest.fixture(scope="module")
def humanoid():
    m = soup_humanoid()
    feats = compute_features(as_mesh(m), grid=88)
    names = [n for n, _, _ in SOUP_HUMANOID_JOINTS]
    parents = [-1 if p is None else names.index(p) for _, p, _ in SOUP_HUMANOID_JOINTS]
    ref = Skeleton(names, np.array([p for *_, p in SOUP_HUMANOID_JOINTS], float), parents)
    canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
    return feats, canon


def undirected_edges(skel, mapping=None):
    m = mapping if mapping is not None else np.arange(len(skel))
    return {frozenset((int(m[c]), int(m[p]))) for p, c in skel.bones}


def test_recovers_known_skeleton_within_one_voxel(humanoid):
    feats, ref = humanoid
    jm, bm = joint_map(feats.grid, ref), bone_map(feats.grid, ref)
    plane = detect_symmetry(feats.samples.points)
    got = extract_skeleton(jm, bm, feats.mask, feats.grid, plane, GT_SETTINGS)
    assert len(got) == len(ref)
    d = np.linalg.norm(got.positions[:, None] - ref.positions[None], axis=-1) / feats.grid.voxel_size
    match = d.argmin(axis=1)
    assert len(set(match)) == len(ref) and d.min(axis=1).max() < 1.0
    assert undirected_edges(got, match) == undirected_edges(ref)


def test_symmetric_input_gives_a_mirrored_rig(humanoid):
    feats, ref = humanoid
    rng = np.random.default_rng(0)
    jm = joint_map(feats.grid, ref) * rng.uniform(0.8, 1.0, feats.grid.shape)  # noisy, asymmetric maps
    bm = bone_map(feats.grid, ref) * rng.uniform(0.8, 1.0, feats.grid.shape)
    plane = detect_symmetry(feats.samples.points)
    assert plane.symmetric
    got = extract_skeleton(jm, bm, feats.mask, feats.grid, plane, GT_SETTINGS)
    mirrored = plane.reflect(got.positions)
    for j, name in enumerate(got.names):
        if name.startswith(("l_", "r_")):
            twin = got.names.index(("r_" if name[0] == "l" else "l_") + name[2:])
            np.testing.assert_allclose(mirrored[j], got.positions[twin], atol=1e-9)
        else:
            assert abs(plane.side(got.positions[j:j + 1])[0]) < 1e-9
    assert sum(n.startswith("l_") for n in got.names) == sum(n.startswith("r_") for n in got.names) == 6


def test_names_are_readable_unique_and_side_aware(humanoid):
    feats, ref = humanoid
    got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid,
                           detect_symmetry(feats.samples.points), GT_SETTINGS)
    assert len(set(got.names)) == len(got.names)
    assert got.names[0] == "root" and got.parents[0] == -1
    assert {"l_arm_01", "r_arm_01", "l_leg_01", "r_leg_01"} <= set(got.names)
    hand = got.positions[got.names.index("l_arm_03")]
    assert hand[0] > 0.3  # left is +x


def test_segment_through_zero_probability_costs_more_than_any_inside_path():
    prob = np.full((20, 20, 20), 0.9)
    mask = np.ones((20, 20, 20), bool)
    prob[10, 5:15, 10] = 0.0  # a dead voxel line
    cost = voxel_costs(prob, mask)
    a, b = np.array([[10.0, 2, 10]]), np.array([[10.0, 18, 10]])
    through = segment_costs(a, b, cost)[0]
    around = segment_costs(np.array([[10.0, 2, 10], [14, 10, 10]]), np.array([[14.0, 10, 10], [10, 18, 10]]), cost).sum()
    assert through > around
    mask[:, :, :] = True
    mask[5, 5, 5] = False
    out = segment_costs(np.array([[5.0, 0, 5]]), np.array([[5.0, 10, 5]]), voxel_costs(prob, mask))[0]
    assert out >= OUTSIDE_COST


def test_exact_grid_traversal_counts_every_crossed_voxel():
    cost = np.ones((10, 10, 10))
    # along an axis from centre 1 to centre 6: voxels 1..6
    assert segment_costs(np.array([[1.0, 2, 2]]), np.array([[6.0, 2, 2]]), cost)[0] == 6
    # a diagonal in a plane through voxel corners' interiors: each step crosses into 2 new voxels
    c = segment_costs(np.array([[0.0, 0.2, 3]]), np.array([[3.0, 3.2, 3]]), cost)[0]
    assert c == 7


def test_prim_tree_is_the_minimum_spanning_tree():
    from scipy.sparse.csgraph import minimum_spanning_tree

    rng = np.random.default_rng(1)
    w = rng.random((12, 12))
    w = w + w.T
    np.fill_diagonal(w, 0)
    parent = prim_tree(w, root=3)
    assert parent[3] == -1 and (parent >= 0).sum() == 11
    total = sum(w[j, p] for j, p in enumerate(parent) if p >= 0)
    assert total == pytest.approx(minimum_spanning_tree(w).sum())


def test_soft_nms_finds_separated_peaks_subvoxel():
    from volskel.data.targets import _gaussian_of_distance

    g = grid_for_bounds(np.array([[0, 0, 0], [1, 1, 1.0]]), 40)
    pts = np.array([[0.2, 0.2, 0.2], [0.7, 0.3, 0.5], [0.5, 0.8, 0.8]])
    vol = _gaussian_of_distance(g, pts, 1.5)
    got = soft_nms(vol, sigma=3.0, threshold=0.2)
    assert len(got) == 3
    d = np.linalg.norm(g.to_canonical(got)[:, None] - pts[None], axis=-1).min(axis=1) / g.voxel_size
    assert d.max() < 0.5


def test_euclidean_mst_ablation(humanoid):
    feats, ref = humanoid
    got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid, None,
                           ExtractionSettings(sigma=4.5, threshold=0.1, mst="euclidean"))
    assert len(got) == len(ref)

import numpy as np
import pytest
import trimesh

from rigs_util import biped
from volskel.data.augment import augment, mirror_pairs, random_rotations, self_intersection
from volskel.skin.pose import forward_kinematics, pose
from volskel.data.synth.generate import generate_character
from volskel.data.targets import bone_map, granularity, joint_map
from volskel.features.grid import grid_for_bounds


def test_targets_peak_at_joints_and_along_bones():
    s = biped()
    g = grid_for_bounds(np.array([[-0.5, 0, -0.5], [0.5, 2.0, 0.5]]), 48)
    jm, bm = joint_map(g, s), bone_map(g, s)
    idx = g.voxel_index(s.positions)
    assert (jm[tuple(idx.T)] > 0.8).all()
    # the max-aggregated Gaussians equal the Gaussian of the distance to the nearest joint
    from volskel.data.targets import TARGET_SIGMA

    centres = g.to_voxel(g.centers())
    d = np.linalg.norm(centres[:, None] - g.to_voxel(s.positions)[None], axis=-1).min(axis=1)
    expect = np.where(d <= 3.5 * TARGET_SIGMA, np.exp(-0.5 * (d / TARGET_SIGMA) ** 2), 0.0)
    np.testing.assert_allclose(jm.ravel(), expect, atol=1e-6)
    mid = g.voxel_index((s.positions[[0]] + s.positions[[1]]) / 2)
    assert bm[tuple(mid.T)] > 0.8 and jm[tuple(mid.T)] < 0.1
    far = g.voxel_index(np.array([[0.45, 1.9, 0.45]]))
    assert jm[tuple(far.T)] == 0 and bm[tuple(far.T)] == 0


def test_granularity_is_low_percentile_of_diameter_near_bones():
    s = biped()
    pts = np.concatenate([s.positions + [0.01, 0, 0], [[5, 5, 5]]])
    diam = np.concatenate([np.linspace(0.1, 0.2, len(s)), [0.0001]])
    g = granularity(s, pts, diam, 0.01)
    assert 0.1 <= g < 0.11  # the far point with a tiny diameter is not near any bone


def capsule_arm():
    """A horizontal capsule skinned to a 3-joint chain (shoulder, elbow, hand)."""
    from volskel.rig import Skeleton
    import scipy.sparse as sp

    m = trimesh.creation.capsule(height=2.0, radius=0.2, count=[24, 24])
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    v = np.asarray(m.vertices)
    pos = np.array([[-1.0, 0, 0], [0, 0, 0], [1.0, 0, 0]])
    w = np.zeros((len(v), 3))
    w[:, 0] = np.clip(0.5 - v[:, 0] * 5, 0, 1)
    w[:, 1] = 1 - w[:, 0]
    return v, np.asarray(m.faces), Skeleton(["shoulder", "elbow", "hand"], pos, [-1, 0, 1], sp.csr_matrix(w))


def test_pose_rotates_the_subtree_and_keeps_weights():
    v, f, s = capsule_arm()
    R = np.tile(np.eye(3), (3, 1, 1))
    R[1] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]
    pv, ps = pose(v, s, R)
    np.testing.assert_allclose(ps.positions[2], [0, 1, 0], atol=1e-12)  # the hand swung up
    np.testing.assert_allclose(ps.positions[:2], s.positions[:2], atol=1e-12)
    far = v[:, 0] < -0.5
    np.testing.assert_allclose(pv[far], v[far], atol=1e-12)  # the upper arm does not move
    tip = np.argmax(v[:, 0])  # on the forearm, fully weighted to the elbow: rotated 90° about z
    np.testing.assert_allclose(pv[tip], [-v[tip, 1], v[tip, 0], v[tip, 2]], atol=1e-9)
    assert (ps.weights != s.weights).nnz == 0
    G = forward_kinematics(s, R)
    np.testing.assert_allclose(G[0], np.eye(4))


def test_mirror_pairs_and_symmetric_rotations():
    s = biped()
    pair = mirror_pairs(s)
    names = s.names
    assert names[pair[names.index("l_leg")]] == "r_leg" and pair[names.index("spine")] == names.index("spine")
    R = random_rotations(s, np.random.default_rng(0), fraction=1.0)
    M = np.diag([-1.0, 1, 1])
    for j, k in enumerate(pair):
        np.testing.assert_allclose(R[k], M @ R[j] @ M, atol=1e-12)
    # the posed skeleton stays mirror-symmetric
    V = np.zeros((1, 3))
    import scipy.sparse as sp
    from volskel.rig import Skeleton

    sw = Skeleton(s.names, s.positions, s.parents, sp.csr_matrix(np.ones((1, len(s))) / len(s)))
    _, ps = pose(V, sw, R)
    np.testing.assert_allclose(ps.positions[pair] * [-1, 1, 1], ps.positions, atol=1e-9)


def test_augment_keeps_joints_inside_and_weights():
    import igl

    V, F, S, _ = generate_character(2, 0, plan="humanoid")
    rng = np.random.default_rng(1)
    done = 0
    for _ in range(3):
        out = augment(V, F, S, rng)
        if out is None:
            continue
        v2, s2, info = out
        done += 1
        assert info["posed"] and all(0.5 <= k <= 1.5 for k in info["scale"])
        wn = igl.fast_winding_number(v2, np.ascontiguousarray(F, np.int64), s2.positions)
        assert np.mean(wn > 0.5) >= 0.9
        np.testing.assert_allclose(np.asarray(s2.weights.sum(axis=1)).ravel(), 1.0, atol=1e-6)
        assert s2.names == S.names and np.array_equal(s2.parents, S.parents)
    assert done >= 2


def test_self_intersection_detects_overlap():
    a = trimesh.creation.icosphere(3)
    b = trimesh.creation.icosphere(3)
    b.apply_translation([0.8, 0, 0])
    clean = self_intersection(np.asarray(a.vertices), np.asarray(a.faces))
    both = trimesh.util.concatenate([a, b])
    assert clean < 0.01 and self_intersection(np.asarray(both.vertices), np.asarray(both.faces)) > 0.1

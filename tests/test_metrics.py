"""Metrics on hand-computed cases."""

import numpy as np
import pytest
import trimesh

from rigs_util import biped, chain_skeleton
from volskel.eval.metrics import (bone_directions, bones_outside, cd_b2b, cd_j2b, cd_j2j, chamfer, detour_bones,
                                  detour_rate, hungarian_match, joint_tolerances, local_shape_diameter, match_rates,
                                  sample_bones, score_rig)
from volskel.rig import Skeleton


def body_mesh():
    m = trimesh.creation.capsule(height=2.0, radius=0.4, count=[64, 64])
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation([0, 1.4, 0])
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_identical_skeletons_score_zero_and_full():
    v, f = body_mesh()
    s = biped()
    r = score_rig(s, s, v, f).to_dict()
    for k in ("cd_j2j", "cd_j2b", "cd_b2b"):
        assert r[k] == pytest.approx(0.0, abs=1e-12)
    for k in ("mr_pred", "mr_ref", "iou", "prec", "rec"):
        assert r[k] == 1.0


def test_known_offset_gives_known_distances():
    ref = chain_skeleton(5, step=1.0, axis=0)
    delta = 0.1
    pred = ref.with_positions(ref.positions + [0, delta, 0])  # perpendicular to every bone
    assert cd_j2j(pred, ref) == pytest.approx(delta)
    assert cd_j2b(pred, ref) == pytest.approx(delta)
    assert cd_b2b(pred, ref, scale=4.0) == pytest.approx(delta / 4.0)
    assert cd_j2j(pred, ref, scale=4.0) == pytest.approx(delta / 4.0)


def test_chamfer_hand_case():
    x = np.array([[0, 0, 0], [1, 0, 0]], float)
    y = np.array([[0, 0.5, 0]], float)
    # x->y: 0.5, sqrt(1.25); y->x: 0.5
    assert chamfer(x, y) == pytest.approx(0.5 * ((0.5 + np.sqrt(1.25)) / 2 + 0.5))


def test_j2b_hand_case():
    ref = Skeleton(["a", "b"], [[0, 0, 0], [2, 0, 0]], [-1, 0])
    pred = Skeleton(["p"], [[1, 1, 0]], [-1])
    # pred joint to ref bone: 1; ref joints to the pred's lone joint: sqrt(2) each
    assert cd_j2b(pred, ref) == pytest.approx(0.5 * (1.0 + np.sqrt(2)))


def test_sample_bones_step_and_endpoints():
    s = chain_skeleton(2, step=1.0)
    p = sample_bones(s, 0.25)
    np.testing.assert_allclose(p[:, 0], [0, 0.25, 0.5, 0.75, 1.0])


def test_match_rates_hand_case():
    ref = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    tol = np.array([0.1, 0.1, 0.5])
    pred = np.array([[0.05, 0, 0], [1.3, 0, 0], [2.4, 0, 0], [2.45, 0, 0]])
    mr_pred, mr_ref = match_rates(pred, ref, tol)
    # pred: 0.05 ok (ref0), 1.3 -> ref1 at 0.3 > 0.1 no, 2.4 -> ref2 0.4 ok, 2.45 ok -> 3/4
    assert mr_pred == pytest.approx(0.75)
    # ref: ref0 0.05 ok, ref1 nearest 0.3 no, ref2 nearest 0.4 ok -> 2/3
    assert mr_ref == pytest.approx(2 / 3)


def test_hungarian_is_one_to_one():
    ref = np.array([[0, 0, 0], [1, 0, 0]], float)
    tol = np.array([0.2, 0.2])
    pred = np.array([[0.05, 0, 0], [0.1, 0, 0], [0.95, 0, 0]])
    m, prec, rec, iou = hungarian_match(pred, ref, tol)
    # both pred0 and pred1 are near ref0, but only one may take it
    assert m == 2 and prec == pytest.approx(2 / 3) and rec == 1.0 and iou == pytest.approx(4 / 5)
    # the optimum assignment: total distance 0.05 + 0.05 (pred0->ref0, pred2->ref1)
    m, *_ = hungarian_match(pred[[1]], ref, tol)
    assert m == 1


def test_local_shape_diameter_on_cylinder_axis_is_2r():
    r = 0.3
    cyl = trimesh.creation.cylinder(radius=r, height=4.0, sections=256)
    pts = np.array([[0, 0, 0], [0, 0, 1.0], [0.1, 0, -0.5]])
    axes = np.tile([0, 0, 1.0], (3, 1))
    d = local_shape_diameter(pts, axes, np.asarray(cyl.vertices), np.asarray(cyl.faces))
    assert d[0] == pytest.approx(2 * r, rel=2e-3) and d[1] == pytest.approx(2 * r, rel=2e-3)
    # off-axis: chords through the point average to less than 2r but stay close
    assert 0.9 * 2 * r < d[2] < 2 * r


def test_local_shape_diameter_outside_is_twice_distance():
    cyl = trimesh.creation.cylinder(radius=0.3, height=4.0, sections=256)
    d = local_shape_diameter(np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]), np.asarray(cyl.vertices), np.asarray(cyl.faces))
    assert d[0] == pytest.approx(2 * 0.7, rel=1e-2)


def test_bone_directions_root_uses_first_child():
    s = biped()
    d = bone_directions(s)
    np.testing.assert_allclose(d[0], [0, 1, 0])  # hips -> spine
    np.testing.assert_allclose(d[2], [0, -1, 0])  # head -> spine


def test_score_uses_longest_bbox_side():
    v, f = body_mesh()
    scale = np.ptp(v, axis=0).max()
    ref = biped()
    pred = ref.with_positions(ref.positions + [0, 0, 0.05])
    r = score_rig(pred, ref, v, f)
    assert r.cd_j2j == pytest.approx(0.05 / scale)


def test_scores_do_not_depend_on_face_orientation():
    """An inside-out copy of the mesh (w = -1 inside) gives identical tolerances and scores."""
    v, f = body_mesh()
    ref = biped()
    rng = np.random.default_rng(3)
    pred = ref.with_positions(ref.positions + rng.normal(0, 0.03, ref.positions.shape))
    inverted = f[:, ::-1]
    # (Embree's float32 hit distances differ in the 8th digit with the winding)
    np.testing.assert_allclose(joint_tolerances(ref, v, f), joint_tolerances(ref, v, inverted), rtol=1e-6)
    a, b = score_rig(pred, ref, v, f).to_dict(), score_rig(pred, ref, v, inverted).to_dict()
    assert a == pytest.approx(b, rel=1e-6)
    # and the tolerance is the local diameter, not the outside fallback (2 x distance to surface)
    tol = joint_tolerances(ref, v, inverted)
    assert tol.max() > 0.2


def test_bone_out_and_bad_bones_hand_case():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    v, f = np.asarray(cube.vertices), np.asarray(cube.faces)
    # bone 0: (0.5,.5,.5) -> (1.5,.5,.5): samples t = k/23 inside for k <= 11, so 12/24 outside;
    # bone 1: fully inside, length 0.4
    s = Skeleton(["a", "b", "c"], [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 0.9, 0.5]], [-1, 0, 0])
    out, bad = bones_outside(s, v, f)
    assert out == pytest.approx(0.5 * 1.0 / 1.4)
    assert bad == 0.5
    assert bones_outside(s, v, f[:, ::-1]) == (out, bad)
    assert bones_outside(Skeleton(["a"], [[0.5, 0.5, 0.5]], [-1]), v, f) == (0.0, 0.0)


def test_detour_flags_a_foot_to_foot_bone():
    # reference: hips at (0,1,0), a leg to each foot at (+-0.3, 0, 0)
    ref = Skeleton(["hips", "l_foot", "r_foot"], [[0, 1, 0], [0.3, 0, 0], [-0.3, 0, 0]], [-1, 0, 0])
    good = Skeleton(["hips", "l_knee", "l_foot", "r_foot"], [[0, 1, 0], [0.15, 0.5, 0], [0.3, 0, 0], [-0.3, 0, 0]],
                    [-1, 0, 1, 0])
    assert detour_rate(good, ref) == 0.0
    # the right foot hangs from the left foot: the reference joins them by 2 x 1.044 > 2 x 0.6 + 0.05
    bad = Skeleton(["hips", "l_foot", "r_foot"], [[0, 1, 0], [0.3, 0, 0], [-0.3, 0, 0]], [-1, 0, 1])
    assert detour_rate(bad, ref) == 0.5
    # which bone: (hips, l_foot) is no detour, (l_foot, r_foot) is
    np.testing.assert_array_equal(bad.bones, [[0, 1], [1, 2]])
    np.testing.assert_array_equal(detour_bones(bad, ref), [False, True])
    assert detour_rate(ref, ref) == 0.0
    assert detour_bones(Skeleton(["a"], [[0, 0, 0]], [-1]), ref).shape == (0,)


def test_detour_takes_the_shortest_of_ambiguous_projections():
    """Two reference bones leave the chest side by side (chest->neck, chest->shoulder, 0.02
    apart at the top); a clavicle from the neck's base to the arm is no detour, though its first
    joint is nearest to the neck bone and the tree joins the two picks only through the chest."""
    ref = Skeleton(["chest", "neck", "shoulder", "arm"], [[0, 0, 0], [0, 1, 0], [0.02, 1, 0], [0.4, 1, 0]],
                   [-1, 0, 0, 2])
    clavicle = Skeleton(["chest", "neck_base", "arm"], [[0, 0, 0], [0.005, 0.95, 0], [0.4, 1, 0]], [-1, 0, 1])
    assert detour_rate(clavicle, ref, ambiguity=0.0) == 0.5  # strict nearest: 0.95 + 0.95 + 0.4 > 2 x 0.4 + 0.05
    assert detour_rate(clavicle, ref) == 0.0
    # the foot-to-foot bone stays a detour: the other leg is far beyond the ambiguity
    legs = Skeleton(["hips", "l_foot", "r_foot"], [[0, 1, 0], [0.3, 0, 0], [-0.3, 0, 0]], [-1, 0, 0])
    assert detour_rate(Skeleton(legs.names, legs.positions, [-1, 0, 1]), legs, ambiguity=0.1) == 0.5

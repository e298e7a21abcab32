"""Skinning metrics and posing: hand-computed cases, a second implementation, and the weights
volskel gives a synthetic humanoid against its generator's own (known) weights."""

import json

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh
from scipy.spatial.transform import Rotation

from volskel.data.synth.generate import generate_character
from volskel.eval.bone_heat import blender_available, bone_heat_weights, segment_bones
from volskel.eval.metrics import edge_stretch, random_pose_transforms, skin_scores, tree_hops
from volskel.rig import Skeleton
from volskel.skin import geodesic_weights
from volskel.skin.geodesic import SkinSettings
from volskel.skin.pose import forward_kinematics, linear_blend, pose, posed_joints, random_local_rotations


def chain(n=4, step=1.0):
    """n joints along +y, each the parent of the next."""
    return Skeleton([f"j{i}" for i in range(n)], [[0, i * step, 0] for i in range(n)], [-1] + list(range(n - 1)))


def test_linear_blend_matches_a_per_vertex_loop_and_moves_about_the_joint():
    s = chain(3)
    R = np.tile(np.eye(3), (3, 1, 1))
    R[1] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    G = forward_kinematics(s, R)
    np.testing.assert_allclose(posed_joints(s, G)[2], [-1, 1, 0], atol=1e-12)  # j2 swung about j1
    rng = np.random.default_rng(0)
    v = rng.normal(size=(50, 3))
    W = rng.random((50, 3)) * (rng.random((50, 3)) > 0.3)
    W[0] = 0  # unweighted: follows the root (fallback)
    out = linear_blend(v, W, G)
    for i in range(50):  # the textbook formula, one vertex at a time
        w = W[i] / W[i].sum() if W[i].sum() else np.eye(3)[0]
        want = sum(w[j] * (G[j] @ np.r_[v[i], 1])[:3] for j in range(3))
        np.testing.assert_allclose(out[i], want, atol=1e-12)
    many = linear_blend(v, W, np.stack([G, np.tile(np.eye(4), (3, 1, 1))]))
    np.testing.assert_allclose(many[0], out)
    np.testing.assert_allclose(many[1], v)
    posed, moved = pose(v, Skeleton(s.names, s.positions, s.parents, sp.csr_matrix(W)), R)
    np.testing.assert_allclose(posed, out)
    np.testing.assert_allclose(moved.positions[2], [-1, 1, 0], atol=1e-12)


def test_random_rotations_are_seeded_and_within_the_angle():
    a = random_local_rotations(5, 10, 30.0, seed=3)
    np.testing.assert_array_equal(a, random_local_rotations(5, 10, 30.0, seed=3))
    angles = np.degrees(np.linalg.norm(Rotation.from_matrix(a.reshape(-1, 3, 3)).as_rotvec(), axis=1))
    assert angles.max() <= 30.0 + 1e-9 and angles.max() > 25.0


def test_tree_hops_and_edge_stretch_hand_cases():
    np.testing.assert_array_equal(tree_hops(chain(4))[0], [0, 1, 2, 3])
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    f = np.array([[0, 1, 2]])
    posed = v.copy()[None].repeat(2, axis=0)
    posed[1, 1] = [3, 0, 0]  # edge 0-1 three times as long in the second pose; 1-2 sqrt(10)/sqrt(2) > 2
    assert edge_stretch(v, f, posed) == pytest.approx(2 / 6)


def test_skin_scores_identical_swapped_and_bleeding_weights():
    s = chain(5)
    v = np.array([[0.1, y, 0] for y in np.linspace(0, 4, 41)])
    f = np.array([[i, i + 1, i + 2] for i in range(39)])
    ref = np.zeros((41, 5))
    ref[np.arange(41), np.minimum((v[:, 1]).astype(int), 4)] = 1.0
    same = skin_scores(ref, ref, s, v, f)
    assert same["skin_prec"] == 1 and same["skin_rec"] == 1 and same["skin_l1"] == 0
    assert same["deform_mean"] == 0 and same["bleed"] == 0 and same["stretch"] == same["stretch_ref"]
    assert same["influences"] == 1 and same["top_weight"] == 1 and same["unweighted"] == 0
    # every vertex on j0 moved half onto j4: four hops away from the artist's joint where ref is j0
    bad = ref.copy()
    on0 = ref[:, 0] > 0
    bad[on0] = 0.5 * ref[on0] + 0.5 * np.eye(5)[4]
    r = skin_scores(bad, ref, s, v, f)
    assert r["bleed"] == pytest.approx(on0.mean())
    assert r["skin_prec"] == pytest.approx(1 - 0.5 * on0.mean())
    assert r["skin_l1"] == pytest.approx(on0.mean() * 1.0)
    assert r["deform_mean"] > 0
    empty = skin_scores(np.zeros_like(ref), ref, s, v, f)
    assert empty["unweighted"] == 1 and empty["skin_prec"] == 0
    # loose points (on no face, far out, weighted wrong and not at all) count in no figure
    v2 = np.vstack([[[5.0, 9.0, 0.0], [0.1, 2.0, 3.0]], v])
    f2 = f + 2
    bad2, ref2 = np.vstack([[np.eye(5)[4], np.zeros(5)], bad]), np.vstack([[np.eye(5)[0], np.eye(5)[1]], ref])
    assert skin_scores(bad2, ref2, s, v2, f2) == r


@pytest.fixture(scope="module")
def humanoid():
    """A synthetic humanoid with its generator's weights, and volskel's on the same skeleton."""
    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    bare = Skeleton(S.names, S.positions, S.parents)
    return V, F, S, bare, geodesic_weights(V, F, bare)


def test_every_joint_but_an_end_marker_owns_geometry(humanoid):
    V, F, S, bare, W = humanoid
    carried = np.asarray(W.sum(axis=0)).ravel()
    ends = [j for j, n in enumerate(S.names) if n.endswith("_end")]
    assert ends and (carried[ends] == 0).all()
    moving = [j for j in range(len(S)) if j not in ends]
    assert (carried[moving] > 0).all(), [S.names[j] for j in moving if carried[j] == 0]
    # the hand joint (at the wrist) owns the hand the generator gave it
    hand = S.index("l_hand")
    mine = S.weights.toarray()[:, hand] > 0.9
    assert mine.sum() > 10 and np.median(W.toarray()[mine, hand]) > 0.9


def test_a_leaf_without_an_end_marker_owns_what_lies_beyond_it(humanoid):
    V, F, S, bare, _ = humanoid
    cut = bare.without([j for j, n in enumerate(bare.names) if n.endswith("_end")])
    W = geodesic_weights(V, F, cut).toarray()
    for name in ("l_hand", "r_leg_ankle", "head"):
        j = cut.index(name)
        assert not len(cut.children(j)) and W[:, j].sum() > 5, name


def test_a_tip_joint_not_named_as_a_marker_still_moves_the_tip(humanoid):
    """The end markers renamed (a detail stage's fingertip branch, an artist's last tail joint):
    joints at the very tip of their part, with nothing beyond them, each carry the tip."""
    V, F, S, bare, _ = humanoid
    tips = [j for j, n in enumerate(bare.names) if n.endswith("_end")]
    renamed = Skeleton([n.replace("_end", "_last") if j in tips else n for j, n in enumerate(bare.names)],
                       bare.positions, bare.parents)
    W = geodesic_weights(V, F, renamed).toarray()
    assert (W[:, tips].sum(axis=0) > 0.5).all(), [renamed.names[j] for j in tips if W[:, j].sum() <= 0.5]
    # the tip's vertices stay mostly its parent's: the joint owns its own voxel, not the part
    for j in tips:
        assert W[:, j].sum() < W[:, renamed.parents[j]].sum()


def test_volskel_weights_are_sharp_and_close_to_the_generators(humanoid):
    V, F, S, bare, W = humanoid
    r = skin_scores(W, S.weights, bare, V, F)
    assert r["influences"] < 2.6 and r["top_weight"] > 0.7
    assert r["skin_prec"] > 0.6 and r["skin_rec"] > 0.7 and r["skin_l1"] < 0.7
    assert r["bleed"] < 0.02 and r["hand_leg"] == 0 and r["torso_arm"] < 0.05
    assert r["deform_mean"] < 0.01
    # every step of the binding is continuous, so slivers keep equal weights at both ends, and
    # the steps a turn would tear are eased: 0.26% of the edges stretch > 2x (0.31% without the
    # easing, sharp hard cuts 0.94%), the generator's own soft weights 0.27%
    assert r["stretch"] < r["stretch_ref"]
    loose = skin_scores(geodesic_weights(V, F, bare, SkinSettings(ease_iterations=0, ease_tail=0)), S.weights, bare,
                        V, F)
    assert loose["stretch"] > 1.1 * r["stretch"]


def test_hands_on_the_thighs_take_no_leg_weight():
    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    # arms down beside the body: the shoulders turn the arms 80° down, the hands against the thighs
    R = np.tile(np.eye(3), (len(S), 1, 1))
    for side, sign in (("l", -1), ("r", 1)):
        R[S.index(f"{side}_upperarm")] = Rotation.from_euler("z", sign * 80, degrees=True).as_matrix()
    posed, P = pose(V, S, R)
    bare = Skeleton(P.names, P.positions, P.parents)
    r = skin_scores(geodesic_weights(posed, F, bare), S.weights, bare, posed, F)
    # touching parts join in the binding grid; the tree-hop limit keeps the leg off all but a few
    # of the hand's vertices (0.6% of the mesh here). Arms hanging against the hips still lend
    # them their weight (bleed 13%, torso->arm 13% here; 15% and 14% without the outside-first
    # probe): a known gap, held here, not yet closed. A quarter of those vertices lie inside the
    # arm (winding number 1.5: blending the T-pose by 80° sinks the arm into the hips)
    assert r["hand_leg"] < 0.01 and r["bleed"] < 0.14 and r["torso_arm"] < 0.14


def test_limbs_are_read_from_an_artists_names_in_any_pose():
    from volskel.eval.metrics import limb_joints

    # a Mixamo-named stick figure, its left hand across the chest to the right, its right arm
    # raised, a stride: no mirror plane or T-pose tells the limbs apart here, the names do
    names = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:LeftShoulder", "mixamorig:LeftArm", "mixamorig:LeftForeArm",
             "mixamorig:LeftHand", "mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm",
             "mixamorig:RightHand", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:RightUpLeg", "mixamorig:RightLeg"]
    parents = [-1, 0, 1, 2, 3, 4, 1, 6, 7, 8, 0, 10, 0, 12]
    pos = [[0, 1, 0], [0, 1.4, 0], [0.1, 1.4, 0], [0.2, 1.4, 0], [0.15, 1.2, 0.25], [-0.15, 1.25, 0.2],
           [-0.1, 1.4, 0], [-0.2, 1.4, 0], [-0.25, 1.7, 0], [-0.3, 1.95, 0.05],
           [0.1, 0.95, 0], [0.1, 0.55, 0.35], [-0.1, 0.95, 0], [-0.1, 0.5, -0.25]]
    arm, leg = limb_joints(Skeleton(names, pos, parents))
    assert [names[j] for j in np.flatnonzero(arm)] == [names[j] for j in (3, 4, 5, 7, 8, 9)]  # clavicles: torso
    assert [names[j] for j in np.flatnonzero(leg)] == [names[j] for j in (10, 11, 12, 13)]


def test_segment_bones_give_each_child_and_leaf_a_bone():
    s = chain(3)
    bones, owner = segment_bones(s)
    assert [b[0] for b in bones] == ["b0_0", "b1_0", "b2_0"] and list(owner) == [0, 1, 2]
    np.testing.assert_allclose(bones[2][2], [0, 2.5, 0])  # the leaf: half its parent bone on


@pytest.mark.skipif(not blender_available(), reason="blender is not installed")
def test_bone_heat_through_blender_weights_a_bent_tube():
    tube = trimesh.creation.cylinder(radius=0.15, height=2.0, sections=24)
    tube = tube.subdivide().subdivide()
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    tube.apply_translation([0, 1.0, 0])
    v, f = np.asarray(tube.vertices), np.asarray(tube.faces)
    s = chain(3, step=1.0)
    W, info = bone_heat_weights(v, f, s)
    assert W.shape == (len(v), 3) and info["unweighted"] == 0 and not info["no_solution"]
    D = W.toarray()
    np.testing.assert_allclose(D.sum(axis=1), 1.0, atol=1e-6)
    low, high = v[:, 1] < 0.5, v[:, 1] > 1.5
    assert D[low, 0].mean() > 0.8 and D[high, 1:].sum(axis=1).mean() > 0.8 and D[high, 0].max() < 0.2


def test_eval_and_score_report_skinning(tmp_path, run_cli):
    from volskel.io.rignet import write_rignet

    root = tmp_path / "data"
    (root / "obj").mkdir(parents=True)
    (root / "rig_info").mkdir()
    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    trimesh.Trimesh(V, F, process=False).export(root / "obj" / "h0.obj")
    write_rignet(S, root / "rig_info" / "h0.txt")
    (root / "split.json").write_text(json.dumps({"test": ["h0"]}))
    out = tmp_path / "ev"
    code, stdout, err = run_cli("eval", root, "--method", "none", "--skin", "volskel,reference", "--out", out)
    assert code == 0, err
    r = json.loads((out / "results.json").read_text())["skinning"]["methods"]
    assert r["reference"]["mean"]["skin_l1"] == 0 and r["volskel"]["count"] == 1
    assert 0 < r["volskel"]["mean"]["skin_l1"] < 1 and r["volskel"]["mean"]["stretch_ref"] == r["reference"]["mean"]["stretch"]
    md = (out / "results.md").read_text()
    assert "## Skin weights on the reference skeleton" in md and "| volskel |" in md
    assert run_cli("eval", root, "--method", "none", "--skin", "magic", "--out", out)[0] == 2
    pred = tmp_path / "pred"
    pred.mkdir()
    write_rignet(S, pred / "h0.txt")  # the generator's weights as a prediction
    code, stdout, err = run_cli("score", root, pred, "--split", "test", "--skin", "--json", tmp_path / "s.json")
    assert code == 0, err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["stretch"] is not None and s["skinning"]["methods"]["volskel"]["count"] == 1
    assert "predicted weights:" in stdout

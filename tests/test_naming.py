"""Joint names from the tree and its geometry, on synthetic characters whose true parts are known."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from volskel.skeleton.naming import HUMANOID_BONES, HUMANOID_ENDS, HUMANOID_FINGERS, label_joints, name_joints, reroot

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from naming import HUMANOID_PLANS, creature, humanoid_truth, mirror_of, true_part  # noqa: E402

PLANS_TO_CHECK = ["humanoid", "humanoid_fingers", "ape", "biped_tail", "robot_humanoid", "multi_armed",
                  "quadruped_long", "horned", "centaur", "dragon", "bird", "snake", "spider", "octopus", "frog"]


def labelled(plan, i):
    names, pos, parents = creature(plan, i)
    mirror = mirror_of(pos)
    return names, pos, parents, mirror, label_joints(pos, parents, pos[:, 0], mirror)


@pytest.mark.parametrize("plan", PLANS_TO_CHECK)
def test_labels_are_right_or_unsure_on_every_body_plan(plan):
    right = wrong = total = 0
    for i in range(4):
        names, *_, parts = labelled(plan, i)
        for n, got in zip(names, parts.label):
            total += 1
            right += got == true_part(n)
            wrong += got not in ("", true_part(n))
    assert wrong / total <= 0.03, f"{plan}: {wrong}/{total} joints labelled as the wrong part"
    assert right / total >= 0.75  # the rest unsure: neutral names, never a wrong part


@pytest.mark.parametrize("plan", HUMANOID_PLANS)
def test_humanoids_get_the_humanoid_profile_and_its_true_bones(plan):
    for i in range(4):
        names, pos, parents, mirror, _ = labelled(plan, i)
        got, new_parents, new_pos = name_joints(pos, parents, pos[:, 0], mirror)
        right, checked = humanoid_truth(names, got)
        assert checked >= 17 and right == checked, (plan, i, [(a, b) for a, b in zip(names, got)])
        assert got[int(np.flatnonzero(new_parents < 0)[0])] == "Hips"
        assert new_pos[got.index("LeftHand"), 0] > 0 > new_pos[got.index("RightHand"), 0]  # the character's left is +x
        assert set(got) & set(HUMANOID_BONES) >= {"Hips", "Spine", "Head", "LeftUpperArm", "LeftLowerArm",
                                                  "LeftHand", "LeftUpperLeg", "LeftLowerLeg", "LeftFoot"}


def test_a_quadruped_is_not_named_as_a_humanoid_and_its_legs_are_front_and_back():
    names, pos, parents, mirror, _ = labelled("quadruped_long", 0)
    got, new_parents, _ = name_joints(pos, parents, pos[:, 0], mirror)
    assert not set(got) & set(HUMANOID_BONES)
    assert np.array_equal(new_parents, parents)
    for side, x in (("l", 1), ("r", -1)):
        for end in ("front", "back"):
            leg = [j for j, n in enumerate(got) if n.startswith(f"{side}_leg_{end}_")]
            assert len(leg) >= 3 and np.all(np.sign(pos[leg, 0]) == x)
        front = np.mean([pos[j, 2] for j, n in enumerate(got) if n.startswith(f"{side}_leg_front_")])
        back = np.mean([pos[j, 2] for j, n in enumerate(got) if n.startswith(f"{side}_leg_back_")])
        assert front > back
    assert any(n.startswith("tail_") for n in got) and "head" in got


GODOT3_FIXED_POINT = re.compile(r"^[a-z]+(_([a-z]+|[1-9][0-9]*))*$")


def exactly_symmetric(names, pos):
    """The generator draws some left and right lengths apart: make every r_ joint the mirror
    image of its l_ twin, as symmetric extraction gives them."""
    pos = pos.copy()
    index = {n: i for i, n in enumerate(names)}
    for i, n in enumerate(names):
        if n.startswith("r") and "_" in n and "l" + n[1:] in index:
            pos[i] = pos[index["l" + n[1:]]] * [-1, 1, 1]
    return pos


def test_names_mirror_exactly_and_survive_godot3s_renaming():
    for plan in ("humanoid_fingers", "spider", "dragon"):
        names, pos, parents, _, _ = labelled(plan, 1)
        pos = exactly_symmetric(names, pos)
        mirror = mirror_of(pos)
        for scheme in ("humanoid", "generic"):
            got, _, _ = name_joints(pos, parents, pos[:, 0], mirror, scheme=scheme)
            assert len(set(got)) == len(got)
            generic = [n for n in got if n not in HUMANOID_BONES + HUMANOID_ENDS + HUMANOID_FINGERS]
            # Godot 3 snake-cases bone names, splits letters from digits and drops zero padding:
            # lowercase words and unpadded numbers between single underscores come through as they are
            assert all(GODOT3_FIXED_POINT.match(n) for n in generic), [n for n in generic if not GODOT3_FIXED_POINT.match(n)]
            for j, k in enumerate(mirror):
                if k != j and pos[j, 0] < 0:
                    twin = got[k]
                    assert got[j] == ("r_" + twin[2:] if twin.startswith("l_") else "Right" + twin[4:]), (got[j], twin)


def test_an_unknown_shape_gets_neutral_names():
    # a flat star: five arms radiating on the ground from a raised centre, no head, no legs' body
    angles = np.radians(np.arange(5) * 72.0 + 18.0)
    pos = [[0.0, 0.3, 0.0]]
    parents = [-1]
    for a in angles:
        for r in (0.2, 0.4, 0.6):
            pos.append([np.sin(a) * r, 0.3, np.cos(a) * r])
            parents.append(0 if r == 0.2 else len(pos) - 2)
    pos = np.array(pos)
    got, _, _ = name_joints(pos, np.array(parents), pos[:, 0], side_tolerance=1e-9)
    assert got[0] == "root"
    assert all("chain_" in n for n in got[1:]), got


def test_generic_scheme_never_uses_humanoid_names_and_keeps_the_root():
    names, pos, parents, mirror, _ = labelled("humanoid", 0)
    got, new_parents, _ = name_joints(pos, parents, pos[:, 0], mirror, scheme="generic")
    assert not set(got) & set(HUMANOID_BONES) and np.array_equal(new_parents, parents)
    assert {"l_arm_1", "r_arm_1", "l_leg_1", "r_leg_1", "head"} <= set(got)


def test_reroot_reverses_the_path_only():
    parents = np.array([-1, 0, 1, 2, 1, 0])
    new = reroot(parents, 3)
    assert new.tolist() == [1, 2, 3, -1, 1, 0]


def posed_creature(plan, i, arms_down=0.0, stride=0.0, elbows=0.0):
    """A generator's humanoid with its joints posed by forward kinematics: the upper arms turned
    ``arms_down`` degrees down from the T-pose, the hips ``stride`` degrees forward and back, the
    elbows bent ``elbows`` degrees forward."""
    from scipy.spatial.transform import Rotation

    from volskel.rig import Skeleton
    from volskel.skin.pose import forward_kinematics, posed_joints

    names, pos, parents = creature(plan, i)
    s = Skeleton(names, pos, parents)
    R = np.tile(np.eye(3), (len(s), 1, 1))
    for side, sign in (("l", -1), ("r", 1)):
        R[names.index(f"{side}_upperarm")] = Rotation.from_euler("z", sign * arms_down, degrees=True).as_matrix()
        R[names.index(f"{side}_forearm")] = Rotation.from_euler("y", -sign * elbows, degrees=True).as_matrix()
        R[names.index(f"{side}_leg_hip")] = Rotation.from_euler("x", sign * stride, degrees=True).as_matrix()
    return names, posed_joints(s, forward_kinematics(s, R)), parents


@pytest.mark.parametrize("pose", [dict(arms_down=40), dict(arms_down=60), dict(arms_down=60, elbows=50),
                                  dict(arms_down=45, stride=15)], ids=["A-pose", "arms-down", "arms-forward", "stride"])
def test_posed_humanoids_keep_the_profile_and_its_true_bones(pose):
    for plan in ("humanoid", "robot_humanoid"):
        for i in range(3):
            names, pos, parents = posed_creature(plan, i, **pose)
            # a posed character is not mirror-symmetric: extraction gives no mirror pairs, only the plane
            got, new_parents, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
            right, checked = humanoid_truth(names, got)
            assert checked >= 17 and right == checked, (plan, i, [(a, b) for a, b in zip(names, got) if a != b])


def test_a_humanoid_without_clavicles_gets_them_inserted_and_toes_at_the_ball_of_the_foot():
    from volskel.rig import Skeleton

    names, pos, parents = creature("humanoid", 0)
    s = Skeleton(names, pos, parents).without([names.index("l_shoulder"), names.index("r_shoulder")])
    got, new_parents, new_pos = name_joints(s.positions, s.parents, s.positions[:, 0], mirror_of(s.positions))
    assert len(got) == len(s) + 4  # two clavicles, two toes
    for side, x in (("Left", 1), ("Right", -1)):
        sh, up, chest = got.index(side + "Shoulder"), got.index(side + "UpperArm"), got.index("UpperChest")
        assert new_parents[up] == sh and new_parents[sh] == chest
        assert 0 < x * new_pos[sh, 0] < x * new_pos[up, 0]  # between the midline and the shoulder
        assert got[new_parents[got.index(side + "LowerArm")]] == side + "UpperArm"
        toes, foot, tip = got.index(side + "Toes"), got.index(side + "Foot"), got.index(side + "Toes_end")
        assert new_parents[toes] == foot and new_parents[tip] == toes
        np.testing.assert_allclose(new_pos[toes], new_pos[foot] + 0.6 * (new_pos[tip] - new_pos[foot]))
    Skeleton(got, new_pos, new_parents).validate()


def test_every_frame_of_a_walk_names_the_walker_by_the_profile():
    """The walker (a stride, arms swinging, elbows bent, pelvis turned) posed frame by frame: its
    own Mixamo-style names say which joint is which, and each frame's profile names land on them."""
    from volskel.motion.walk import walk
    from volskel.skeleton.aliases import profile_joints

    motion = walk()
    skel = motion.skeleton
    truth = profile_joints(skel.names)
    for frame in range(0, len(motion.motion), 5):
        pos = motion.joint_positions()[frame]
        got, _, new_pos = name_joints(pos, skel.parents, pos[:, 0], None, side_tolerance=0.5)
        for role, j in truth.items():
            if role in got and role not in ("Spine", "Chest", "UpperChest"):
                np.testing.assert_allclose(new_pos[got.index(role)], pos[j], err_msg=f"{role} at frame {frame}")
        assert {"LeftLowerArm", "RightLowerLeg", "Head", "LeftFoot"} <= set(got), (frame, got)


def test_legs_in_a_dress_get_hips_and_thighs_inserted():
    """A dress joins the thighs: the tree has one midline joint at the knees that both shins hang
    from. The hips are the torso joint at hip height; each leg gets its hip joint above its knee."""
    from volskel.rig import Skeleton

    names = ["pelvis", "skirt", "l_shin", "l_ankle", "l_tip", "r_shin", "r_ankle", "r_tip", "chest", "head",
             "l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand"]
    pos = np.array([[0, 0.55, 0], [0, 0.3, 0], [0.08, 0.28, 0], [0.09, 0.05, 0], [0.09, 0.0, 0.1],
                    [-0.08, 0.28, 0], [-0.09, 0.05, 0], [-0.09, 0.0, 0.1], [0, 0.82, 0], [0, 1.0, 0],
                    [0.12, 0.8, 0], [0.35, 0.8, 0], [0.55, 0.8, 0], [-0.12, 0.8, 0], [-0.35, 0.8, 0], [-0.55, 0.8, 0]])
    parents = [-1, 0, 1, 2, 3, 1, 5, 6, 0, 8, 8, 10, 11, 8, 13, 14]
    got, new_parents, new_pos = name_joints(pos, np.array(parents), pos[:, 0], None, side_tolerance=0.01)
    Skeleton(got, new_pos, new_parents).validate()
    assert got[0] == "Hips"
    for side, x in (("Left", 1), ("Right", -1)):
        thigh, knee, ankle = (got.index(side + p) for p in ("UpperLeg", "LowerLeg", "Foot"))
        np.testing.assert_allclose(new_pos[thigh], [x * 0.08, 0.55, 0])
        assert new_parents[thigh] == 0 and new_parents[knee] == thigh and new_parents[ankle] == knee
        np.testing.assert_allclose(new_pos[knee], pos[names.index(("l" if x > 0 else "r") + "_shin")])
    assert got[1] not in ("LeftUpperLeg", "RightUpperLeg")  # the skirt stays, a generic joint


def test_legs_in_a_robe_with_hip_and_knee_both_at_the_knees_get_their_thighs():
    """0 A.D.'s robes: the legs leave the midline at the knees, each with two joints there (a hip
    a little above its knee), so each leg has a hip, a knee and an ankle and the rule for a knee
    without a hip does not apply; the knee being nearly as high as the hip says the thighs are
    missing. The hips go up to the torso joint at hip height, a thigh joint above each knee. A
    short-legged character (knees at half the hips' height) keeps its own legs."""
    from volskel.rig import Skeleton

    names = ["pelvis", "skirt", "l_top", "l_shin", "l_ankle", "l_tip", "r_top", "r_shin", "r_ankle", "r_tip",
             "chest", "head", "l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand"]
    pos = np.array([[0, 0.55, 0], [0, 0.33, 0], [0.08, 0.31, 0], [0.08, 0.27, 0], [0.09, 0.02, 0], [0.09, 0.0, 0.1],
                    [-0.08, 0.31, 0], [-0.08, 0.27, 0], [-0.09, 0.02, 0], [-0.09, 0.0, 0.1], [0, 0.82, 0], [0, 1.0, 0],
                    [0.12, 0.8, 0], [0.35, 0.8, 0], [0.55, 0.8, 0], [-0.12, 0.8, 0], [-0.35, 0.8, 0], [-0.55, 0.8, 0]])
    parents = np.array([-1, 0, 1, 2, 3, 4, 1, 6, 7, 8, 0, 10, 10, 12, 13, 10, 15, 16])
    got, new_parents, new_pos = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    Skeleton(got, new_pos, new_parents).validate()
    assert got[0] == "Hips" and got[1] not in ("Hips", "LeftUpperLeg", "RightUpperLeg")
    for side, x in (("Left", 1), ("Right", -1)):
        thigh, knee = got.index(side + "UpperLeg"), got.index(side + "LowerLeg")
        np.testing.assert_allclose(new_pos[thigh], [x * 0.08, 0.55, 0])
        assert new_parents[thigh] == 0 and 0.25 < new_pos[knee, 1] < 0.33
    # the same tree with the knees at half the hips' height: real thighs, the hips stay at the fork
    short = pos.copy()
    short[[3, 7], 1] = 0.16
    got, _, new_pos = name_joints(short, parents, short[:, 0], None, side_tolerance=0.01)
    assert got[1] == "Hips" and got[2] == "LeftUpperLeg" and new_pos[got.index("LeftLowerLeg"), 1] == 0.16


def test_legs_hung_from_the_waist_are_hung_again_from_the_hip_joints_the_network_found():
    """0 A.D.'s dresses: the tree hangs the legs from the waist (the skirt's top, well above the
    hips' height) while the network found each hip joint, left as a lone joint off the torso.
    Each knee is hung from its hip joint, which becomes the UpperLeg; the torso joint carrying
    them the Hips. A hand's branch hanging by the hip (an arm down) is no hip joint."""
    from volskel.rig import Skeleton

    names = ["waist", "l_top", "l_knee", "l_ankle", "l_tip", "r_top", "r_knee", "r_ankle", "r_tip", "pelvis",
             "l_hip", "r_hip", "chest", "head", "l_arm", "l_elbow", "l_hand", "l_thumb", "r_arm", "r_elbow", "r_hand",
             "r_thumb", "l_fingers", "r_fingers"]
    pos = np.array([[0, 0.74, 0], [0.05, 0.77, 0], [0.07, 0.32, 0], [0.08, 0.03, 0], [0.08, 0.0, 0.1],
                    [-0.05, 0.77, 0], [-0.07, 0.32, 0], [-0.08, 0.03, 0], [-0.08, 0.0, 0.1], [0, 0.69, 0],
                    [0.07, 0.62, 0], [-0.07, 0.62, 0], [0, 0.86, 0], [0, 1.0, 0],
                    [0.12, 0.85, 0], [0.14, 0.72, 0], [0.15, 0.6, 0], [0.1, 0.58, 0.02],
                    [-0.12, 0.85, 0], [-0.14, 0.72, 0], [-0.15, 0.6, 0], [-0.1, 0.58, 0.02],
                    [0.16, 0.5, 0], [-0.16, 0.5, 0]])
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 9, 0, 12, 12, 14, 15, 16, 12, 18, 19, 20, 16, 20])
    got, new_parents, new_pos = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    Skeleton(got, new_pos, new_parents).validate()
    assert got[names.index("pelvis")] == "Hips" and got[names.index("waist")] != "Hips"
    for side in ("l", "r"):
        hip, knee = names.index(side + "_hip"), names.index(side + "_knee")
        assert got[hip] == ("Left" if side == "l" else "Right") + "UpperLeg" and new_parents[knee] == hip
        assert got[knee].endswith("LowerLeg")
    assert got[names.index("l_thumb")] not in ("LeftUpperLeg",) and new_parents[names.index("l_thumb")] == names.index("l_hand")
    # without the lone hip joints the legs stay where the tree hangs them, not from the thumbs
    keep = [i for i, n in enumerate(names) if n not in ("l_hip", "r_hip")]
    remap = {old: new for new, old in enumerate(keep)}
    got, _, _ = name_joints(pos[keep], np.array([remap.get(int(parents[i]), -1) for i in keep]), pos[keep, 0], None,
                            side_tolerance=0.01)
    assert got[keep.index(names.index("l_top"))] == "LeftUpperLeg"


def test_a_tree_that_reaches_the_chest_through_the_head_is_put_upright():
    """Hips, top of the head, neck, chest (both arms): the stretch is reversed so the chest carries
    the neck and the head ends it."""
    names = ["hips", "headtop", "neck", "chest", "l_thigh", "l_knee", "l_ankle", "r_thigh", "r_knee", "r_ankle",
             "l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand"]
    pos = np.array([[0, 0.55, 0], [0, 1.0, 0], [0, 0.92, 0], [0, 0.82, 0], [0.08, 0.5, 0], [0.08, 0.28, 0],
                    [0.08, 0.05, 0], [-0.08, 0.5, 0], [-0.08, 0.28, 0], [-0.08, 0.05, 0],
                    [0.12, 0.8, 0], [0.35, 0.8, 0], [0.55, 0.8, 0], [-0.12, 0.8, 0], [-0.35, 0.8, 0], [-0.55, 0.8, 0]])
    parents = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 3, 10, 11, 3, 13, 14]
    got, new_parents, _ = name_joints(pos, np.array(parents), pos[:, 0], None, side_tolerance=0.01)
    assert (got[1], got[2]) == ("Head_end", "Head") and got[3] in ("Chest", "UpperChest", "Spine")
    assert new_parents[1] == 2 and new_parents[2] == 3 and new_parents[3] == 0
    assert got[names.index("l_elbow")] == "LeftLowerArm"


def test_landmarks_find_both_arms_of_a_torso_leaning_over_them():
    """A character leaning to its left with the right hand before its belly: both hands lie left
    of the joints' median x (the right one too, pulled there by the torso), but each lies on its
    own side of the chest it hangs from, which names the arms; the hips lie between the feet,
    not on the median (the leaning spine is)."""
    from volskel.skeleton.naming import landmark_parts

    joints = {"hips": ((0, 1, 0), None), "l_hip": ((.3, .95, 0), "hips"), "l_knee": ((.3, .5, 0), "l_hip"),
              "l_foot": ((.3, .05, 0), "l_knee"), "r_hip": ((-.3, .95, 0), "hips"), "r_knee": ((-.3, .5, 0), "r_hip"),
              "r_foot": ((-.3, .05, 0), "r_knee"), "skirt1": ((-.3, .8, .1), "r_hip"), "skirt2": ((-.3, .7, .1), "skirt1"),
              "skirt3": ((-.3, .6, .1), "skirt2"), "skirt4": ((-.3, .5, .1), "skirt3"), "spine": ((.15, 1.2, 0), "hips"),
              "chest": ((.25, 1.4, 0), "spine"), "neck": ((.28, 1.55, 0), "chest"), "head": ((.3, 1.7, 0), "neck"),
              "l_sh": ((.4, 1.45, 0), "chest"), "l_el": ((.55, 1.25, 0), "l_sh"), "l_hand": ((.7, 1.05, 0), "l_el"),
              "r_sh": ((.18, 1.42, .05), "chest"), "r_el": ((.15, 1.2, .1), "r_sh"), "r_hand": ((.2, 1.0, .2), "r_el")}
    names = list(joints)
    pos = np.array([p for p, _ in joints.values()], float)
    parents = np.array([-1 if q is None else names.index(q) for _, q in joints.values()])
    assert pos[names.index("r_hand"), 0] > np.median(pos[:, 0])  # the median says both hands are left
    _, parts = landmark_parts(pos, parents)
    arms = {parts.side[first]: names[first] for first, _, _ in parts.limbs if parts.label[first] == "arm"}
    assert arms == {"l": "l_sh", "r": "r_sh"}
    legs = {parts.side[first]: (names[first], names[attach]) for first, attach, _ in parts.limbs
            if parts.label[first] == "leg"}
    assert legs == {"l": ("l_hip", "hips"), "r": ("r_hip", "hips")}
    assert parts.head == names.index("head")


def _humanoid_from(joints: dict) -> tuple[list[str], np.ndarray, np.ndarray]:
    names = list(joints)
    pos = np.array([p for p, _ in joints.values()], float)
    parents = np.array([-1 if q is None else names.index(q) for _, q in joints.values()])
    return names, pos, parents


def _legs_and_head(hip_parents=("hips", "hips")) -> dict:
    return {"hips": ((0, 1, 0), None), "l_hip": ((.1, .98, 0), hip_parents[0]), "l_knee": ((.1, .5, 0), "l_hip"),
            "l_foot": ((.1, .05, 0), "l_knee"), "l_toe": ((.1, 0, .12), "l_foot"),
            "r_hip": ((-.1, .98, 0), hip_parents[1]), "r_knee": ((-.12, .55, .1), "r_hip"),
            "r_foot": ((-.12, .1, -.05), "r_knee"), "r_toe": ((-.12, .03, .07), "r_foot")}


def test_landmarks_name_a_humanoid_whose_spine_hangs_from_one_hip():
    """The network's pelvis of two joints: the root, a right hip off it, and a left hip that
    carries the left leg and the whole spine. The spine leaves the legs at the left hip, so the
    hips are looked for from there up (from the root, the left leg would hold the arms)."""
    joints = _legs_and_head() | {
        "spine": ((.02, 1.2, 0), "l_hip"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"),
        "l_arm": ((.15, 1.45, 0), "chest"), "l_elbow": ((.32, 1.25, .05), "l_arm"), "l_hand": ((.4, 1.02, .1), "l_elbow"),
        "r_arm": ((-.15, 1.45, 0), "chest"), "r_elbow": ((-.3, 1.2, -.05), "r_arm"), "r_hand": ((-.35, 1.0, 0), "r_elbow")}
    names, pos, parents = _humanoid_from(joints)
    got, _, new_pos = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    for side, s in (("Left", "l"), ("Right", "r")):
        for role, joint in (("LowerArm", "elbow"), ("Hand", "hand"), ("LowerLeg", "knee"), ("Foot", "foot")):
            np.testing.assert_allclose(new_pos[got.index(side + role)], pos[names.index(f"{s}_{joint}")])
    np.testing.assert_allclose(new_pos[got.index("Head")], pos[names.index("neck")])


def test_landmarks_name_a_humanoid_with_both_hands_raised_above_its_head():
    """Arms straight up: the highest leaves are the hands, and they point up; the head is the next
    highest leaf, and raised arms are taken when no other is found."""
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"),
        "l_arm": ((.15, 1.5, 0), "chest"), "l_elbow": ((.22, 1.78, .02), "l_arm"), "l_hand": ((.25, 2.05, 0), "l_elbow"),
        "r_arm": ((-.15, 1.5, 0), "chest"), "r_elbow": ((-.2, 1.75, -.03), "r_arm"), "r_hand": ((-.28, 2.0, 0), "r_elbow")}
    names, pos, parents = _humanoid_from(joints)
    got, _, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    assert got[names.index("l_elbow")] == "LeftLowerArm" and got[names.index("r_elbow")] == "RightLowerArm"
    assert got[names.index("neck")] == "Head" and got[names.index("head")] == "Head_end"


def test_landmarks_read_on_past_a_collars_stubs_to_the_raised_arms():
    """Both arms raised above the head and a collar's two stubs off the chest pointing sideways
    (human_0_00161_mixamo_posed0's tree): the first reading takes the stubs for the hands (the
    raised arms point up) and has arms of two joints, which name nothing; the next readings take
    the raised hands, and the elbows and wrists get their names."""
    from volskel.skeleton.naming import landmark_parts, landmark_readings

    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"),
        "l_collar": ((.12, 1.42, 0), "chest"), "l_stub": ((.26, 1.40, .02), "l_collar"),
        "r_collar": ((-.12, 1.42, 0), "chest"), "r_stub": ((-.26, 1.41, -.02), "r_collar"),
        "l_arm": ((.15, 1.5, 0), "chest"), "l_elbow": ((.22, 1.78, .02), "l_arm"), "l_wrist": ((.25, 2.0, 0), "l_elbow"),
        "l_hand": ((.26, 2.1, 0), "l_wrist"),
        "r_arm": ((-.15, 1.5, 0), "chest"), "r_elbow": ((-.2, 1.75, -.03), "r_arm"), "r_wrist": ((-.27, 1.98, 0), "r_elbow"),
        "r_hand": ((-.28, 2.08, 0), "r_wrist")}
    names, pos, parents = _humanoid_from(joints)
    _, first = landmark_parts(pos, parents)
    hands = {names[first.limbs[k][0]] for k in range(len(first.limbs)) if first.label[first.limbs[k][0]] == "arm"}
    assert hands == {"l_collar", "r_collar"}  # the stubs: as before, this reading names no humanoid
    assert len(list(landmark_readings(pos, parents))) > 1
    got, _, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    for s, side in (("l", "Left"), ("r", "Right")):
        assert (got[names.index(f"{s}_elbow")], got[names.index(f"{s}_wrist")]) == (side + "LowerArm", side + "Hand")
    assert got[names.index("neck")] == "Head" and got[names.index("head")] == "Head_end"


#: human_0_00391_mixamo_posed0's tree as the network gives it (canonical positions, parents), each
#: joint's distance to its surface and to the (not mirror-symmetric) body's plane: the right hand
#: raised past the head (joints 2, 7, 19, 24, 22, the highest leaf), the head's chain 1, 23, 12, 26
#: off the chest (20), the left arm hanging.
RAISED_HAND_TREE = (
    [[-0.12, 0.072, -0.0955], [0.005, 0.7865, -0.0208], [-0.1982, 0.9622, 0.1492],
     [-0.0679, 0.337, 0.006], [0.2007, 0.6836, 0.0246], [0.1104, 0.0663, -0.0909],
     [-0.0191, 0.513, 0.0037], [-0.1722, 0.8876, 0.0249], [-0.0922, 0.7643, -0.0226],
     [0.1051, 0.7464, 0.1531], [0.0803, 0.7628, -0.0007], [0.0839, 0.3346, 0.0053],
     [-0.0187, 0.9631, -0.0235], [-0.0434, 0.8618, 0.0029], [0.0073, 0.6121, 0.0267],
     [0.0543, 0.5127, 0.0044], [0.1057, 0.0348, -0.0292], [0.1293, 0.7392, 0.1291],
     [-0.1206, 0.0502, -0.0267], [-0.1629, 0.8419, -0.0196], [-0.0179, 0.7404, -0.0009],
     [0.126, 0.74, -0.0143], [-0.2068, 0.9745, 0.1887], [0.0019, 0.8587, -0.0197],
     [-0.1908, 0.9411, 0.1089], [0.0514, 0.5863, 0.0262], [0.0018, 0.9615, -0.0624],
     [0.1063, 0.2362, -0.0433], [0.0054, 0.6605, 0.0068], [0.2019, 0.6753, -0.005],
     [-0.0592, 0.512, 0.0033]],
    [3, 20, 24, 6, 21, 27, 15, 19, 20, 17, 1, 15, 23, 20, -1, 25, 5, 4, 0, 8, 28, 10, 2, 1, 7, 14, 12, 11, 14, 4, 6],
    [0.017, 0.039, 0.007, 0.036, 0.012, 0.018, 0.058, 0.019, 0.018, 0.004, 0.031, 0.039, 0.036, 0.0, 0.05, 0.059,
     0.013, 0.012, 0.007, 0.016, 0.045, 0.019, 0.002, 0.02, 0.011, 0.046, 0.021, 0.024, 0.061, 0.003, 0.024],
    [-0.1149, -0.0175, -0.225, -0.072, 0.1828, 0.1156, -0.0302, -0.1978, -0.1137, 0.0867,
     0.059, 0.0798, -0.0481, -0.0684, -0.0075, 0.0432, 0.1131, 0.1108, -0.1136, -0.1874,
     -0.0381, 0.1054, -0.2335, -0.0234, -0.2174, 0.0376, -0.0281, 0.1054, -0.0116, 0.184,
     -0.0702])


def test_a_hand_raised_past_the_head_is_not_the_head_when_the_surface_says_which_is_thicker():
    """The highest leaf is a raised hand: read from the extremities alone, the first humanoid
    found takes it for the head and the real head for the right hand. With each joint's depth in
    the surface, that reading's head (0.007 deep at most) is thinner than the arm it made of the
    head (0.036), so the next reading is taken: the head's chain is the head, the raised arm the
    right arm, its elbow and wrist the forearm's and the hand's joints."""
    from volskel.skeleton.naming import head_thicker

    pos, parents, radius, side = (np.array(a, float) for a in RAISED_HAND_TREE)
    parents = parents.astype(np.int64)
    raised, head_chain = [2, 7, 19, 24, 22], [23, 12, 26]

    def depth(points):  # each joint's own depth (name_joints asks for the joints it was given)
        return radius[np.argmin(np.linalg.norm(points[:, None] - pos[None], axis=-1), axis=1)]

    blind, blind_parents, _ = name_joints(pos, parents, side, None, side_tolerance=0.0125)
    assert blind.index("Head") in raised and blind.index("RightHand") in head_chain  # the failure it fixes
    got, new_parents, _ = name_joints(pos, parents, side, None, side_tolerance=0.0125, depth=depth)
    assert got.index("Head") in head_chain and got.index("Head_end") == 26
    assert {got.index(b) for b in ("RightLowerArm", "RightHand")} <= set(raised)
    assert got.index("RightHand") != 22 and pos[got.index("RightHand"), 1] > pos[got.index("RightLowerArm"), 1] > 0.85
    assert got.index("LeftHand") == 4 and got.index("LeftLowerArm") == 21  # the hanging arm as it was
    # (the profile's inserted joints, a clavicle or the toes, lie on neither part)
    assert head_thicker(dict(enumerate(got)), new_parents, radius)
    assert not head_thicker(dict(enumerate(blind)), blind_parents, radius)


#: human_0_00371_mixamo_posed0's tree as the network gives it (canonical positions, parents, the
#: side of the plane): the hips (22) carry the left hip (4), which carries the spine (11) and the
#: left leg; the right leg is its knee (3) and ankle (0) alone, hung from the hips.
KNEE_ONLY_LEG_TREE = (
    [[-0.1247, 0.0369, -0.0462], [0.0237, 0.9602, -0.0458], [0.0748, 0.0415, -0.0647],
     [-0.0779, 0.3382, 0.0036], [-0.0506, 0.5611, 0.0028], [0.0455, 0.5604, 0.0022],
     [-0.1754, 0.7602, 0.0787], [0.0215, 0.8367, -0.0202], [0.3005, 0.6758, 0.0534],
     [0.1743, 0.7114, -0.0943], [-0.1284, 0.7598, 0.2577], [-0.0024, 0.6636, 0.0068],
     [0.0515, 0.34, 0.0272], [0.097, 0.7642, -0.0469], [-0.0511, 0.8118, 0.0052],
     [-0.1277, 0.7866, 0.0534], [-0.0026, 0.7365, 0.0043], [0.0066, 0.9153, -0.0236],
     [0.2162, 0.6887, -0.072], [0.313, 0.6573, 0.075], [0.0731, 0.0366, -0.0039],
     [-0.1656, 0.7515, 0.2064], [-0.0013, 0.5422, -0.0175], [0.0491, 0.7874, -0.0437],
     [-0.1887, 0.75, 0.1247], [0.0744, 0.0748, -0.0633], [-0.1124, 0.7597, 0.2873],
     [0.2926, 0.676, 0.0171], [0.0234, 0.9444, -0.0789]],
    [3, 17, 25, 4, 22, 4, 15, 14, 27, 13, 21, 22, 5, 23, 16, 14, 11, 7, 9, 8, 2, 24, -1, 7, 6, 12, 10, 18, 1],
    [-0.0984, 0.0093, 0.1011, -0.0662, -0.0486, 0.0475, -0.1838, 0.0119, 0.2958, 0.1719,
     -0.1412, -0.005, 0.0625, 0.0911, -0.0602, -0.1367, -0.0083, -0.0064, 0.2141, 0.3086,
     0.0982, -0.1768, 0.002, 0.0422, -0.1978, 0.0992, -0.126, 0.2888, 0.0105])


def test_a_leg_of_a_knee_and_an_ankle_beside_a_whole_one_gets_its_hip_inserted():
    """One leg is its knee and ankle alone, hung from the hips, while the spine hangs from the
    other leg's hip joint: read as a dress's legs (thighs not in the tree), its hips went to a
    spine joint no higher than they are, and no humanoid was named. The knee is that leg's
    `RightLowerLeg` now, the ankle its `RightFoot`, and its `RightUpperLeg` is inserted above
    the knee at the other hip's height."""
    pos, parents, side = (np.array(a, float) for a in KNEE_ONLY_LEG_TREE)
    parents = parents.astype(np.int64)
    got, new_parents, new_pos = name_joints(pos, parents, side, None, side_tolerance=0.0125)
    assert (got[3], got[0]) == ("RightLowerLeg", "RightFoot")
    assert (got[5], got[12], got[25]) == ("LeftUpperLeg", "LeftLowerLeg", "LeftFoot")
    hip = got.index("RightUpperLeg")
    assert hip >= len(pos) and new_parents[3] == hip  # inserted, above the knee
    assert new_pos[hip, 1] == pytest.approx(pos[5, 1], abs=0.03) and new_pos[hip, 1] > pos[3, 1] + 0.15
    assert {"Hips", "Head", "LeftHand", "RightHand", "LeftLowerArm", "RightLowerArm"} <= set(got)


def test_landmarks_hang_an_arm_that_leaves_the_spine_above_its_twin_from_the_chest():
    """The left arm leaves the chest, the right one two spine joints higher, at the neck's base
    (the network's tree of a torso turned in a pose): the right arm is hung from the chest beside
    its twin, and the spine keeps its joints."""
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.36, 0), "spine"), "upper": ((.01, 1.43, 0), "chest"),
        "neckbase": ((0, 1.5, 0), "upper"), "neck": ((0, 1.6, 0), "neckbase"), "head": ((0, 1.72, 0), "neck"),
        "l_arm": ((.15, 1.42, 0), "chest"), "l_elbow": ((.35, 1.3, .1), "l_arm"), "l_hand": ((.5, 1.2, .2), "l_elbow"),
        "r_arm": ((-.15, 1.45, 0), "neckbase"), "r_elbow": ((-.4, 1.4, 0), "r_arm"), "r_hand": ((-.62, 1.38, 0), "r_elbow")}
    names, pos, parents = _humanoid_from(joints)
    got, new_parents, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    named = {n: got[names.index(n)] for n in ("chest", "upper", "neckbase", "neck", "r_arm", "r_elbow", "l_elbow")}
    assert named == {"chest": "Chest", "upper": "Neck", "neckbase": "neck_2", "neck": "Head",
                     "r_arm": "RightUpperArm", "r_elbow": "RightLowerArm", "l_elbow": "LeftLowerArm"}, named
    for side in ("Left", "Right"):
        assert got[new_parents[got.index(side + "Shoulder")]] == "Chest"


def test_landmarks_take_an_arms_side_from_its_shoulder_when_the_hand_reaches_across():
    """A left arm across the body (a hand on the right hip or a shield's grip): both hands lie right
    of the joints' median and of the chest; the left arm's first joint off the spine lies left of
    it, which names the arm (the posed humans' val copies had 4 of 7 misses so)."""
    from volskel.skeleton.naming import landmark_parts

    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"),
        "l_arm": ((.15, 1.45, 0), "chest"), "l_elbow": ((.1, 1.25, .25), "l_arm"), "l_hand": ((-.12, 1.15, .3), "l_elbow"),
        "r_arm": ((-.15, 1.45, 0), "chest"), "r_elbow": ((-.3, 1.2, -.05), "r_arm"), "r_hand": ((-.38, 1.0, 0), "r_elbow")}
    names, pos, parents = _humanoid_from(joints)
    assert pos[names.index("l_hand"), 0] < min(np.median(pos[:, 0]), pos[names.index("chest"), 0])
    _, parts = landmark_parts(pos, parents)
    arms = {parts.side[first]: names[first] for first, _, _ in parts.limbs if parts.label[first] == "arm"}
    assert arms == {"l": "l_arm", "r": "r_arm"}
    got, _, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    assert [got[names.index(n)] for n in ("l_elbow", "l_hand", "r_elbow")] == ["LeftLowerArm", "LeftHand", "RightLowerArm"]


def test_landmarks_do_not_take_two_tips_of_one_crossing_arm_for_both_hands():
    """The right arm crosses the chest and its hand forks (fingers and thumb), one tip reaching
    further left than the bent left arm's hand: the two tips share the whole arm as a stem, far
    longer than a clavicle, so they are one arm's, and the left hand is the left arm's own."""
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"),
        "l_arm": ((.15, 1.45, 0), "chest"), "l_elbow": ((.3, 1.25, -.05), "l_arm"), "l_hand": ((.28, 1.1, .1), "l_elbow"),
        "r_arm": ((-.15, 1.45, 0), "chest"), "r_elbow": ((-.3, 1.2, .1), "r_arm"), "r_wrist": ((-.05, 1.2, .3), "r_elbow"),
        "r_tip1": ((.35, 1.3, .4), "r_wrist"), "r_tip2": ((-.1, 1.15, .38), "r_wrist")}
    names, pos, parents = _humanoid_from(joints)
    chest = pos[names.index("chest")]
    reach = {n: np.linalg.norm(pos[names.index(n)] - chest) for n in ("l_hand", "r_tip1")}
    assert reach["r_tip1"] > reach["l_hand"]  # the furthest leaf on the left is the right arm's
    got, _, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    named = {n: got[names.index(n)] for n in ("l_elbow", "l_hand", "r_elbow", "r_wrist")}
    assert named == {"l_elbow": "LeftLowerArm", "l_hand": "LeftHand", "r_elbow": "RightLowerArm",
                     "r_wrist": "RightHand"}, named


def test_landmarks_find_a_foot_raised_to_knee_height_and_an_arm_hung_low_on_the_spine():
    """A knee raised to the hips lifts the foot above the stride's reach (a quarter of the rig's
    size), and the network hangs the left arm from the spine's first joint, below the chest: the
    foot is found at the second lift, and the arm by its first joint's height (the posed humans'
    val copies had 3 misses of the 8 left so)."""
    from volskel.skeleton.naming import landmark_parts

    joints = _legs_and_head() | {
        "spine1": ((0, 1.08, 0), "hips"), "spine": ((0, 1.2, 0), "spine1"), "chest": ((0, 1.4, 0), "spine"),
        "neck": ((0, 1.55, 0), "chest"), "head": ((0, 1.7, 0), "neck"),
        "l_arm": ((.15, 1.45, 0), "spine1"), "l_elbow": ((.3, 1.22, .05), "l_arm"), "l_hand": ((.36, 1.02, .1), "l_elbow"),
        "r_arm": ((-.15, 1.45, 0), "chest"), "r_elbow": ((-.3, 1.2, -.05), "r_arm"), "r_hand": ((-.35, 1.0, 0), "r_elbow")}
    joints |= {"l_knee": ((.12, .95, .35), "l_hip"), "l_foot": ((.12, .52, .4), "l_knee"), "l_toe": ((.12, .5, .52), "l_foot")}
    names, pos, parents = _humanoid_from(joints)
    extent = np.ptp(pos, axis=0).max()
    assert 0.25 * extent < pos[names.index("l_toe"), 1] - pos[:, 1].min() < 0.35 * extent
    _, parts = landmark_parts(pos, parents)
    limbs = {(parts.label[first], parts.side[first]): names[first] for first, _, _ in parts.limbs}
    assert limbs == {("leg", "l"): "l_hip", ("leg", "r"): "r_hip", ("arm", "l"): "l_arm", ("arm", "r"): "r_arm"}


def test_a_dress_in_a_stride_with_one_knee_gets_both_legs():
    """A dress in a stride: the map has one knee under the skirt, a shin of one bone from it to
    each foot (one forward, one back), and the tree is not mirror-symmetric. Each leg gets a hip
    at the hips' height and a knee where its shin starts: both at the knee when it lies on the
    midline; when it is the front leg's own (off the midline), the landmarks hang the back leg
    from the skirt's joint above it, one bone to its foot: too high for a knee (:data:`FORK_BELOW`:
    two of 0 A.D.'s dresses walking fork 0.25-0.4 of the way down), its knee goes half way down."""
    from volskel.rig import Skeleton

    def legs(knee_x: float, skirt_y: float):
        joints = {"hips": ((0, 1, 0), None), "skirt": ((-.01, skirt_y, .02), "hips"), "knee": ((knee_x, .52, .06), "skirt"),
                  "r_foot": ((-.09, .06, .3), "knee"), "r_toe": ((-.09, 0, .42), "r_foot"),
                  "l_foot": ((.09, .1, -.3), "knee"),
                  "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
                  "head": ((0, 1.7, 0), "neck"),
                  "l_arm": ((.15, 1.45, 0), "chest"), "l_elbow": ((.3, 1.22, -.05), "l_arm"),
                  "l_hand": ((.36, 1.0, -.1), "l_elbow"), "r_arm": ((-.15, 1.45, 0), "chest"),
                  "r_elbow": ((-.3, 1.2, .08), "r_arm"), "r_hand": ((-.35, 1.0, .15), "r_elbow")}
        names, pos, parents = _humanoid_from(joints)
        got, new_parents, new_pos = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
        Skeleton(got, new_pos, new_parents).validate()
        assert got[names.index("hips")] == "Hips"
        for side, foot in (("Left", "l_foot"), ("Right", "r_foot")):
            thigh, knee, ankle = (got.index(side + p) for p in ("UpperLeg", "LowerLeg", "Foot"))
            assert ankle == names.index(foot) and new_parents[ankle] == knee and new_parents[knee] == thigh
            assert new_parents[thigh] == names.index("hips") and new_pos[thigh, 1] == 1.0
            assert new_pos[ankle, 1] < new_pos[knee, 1] < new_pos[thigh, 1]
        return {s + p: new_pos[got.index(s + p)] for s in ("Left", "Right") for p in ("UpperLeg", "LowerLeg", "Foot")
                } | {"knee": pos[names.index("knee")]}

    mid = legs(-0.02, 0.75)
    for side in ("Left", "Right"):
        np.testing.assert_allclose(mid[side + "LowerLeg"], mid["knee"])
    off = legs(-0.08, 0.85)  # the skirt's joint a sixth of the way down the leg: no knee
    np.testing.assert_allclose(off["RightLowerLeg"], off["knee"])  # the front leg keeps the fork
    np.testing.assert_allclose(off["LeftLowerLeg"], 0.5 * (off["LeftUpperLeg"] + off["LeftFoot"]))

def _hand(s: str, x: float) -> dict:
    """A hand at the end of a T-posed arm along ``x`` (+1 left): thumb in front (+z), four
    fingers of three joints and a tip, their knuckles on a curved line; the tree hangs each
    knuckle from the one before it (as the minimum spanning tree does: the knuckles are nearer
    one another than the wrist), and a lone bump by the wrist hangs from the hand."""
    joints = {f"{s}_hand": ((x * .7, 1.4, 0), f"{s}_elbow"), f"{s}_bump": ((x * .72, 1.41, 0), f"{s}_hand"),
              f"{s}_thumb1": ((x * .72, 1.39, .04), f"{s}_hand"), f"{s}_thumb2": ((x * .75, 1.385, .07), f"{s}_thumb1"),
              f"{s}_thumb3": ((x * .78, 1.38, .09), f"{s}_thumb2"), f"{s}_thumb4": ((x * .8, 1.38, .1), f"{s}_thumb3")}
    before = f"{s}_hand"
    for finger, (kx, z) in zip(("index", "middle", "ring", "little"), ((.78, .03), (.785, .01), (.78, -.01), (.77, -.03))):
        joints[f"{s}_{finger}1"] = ((x * kx, 1.4, z), before)
        for k, dx in ((2, .035), (3, .06), (4, .08)):
            joints[f"{s}_{finger}{k}"] = ((x * (kx + dx), 1.4, z), f"{s}_{finger}{k - 1}")
        before = f"{s}_{finger}1"
    return joints


def test_knuckles_the_tree_chained_are_hung_from_the_hand_and_five_fingers_named():
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"), "l_arm": ((.15, 1.42, 0), "chest"), "l_elbow": ((.45, 1.4, 0), "l_arm"),
        "r_arm": ((-.15, 1.42, 0), "chest"), "r_elbow": ((-.45, 1.4, 0), "r_arm")} | _hand("l", 1) | _hand("r", -1)
    names, pos, parents = _humanoid_from(joints)
    got, new_parents, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    for side, s in (("Left", "l"), ("Right", "r")):
        hand = got.index(side + "Hand")
        assert hand == names.index(f"{s}_hand")
        for finger in ("Index", "Middle", "Ring", "Little"):
            chain = [got[names.index(f"{s}_{finger.lower()}{k}")] for k in range(1, 5)]
            assert chain == [f"{side}{finger}{p}" for p in ("Proximal", "Intermediate", "Distal")] + [f"{side}{finger}_end"]
            assert new_parents[names.index(f"{s}_{finger.lower()}1")] == hand
        assert [got[names.index(f"{s}_thumb{k}")] for k in range(1, 4)] == [side + p for p in (
            "ThumbMetacarpal", "ThumbProximal", "ThumbDistal")]
        assert new_parents[names.index(f"{s}_thumb2")] == names.index(f"{s}_thumb1")  # the thumb stays whole
        assert not any(f in got[names.index(f"{s}_bump")] for f in ("Thumb", "Index", "Middle", "Ring", "Little"))


def test_a_staff_held_in_the_hand_is_no_finger():
    """A chain off the hand that reaches further than the forearm is long (a staff the network
    rigged, human_0_00051_mixamo's prop 0.5 m down from the wrist) keeps generic names; the five
    fingers beside it are named as without it."""
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"), "l_arm": ((.15, 1.42, 0), "chest"), "l_elbow": ((.45, 1.4, 0), "l_arm"),
        "r_arm": ((-.15, 1.42, 0), "chest"), "r_elbow": ((-.45, 1.4, 0), "r_arm")} | _hand("l", 1) | _hand("r", -1)
    joints |= {"r_staff1": ((-.72, 1.3, .12), "r_hand"), "r_staff2": ((-.74, 1.05, .3), "r_staff1"),
               "r_staff3": ((-.76, .8, .48), "r_staff2")}  # 0.5 from the wrist; the forearm is 0.25
    names, pos, parents = _humanoid_from(joints)
    got, _, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    assert not any(any(f in got[names.index(f"r_staff{k}")] for f in ("Thumb", "Index", "Middle", "Ring", "Little"))
                   for k in (1, 2, 3))
    for finger in ("index", "middle", "ring", "little"):
        assert got[names.index(f"r_{finger}1")] == f"Right{finger.title()}Proximal"
    assert got[names.index("r_thumb1")] == "RightThumbMetacarpal"


def test_a_finger_hung_from_its_neighbours_knuckle_goes_on_from_its_own():
    """The tree leaves the little finger's knuckle a lone joint on the hand and hangs the rest of
    that finger from the ring finger's knuckle beside it (the shorter edge): the chain is
    re-hung from its own knuckle, and the ring knuckle keeps only its finger."""
    joints = _legs_and_head() | {
        "spine": ((0, 1.2, 0), "hips"), "chest": ((0, 1.4, 0), "spine"), "neck": ((0, 1.55, 0), "chest"),
        "head": ((0, 1.7, 0), "neck"), "l_arm": ((.15, 1.42, 0), "chest"), "l_elbow": ((.45, 1.4, 0), "l_arm"),
        "r_arm": ((-.15, 1.42, 0), "chest"), "r_elbow": ((-.45, 1.4, 0), "r_arm")} | _hand("l", 1) | _hand("r", -1)
    for s in ("l", "r"):
        joints[f"{s}_little1"] = (joints[f"{s}_little1"][0], f"{s}_hand")
        joints[f"{s}_little2"] = (joints[f"{s}_little2"][0], f"{s}_ring1")
    names, pos, parents = _humanoid_from(joints)
    got, new_parents, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    for side, s in (("Left", "l"), ("Right", "r")):
        chain = [got[names.index(f"{s}_little{k}")] for k in range(1, 4)]
        assert chain == [f"{side}Little{p}" for p in ("Proximal", "Intermediate", "Distal")]
        assert new_parents[names.index(f"{s}_little2")] == names.index(f"{s}_little1")
        assert got[names.index(f"{s}_ring2")] == f"{side}RingIntermediate"


def test_a_spur_off_the_elbow_is_not_taken_for_the_hand():
    # a sleeve's or a pouch's joint hangs from each elbow: a fork with a whole forearm below it.
    # Narrowed to a human's proportions (the elbow half the hips' height from the chest, the
    # generator's 0.7), since a fork as far out as a wrist is the hand whatever hangs below it
    names, pos, parents = creature("humanoid", 0)
    pos = pos * [0.75, 1.0, 1.0]
    for side, x in (("l", 1), ("r", -1)):
        elbow = names.index(f"{side}_forearm")
        names, parents = names + [f"{side}_spur"], np.r_[parents, elbow]
        pos = np.vstack([pos, pos[elbow] + [0.01 * x, -0.06, 0.0]])
    got, _, _ = name_joints(pos, parents, pos[:, 0], mirror_of(pos))
    right, checked = humanoid_truth(names, got)
    assert checked >= 17 and right == checked, [(a, b) for a, b in zip(names, got) if a != b]
    assert got[names.index("l_spur")].startswith("l_arm_branch")
    # a hand holding a sword: the fork at the wrist is the hand though the blade runs on past it
    hand = names.index("l_hand")
    sword = np.vstack([pos, pos[hand] + [0.02, 0.0, 0.1], pos[hand] + [0.04, 0.0, 0.5]])
    armed = name_joints(sword, np.r_[parents, hand, len(pos)], sword[:, 0])[0]
    assert armed[hand] == "LeftHand" and armed[names.index("l_forearm")] == "LeftLowerArm"


def _posed_legs_body(left_leg, right_leg):
    """A humanoid torso (hips at the origin's height 0.55, chest, head, two arms) with the two
    legs given as lists of (name, position) from the first joint below the hips to the toe tip;
    returns names, positions, parents."""
    names = ["hips", "chest", "head", "l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand"]
    pos = [[0, 0.55, 0], [0, 0.82, 0], [0, 1.0, 0], [0.12, 0.8, 0], [0.35, 0.8, 0], [0.55, 0.8, 0],
           [-0.12, 0.8, 0], [-0.35, 0.8, 0], [-0.55, 0.8, 0]]
    parents = [-1, 0, 1, 1, 3, 4, 1, 6, 7]
    for leg in (left_leg, right_leg):
        for i, (name, p) in enumerate(leg):
            parents.append(0 if i == 0 else len(names) - 1)
            names.append(name)
            pos.append(p)
    return names, np.array(pos, np.float64), np.array(parents)


def _mirror_leg(leg):
    return [("r" + name[1:], [-p[0], p[1], p[2]]) for name, p in leg]


def test_a_crouched_or_raised_leg_keeps_its_hip_at_the_hip():
    """Thighs that run forward, not down: a crouch whose thigh the map splits in several joints
    (the first drops less than the rule for a hip asks), and a knee raised to the hips' height. The
    hip is where the thigh leaves the pelvis's sideways offset, not the last joint before the first
    bone that drops (one mid-thigh, or the knee)."""
    crouch = [("l_offset", [0.05, 0.55, 0.0]), ("l_hip", [0.09, 0.53, 0.01]), ("l_mid", [0.11, 0.51, 0.13]),
              ("l_mid2", [0.14, 0.46, 0.31]), ("l_knee", [0.17, 0.38, 0.50]), ("l_ankle", [0.17, 0.06, 0.05]),
              ("l_tip", [0.17, 0.0, 0.15])]
    raised = [("l_hip", [0.09, 0.52, 0.0]), ("l_knee", [0.10, 0.52, 0.42]), ("l_ankle", [0.10, 0.12, 0.42]),
              ("l_tip", [0.10, 0.08, 0.52])]
    standing = [("l_hip", [0.09, 0.52, 0.0]), ("l_knee", [0.09, 0.28, 0.0]), ("l_ankle", [0.09, 0.05, 0.0]),
                ("l_tip", [0.09, 0.0, 0.1])]
    for left in (crouch, raised):
        names, pos, parents = _posed_legs_body(left, _mirror_leg(standing))
        got, new_parents, _ = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
        assert got[names.index("l_hip")] == "LeftUpperLeg", list(zip(names, got))
        assert got[names.index("l_knee")] == "LeftLowerLeg" and got[names.index("l_ankle")] == "LeftFoot"
        assert got[names.index("r_hip")] == "RightUpperLeg" and got[names.index("r_knee")] == "RightLowerLeg"


def test_a_leg_hung_from_the_hips_by_its_knee_gets_a_hip_joint():
    """The hips joint sits on the right hip (a posed body): the right leg's first joint is its
    knee. A hip joint is inserted above the knee at the hips' height; the left leg is as it was."""
    from volskel.rig import Skeleton

    left = [("l_hip", [0.09, 0.55, 0.0]), ("l_knee", [0.09, 0.30, 0.0]), ("l_ankle", [0.09, 0.05, 0.0]),
            ("l_tip", [0.09, 0.0, 0.1])]
    right = [("r_knee", [-0.09, 0.30, 0.02]), ("r_shin", [-0.09, 0.18, 0.02]), ("r_ankle", [-0.09, 0.05, 0.0]),
             ("r_tip", [-0.09, 0.0, 0.1])]
    names, pos, parents = _posed_legs_body(left, right)
    got, new_parents, new_pos = name_joints(pos, parents, pos[:, 0], None, side_tolerance=0.01)
    Skeleton(got, new_pos, new_parents).validate()
    hip, knee, ankle = (got.index("Right" + p) for p in ("UpperLeg", "LowerLeg", "Foot"))
    np.testing.assert_allclose(new_pos[hip], [-0.09, 0.55, 0.0])
    assert new_parents[hip] == got.index("Hips") and new_parents[knee] == hip
    np.testing.assert_allclose(new_pos[knee], pos[names.index("r_knee")])
    np.testing.assert_allclose(new_pos[ankle], pos[names.index("r_ankle")])
    assert got[names.index("l_hip")] == "LeftUpperLeg" and got[names.index("l_knee")] == "LeftLowerLeg"

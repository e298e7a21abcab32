"""Motions: volskel's procedural walk, joint names read as the humanoid profile, retargeting onto
rigs in other frames, units and rest poses, and the clip in every format and client."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigs_util import gltf_posed_vertices, validate_gltf
from volskel.errors import InputError
from volskel.eval.metrics import hinge_angles, retarget_scores, stance_runs
from volskel.io.bvh import BVHMotion, format_bvh_motion, parse_bvh_motion
from volskel.motion.retarget import character_axes, humanoid_joints, retarget
from volskel.motion.walk import STANCE, walk, walker
from volskel.rig import Skeleton
from volskel.skeleton.aliases import profile_joints, profile_role
from volskel.skin.pose import forward_kinematics, linear_blend, posed_joints

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"


@pytest.fixture(scope="module")
def motion():
    return walk()


@pytest.fixture(scope="module")
def example_rig(tmp_path_factory):
    """The bundled example rigged by the shipped model: (vertices, faces, skinned skeleton)."""
    from volskel.cli import main
    from volskel.io.gltf import read_gltf_rig

    out = tmp_path_factory.mktemp("rig") / "example.glb"
    assert main(["predict", str(EXAMPLE), "-o", str(out)]) == 0
    return (out,) + read_gltf_rig(out)


# ---------------------------------------------------------------------------------------- walk
def test_walk_plants_each_foot_for_its_stance_and_bends_elbows_and_knees(motion):
    P = motion.joint_positions()
    names = motion.skeleton.names
    t = np.arange(len(P)) * motion.frame_time
    for side, lag in (("Left", 0.0), ("Right", 0.5)):
        ankle = P[:, names.index(f"{side}Foot")]
        runs = stance_runs(ankle, motion.frame_time, leg=82.0)
        assert len(runs) >= 2
        for run in runs:
            assert np.ptp(ankle[run], axis=0).max() < 0.1  # cm: planted (the last frame may be lift-off)
        phase = (t / 1.0 - lag) % 1.0
        assert np.all(phase[np.concatenate(runs)] <= STANCE + 1e-9)
    hinges = hinge_angles(P, profile_joints(names))
    elbow, knee = hinges[:, 0], hinges[:, 1]
    assert 115 < elbow.min() < 130 and 160 < elbow.max() < 175
    assert knee.min() < 135 and knee.max() > 170
    half = int(round(0.5 / motion.frame_time))  # the right side lags the left by half a cycle
    np.testing.assert_allclose(hinges[half:, 2:], hinges[:-half, :2], atol=1e-6)
    assert P[:, 0, 2].max() - P[:, 0, 2].min() == pytest.approx(80.0 * 2.0, rel=1e-6)  # 2 s at 80 cm/s


def test_walk_survives_a_bvh_round_trip(motion):
    again = parse_bvh_motion(format_bvh_motion(motion))
    kept = [i for i, n in enumerate(again.skeleton.names) if n in motion.skeleton.names]
    order = [motion.skeleton.names.index(again.skeleton.names[i]) for i in kept]
    np.testing.assert_allclose(again.joint_positions()[:, kept], motion.joint_positions()[:, order], atol=1e-3)
    assert len(again.motion) == len(motion.motion) and again.frame_time == pytest.approx(motion.frame_time)


# ------------------------------------------------------------------------------------- aliases
@pytest.mark.parametrize("name,role", [
    ("mixamorig:LeftForeArm", "LeftLowerArm"), ("mixamorig_RightUpLeg", "RightUpperLeg"), ("LeftLeg", "LeftLowerLeg"),
    ("LeftToeBase", "LeftToes"), ("HeadTop_End", "Head_end"), ("LHipJoint", None), ("LowerBack", "Spine"),
    ("lShldr", "LeftUpperArm"), ("rThigh", "RightUpperLeg"), ("lCollar", "LeftShoulder"), ("bip01_l_calf", "LeftLowerLeg"),
    ("Bip01 R UpperArm", "RightUpperArm"), ("bip01_pelvis", "Hips"), ("bip01", None), ("thigh.R", "RightUpperLeg"),
    ("upper_arm.L", "LeftUpperArm"), ("forearm_L", "LeftLowerArm"), ("LeftHandIndex1", "LeftIndexProximal"), ("LeftKnee", "LeftLowerLeg"),
    ("LeftHip", "LeftUpperLeg"), ("hip", "Hips"), ("LeftElbow", "LeftLowerArm"), ("RightWrist", "RightHand"),
    ("Chest", "Chest"), ("l_arm_2", None), ("finger_L", None),
    # OpenClonk's Clonk (foot_ball is its ankle, foot_tip its toes; one body bone, not read as Hips)
    ("skeleton_arm_upper.L", "LeftUpperArm"), ("skeleton_arm_hand.R", "RightHand"), ("skeleton_leg_lower.L", "LeftLowerLeg"),
    ("skeleton_foot_ball.R", "RightFoot"), ("skeleton_foot_tip.L", "LeftToes"), ("skeleton_foot_tip.L_end", "LeftToes_end"),
    ("skeleton_head", "Head"), ("skeleton_body", None)])
def test_names_are_read_as_the_profile(name, role):
    assert profile_role(name) == role


@pytest.mark.parametrize("name,role", [
    ("mixamorig:LeftHandThumb1", "LeftThumbMetacarpal"), ("mixamorig:RightHandPinky3", "RightLittleDistal"),
    ("LeftHandIndex4", "LeftIndex_end"), ("index_01_l", "LeftIndexProximal"), ("thumb_03_r", "RightThumbDistal"),
    ("finger1-1.L", "LeftThumbMetacarpal"), ("finger2-3.R", "RightIndexDistal"), ("finger5-1.L", "LeftLittleProximal"),
    ("bip01_l_finger0", "LeftThumbMetacarpal"), ("Bip01 R Finger12", "RightIndexDistal"),
    ("Bip01 R Finger1Nub", "RightIndex_end"), ("f_pinky.03.R", "RightLittleDistal"), ("Thumb.L", "LeftThumbMetacarpal"),
    ("Thumb.L.001", "LeftThumbProximal"), ("Thumb.R.002_end", "RightThumb_end"), ("Left Thumb Proximal", "LeftThumbProximal"),
    ("DEF-THUMB02.R", "RightThumbProximal"), ("LeftMiddleIntermediate", "LeftMiddleIntermediate"),
    ("skeleton_hand_digit1.L", "LeftThumbMetacarpal"), ("skeleton_hand_small3.R", "RightLittleDistal"),  # OpenClonk
    # schemes that do not say which finger: CMU's, 0 A.D.'s mitten, STK's
    ("LThumb", None), ("LeftHandFinger1", None), ("fingertip_R", None), ("Fingers.L", None), ("Digit_L", None),
    ("tail_middle", None), ("upper_arm.L.001", None), ("Hand.L_end", "LeftHand_end")])
def test_finger_names_of_every_scheme(name, role):
    assert profile_role(name) == role


def test_spine_joints_are_ordered_up_the_tree_where_names_collide():
    # 0 A.D.'s humans: hip, spine, spine1, chest (spine1 and chest would both be a Chest)
    names = ["hip", "chest", "spine1", "spine"]
    found = profile_joints(names, np.array([-1, 2, 3, 0]))
    assert (found["Spine"], found["Chest"], found["UpperChest"]) == (3, 2, 1)


def test_a_rig_named_by_the_profile_takes_no_aliases():
    # volskel's generic spine_2 between Spine and Chest is no Mixamo Spine2 (an UpperChest)
    names = ["Hips", "Spine", "spine_2", "Chest", "LeftUpperArm", "l_arm_2", "LeftUpperLeg"]
    found = profile_joints(names)
    assert "UpperChest" not in found and found["Chest"] == 3
    assert profile_joints(["Hips", "Spine", "Spine2", "LeftArm"])["UpperChest"] == 2  # Mixamo's


# ----------------------------------------------------------------------------------- retarget
def _posed(skel, animation):
    return posed_joints(skel, forward_kinematics(skel, animation.local_rotations, animation.root_translation))


def test_the_walker_retargeted_onto_itself_walks_exactly_as_the_source(motion):
    skel, _ = walker()
    a = retarget(skel, motion)
    # to 0.05 cm: planting the feet also holds the last stance frame, where the source lifts off
    np.testing.assert_allclose(_posed(skel, a), motion.joint_positions(), atol=0.05)


def test_a_mixamo_finger_curl_bends_the_rigs_named_fingers():
    """A source with Mixamo's fingers curling the left index (its three joints 0 → 45° each about
    the front axis) plays on a rig whose fingers carry the profile's names: the same curl."""
    from volskel.io.bvh import animation_bvh
    from volskel.rig import Animation

    body, _ = walker()
    hand = body.names.index("LeftHand")
    fingers = [("Index1", "IndexProximal"), ("Index2", "IndexIntermediate"), ("Index3", "IndexDistal")]
    names = list(body.names) + [f"LeftHand{m}" for m, _ in fingers]
    tips = body.positions[hand] + np.outer([5.0, 9.0, 12.0], [1.0, 0, 0])
    parents = np.r_[body.parents, hand, len(body), len(body) + 1]
    source = Skeleton(names, np.r_[body.positions, tips], parents)
    F, J = 10, len(source)
    local = np.tile(np.eye(3), (F, J, 1, 1))
    curl = Rotation.from_euler("z", np.linspace(0, -45, F)[:, None], degrees=True).as_matrix()
    local[:, J - 3:] = curl[:, None]
    clip = animation_bvh(source, Animation(local, np.zeros((F, 3)), 1 / 30))
    target = Skeleton(list(body.names) + [f"Left{p}" for _, p in fingers], source.positions, parents)
    played = _posed(target, retarget(target, clip))
    np.testing.assert_allclose(played, clip.joint_positions(), atol=1e-6)
    # the tip went down and in as the curl does (before: the fingers kept their rest pose)
    assert played[-1, -1, 1] < tips[-1, 1] - 4.0 and played[-1, -1, 0] < tips[-1, 0] - 2.0


def test_another_frame_units_and_names_change_nothing(motion):
    """The walker in metres, z up, facing -x, with Mixamo's prefixed names, walks the same walk."""
    skel, _ = walker()
    turn = Rotation.from_euler("xz", [90, -90], degrees=True).as_matrix()  # +y → +z, +z front → -x
    other = Skeleton(["mixamorig:" + n for n in skel.names], skel.positions @ turn.T * 0.01 + [3, 1, 2], skel.parents)
    a = retarget(other, motion)
    expect = (_posed(skel, retarget(skel, motion)) - skel.positions[0]) @ turn.T * 0.01 + other.positions[0]
    np.testing.assert_allclose(_posed(other, a), expect, atol=1e-9)
    np.testing.assert_allclose(character_axes(other.positions, humanoid_joints(other)), turn.T, atol=1e-12)


def test_an_a_posed_longer_legged_target_keeps_the_source_hinges_and_feet(motion):
    skel, _ = walker()
    n = skel.names
    R = np.tile(np.eye(3), (len(skel), 1, 1))
    R[n.index("LeftArm")] = Rotation.from_euler("z", -45, degrees=True).as_matrix()
    R[n.index("RightArm")] = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    pos = posed_joints(skel, forward_kinematics(skel, R)) * [1, 1.2, 1]  # A-pose, 20% taller
    target = Skeleton(n, pos, skel.parents)
    a = retarget(target, motion)
    scores = retarget_scores(motion, target, a)
    assert scores["hinge_error"] < 1e-6 and scores["foot_slide"] < 0.01
    # in the source's T-pose rest frame the A-posed arms are raised to the T: at frame 0 (arms
    # hanging 78° in the walk) they hang as the source's do
    P = _posed(target, a)
    arm = P[0, n.index("LeftForeArm")] - P[0, n.index("LeftArm")]
    src = motion.joint_positions()[0]
    src_arm = src[n.index("LeftForeArm")] - src[n.index("LeftArm")]
    assert arm @ src_arm / np.linalg.norm(arm) / np.linalg.norm(src_arm) > 1 - 1e-9
    # the root moved about 1.2x as far: the legs are 1.2x as long
    assert a.root_translation[-1, 2] == pytest.approx(1.2 * 160.0, rel=0.02)


def test_retargeting_needs_a_humanoid_on_both_sides(motion):
    skel, _ = walker()
    creature = Skeleton([f"j{i}" for i in range(len(skel))], skel.positions, skel.parents)
    with pytest.raises(InputError, match="no humanoid profile"):
        retarget(creature, motion)
    with pytest.raises(InputError, match="motion has no humanoid profile"):
        retarget(skel, BVHMotion(creature, motion.offsets, motion.channels, motion.motion, motion.frame_time))


def test_the_example_rig_walks_with_its_source_hinges_planted_feet_and_no_tearing(example_rig, motion):
    _, v, f, skel = example_rig
    a = retarget(skel, motion)
    scores = retarget_scores(motion, skel, a, v, f)
    assert scores["hinge_error"] < 0.01  # degrees
    assert scores["foot_slide"] < 0.05  # of the leg's length
    assert scores["stretch"] < 0.01  # of the edges, over all frames (0 at rest)


# ------------------------------------------------------------------------------------- formats
def test_the_glb_clip_plays_what_forward_kinematics_says(example_rig, motion, tmp_path):
    from volskel.io.gltf import write_glb

    _, v, f, skel = example_rig
    a = retarget(skel, motion)
    out = tmp_path / "walk.glb"
    write_glb(out, v, f, skel, animation=a)
    issues = validate_gltf(out)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:3]
    G = forward_kinematics(skel, a.local_rotations, a.root_translation)
    for frame in (0, 13, 30, len(a) - 1):
        ours = linear_blend(v, skel.weights, G[frame], fallback=skel.root)
        np.testing.assert_allclose(gltf_posed_vertices(out, frame * a.frame_time), ours, atol=2e-5)


def test_the_bvh_of_a_retargeted_rig_plays_its_frames(example_rig, motion, tmp_path):
    from volskel.io.bvh import read_bvh_motion
    from volskel.io.rigs import write_rig

    _, _, _, skel = example_rig
    a = retarget(skel, motion)
    write_rig(tmp_path / "walk.bvh", skel, animation=a)
    played = read_bvh_motion(tmp_path / "walk.bvh")
    order = [played.skeleton.names.index(n) for n in skel.names]
    np.testing.assert_allclose(played.joint_positions()[:, order], _posed(skel, a), atol=1e-4)


# ----------------------------------------------------------------------------------- commands
def test_motion_and_retarget_commands(run_cli, example_rig, tmp_path):
    rig = example_rig[0]
    code, out, _ = run_cli("motion", "walk", "-o", tmp_path / "walk.bvh", "--seconds", 1)
    assert code == 0 and "31 frames" in out
    code, out, _ = run_cli("retarget", rig, tmp_path / "walk.bvh", "-o", tmp_path / "walking.glb")
    assert code == 0 and "31 frames" in out
    from volskel.io.gltf_files import open_gltf

    doc = open_gltf(tmp_path / "walking.glb").doc
    assert len(doc.animations) == 1 and len(doc.animations[0].channels) == len(example_rig[3]) + 1
    code, _, _ = run_cli("retarget", rig, "walk", "-o", tmp_path / "walking.bvh")
    assert code == 0 and "Frames: 61" in (tmp_path / "walking.bvh").read_text()
    code, out, _ = run_cli("retarget", EXAMPLE, "walk", "-o", tmp_path / "meshed.glb")  # a mesh: rigged first
    assert code == 0 and f"on {len(example_rig[3])} joints" in out


@pytest.mark.parametrize("args,message", [
    (["{rig}", "nothing.bvh", "-o", "{tmp}/x.glb"], "no such file"),
    (["{rig}", "run", "-o", "{tmp}/x.glb"], "a motion is a .bvh file or one of: walk"),
    (["{rig}", "walk", "-o", "{tmp}/x.txt"], "retarget writes a .glb"),
    (["{donkey}", "walk", "-o", "{tmp}/x.glb"], "no humanoid profile"),
    (["{rig}", "{tmp}/bad.bvh", "-o", "{tmp}/x.glb"], "malformed BVH"),
])
def test_retarget_refuses_on_one_line(run_cli, example_rig, tmp_path, args, message):
    from volskel.io.gltf import write_glb
    from volskel.rig import Skeleton

    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\nOFFSET 0 x 0\n}\n")
    v, f = example_rig[1], example_rig[2]
    donkey = tmp_path / "creature.glb"  # a rig without the profile
    skel = example_rig[3]
    write_glb(donkey, v, f, Skeleton([f"j{i}" for i in range(len(skel))], skel.positions, skel.parents, skel.weights))
    fill = {"rig": example_rig[0], "tmp": tmp_path, "donkey": donkey}
    code, out, err = run_cli("retarget", *[a.format(**fill) for a in args])
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.glb").exists()


def test_predict_with_a_motion_writes_the_clip_and_notes_a_creature(run_cli, tmp_path):
    from volskel.data.primitives import soup_humanoid

    code, out, err = run_cli("predict", EXAMPLE, "-o", tmp_path / "a.glb", "--motion", "walk")
    assert code == 0 and not err
    from volskel.io.gltf_files import open_gltf

    assert open_gltf(tmp_path / "a.glb").doc.animations[0].name == "retargeted"
    import trimesh

    trimesh.creation.capsule(height=1.0, radius=0.1).export(tmp_path / "worm.obj")
    code, out, err = run_cli("predict", tmp_path / "worm.obj", "-o", tmp_path / "worm.glb", "--motion", "walk")
    assert code == 0 and "written without the motion" in err
    assert not open_gltf(tmp_path / "worm.glb").doc.animations
    del soup_humanoid


# ------------------------------------------------------------------------------------- clients
BLENDER_SCRIPT = r'''
import sys, json
import numpy as np
np.bool = bool  # Blender 3.4's glTF importer on numpy >= 1.24
import bpy
path, out = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
scene = bpy.context.scene
rows = []
for f in range(0, 49, 4):
    scene.frame_set(f)
    P = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
    rows.append({"time": f / scene.render.fps, "joints": P})
json.dump(rows, open(out, "w"))
'''


@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed (apt-get install blender)")
def test_blender_plays_the_clip_with_the_source_elbows(example_rig, motion, tmp_path):
    from volskel.io.gltf import write_glb

    _, v, f, skel = example_rig
    a = retarget(skel, motion)
    write_glb(tmp_path / "walk.glb", v, f, skel, animation=a)
    (tmp_path / "read.py").write_text(BLENDER_SCRIPT)
    subprocess.run(["blender", "-b", "--python-exit-code", "1", "--python", str(tmp_path / "read.py"), "--",
                    str(tmp_path / "walk.glb"), str(tmp_path / "out.json")], check=True, capture_output=True, timeout=300)
    rows = json.loads((tmp_path / "out.json").read_text())
    source = hinge_angles(motion.joint_positions(), profile_joints(motion.skeleton.names))
    for row in rows:
        names = list(row["joints"])
        P = np.array([row["joints"][n] for n in names])[None]
        played = hinge_angles(P, profile_joints(names))[0]
        frame = row["time"] / motion.frame_time
        k = int(np.floor(frame))
        expect = source[k] if frame == k else source[k] + (frame - k) * (source[min(k + 1, len(source) - 1)] - source[k])
        np.testing.assert_allclose(played, expect, atol=3.0)  # Blender resamples the clip at 24 fps


@pytest.mark.skipif(shutil.which("godot3") is None or shutil.which("xvfb-run") is None,
                    reason="Godot 3 is not installed (apt-get install godot3 xvfb)")
def test_godot_skins_every_bone_of_the_example(example_rig):
    """Godot's import of the rig (bench/godot_check.py): as many binds as bones, and every bone
    but an end marker moves the surface as Godot skins it."""
    out = subprocess.run([sys.executable, str(Path(__file__).parents[1] / "bench" / "godot_check.py"), str(example_rig[0])],
                         capture_output=True, text=True, timeout=600, check=True).stdout
    bones = next(line for line in out.splitlines() if line.startswith("bones "))
    n_bones, n_binds = int(bones.split()[1]), int(bones.split()[3])
    assert n_bones == len(example_rig[3]) and n_binds == n_bones, bones
    dead = next(line for line in out.splitlines() if line.startswith("dead bones: "))
    assert dead.startswith("dead bones: 0 of "), dead
    assert "left_lower_arm " in out  # the profile's names, as Godot 3 spells them


@pytest.mark.skipif(shutil.which("godot3") is None or shutil.which("xvfb-run") is None,
                    reason="Godot 3 is not installed (apt-get install godot3 xvfb)")
def test_godot_plays_the_retargeted_walk(example_rig, tmp_path):
    """Godot's AnimationPlayer plays the clip `volskel retarget` writes: the built-in walk's 2 s,
    a track on every bone, the root striding forward and the limbs moving beside it."""
    import re

    from volskel.cli import main

    walking = tmp_path / "walking.glb"
    assert main(["retarget", str(example_rig[0]), "walk", "-o", str(walking)]) == 0
    out = subprocess.run([sys.executable, str(Path(__file__).parents[1] / "bench" / "godot_check.py"), str(walking)],
                         capture_output=True, text=True, timeout=600, check=True).stdout
    clip = re.search(r"clip (\S+): ([\d.]+) s, (\d+) tracks, the root travels ([\d.]+)% of the size, "
                     r"the vertices beside it up to ([\d.]+)%", out)
    assert clip is not None, out
    assert abs(float(clip[2]) - 2.0) < 0.05 and int(clip[3]) == len(example_rig[3])
    assert 30 < float(clip[4]) < 200 and float(clip[5]) > 10  # a stride forward; the arms and legs swing

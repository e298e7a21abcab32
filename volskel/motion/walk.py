"""A procedural walk, written as BVH: the project's own motion for retargeting (no third-party
motion data ships with volskel).

The walker is a 1.7 m humanoid in T-pose with Mixamo's bone names without the ``mixamorig:``
prefix, as most BVH files name them (``Hips``, ``LeftUpLeg``, ``LeftLeg``, ``LeftForeArm``, ...),
in centimetres, +y up, facing +z, its left at +x. Its feet are placed first (planted for the
stance, 60% of a cycle, then swung forward in an arc) and the legs reach them by two-bone
inverse kinematics, so a stance foot does not move at all; the hips bob and sway, the arms swing
opposite to the legs with the elbows bending between ~120° and ~170°.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..io.bvh import BVHMotion
from ..rig import Skeleton
from .retarget import smallest_rotation

#: (name, parent, offset from the parent in cm); Left is +x. Hips' offset is its rest position.
_BONES = [
    ("Hips", None, (0, 95, 0)),
    ("Spine", "Hips", (0, 10, 0)), ("Spine1", "Spine", (0, 13, 0)), ("Spine2", "Spine1", (0, 13, 0)),
    ("Neck", "Spine2", (0, 15, 0)), ("Head", "Neck", (0, 10, 0)), ("HeadTop_End", "Head", (0, 17, 0)),
]
for _side, _s in (("Left", 1), ("Right", -1)):
    _BONES += [
        (f"{_side}Shoulder", "Spine2", (_s * 3, 10, 0)), (f"{_side}Arm", f"{_side}Shoulder", (_s * 14, 0, 0)),
        (f"{_side}ForeArm", f"{_side}Arm", (_s * 28, 0, 0)), (f"{_side}Hand", f"{_side}ForeArm", (_s * 25, 0, 0)),
        (f"{_side}HandEnd", f"{_side}Hand", (_s * 17, 0, 0)),
        (f"{_side}UpLeg", "Hips", (_s * 9, -6, 0)), (f"{_side}Leg", f"{_side}UpLeg", (0, -42, 0)),
        (f"{_side}Foot", f"{_side}Leg", (0, -40, 0)), (f"{_side}ToeBase", f"{_side}Foot", (0, -5, 12)),
        (f"{_side}Toe_End", f"{_side}ToeBase", (0, 0, 8)),
    ]
_ENDS = {"HeadTop_End", "LeftHandEnd", "RightHandEnd", "LeftToe_End", "RightToe_End"}

STANCE = 0.6  # share of a cycle a foot is on the ground
FOOT_LIFT = 9.0  # cm, the swing's highest foot lift
HIP_BOB = 1.2  # cm, half the hips' rise and fall (twice a cycle)
HIP_DROP = 2.8  # cm, the hips' mean height under the T-pose's
PELVIS_YAW = 5.0  # degrees, the pelvis's turn towards the leg swinging forward
ARM_SWING = 22.0  # degrees of the upper arm about the shoulder, forward and back
ARM_DOWN = 78.0  # degrees the arms hang down from the T-pose
ELBOW_BEND = (12.0, 58.0)  # degrees of forearm flexion, arm back to arm forward


def walker() -> tuple[Skeleton, np.ndarray]:
    """The walker's rest skeleton (cm, T-pose) and its (J,3) offsets from each parent."""
    names = [b[0] for b in _BONES]
    parents = np.array([names.index(b[1]) if b[1] else -1 for b in _BONES])
    offsets = np.array([b[2] for b in _BONES], dtype=np.float64)
    positions = offsets.copy()
    for j, p in enumerate(parents):  # parents are listed before their children
        if p >= 0:
            positions[j] += positions[p]
    return Skeleton(names, positions, parents), offsets


def _feet(t: np.ndarray, period: float, speed: float, phase: float, ankle: float) -> np.ndarray:
    """(F,3) world position of one ankle (without its sideways offset): planted for the stance,
    swung forward by one stride in a raised arc. ``phase``: the cycle's share this foot lags."""
    u = t / period - phase
    k, s = np.floor(u), u - np.floor(u)
    planted = speed * period * (k + phase + STANCE / 2)  # under the hips at mid-stance
    swing = np.clip((s - STANCE) / (1 - STANCE), 0.0, 1.0)
    z = planted + speed * period * (1 - np.cos(np.pi * swing)) / 2
    y = ankle + FOOT_LIFT * np.sin(np.pi * swing)
    return np.stack([np.zeros_like(t), y, z], axis=1)


def walk(seconds: float = 2.0, fps: float = 30.0, speed: float = 80.0, period: float = 1.0) -> BVHMotion:
    """A straight walk of ``seconds`` at ``speed`` cm/s, one cycle (two steps) per ``period``
    seconds, sampled at ``fps``."""
    skel, offsets = walker()
    J = len(skel)
    idx = {n: j for j, n in enumerate(skel.names)}
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    F = len(t)
    cycle = 2 * np.pi * t / period
    world = np.tile(np.eye(3), (F, J, 1, 1))  # world rotation of every joint, filled down the tree
    yaw = Rotation.from_euler("y", (PELVIS_YAW * np.sin(cycle))[:, None], degrees=True).as_matrix()
    world[:, idx["Hips"]] = yaw
    # the hips are highest at each mid-stance and low enough for a straight leg at its ends
    bob = HIP_BOB * np.cos(2 * (cycle - 2 * np.pi * STANCE / 2))
    hips = np.stack([np.zeros(F), skel.positions[idx["Hips"], 1] - HIP_DROP + bob, speed * t], 1)
    down = np.array([0.0, -1.0, 0.0])
    for side, s, phase in (("Left", 1, 0.0), ("Right", -1, 0.5)):
        up_leg, leg, foot = idx[f"{side}UpLeg"], idx[f"{side}Leg"], idx[f"{side}Foot"]
        thigh, shin = np.linalg.norm(offsets[leg]), np.linalg.norm(offsets[foot])
        hip = hips + np.einsum("fab,b->fa", yaw, offsets[up_leg])
        ankle = _feet(t, period, speed, phase, skel.positions[foot, 1]) + [offsets[up_leg, 0], 0, 0]
        reach = ankle - hip
        d = np.linalg.norm(reach, axis=1)
        d_clamped = np.minimum(d, 0.999 * (thigh + shin))
        u = reach / d[:, None]
        front = np.array([0.0, 0.0, 1.0]) - u[:, 2:3] * u  # the knee bends forward
        front /= np.linalg.norm(front, axis=1, keepdims=True)
        bend = np.arccos(np.clip((thigh ** 2 + d_clamped ** 2 - shin ** 2) / (2 * thigh * d_clamped), -1, 1))
        knee = hip + thigh * (np.cos(bend)[:, None] * u + np.sin(bend)[:, None] * front)
        world[:, up_leg] = smallest_rotation(np.einsum("fab,b->fa", yaw, down), (knee - hip) / thigh) @ yaw
        shin_dir = (hip + d_clamped[:, None] * u - knee) / shin
        world[:, leg] = smallest_rotation(np.einsum("fab,b->fa", world[:, up_leg], down), shin_dir) @ world[:, up_leg]
        world[:, foot] = yaw  # the foot stays level, turned with the pelvis
        world[:, idx[f"{side}ToeBase"]] = yaw
        # arms: hang down from the T-pose, swing against this side's leg, bend the elbow forward
        swing = -np.cos(cycle - 2 * np.pi * phase)  # +1: this arm forward, as the other leg is
        hang = Rotation.from_euler("z", -s * ARM_DOWN, degrees=True).as_matrix()
        fore = Rotation.from_euler("x", (-ARM_SWING * swing)[:, None], degrees=True).as_matrix()
        upper = fore @ hang
        flex_deg = ELBOW_BEND[0] + (ELBOW_BEND[1] - ELBOW_BEND[0]) * (1 + swing) / 2
        arm = np.einsum("fab,b->fa", upper, [s, 0.0, 0.0])
        lateral = np.cross(arm, [0.0, 0.0, 1.0])  # the forearm bends forward, towards +z
        lateral /= np.linalg.norm(lateral, axis=1, keepdims=True)
        flex = Rotation.from_rotvec(np.radians(flex_deg)[:, None] * lateral).as_matrix()
        chest = yaw.transpose(0, 2, 1)  # the chest turns back against the pelvis
        world[:, idx[f"{side}Shoulder"]] = chest
        world[:, idx[f"{side}Arm"]] = chest @ upper
        world[:, idx[f"{side}ForeArm"]] = chest @ flex @ upper
        world[:, idx[f"{side}Hand"]] = world[:, idx[f"{side}ForeArm"]]
    for name in ("Spine", "Spine1"):
        world[:, idx[name]] = yaw
    for name in ("Spine2", "Neck", "Head"):
        world[:, idx[name]] = np.tile(np.eye(3), (F, 1, 1))  # the chest and the head look ahead
    channels, columns = [], []
    for j in range(J):
        p = skel.parents[j]
        if skel.names[j] in _ENDS:
            channels.append([])
            continue
        local = world[:, j] if p < 0 else world[:, p].transpose(0, 2, 1) @ world[:, j]
        euler = Rotation.from_matrix(local).as_euler("ZXY", degrees=True)  # = Rz·Rx·Ry, BVH's order
        if p < 0:
            channels.append(["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"])
            columns.append(np.c_[hips, euler])
        else:
            channels.append(["Zrotation", "Xrotation", "Yrotation"])
            columns.append(euler)
    return BVHMotion(skel, offsets, channels, np.concatenate(columns, axis=1), 1.0 / fps)

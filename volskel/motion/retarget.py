"""Retargeting a motion onto a humanoid rig by its joints' profile names.

Both skeletons are read through :func:`volskel.skeleton.aliases.profile_joints`, so the source
may be named as Mixamo, CMU or most BVH files name joints, and the target may be a volskel rig
or an artist's. Every profile joint the two share is *mapped*, and each side's left/up/front
axes come from its own joints, so the two may lie in different frames and units.

A mapped joint takes the source joint's world rotation (in character axes). The limbs' long
bones (:data:`LIMB_BONES`: upper arm, forearm, thigh, shin) first get a fixed rotation that takes
the target's rest bone onto the source's (the T- vs A-pose difference, bone by bone), then, in
every frame, the smallest turn that makes the bone point exactly where the source's points: the
angle at an elbow or a knee is the source's. The joints below them (hand, foot, toes) inherit
that rest-pose rotation, and so do fingers both sides name (mapped like the hand). The torso,
neck and head take no such rotation: their short bones' directions say little (a predicted
hips-to-spine bone may lean, an end marker may point back), and both torsos stand upright in their
own axes by construction. Unmapped target joints (unnamed fingers, a tail, a generic joint inside a
limb) keep their rest pose relative to their parent.
The root moves as the source's hips do, scaled by the ratio of leg lengths, and then, while a
source foot is in stance, along the ground by as much as keeps the target's foot where it was
(proportions differ: a longer thigh would otherwise slide the foot). Retargeting needs
:data:`REQUIRED` on both sides.
"""

from __future__ import annotations

import numpy as np

from ..arrays import unit_vectors
from ..errors import InputError
from ..io.bvh import BVHMotion
from ..rig import Animation, Skeleton
from ..skeleton.aliases import profile_joints

REQUIRED = ("Hips", "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "RightUpperLeg", "RightLowerLeg", "RightFoot",
            "LeftUpperArm", "LeftLowerArm", "LeftHand", "RightUpperArm", "RightLowerArm", "RightHand")
_UP = ("Head", "Neck", "UpperChest", "Chest", "Spine")
#: bone (its joint → the next joint) whose direction the retargeted motion copies exactly
LIMB_BONES = {f"{s}{a}": f"{s}{b}" for s in ("Left", "Right")
              for a, b in (("UpperArm", "LowerArm"), ("LowerArm", "Hand"), ("UpperLeg", "LowerLeg"),
                           ("LowerLeg", "Foot"))}


def humanoid_joints(skel: Skeleton, what: str = "rig") -> dict[str, int]:
    """{profile joint: index} of a humanoid skeleton; InputError naming what is missing."""
    found = profile_joints(skel.names, skel.parents)
    missing = [r for r in REQUIRED if r not in found]
    if missing or not any(u in found for u in _UP):
        missing = missing or ["Head/Neck/Spine"]
        raise InputError(f"the {what} has no humanoid profile (missing {', '.join(missing[:4])}"
                         f"{' ...' if len(missing) > 4 else ''}): retargeting needs humanoid joint names")
    return found


#: A skeleton's up or left axis within this many degrees of a coordinate axis is that axis: a
#: character leaning forward at rest (its head ahead of its hips) still walks on level ground.
SNAP_DEGREES = 30.0


def _snapped(v: np.ndarray) -> np.ndarray:
    """Unit ``v``, or the coordinate axis (±x, ±y, ±z) within :data:`SNAP_DEGREES` of it."""
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) >= np.cos(np.radians(SNAP_DEGREES)):
        v = np.sign(v[k]) * np.eye(3)[k]
    return v


def character_axes(positions: np.ndarray, joints: dict[str, int]) -> np.ndarray:
    """(3,3) rows: a humanoid's left, up and front unit axes in the frame of (J,3) ``positions``,
    from its hips, head (or neck, chest, spine) and the left/right legs and arms; each of up and
    left is snapped to a coordinate axis near it (:data:`SNAP_DEGREES`)."""
    up = _snapped(positions[joints[next(u for u in _UP if u in joints)]] - positions[joints["Hips"]])
    left = (positions[joints["LeftUpperLeg"]] - positions[joints["RightUpperLeg"]]
            + positions[joints["LeftUpperArm"]] - positions[joints["RightUpperArm"]])
    left = _snapped(left - (left @ up) * up)
    front = np.cross(left, up)
    front /= np.linalg.norm(front)
    return np.stack([np.cross(up, front), up, front])


def leg_length(positions: np.ndarray, joints: dict[str, int]) -> float:
    """Mean over both legs of thigh plus shin length."""
    total = 0.0
    for side in ("Left", "Right"):
        hip, knee, ankle = (positions[joints[f"{side}{p}"]] for p in ("UpperLeg", "LowerLeg", "Foot"))
        total += np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    return total / 2


#: A source foot moving slower than this many leg lengths per second is in stance.
STANCE_SPEED = 0.1


def stance(feet: np.ndarray, frame_time: float, leg: float) -> np.ndarray:
    """(F,) bool per frame of (F,3) foot positions: the foot stays put (moves slower than
    :data:`STANCE_SPEED` leg lengths per second) from this frame to the next."""
    speed = np.linalg.norm(np.diff(feet, axis=0), axis=1) / frame_time
    return np.r_[speed < STANCE_SPEED * leg, False]


def smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(...,3,3) the smallest rotations taking directions (...,3) ``a`` to (...,3) ``b``
    (Rodrigues; opposite directions turn half a circle about any axis perpendicular to them)."""
    a, b = unit_vectors(a), unit_vectors(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip((a * b).sum(-1), -1.0, 1.0)
    spare = np.cross(a, np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0, 0], [0, 1.0, 0]))
    axis = np.where((s < 1e-9)[..., None] & (c < 0)[..., None], spare, axis)
    k = unit_vectors(axis)
    K = np.zeros(k.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    angle = np.arctan2(s, c)[..., None, None]
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def retarget(target: Skeleton, source: BVHMotion) -> Animation:
    """The source's motion on the target skeleton (see the module's docstring)."""
    t_joints = humanoid_joints(target, "rig")
    s_joints = humanoid_joints(source.skeleton, "motion")
    J, F = len(target), len(source.motion)
    if F == 0:
        raise InputError("the motion has no frames")
    shared = {role: (j, s_joints[role]) for role, j in t_joints.items() if role in s_joints}
    src_of = np.full(J, -1)
    for j, s in shared.values():
        src_of[j] = s
    M_t = character_axes(target.positions, t_joints)
    M_s = character_axes(source.skeleton.positions, s_joints)
    W, P = source.world_transforms()  # (F,Js,3,3), (F,Js,3) in the source's frame
    W = M_s @ W @ M_s.T  # both sides in character axes from here on
    P = P @ M_s.T
    rest_s = source.skeleton.positions @ M_s.T
    rest_t = target.positions @ M_t.T
    bone_to = {shared[a][0]: shared[b] for a, b in LIMB_BONES.items() if a in shared and b in shared}
    world = np.zeros((F, J, 3, 3))
    align = np.tile(np.eye(3), (J, 1, 1))  # target rest bone → source rest bone, per joint
    for j in target.depth_first():
        p = target.parents[j]
        align[j] = align[p] if p >= 0 else np.eye(3)
        if src_of[j] < 0:
            world[:, j] = world[:, p] if p >= 0 else np.eye(3)
            continue
        s = src_of[j]
        if j not in bone_to:
            world[:, j] = W[:, s] @ align[j]
            continue
        c, s_c = bone_to[j]
        u = rest_t[c] - rest_t[j]
        align[j] = smallest_rotation(u, rest_s[s_c] - rest_s[s])
        first = W[:, s] @ align[j]
        world[:, j] = smallest_rotation(first @ u, P[:, s_c] - P[:, s]) @ first
    parent_world = np.where((target.parents >= 0)[None, :, None, None], world[:, np.maximum(target.parents, 0)],
                            np.eye(3))
    local = np.swapaxes(parent_world, -1, -2) @ world
    local = M_t.T @ local @ M_t  # back to the target's own frame
    hips_s = s_joints["Hips"]
    leg_t, leg_s = leg_length(rest_t, t_joints), leg_length(rest_s, s_joints)
    moved = leg_t / leg_s * (P[:, hips_s] - rest_s[hips_s]) @ M_t
    clip = Animation(local, moved, float(source.frame_time), name="retargeted")
    planted = np.stack([stance(P[:, s_joints[f"{side}Foot"]], clip.frame_time, leg_s) for side in ("Left", "Right")])
    return plant_feet(target, clip, [t_joints["LeftFoot"], t_joints["RightFoot"]], planted, M_t[1])


def plant_feet(target: Skeleton, clip: Animation, feet: list[int], planted: np.ndarray, up: np.ndarray) -> Animation:
    """``clip`` with its root moved along the ground (perpendicular to ``up``) so that the target's
    ``feet`` joints stay put from a frame to the next wherever (K,F) ``planted`` says the source's
    do (both feet planted: their mean drift)."""
    from ..skin.pose import forward_kinematics, posed_joints

    at = posed_joints(target, forward_kinematics(target, clip.local_rotations, clip.root_translation))[:, feet]
    step = np.diff(at, axis=0)  # (F-1,K,3)
    step -= np.einsum("fk,c->fkc", step @ up, up)
    hold = planted[:, :-1].T  # (F-1,K)
    count = hold.sum(axis=1, keepdims=True)
    shift = -(step * hold[..., None]).sum(axis=1) / np.maximum(count, 1)
    root = clip.root_translation + np.r_[np.zeros((1, 3)), np.cumsum(shift, axis=0)]
    return Animation(clip.local_rotations, root, clip.frame_time, clip.name)

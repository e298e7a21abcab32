"""Joint names that say the truth: body-part labels from the tree and its geometry, humanoid
bone names when the rig is a humanoid, neutral names where the shape does not tell.

The tree is split into a *core* (the joints on the symmetry plane that the root reaches through
joints on the plane) and *limbs* (each subtree that leaves the plane from a core joint; one that comes back to the
plane, a body hung from a leg, is left unnamed). With
canonical positions (+y up, +z front, +x the character's left):

- a **leg** is a limb that ends on the ground (its lowest joint within ``GROUND`` of the rig's
  lowest joint) and carries the body (it drops at least ``LEG_DROP`` from where it hangs);
- an **arm** hangs from the upper torso of a body standing on legs: it attaches higher than every
  leg by ``ARM_RISE`` or more, reaches ``ARM_REACH`` or further (a shorter stub is not an arm),
  does not end on the ground and does not point up; of several pairs at one joint, one
  reaching more than ``WING_REACH`` times as far as another (a wing) is not an arm;
- the **head** is the core's leaf that lies furthest up and forward from the joints' centroid (by
  ``HEAD_REACH`` at least); the core path to it past the last limb is the neck and head;
- a **tail** is a core leaf chain of ``TAIL_JOINTS`` or more that leaves the torso where the
  hind legs hang and ends behind the whole torso (a shorter one may be an insect's abdomen),
  unless it ends on the ground like a leg (an octopus's arm on the plane);
- the **torso** is the core path from the root to every limb, the head and the tails.

A humanoid the plane leaves unnamed is tried again with a looser plane, with an upside-down neck
put right (:func:`upright_head`), and from its extremities alone (:func:`landmark_readings`).

Everything else (a jaw, wings, fins, antennae, a trunk, a second head) gets a neutral name
(``chain_3_2``, ``l_chain_1_4``). Lengths are fractions of the rig's largest extent.

Generic names are lowercase words and unpadded numbers joined by single underscores: Godot 3's
glTF importer rewrites every bone name into that form (``l_arm_02`` → ``l_arm_2``, ``chain1``
→ ``chain_1``, ``LeftHand`` → ``left_hand``), so these come through unchanged. The humanoid
profile's names are CamelCase by definition; Godot 4, Unity, Blender and three.js keep them.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..arrays import unit_vectors
from ..rig import main_children

GROUND = 0.12
LEG_DROP = 0.08
ARM_RISE = 0.1
ARM_UP = 0.7
ARM_REACH = 0.1
WING_REACH = 1.25
HEAD_REACH = 0.1
TAIL_BEHIND = 0.03
TAIL_JOINTS = 3

LABELS = ("torso", "head", "arm", "leg", "tail")

#: The humanoid profile: Godot 4's SkeletonProfileHumanoid, whose names are Unity's
#: HumanBodyBones (Mixamo's retargeters map them too). The ones volskel can place:
HUMANOID_BONES = ("Hips", "Spine", "Chest", "UpperChest", "Neck", "Head",
                  "LeftShoulder", "LeftUpperArm", "LeftLowerArm", "LeftHand",
                  "RightShoulder", "RightUpperArm", "RightLowerArm", "RightHand",
                  "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToes",
                  "RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToes")
#: The profile's tip markers past the head, the hands and the toes: no weight, by convention.
HUMANOID_ENDS = ("Head_end", "LeftHand_end", "RightHand_end", "LeftToes_end", "RightToes_end")
#: The profile's fingers, thumb first, and their three joints from the hand out (Godot 4's
#: SkeletonProfileHumanoid, VRM 1.0: the thumb's first joint is its metacarpal); a fourth joint
#: at the end of a finger is its tip marker, ``LeftIndex_end``.
FINGERS = ("Thumb", "Index", "Middle", "Ring", "Little")
PHALANGES = {"Thumb": ("Metacarpal", "Proximal", "Distal")} | {
    f: ("Proximal", "Intermediate", "Distal") for f in FINGERS[1:]}
HUMANOID_FINGERS = tuple(f"{side}{f}{p}" for side in ("Left", "Right") for f in FINGERS for p in PHALANGES[f]) + tuple(
    f"{side}{f}_end" for side in ("Left", "Right") for f in FINGERS)


@dataclass
class BodyParts:
    """What :func:`label_joints` found.

    label: (J,) per joint one of :data:`LABELS`, or "" where unsure.
    side: (J,) "l", "r" or "" (on the plane).
    limb: (J,) index into ``limbs`` of the limb holding each joint, -1 for the core.
    limbs: per limb (its first joint, the core joint it hangs from, its joints).
    head: the head's leaf joint, -1 when there is none.
    tails: the tails' first joints.
    """

    label: list[str]
    side: list[str]
    limb: np.ndarray
    limbs: list[tuple[int, int, list[int]]]
    head: int
    tails: list[int]


def _children(parents: np.ndarray) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in range(len(parents))]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def _subtree(kids: list[list[int]], j: int) -> list[int]:
    out, stack = [], [j]
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(kids[k])
    return out


def _path(parents: np.ndarray, a: int, b: int) -> list[int]:
    """Joints from a to b along the tree (both included)."""
    up_a, k = [a], a
    while parents[k] >= 0:
        k = parents[k]
        up_a.append(k)
    up_b, k = [b], b
    where = {j: i for i, j in enumerate(up_a)}
    while k not in where:
        k = parents[k]
        up_b.append(k)
    return up_a[: where[k]] + up_b[::-1]


def label_joints(positions: np.ndarray, parents: np.ndarray, side: np.ndarray, mirror: np.ndarray | None = None,
                 side_tolerance: float = 0.0) -> BodyParts:
    """Body-part labels of a rig: (J,3) canonical positions, (J,) parents, (J,) signed distance
    to the symmetry plane (+ = the character's left), (J,) mirror index (a joint is on the
    plane where it is its own mirror) or None (on the plane within ``side_tolerance``)."""
    pos = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    side = np.asarray(side, dtype=np.float64)
    J = len(pos)
    root = int(np.flatnonzero(parents < 0)[0])
    kids = _children(parents)
    central = (np.asarray(mirror) == np.arange(J)) if mirror is not None else np.abs(side) <= side_tolerance
    central[root] = True
    extent = max(float(np.ptp(pos, axis=0).max()), 1e-12)
    ground = pos[:, 1].min()
    limb = np.full(J, -1, np.int64)
    limbs: list[tuple[int, int, list[int]]] = []
    core, stack = [], [root]
    while stack:
        j = stack.pop()
        core.append(j)
        for c in kids[j]:
            if central[c]:
                stack.append(c)
            else:
                members = _subtree(kids, c)
                limb[members] = len(limbs)
                limbs.append((c, j, members))
    sides = [""] * J
    label = [""] * J
    kind = []
    for first, attach, members in limbs:
        s = "l" if side[members].mean() > 0 else "r"
        for j in members:
            sides[j] = s
        low = pos[members, 1].min()
        on_ground = low - ground <= GROUND * extent
        drop = pos[attach, 1] - low
        # a side joint carrying joints on the plane (a body hung from a leg) is no limb we can name
        whole = not central[members].any()
        kind.append("leg" if whole and on_ground and drop >= LEG_DROP * extent else "")
    legs = [k for k, t in enumerate(kind) if t == "leg"]
    if len(legs) >= 2:
        hip_top = max(pos[limbs[k][1], 1] for k in legs)
        candidates = []
        for k, (first, attach, members) in enumerate(limbs):
            if kind[k] or central[members].any() or pos[attach, 1] < hip_top + ARM_RISE * extent:
                continue
            tip = members[int(np.argmax(np.linalg.norm(pos[members] - pos[attach], axis=1)))]
            reach = pos[tip] - pos[attach]
            if reach[1] > ARM_UP * np.linalg.norm(reach) or np.linalg.norm(reach) < ARM_REACH * extent:
                continue
            candidates.append((k, float(np.linalg.norm(reach))))
        by_attach: dict[int, list[tuple[int, float]]] = {}
        for k, r in candidates:
            by_attach.setdefault(limbs[k][1], []).append((k, r))
        for group in by_attach.values():
            shortest = min(r for _, r in group)
            for k, r in group:
                if r <= WING_REACH * shortest:
                    kind[k] = "arm"
    for k, (_, _, members) in enumerate(limbs):
        for j in members:
            label[j] = kind[k]

    core_set = set(core)
    attached = {a for _, a, _ in limbs}
    core_leaves = [j for j in core if j != root and not any(c in core_set for c in kids[j])]
    rel = pos - pos.mean(axis=0)
    head = -1
    carrying = {limbs[k][1] for k, t in enumerate(kind) if t}
    scored = [(rel[j, 1] + rel[j, 2], j) for j in core_leaves if j not in carrying]
    if scored and max(scored)[0] >= HEAD_REACH * extent:
        head = max(scored)[1]

    def leaf_chain(leaf: int) -> list[int]:
        """The leaf's unbranched run of core joints up to (not including) the joint it leaves."""
        chain = [leaf]
        while True:
            p = parents[chain[-1]]
            if p == root or p < 0 or p in attached or len(kids[p]) != 1:
                return chain[::-1]
            chain.append(p)

    tails: list[int] = []
    if legs:
        rear = min(pos[limbs[k][1], 2] for k in legs)
        torso_back = min(pos[a, 2] for a in attached | {root})
        for leaf in core_leaves:
            chain = leaf_chain(leaf)
            base = parents[chain[0]]
            leg_like = pos[chain, 1].min() - ground <= GROUND * extent and pos[base, 1] - pos[chain, 1].min() >= LEG_DROP * extent
            if (leaf != head and len(chain) >= TAIL_JOINTS and not leg_like
                    and pos[leaf, 2] < torso_back - TAIL_BEHIND * extent and pos[base, 2] <= rear + TAIL_BEHIND * extent):
                tails.append(chain[0])
                for j in chain:
                    label[j] = "tail"
    torso_ends = sorted(attached) + [parents[t] for t in tails] + ([head] if head >= 0 else [])
    if not legs and head >= 0:  # a body without legs (fish, snake): its far end is torso too
        far = max(core_leaves, key=lambda j: np.linalg.norm(pos[j] - pos[head]))
        torso_ends.append(far)
    for a in torso_ends:
        for j in _path(parents, root, a):
            if label[j] == "":
                label[j] = "torso"
    label[root] = "torso"
    if head >= 0:
        path = _path(parents, root, head)
        last = max(i for i, j in enumerate(path) if j in attached or j == root)
        for j in path[last + 1:] or [head]:
            label[j] = "head"
    return BodyParts(label, sides, limb, limbs, head, tails)


def reroot(parents: np.ndarray, root: int) -> np.ndarray:
    """(J,) parents of the same tree hanging from ``root``: the bones on the path from the old
    root to it are reversed."""
    parents = np.asarray(parents, dtype=np.int64).copy()
    old = int(np.flatnonzero(parents < 0)[0])
    path = _path(parents, old, root)
    for a, b in zip(path[:-1], path[1:]):
        parents[a] = b
    parents[root] = -1
    return parents


def _main_chain(main: np.ndarray, first: int) -> list[int]:
    """From ``first`` down to a leaf along each joint's main child (:func:`volskel.rig.main_children`:
    the child that best continues the bone), the path the limb's bones point along."""
    chain = [first]
    while main[chain[-1]] >= 0:
        chain.append(int(main[chain[-1]]))
    return chain


#: Where the shoulder joint, the elbow and the wrist lie along an arm, as fractions of the arc
#: length from the chest joint on the midline it hangs from to the hand's end: between a human's
#: (0.19, 0.52, 0.80) and the synthetic humanoids' (0.3, 0.6, 0.88). Measured from the midline,
#: so an arm whose tree starts at the clavicle and one that starts at the shoulder read alike.
ARM_JOINTS_AT = (0.24, 0.56, 0.84)
#: A fork of the arm is the elbow with a spur, not the hand, when it is nearer the chest than this
#: share of the hips' height (a human's elbow about half of it, the wrist three quarters) and more than
#: ``HAND_REACH`` of the arm up to it follows (a hand's fingers: a quarter).
SPUR_BEFORE = 0.6
HAND_REACH = 0.6
#: Where an inserted clavicle sits between the chest joint and the upper arm.
CLAVICLE_AT = 0.35
#: Where inserted toes (the ball of the foot) sit between the ankle and the toe tip.
TOES_AT = 0.6
#: A leg's hip joint is the last one before its first segment that drops more than HIP_DROP of
#: the leg's height, is longer than HIP_LONG of its arc length to the ankle or, longer than
#: HIP_STUB of it, runs less than HIP_SIDEWAYS of its length sideways (a joint before it is a
#: pelvis offset); its knee the joint nearest ``KNEE_AT`` of the arc length from hip to ankle (a
#: thigh about as long as the shin).
HIP_DROP = 0.15
HIP_LONG = 0.25
HIP_SIDEWAYS = 0.5
HIP_STUB = 0.08
#: A leg's ankle is its first joint within this share of the leg's height above its lowest point.
ANKLE_HEIGHT = 0.15
KNEE_AT = 0.5
#: Where the hips sit between the ground and the top of the head when the thighs are not in the
#: tree (a dress): a human's hip joints at about half the height.
HIP_HEIGHT = 0.53
#: Legs hanging from a midline joint lower than this share of that height hang from the knees.
MERGED_BELOW = 0.75
#: A leg of one bone (its first joint the ankle) that hangs from a joint this share of the way
#: down from its hip to its ankle or lower hangs from the knee (the fork of a striding dress's
#: legs, where its shin starts); from a higher one (its hip), its knee goes half way down.
FORK_BELOW = 0.25
#: A leg whose hip joint lies lower than this share of the other leg's hip above the ground
#: starts at its knee: its hip is inserted above it.
LOW_HIP = 0.8
#: A leg whose knee is higher than this share of its hip's height above the ground has no thigh
#: in the tree (a human's knee is at about half of it).
HIGH_KNEE = 0.75
#: A joint off the torso that is no limb (a leaf, or a joint and its tip) lying above a leg's knee
#: within ``SPUR_NEAR`` of the rig's height from the hips' height (:data:`HIP_HEIGHT`) is the
#: leg's hip joint when the leg's own hip is ``SPUR_GAIN`` further from there: the network finds
#: the hip joints of a dress or a robe, and the tree hangs the legs from the skirt's top or its
#: knees instead (0 A.D.'s robes).
SPUR_NEAR = 0.12
SPUR_GAIN = 0.05
#: When the symmetry plane leaves the humanoid unnamed (a character not mirror-symmetric, in a
#: pose), joints this close to the plane, as a share of the rig's size, count as on it.
LOOSE_PLANE = 0.03
#: A foot found from the extremities may be lifted (a stride): its tip within this share of the
#: rig's size above the lowest joint, or, where no such leaf lies on one side, the second (a knee
#: raised to the hips; a hand hanging beside it is the lower leaf on its side, which is the first).
FOOT_LIFT = (0.25, 0.35)
#: Leaves tried as the head, highest first (hands raised above it come first).
HEAD_TRIES = 3
#: Readings of a humanoid from its extremities tried in all (heads times pairs of hands) before
#: the rig keeps its generic names.
LANDMARK_READINGS = 12
#: Two hands found from the extremities whose arms run through one joint off the spine are one
#: arm hung from its twin only when the stem they share is shorter than this share of the
#: shorter one's reach (a clavicle); a longer one is one arm's own (a hand and its thumb).
TWIN_STEM = 0.5


def _arm_joints(pos: np.ndarray, chain: list[int], kids: list[list[int]], attach: int, hip_height: float = np.inf
                ) -> tuple[int, int, int] | None:
    """Indices in ``chain`` of the upper arm, forearm and hand joints: the increasing triple
    nearest :data:`ARM_JOINTS_AT` by arc length from the chest joint ``attach``, the hand being
    the first joint past the elbow where the chain branches (fingers) if there is one: not a fork
    nearer the chest than :data:`SPUR_BEFORE` of ``hip_height`` (the hips' height above the
    ground, a ruler for the arm) with more than :data:`HAND_REACH` of the arm up to it below it,
    which is the elbow with a spur (a sleeve's joint, a pouch). None for a chain of fewer than 3
    joints."""
    if len(chain) < 3:
        return None
    path = pos[[attach] + chain]
    arc = np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))
    triples = np.array(list(itertools.combinations(range(len(chain)), 3)))
    # the chain past a hand can be as long (a held sword): only a fork at the elbow's distance is a spur
    branching = [i for i in range(2, len(chain)) if len(kids[chain[i]]) > 1
                 and not (arc[i] < SPUR_BEFORE * hip_height and arc[-1] - arc[i] > HAND_REACH * arc[i])]
    if branching:
        triples = triples[triples[:, 2] == branching[0]]
        t = arc / max(arc[branching[0]] / ARM_JOINTS_AT[2], 1e-300)
    else:
        t = arc / max(arc[-1], 1e-300)
    cost = np.abs(t[triples] - np.asarray(ARM_JOINTS_AT)).sum(axis=1)
    return tuple(int(x) for x in triples[int(np.argmin(cost))])


def _near_ground(y: np.ndarray, top: float) -> np.ndarray:
    """Indices of the heights ``y`` (a leg's joints, hip first) within :data:`ANKLE_HEIGHT` of the
    leg's height (from ``top``, the hip's height) above their lowest: the first is the ankle."""
    return np.flatnonzero(y - y.min() <= ANKLE_HEIGHT * (top - y.min()))


def _hip_above(pos: np.ndarray, joint: int, hips: int) -> np.ndarray:
    """(3,) where a hip joint missing from the tree goes above a leg's ``joint``: at the hips'
    height and depth, to the side where the leg is."""
    return np.array([pos[joint, 0], pos[hips, 1], pos[hips, 2]])


def _leg_joints(pos: np.ndarray, chain: list[int]) -> tuple[int, int, int] | None:
    """Indices in ``chain`` of the hip, knee and ankle joints: the ankle is the first joint where
    the leg reaches the ground, the hip and knee as :data:`HIP_DROP`, :data:`HIP_LONG`,
    :data:`HIP_SIDEWAYS`, :data:`HIP_STUB` and :data:`KNEE_AT` say.
    None when the chain reaches the ground before its third joint."""
    y = pos[chain, 1]
    low = _near_ground(y, y[0])
    if not len(low) or low[0] < 2:
        return None
    foot = int(low[0])
    step = np.diff(pos[chain[:foot + 1]], axis=0)
    length = np.linalg.norm(step, axis=1)
    # a thigh drops, or runs long where it is raised (a knee lifted, a seated body), or leaves the
    # hips forward (a crouch, its thigh in several joints); a pelvis offset before the hip runs
    # sideways, or is a stub
    steep = np.flatnonzero(((y[:foot - 1] - y[1:foot] > HIP_DROP * (y[0] - y[foot]))
                            | (length[:foot - 1] > HIP_LONG * length.sum())
                            | ((np.abs(step[:foot - 1, 0]) < HIP_SIDEWAYS * length[:foot - 1])
                               & (length[:foot - 1] > HIP_STUB * length.sum()))))
    hip = int(steep[0]) if len(steep) else 0
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pos[chain[hip:foot + 1]], axis=0), axis=1))]
    inner = np.arange(1, foot - hip)
    knee = hip + int(inner[np.argmin(np.abs(arc[inner] / max(arc[-1], 1e-300) - KNEE_AT))])
    return hip, knee, foot


@dataclass
class Inserted:
    """A joint the humanoid profile needs and the tree lacks: ``name`` at ``position`` (3,),
    between ``parent`` and ``child`` (indices of existing joints; a parent J + k is the k-th
    inserted joint, for two in a row: a hip and a knee above a leg that has neither)."""

    name: str
    position: np.ndarray
    parent: int
    child: int


def _far_path(parents: np.ndarray, kids: list[list[int]], pos: np.ndarray, first: int, key) -> list[int]:
    """From ``first`` to the leaf of its subtree with the largest ``key(position)``: a limb's
    bones along the way to its foot or hand, past any spur the main chain would take."""
    leaves = [j for j in _subtree(kids, first) if not kids[j]]
    return _path(parents, first, max(leaves, key=lambda j: (key(pos[j]), -j)))


def humanoid_bones(parts: BodyParts, positions: np.ndarray, parents: np.ndarray
                   ) -> tuple[dict[int, str], list[Inserted], np.ndarray] | None:
    """({joint: humanoid bone name}, the joints to insert, (J,) parents re-rooted at the hips)
    when the rig is a humanoid (two legs hanging from one joint, two arms from one joint above it
    on the way to the head), else None. The joints are the anatomical ones: LowerArm at the
    elbow, Hand at the wrist, LowerLeg at the knee, Foot at the ankle, Toes at the ball of the
    foot; a leaf past the hand, the toes or the head is its end marker (``LeftHand_end``,
    ``LeftToes_end``, ``Head_end``). A clavicle (``LeftShoulder``) missing between the chest and
    the upper arm, and toes missing between the ankle and the toe tip, are to be inserted; so are
    the hips' joints of legs that hang, as in a dress or a robe, from a joint at the knees on
    the midline (the hips are then the torso joint at :data:`HIP_HEIGHT`)."""
    pos = np.asarray(positions, dtype=np.float64)
    kinds = [parts.label[first] for first, _, _ in parts.limbs]
    legs = [k for k, t in enumerate(kinds) if t == "leg"]
    arms = [k for k, t in enumerate(kinds) if t == "arm"]
    if parts.head < 0 or len(legs) != 2 or len(arms) != 2:
        return None
    if {parts.side[parts.limbs[k][0]] for k in legs} != {"l", "r"} or {parts.side[parts.limbs[k][0]] for k in arms} != {"l", "r"}:
        return None
    hips = {parts.limbs[k][1] for k in legs}
    chest = {parts.limbs[k][1] for k in arms}
    if len(hips) != 1 or len(chest) != 1:
        return None
    hips, chest = hips.pop(), chest.pop()
    axis = _path(parents, hips, parts.head)
    if chest == hips or chest not in axis:
        return None
    kids = _children(parents)
    ground = pos[:, 1].min()
    leg_paths = {k: _far_path(parents, kids, pos, parts.limbs[k][0], lambda p: -p[1]) for k in legs}
    target = ground + HIP_HEIGHT * (pos[axis, 1].max() - ground)
    # one joint above the ankle (a knee, no hip) on a leg hung low, or a knee as high as the hip
    # (0 A.D.'s robes: hip and knee both at the robe's knees): the thighs are not in the tree
    kneeless = all((pos[leg_paths[k], 1] - ground > ANKLE_HEIGHT * (target - ground)).sum() <= 1 for k in legs)
    found = {k: _leg_joints(pos, leg_paths[k]) for k in legs}
    whole = [at for at in found.values() if at is not None]
    for k in legs:
        # a knee and an ankle alone beside a whole leg (the spine hangs from that leg's hip joint,
        # and the tree hangs this knee from the hips): the knee stands for the hip here, and
        # LOW_HIP below inserts the hip above it; not the legs of a dress, which both lack it
        chain, at = leg_paths[k], found[k]
        if at is None and len(whole) == 1 and len(chain) >= 2:
            other = leg_paths[next(j for j in legs if j != k)]
            low = _near_ground(pos[chain, 1], pos[chain[0], 1])
            knee_low = pos[chain[0], 1] - ground < LOW_HIP * (pos[other[whole[0][0]], 1] - ground)
            if len(low) and low[0] >= 1 and knee_low:
                found[k] = (0, 0, int(low[0]))
    thighless = all(at is not None and pos[leg_paths[k][at[1]], 1] - ground > HIGH_KNEE * (pos[leg_paths[k][at[0]], 1] - ground)
                    for k, at in found.items())
    merged = (((kneeless or thighless) and pos[hips, 1] - ground < MERGED_BELOW * (target - ground))
              or any(at is None for at in found.values()))
    if merged:  # the legs leave the midline at the knees: the thighs run inside one shape
        torso = axis[1: axis.index(chest)]
        if not torso:
            return None
        top = torso[int(np.argmin(np.abs(pos[torso, 1] - target)))]
        if pos[top, 1] <= pos[hips, 1]:
            return None
        hips = top
    # each leg's hip joint's height above the ground, as its chain gives it
    hip_heights = {k: pos[leg_paths[k][at[0]], 1] - ground for k, at in found.items() if at is not None}
    parents = reroot(parents, hips)
    kids = _children(parents)
    axis = _path(parents, hips, parts.head)
    bones = {hips: "Hips"}
    inserted: list[Inserted] = []
    spine = axis[1: axis.index(chest) + 1]
    if len(spine) >= 1:
        bones[spine[0]] = "Spine"
    if len(spine) >= 2:
        bones[spine[-1]] = "Chest" if len(spine) == 2 else "UpperChest"
    if len(spine) >= 3:
        bones[spine[-2]] = "Chest"
    neck = axis[axis.index(chest) + 1:]
    if len(neck) >= 3:
        bones[neck[0]] = "Neck"
    if len(neck) >= 2:
        bones[neck[-2]], bones[neck[-1]] = "Head", "Head_end"
    else:
        bones[neck[-1]] = "Head"
    for k in arms + legs:
        first, attach, _ = parts.limbs[k]
        side = "Left" if parts.side[first] == "l" else "Right"
        if k in arms:
            chain = _far_path(parents, kids, pos, first, lambda p, a=pos[attach]: np.linalg.norm(p - a))
            at = _arm_joints(pos, chain, kids, attach, pos[hips, 1] - ground)
            if at is None:
                return None
            named = dict(zip(at, ("UpperArm", "LowerArm", "Hand")))
            if at[0] >= 1:
                named[at[0] - 1] = "Shoulder"
            else:
                up = chain[at[0]]
                inserted.append(Inserted(side + "Shoulder", pos[attach] + CLAVICLE_AT * (pos[up] - pos[attach]),
                                         attach, up))
            end = at[2]
        else:
            chain = leg_paths[k]
            if merged:  # a hip joint above the leg, at the hips' height; the knee by arc length below it
                hip_at = _hip_above(pos, first, hips)
                inserted.append(Inserted(side + "UpperLeg", hip_at, hips, first))
                low = _near_ground(pos[chain, 1], hip_at[1])
                if not len(low):
                    return None
                foot = int(low[0])
                if foot == 0:  # the leg's first joint is its ankle: the knee is where its shin starts, at
                    # the fork of the legs (a stride in a dress: one knee in the map, a shin to each
                    # foot), or half way down where the leg hangs from the hips (:data:`FORK_BELOW`)
                    fork = pos[attach, 1] < hip_at[1] - FORK_BELOW * (hip_at[1] - pos[first, 1])
                    knee_at = pos[attach] if fork else hip_at + KNEE_AT * (pos[first] - hip_at)
                    inserted.append(Inserted(side + "LowerLeg", knee_at.copy(), len(pos) + len(inserted) - 1, first))
                    named = {foot: "Foot"}
                else:
                    arc = np.cumsum(np.linalg.norm(np.diff(np.vstack([hip_at, pos[chain[:foot + 1]]]), axis=0),
                                                   axis=1))
                    knee = int(np.argmin(np.abs(arc[:foot] / max(arc[-1], 1e-300) - KNEE_AT)))
                    named = {knee: "LowerLeg", foot: "Foot"}
            else:
                at = found[k]  # the same chain and positions: re-rooting moves no joint
                named = dict(zip(at, ("UpperLeg", "LowerLeg", "Foot")))
                foot = at[2]
                if hip_heights[k] < LOW_HIP * max(hip_heights.values()):
                    # the leg's first joint is its knee (a posed body whose hips joint sits on one
                    # hip, that leg hung from it): its hip joint goes above the knee, at the hips'
                    # height, and the shin's joints below keep generic names
                    first_joint = chain[at[0]]
                    hip_at = _hip_above(pos, first_joint, hips)
                    inserted.append(Inserted(side + "UpperLeg", hip_at, parents[first_joint], first_joint))
                    # the ankle by the whole leg's height, from the hip
                    foot = max(int(_near_ground(pos[chain, 1], hip_at[1])[0]), at[0] + 1)
                    named = {at[0]: "LowerLeg", foot: "Foot"}
            if foot + 2 < len(chain):
                named[foot + 1] = "Toes"
                end = foot + 1
            elif foot + 1 < len(chain):  # the foot's one child is the toe tip: toes go between
                tip = chain[foot + 1]
                inserted.append(Inserted(side + "Toes", pos[chain[foot]] + TOES_AT * (pos[tip] - pos[chain[foot]]),
                                         chain[foot], tip))
                named[foot + 1] = "Toes_end"
                end = None
            else:
                end = None
        if end is not None and end + 2 == len(chain) and len(kids[chain[end]]) == 1 and not kids[chain[-1]]:
            named[end + 1] = named[end] + "_end"  # the hand's or the toes' one child, a tip: its marker
        for i, name in named.items():
            if i < len(chain):
                bones[chain[i]] = side + name
    return bones, inserted, parents


def upright_head(parts: BodyParts, positions: np.ndarray, parents: np.ndarray) -> np.ndarray | None:
    """(J,) parents with an upside-down neck put right, or None where there is none: when the
    tree reaches the joint both arms hang from only through a joint above it (the top of the
    head: the tree runs hips, head, neck, chest), that stretch is reversed so that the chest
    carries the neck and the head ends it."""
    arms = {a for f, a, _ in parts.limbs if parts.label[f] == "arm"}
    if parts.head >= 0 or len(arms) != 1:
        return None
    chest = arms.pop()
    root = int(np.flatnonzero(parents < 0)[0])
    path = _path(parents, root, chest)
    top = path[1 + int(np.argmax(np.asarray(positions)[path[1:], 1]))] if len(path) > 1 else chest
    if top == chest:
        return None
    stretch = path[path.index(top):]
    parents = parents.copy()
    parents[chest] = parents[top]
    for a, b in zip(stretch[:-1], stretch[1:]):
        parents[a] = b
    return parents


def insert_joints(positions: np.ndarray, parents: np.ndarray, inserted: list[Inserted]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(J+K,3) positions and (J+K,) parents with ``inserted`` joints appended, each between its
    parent and child."""
    pos = np.concatenate([positions, [i.position for i in inserted]]) if inserted else np.asarray(positions)
    par = np.concatenate([parents, [i.parent for i in inserted]]) if inserted else np.asarray(parents)
    for k, i in enumerate(inserted):
        par[i.child] = len(positions) + k
    return pos, par.astype(np.int64)


def _letters(n: int, i: int) -> str:
    return "" if n == 1 else f"_{chr(ord('a') + i)}" if n <= 26 else f"_{i + 1}"


def _lca(parents: np.ndarray, a: int, b: int) -> int:
    """The lowest common ancestor of joints a and b of a tree."""
    up = set()
    while a >= 0:
        up.add(a)
        a = parents[a]
    while b >= 0 and b not in up:
        b = parents[b]
    return b


def landmark_parts(positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, BodyParts] | None:
    """The first of :func:`landmark_readings`, or None."""
    return next(landmark_readings(positions, parents), None)


def landmark_readings(positions: np.ndarray, parents: np.ndarray) -> Iterator[tuple[np.ndarray, BodyParts]]:
    """Humanoids found from their extremities alone, for a rig the symmetry plane cannot label (a
    character in a pose, whose tree hangs one leg from the other), each (J,) parents made humanoid
    and its :class:`BodyParts`, the likeliest first. The feet are the lowest leaf on either side
    of the joints' median x, the head the highest leaf (or the next highest, :data:`HEAD_TRIES`
    in all, for hands raised above it); the hips the first joint near the midline (the joints' median x, or
    midway between the feet, for a torso that leans) on the way to the head from where the spine
    leaves the legs (a two-joint pelvis may hang the spine from one hip; the tree is re-rooted
    there); the hands the leaves reaching furthest from the spine (hips to head) on either side,
    above the hips (either side of the joints' median, or where none lies on one side, of the
    spine joint each leaves, or of the arm's first joint off it: an arm across the body),
    pointing down or sideways, or up where no other is found, and not two tips of one arm. A leg
    or an arm that hangs from its twin is moved to the hips or to the spine joint the arms leave
    the spine from (the chest). The next pair of hands and the next head are further readings (a
    reading's hands may be a collar's stubs, the arms' real tips the next pair), up to
    :data:`LANDMARK_READINGS`."""
    pos = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    J = len(pos)
    extent = max(float(np.ptp(pos, axis=0).max()), 1e-12)
    mid = float(np.median(pos[:, 0]))
    kids = _children(parents)
    leaves = [j for j in range(J) if not kids[j] and parents[j] >= 0]
    ground = pos[:, 1].min()
    for lift in FOOT_LIFT:
        low = [j for j in leaves if pos[j, 1] - ground <= lift * extent]
        feet = [min((j for j in low if (pos[j, 0] - mid) * s > 0), key=lambda j: pos[j, 1], default=-1)
                for s in (1, -1)]
        if min(feet) >= 0:
            break
    others = [j for j in leaves if j not in feet]
    if min(feet) < 0 or not others:
        return
    # the head is the highest leaf, unless a hand is raised above it: the next highest are tried
    heads = sorted(others, key=lambda j: -pos[j, 1])[:HEAD_TRIES]
    readings = (r for head in heads for r in _landmarks_from(pos, parents.copy(), feet, others, head, mid, extent))
    yield from itertools.islice(readings, LANDMARK_READINGS)


def _landmarks_from(pos: np.ndarray, parents: np.ndarray, feet: list[int], others: list[int], head: int,
                    mid: float, extent: float) -> Iterator[tuple[np.ndarray, BodyParts]]:
    """:func:`landmark_readings` with its feet, the other leaves and a choice of head."""
    J = len(pos)
    # the hips lie between the feet, whichever way the torso leans
    between = 0.5 * (pos[feet[0], 0] + pos[feet[1], 0])
    up = _path(parents, _lca(parents, *feet), head)
    # where the spine leaves the legs: a pelvis of two joints may hang the spine from one hip
    on_up = set(up)
    leaves_legs = max(up.index(next(j for j in _path(parents, f, head) if j in on_up)) for f in feet)
    central = [j for j in up[leaves_legs:]
               if min(abs(pos[j, 0] - mid), abs(pos[j, 0] - between)) <= LOOSE_PLANE * extent]
    if not central:
        return
    hips = central[0]
    parents = reroot(parents, hips)

    def untwin(par, tips, base):
        """The first joints of the two limbs ending at ``tips`` off ``base``; where both run
        through one joint off it, the limb on the other side is moved onto ``base`` (in ``par``)."""
        shared = _lca(par, *tips)
        if shared != base:
            own = 0 if (pos[shared, 0] - mid) * (pos[tips[0], 0] - mid) > 0 else 1
            par[_path(par, shared, tips[1 - own])[1]] = base
        return [_path(par, base, t)[1] for t in tips]

    if hips in feet or _lca(parents, *feet) in feet:
        return
    leg_firsts = untwin(parents, feet, hips)
    spine = _path(parents, hips, head)
    on_spine = set(spine)
    kids = _children(parents)
    in_legs = set(_subtree(kids, leg_firsts[0])) | set(_subtree(kids, leg_firsts[1]))

    def attach(j, par=parents):
        while j not in on_spine:
            j = par[j]
        return j

    def hands_on(s: int, side_from: str, raised: bool = False) -> list[tuple[float, int]]:
        """(reach, leaf) of the leaves on side ``s`` (+1 left) reaching from the spine as an arm
        does, furthest first. Their side: where they lie from the joints' median ("median"), from
        the spine joint their arm leaves ("spine": a torso that leans or turns and has both hands
        on one side) or where the arm's first joint lies from it ("shoulder": an arm across the
        body); ``raised``: an arm may point up."""
        found = []
        for j in others:
            if j == head or j in in_legs:
                continue
            a = attach(j)
            d = pos[j] - pos[a]
            first = _path(parents, a, j)[1]
            across = {"median": pos[j, 0] - mid, "spine": d[0], "shoulder": pos[first, 0] - pos[a, 0]}[side_from]
            # the arm's first joint may stand for a spine joint low on the torso (an arm hung low)
            if (across * s <= 0 or max(pos[a, 1], pos[first, 1]) < pos[hips, 1] + ARM_RISE * extent
                    or (d[1] > ARM_UP * np.linalg.norm(d) and not raised)):
                continue
            if np.linalg.norm(d) > ARM_REACH * extent:
                found.append((float(np.linalg.norm(d)), j))
        return sorted(found, reverse=True)

    def arm_pairs(left: list[tuple[float, int]], right: list[tuple[float, int]]) -> Iterator[tuple[int, int]]:
        """Pairs of hands, reaching furthest together first, whose arms share no more than a
        twin's stem: two tips of one arm that crosses the body (hand and thumb) are not two arms."""
        pairs = sorted(((rl + rr, l, r) for rl, l in left for rr, r in right if l != r), reverse=True)
        for _, l, r in pairs:
            shared = _lca(parents, l, r)
            base = attach(shared)
            stem = _path(parents, base, shared)
            if shared == base or (np.linalg.norm(np.diff(pos[stem], axis=0), axis=1).sum()
                                  <= TWIN_STEM * min(np.linalg.norm(pos[t] - pos[base]) for t in (l, r))):
                yield l, r

    def read(hands: list[int]) -> tuple[np.ndarray, BodyParts] | None:
        """The reading with these hands: the arms hung from the chest (None where they meet above
        the neck)."""
        par = parents.copy()
        chest = attach(_lca(par, *hands))
        if chest == head:
            return None
        arm_firsts = untwin(par, hands, chest)
        for i, first in enumerate(arm_firsts):
            if first not in on_spine:
                continue
            leaves_at = attach(hands[i], par)
            if leaves_at != first:
                # the arm leaves the spine above its twin: it hangs from the chest with it
                arm_firsts[i] = _path(par, leaves_at, hands[i])[1]
                par[arm_firsts[i]] = chest
            else:  # the neck hangs from a shoulder: it goes to the chest
                par[spine[spine.index(first) + 1]] = chest
        axis = _path(par, hips, head)
        kids = _children(par)
        label, side = [""] * J, [""] * J
        limb = np.full(J, -1, np.int64)
        limbs = []
        for first, kind, s in ((leg_firsts[0], "leg", "l"), (leg_firsts[1], "leg", "r"),
                               (arm_firsts[0], "arm", "l"), (arm_firsts[1], "arm", "r")):
            members = _subtree(kids, first)
            limb[members] = len(limbs)
            limbs.append((first, int(par[first]), members))
            for j in members:
                label[j], side[j] = kind, s
        for i, j in enumerate(axis):
            label[j] = "head" if i > axis.index(chest) else "torso"
        return par, BodyParts(label, side, limb, limbs, head, [])

    # the hands as the arms hang, then as they cross the body, then raised: each way's pairs in turn
    tried = set()
    for raised in (False, True):
        for side_from in ("median", "spine", "shoulder"):
            for hands in arm_pairs(hands_on(1, side_from, raised), hands_on(-1, side_from, raised)):
                reading = None if hands in tried else read(list(hands))
                tried.add(hands)
                if reading is not None:
                    yield reading


#: A reading's head thinner than this share of a forearm is a hand (a raised arm taken for the
#: head): a head's joints sit in the skull, about twice as deep in the surface as an elbow in its
#: arm, but the network's joints lie anywhere across a part, so only a clear difference counts.
#: On the humans' posed val characters, the profile's 90th percentile: 10.3% of height taking
#: the first reading, 10.0% with this share, 10.2% at 1.0; the best reading of each, 9.7%.
HEAD_DEPTH = 0.3


def head_thicker(human: dict[int, str], parents: np.ndarray, radius: np.ndarray) -> bool:
    """Whether the head in ``human`` ({joint: humanoid bone name} of the tree ``parents``) is no
    hand: the deepest of ``radius`` ((J,) each joint's distance to the surface) over the ``Head``
    joint and the joints past it is at least :data:`HEAD_DEPTH` of the same over each
    ``LowerArm`` and past it (joints at a tip lie near the surface, so the whole part counts)."""
    kids = _children(parents)
    at = {bone: j for j, bone in human.items()}

    def deepest(bone: str) -> float:
        return float(radius[_subtree(kids, at[bone])].max())

    arms = [deepest(f"{side}LowerArm") for side in ("Left", "Right") if f"{side}LowerArm" in at]
    return "Head" not in at or not arms or deepest("Head") >= HEAD_DEPTH * max(arms)


def hang_legs_from_hip_spurs(human: dict[int, str], inserted: list[Inserted], pos: np.ndarray,
                             parents: np.ndarray) -> np.ndarray | None:
    """(J,) parents with each leg hung from its hip spur (:data:`SPUR_NEAR`: off the torso or the
    leg's own top, not off an arm, a hand or the head), or None when the
    legs' hips are where they belong or either leg has no spur (both legs or neither, so a
    mirror-symmetric tree stays so). A spur also replaces a hip joint the profile would insert
    beside it. The leg's first own joint below the spur is hung from it; what was above goes on
    carrying what it carried (a skirt joint, the waist)."""
    at = {bone: j for j, bone in human.items()}
    if any(f"{s}LowerLeg" not in at for s in ("Left", "Right")):
        return None
    ground, top = pos[:, 1].min(), pos[:, 1].max()
    height = top - ground
    target = ground + HIP_HEIGHT * height
    kids = _children(parents)
    sub = [set(_subtree(kids, c)) for c in range(len(pos))]  # each joint's subtree, itself included
    spread = abs(pos[at["LeftLowerLeg"], 0] - pos[at["RightLowerLeg"], 0])
    new, chosen = parents.copy(), []
    shared = set(_path(parents, at["Hips"], at["LeftLowerLeg"])) & set(_path(parents, at["Hips"], at["RightLowerLeg"]))
    for s in ("Left", "Right"):
        knee = at[f"{s}LowerLeg"]
        added = next((i.position for i in inserted if i.name == f"{s}UpperLeg"), None)
        if added is None and f"{s}UpperLeg" not in at:
            return None
        hip = added if added is not None else pos[at[f"{s}UpperLeg"]]
        leg = [j for j in _path(parents, at["Hips"], knee) if j not in shared]  # this leg's own joints, down to the knee
        spurs = [c for c in range(len(pos)) if c not in human and parents[c] >= 0 and parents[c] not in leg[-1:]
                 and len(sub[c]) <= 2 and not sub[c] & human.keys() and knee not in sub[c] and c not in sub[knee]
                 and abs(pos[c, 0] - pos[knee, 0]) <= 0.5 * spread
                 and (pos[c, 0] - pos[at["Hips"], 0]) * np.sign(pos[knee, 0] - pos[at["Hips"], 0]) > 0.25 * spread
                 and pos[c, 1] > pos[knee, 1] and abs(pos[c, 1] - target) <= SPUR_NEAR * height]
        torso = {"Hips", "Spine", "Chest", "UpperChest", f"{s}UpperLeg"}  # what a spur may hang from
        spurs = [c for c in spurs if all(human.get(a, "Hips") in torso for a in _path(parents, at["Hips"], c)[1:-1])]
        # the spur where the leg's hip is far from the hips' height, or where one would be inserted
        # beside it (the spur is the network's own joint there)
        spurs = [c for c in spurs if abs(hip[1] - target) - abs(pos[c, 1] - target) > SPUR_GAIN * height
                 or (added is not None and np.linalg.norm(pos[c] - added) < SPUR_GAIN * height)]
        if not spurs:
            return None
        spur = min(spurs, key=lambda c: abs(pos[c, 0] - pos[knee, 0]))
        below = next(j for j in leg if pos[j, 1] < pos[spur, 1])
        if spur in sub[below] or any(spur in sub[c] or c in sub[spur] for c in chosen):
            return None  # a spur under the leg, or both legs' spurs on one chain: no pair of hips
        chosen.append(spur)
        new[below] = spur
        if parents[spur] in leg:  # off the leg's old top: the spur takes that joint's place under the hips,
            new[spur] = parents[leg[0]]  # which is left a stub (two hip joints in a row turn twice as far)
    return new


def name_joints(positions: np.ndarray, parents: np.ndarray, side: np.ndarray, mirror: np.ndarray | None = None,
                side_tolerance: float = 0.0, scheme: str = "humanoid",
                depth: Callable[[np.ndarray], np.ndarray] | None = None, _rehung: bool = False
                ) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names for a rig (arguments as :func:`label_joints`), its parents and positions: (J',)
    names, (J',) parents re-rooted at the hips when humanoid names are given, (J',3) positions,
    where J' - J joints the humanoid profile needs were appended (a clavicle, the toes; see
    :func:`humanoid_bones`). ``scheme``: "humanoid" (humanoid names when the rig is a humanoid,
    the generic ones otherwise) or "generic" (``root``, ``spine_2``, ``neck_1``, ``head``,
    ``head_end``, ``l_arm_3``, ``l_arm_end``, ``r_leg_front_2``, ``tail_4``, ``tail_end``,
    ``l_arm_branch_1_2``, neutral ``chain_2_1``). A leaf at the end of a limb's or a tail's main
    chain is its tip marker, named ``*_end``: skinning gives such joints no weight. A humanoid
    whose legs hang from the wrong joint while the network found their hips is named again with
    the legs hung there (:func:`hang_legs_from_hip_spurs`). ``depth``: a function from
    (P,3) points to their (P,) distance to the surface, or None; with it, a reading from the
    extremities whose head is much thinner than an arm (:func:`head_thicker`: a raised hand)
    gives way to the next one that is not."""
    if scheme not in ("humanoid", "generic"):
        raise ValueError(f"unknown naming scheme {scheme!r}")
    pos = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    J = len(pos)
    parts = label_joints(pos, parents, side, mirror, side_tolerance)
    human, inserted = None, []
    if scheme == "humanoid":
        # the tree as it is; with the neck put right; with a looser symmetry plane; with both
        loose = max(side_tolerance, LOOSE_PLANE * float(np.ptp(pos, axis=0).max()))
        planes = ((mirror, side_tolerance), (None, loose))
        for plane in planes:
            tried = parts if plane is planes[0] else label_joints(pos, parents, side, *plane)
            fixed = upright_head(tried, pos, parents)
            for tree in [parents] + ([fixed] if fixed is not None else []):
                attempt = tried if tree is parents else label_joints(pos, tree, side, *plane)
                found = humanoid_bones(attempt, pos, tree)
                if found is not None:
                    break
            if found is not None:
                human, inserted, parents = found
                parts, mirror = attempt, plane[0]
                break
        if human is None:  # the plane cannot tell: the extremities may, the first reading that names a humanoid
            # whose head is no hand (else the first that names one): a raised hand is the highest
            # leaf, and the head then reads as a hand
            named = ((found, marked) for tree, marked in landmark_readings(pos, parents)
                     if (found := humanoid_bones(marked, pos, tree)) is not None)
            chosen = fallback = radius = None
            for found, marked in named:
                if depth is not None and radius is None:
                    radius = depth(pos)
                if radius is None or head_thicker(found[0], found[2], radius):
                    chosen = found, marked
                    break
                fallback = fallback or (found, marked)
            if (chosen := chosen or fallback) is not None:
                (human, inserted, parents), parts = chosen
                mirror = None
    if human is not None and not _rehung:
        hung = hang_legs_from_hip_spurs(human, inserted, pos, parents)
        if hung is not None:  # named again on the tree with the legs at their hips, if still a humanoid
            again = name_joints(pos, hung, side, mirror, side_tolerance, scheme, depth, _rehung=True)
            if "Hips" in again[0]:
                return again
    kids = _children(parents)
    main = main_children(pos, parents)
    root = int(np.flatnonzero(parents < 0)[0])
    order = _depth_first(kids, root)
    names = [""] * J
    names[root] = "root"
    counters: dict[str, int] = {}

    def number(base: str) -> str:
        counters[base] = counters.get(base, 0) + 1
        return f"{base}_{counters[base]}"

    label = parts.label
    head_path = [j for j in (_path(parents, root, parts.head) if parts.head >= 0 else []) if label[j] == "head"]
    for i, j in enumerate(head_path):
        last = i == len(head_path) - 1
        names[j] = ("head_end" if len(head_path) > 1 else "head") if last else (
            "head" if i == len(head_path) - 2 else number("neck"))
    tail_of = {}
    for t, first in enumerate(parts.tails):
        for j in _subtree(kids, first):
            tail_of[j] = "tail" if len(parts.tails) == 1 else f"tail_{t + 1}"
    chain_id: dict[int, int] = {}
    for j in order:
        if names[j]:
            continue
        if parts.limb[j] < 0:
            if j in tail_of:
                names[j] = f"{tail_of[j]}_end" if not kids[j] else number(tail_of[j])
            elif label[j] in ("torso", "head"):
                names[j] = number("spine" if label[j] == "torso" else "neck")
            else:  # a neutral run of core joints: one number per run
                p = parents[j]
                run = chain_id.get(p) if p >= 0 and parts.limb[p] < 0 and label[p] == "" else None
                chain_id[j] = run if run is not None else len(set(chain_id.values())) + 1
                names[j] = number(f"chain_{chain_id[j]}")
    # limbs: grouped by side and kind, front to back
    groups: dict[tuple[str, str], list[int]] = {}
    for k, (first, attach, _) in enumerate(parts.limbs):
        groups.setdefault((parts.side[first], label[first] or "chain"), []).append(k)
    for (s, kind), members in groups.items():
        members.sort(key=lambda k: (-pos[parts.limbs[k][1], 2], -pos[parts.limbs[k][1], 1], parts.limbs[k][0]))
        front_back = (kind == "leg" and len(members) == 2
                      and pos[parts.limbs[members[0]][1], 2] - pos[parts.limbs[members[1]][1], 2] > 0.1 * np.ptp(pos, axis=0).max())
        for i, k in enumerate(members):
            first, attach, _ = parts.limbs[k]
            if kind == "chain":
                base = f"{s}_chain_{i + 1}"
            else:
                base = f"{s}_{kind}" + (("_front", "_back")[i] if front_back else _letters(len(members), i))
            for n, j in enumerate(_main_chain(main, first)):
                names[j] = f"{base}_{n + 1}" if kids[j] or n == 0 else f"{base}_end"
            branch: dict[int, str] = {}
            for j in _depth_first(kids, first):
                if not names[j]:  # off the main chain: a branch (a finger, a toe) of its own
                    p = parents[j]
                    branch[j] = branch[p] if p in branch else f"{base}_branch_{len(set(branch.values())) + 1}"
                    names[j] = number(branch[j])
    if human is not None:
        for j, bone in human.items():
            names[j] = bone
        at = {bone: j for j, bone in human.items()}
        hands = [side for side in ("Left", "Right") if f"{side}Hand" in at and f"{side}LowerArm" in at]
        for side in hands:
            parents = hang_knuckles(pos, parents, at[f"{side}Hand"], at[f"{side}LowerArm"])
        kids, main = _children(parents), main_children(pos, parents)
        for side in hands:
            names_of = finger_names(pos, kids, main, at[f"{side}Hand"], at[f"{side}LowerArm"], side)
            for j, name in names_of.items():
                names[j] = name
    if mirror is not None:  # a right joint takes its left twin's name, so pairs always match
        for j in range(J):
            k = int(mirror[j])
            if k != j and parts.side[j] == "r" and parts.side[k] == "l":
                if names[k].startswith("l_"):
                    names[j] = "r_" + names[k][2:]
                elif names[k].startswith("Left"):
                    names[j] = "Right" + names[k][4:]
    seen: set[str] = set()
    for j in order:  # unique whatever happened above
        base, n = names[j], 1
        while names[j] in seen:
            n += 1
            names[j] = f"{base}_dup_{n}"
        seen.add(names[j])
    if inserted:
        names += [i.name for i in inserted]
        pos, parents = insert_joints(pos, parents, inserted)
    return names, parents, pos


def _hand_front(pos: np.ndarray, hand: int, elbow: int) -> np.ndarray:
    """(3,) unit vector across a hand from the little finger to the thumb: +z, the front, across
    the forearm (elbow to wrist); up, +y, when the forearm points forward."""
    axis = pos[hand] - pos[elbow]
    axis = axis / max(np.linalg.norm(axis), 1e-300)
    front = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    if np.linalg.norm(front) < 0.5:
        front = np.array([0.0, 1.0, 0.0]) - axis[1] * axis
    return front / max(np.linalg.norm(front), 1e-300)


#: A bone below a knuckle that runs within ~53° of the knuckles' line (across the hand) goes to
#: the next knuckle, not along a finger.
ACROSS_HAND = 0.6
#: A finger's joints run within ~35° of one straight line (cosine between successive bones).
FINGER_STRAIGHT = 0.82


def hang_knuckles(pos: np.ndarray, parents: np.ndarray, hand: int, elbow: int) -> np.ndarray:
    """(J,) parents with each knuckle hung from the hand joint ``hand`` (``elbow`` the joint
    before it): a joint two bones below the hand whose bone runs across the hand (along the
    knuckles' line, :data:`ACROSS_HAND`) and no further from the wrist is the next finger's
    first joint, which the tree hung from its neighbour's (the minimum spanning tree takes the
    shorter edge), so the neighbour would carry that finger; it moves to the hand, and so, in
    turn, do the joints so brought two bones below it. A finger's own next joint runs along the
    hand or bends toward the palm. Then a knuckle left alone on the hand takes a chain hung from
    a neighbouring knuckle (not that knuckle's own finger, the straightest on from it) when the
    chain runs straight on from the lone one (:data:`FINGER_STRAIGHT`): the tree gave the little
    finger's middle joints to the ring's knuckle, which is nearer."""
    parents = parents.copy()
    across = _hand_front(pos, hand, elbow)
    reach = np.linalg.norm(pos - pos[hand], axis=1)
    moved = True
    while moved:
        moved = False
        for first in np.flatnonzero(parents == hand):
            for j in np.flatnonzero(parents == first):
                bone = pos[j] - pos[first]
                length = np.linalg.norm(bone)
                # along the knuckles' line, and no further from the wrist (a thumb's next joint
                # runs across the hand too, but away from the wrist)
                if abs(bone @ across) > ACROSS_HAND * length and reach[j] - reach[first] < 0.5 * length:
                    parents[j] = hand
                    moved = True
    # a finger whose knuckle the tree left as a lone joint on the hand, its next joints hung from
    # the neighbouring finger's knuckle beside it: the chain goes on from the lone knuckle
    for lone in [j for j in np.flatnonzero(parents == hand) if not (parents == j).any()]:
        for first in np.flatnonzero(parents == hand):
            below = np.flatnonzero(parents == first)
            if len(below) < 2:  # a knuckle's one chain is its own finger
                continue
            own = below[np.argmax(unit_vectors(pos[below] - pos[first]) @ unit_vectors(pos[first] - pos[hand]))]
            for j in below[below != own]:
                after = np.flatnonzero(parents == j)
                if not len(after):
                    continue
                step, on = pos[j] - pos[lone], pos[after].mean(axis=0) - pos[j]
                if unit_vectors(step) @ unit_vectors(on) > FINGER_STRAIGHT and np.linalg.norm(step) < 2 * np.linalg.norm(pos[j] - pos[first]):
                    parents[j] = lone
                    break
            if (parents == lone).any():
                break
    return parents


#: A chain off the hand is a finger only within this many forearm lengths (elbow to wrist) of
#: the wrist: a whole hand, wrist to fingertip, is about 0.75 of a forearm, but the network's
#: elbow joint may sit down the forearm (at 1.0, 2 of 40 val bodies' detail-stage hands lost real
#: fingers; at 1.5 none did, and a staff held 2 forearms out is still no finger).
FINGER_REACH = 1.5


def finger_names(pos: np.ndarray, kids: list[list[int]], main: np.ndarray, hand: int, elbow: int,
                 side: str) -> dict[int, str]:
    """{joint: name} for the fingers of the hand joint ``hand`` (the wrist; ``elbow`` the joint
    before it; ``side`` "Left" or "Right"): each chain that leaves the hand (or a palm joint
    that is the hand's one child) is a finger, along its main children (call
    :func:`hang_knuckles` first); a lone joint among two or more longer ones is not, nor is a
    chain that reaches further than :data:`FINGER_REACH` forearms (a held staff). The thumb is
    the one furthest to the front of the hand (+z across the forearm; up, +y, when the forearm
    points forward), the others follow front to back: index, middle, ring, little. That holds
    with the palms down, in, or facing each other; a hand of one chain has no fingers to name."""
    roots = list(kids[hand])
    if len(roots) == 1 and len(kids[roots[0]]) >= 2:  # a palm joint between the wrist and the fingers
        roots = list(kids[roots[0]])
    # a chain reaching further from the wrist than the forearm is long is something held (a staff,
    # a shield), no finger
    reach = FINGER_REACH * np.linalg.norm(pos[hand] - pos[elbow])
    roots = [r for r in roots if np.linalg.norm(pos[_subtree(kids, r)] - pos[hand], axis=1).max() <= reach]
    longer = [r for r in roots if kids[r]]
    if len(longer) >= 2:  # a lone joint beside fingers of two joints or more is a bump, not one
        roots = longer
    if len(roots) < 2:
        return {}
    front = _hand_front(pos, hand, elbow)
    chains = [_main_chain(main, r) for r in roots]
    ahead = [float((pos[c].mean(axis=0) - pos[hand]) @ front) for c in chains]
    out = {}
    for finger, k in zip(FINGERS, np.argsort(ahead)[::-1]):
        for n, j in enumerate(chains[k]):
            if n < 3:
                out[j] = f"{side}{finger}{PHALANGES[finger][n]}"
            elif n == 3 and not kids[j]:
                out[j] = f"{side}{finger}_end"
    return out


def _depth_first(kids: list[list[int]], root: int) -> list[int]:
    order, stack = [], [root]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    return order

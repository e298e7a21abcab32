"""Plausible poses for rigged characters, drawn per body part within joint limits and applied
through the rig's own skin weights (linear blend skinning); the posed rig (joints by forward
kinematics) is the posed mesh's reference.

Humanoids (a rig whose names give both arms and both legs, read through
``skeleton.aliases``) get a pose by parts: each arm down, in an A-pose, forward, raised or left
as it is, the elbow bent; the legs standing, in a stride, a crouch or with one knee raised; the
spine and head turned and bent; the fingers curled. Other characters get a pose by limb chains
found in the tree: legs (chains that end low) swing in a gait phase with bent knees; side
chains (wings, arms, fins) rise, fall or fold back; chains behind (tails) and in front (necks)
bend smoothly; whatever is left turns a little. Every dataset is in volskel's frame (+y up, +z
front, the character's left at +x), so those are the axes.

A pose is rejected when the posed surface passes through itself much more than at rest
(:data:`MAX_SELF_INTERSECTION`), the bones leave the body much more than at rest
(:data:`MAX_BONES_OUTSIDE`), a bone runs through another part much more than at rest
(:data:`MAX_FAR_BONES`: an arm through the head of an open, layered game mesh, whose surface
test misses it) or the skin tears (:data:`MAX_STRETCH`: a skirt weighted to both legs
in a wide stride); up to ``tries`` poses are drawn.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import igl
import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..arrays import unit_vectors
from ..eval.metrics import edge_stretch, rest_edges, sample_bones, tree_hops
from ..io.mesh import format_obj
from ..io.rignet import format_rignet
from ..motion.retarget import smallest_rotation
from ..rig import Skeleton
from ..skeleton.aliases import PROFILE, names_a_humanoid, profile_joints
from ..skin.pose import forward_kinematics, linear_blend, posed_joints
from ..util import progress, write_text_atomic
from .augment import self_intersection

LEFT, UP, FRONT = np.eye(3)
#: Reject a pose whose surface lies inside itself this much more (share of samples) than at rest.
MAX_SELF_INTERSECTION = 0.04
#: ... or whose bone samples lie outside the mesh this much more (share) than at rest.
MAX_BONES_OUTSIDE = 0.05
#: ... or that stretches more than this share of the mesh's edges beyond 2× their rest length.
MAX_STRETCH = 0.01
#: ... or whose bones run through other parts this much more (share of bone samples) than at rest
#: (:func:`bones_in_far_parts`: samples a bone, and how many bones away a part counts as another).
MAX_FAR_BONES = 0.03
FAR_PART_SAMPLES = 8
FAR_PART_HOPS = 3
ARM_STATES = ("rest", "down", "a_pose", "forward", "raised")
LEG_STATES = ("stand", "stride", "crouch", "knee_up")


def _rot(axis: np.ndarray, degrees: float) -> np.ndarray:
    n = np.linalg.norm(axis)
    if n < 1e-12 or degrees == 0:
        return np.eye(3)
    return Rotation.from_rotvec(axis / n * np.radians(degrees)).as_matrix()


def _toward(d: np.ndarray, u: np.ndarray, degrees: float) -> np.ndarray:
    """The rotation by ``degrees`` that turns direction ``d`` toward ``u`` (about d × u)."""
    return _rot(np.cross(d, u), degrees)


class _Pose:
    """Local rotations being set joint by joint: ``turn(j, R)`` composes rotation R (rest-frame
    axes) into joint j; ``aim(j, child, t)`` turns j so that its bone to ``child`` points along
    world direction ``t`` once the ancestors' turns apply."""

    def __init__(self, skel: Skeleton):
        self.skel = skel
        self.R = np.tile(np.eye(3), (len(skel), 1, 1))

    def world(self, j: int) -> np.ndarray:
        Q = np.eye(3)
        while j >= 0:
            Q = self.R[j] @ Q
            j = int(self.skel.parents[j])
        return Q

    def turn(self, j: int, R: np.ndarray) -> None:
        self.R[j] = R @ self.R[j]

    def aim(self, j: int, child: int, target: np.ndarray) -> None:
        d = self.skel.positions[child] - self.skel.positions[j]
        if np.linalg.norm(d) < 1e-9:
            return
        parent = self.world(int(self.skel.parents[j])) if self.skel.parents[j] >= 0 else np.eye(3)
        self.R[j] = smallest_rotation(d, parent.T @ target)


def _bone(skel: Skeleton, a: int, b: int) -> np.ndarray:
    return unit_vectors(skel.positions[b] - skel.positions[a])


def _subtree(skel: Skeleton, j: int) -> np.ndarray:
    """Indices of ``j`` and every joint below it."""
    inside = np.zeros(len(skel), bool)
    inside[j] = True
    for k in skel.depth_first():
        if skel.parents[k] >= 0 and inside[skel.parents[k]]:
            inside[k] = True
    return np.flatnonzero(inside)


def humanoid_pose(skel: Skeleton, roles: dict[str, int], rng: np.random.Generator,
                  jitter: np.random.Generator) -> tuple[np.ndarray, dict]:
    """(J,3,3) local rotations of a humanoid pose and what was drawn. ``rng`` draws the pose by
    parts (a fixed number of draws, so every level of detail of one body gets the same pose from
    the same seed); ``jitter`` the small turns of the joints the profile does not name."""
    P = _Pose(skel)
    info = {}
    legs = LEG_STATES[int(rng.integers(len(LEG_STATES)))]
    draws = rng.uniform(size=24)  # every part's numbers, drawn at once
    info["legs"] = legs
    lead = "Left" if draws[0] < 0.5 else "Right"
    for k, side in enumerate(("Left", "Right")):
        hip, knee, ankle = (roles.get(f"{side}{p}") for p in ("UpperLeg", "LowerLeg", "Foot"))
        if hip is None or knee is None:
            continue
        d = _bone(skel, hip, knee)
        if legs == "stride":
            flex = 15 + 25 * draws[1] if side == lead else -(10 + 20 * draws[2])
            bend = 5 + 20 * draws[3] if side == lead else 10 + 35 * draws[4]
        elif legs == "crouch":
            flex, bend = 55 + 45 * draws[5], 80 + 50 * draws[6]
        elif legs == "knee_up" and side == lead:
            flex, bend = 40 + 45 * draws[7], 60 + 50 * draws[8]
        else:
            flex, bend = -8 + 16 * draws[9 + k], 15 * draws[11 + k]
        spread = (-3 + 12 * draws[13 + k]) * (1 if side == "Left" else -1)
        P.turn(hip, _toward(d, FRONT, flex) @ _rot(FRONT, spread))
        P.turn(knee, _toward(d, -FRONT, bend))
        if ankle is not None:
            # a crouch keeps the sole flat: the ankle undoes the shin's tilt (thigh flex − knee bend)
            flat = (flex - bend) if legs == "crouch" else 0.0
            P.turn(ankle, _rot(LEFT, flat - 15 + 30 * draws[15 + k]))
    info["arms"] = {}
    for side, out in (("Left", LEFT), ("Right", -LEFT)):
        shoulder, elbow, wrist = (roles.get(f"{side}{p}") for p in ("UpperArm", "LowerArm", "Hand"))
        if shoulder is None or elbow is None:
            continue
        state = ARM_STATES[int(rng.integers(len(ARM_STATES)))]
        a, b, c = rng.uniform(size=3)
        info["arms"][side] = state
        target = {"down": -UP + (0.12 + 0.15 * a) * out + 0.1 * (b - 0.3) * FRONT,
                  "a_pose": -UP * (0.6 + 0.6 * a) + out,
                  "forward": FRONT - UP * np.tan(np.radians(-10 + 50 * a)) + 0.15 * (b - 0.5) * out,
                  "raised": UP * np.tan(np.radians(30 + 50 * a)) + out * 0.7 + FRONT * 0.4 * b}.get(state)
        if target is not None:
            P.aim(shoulder, elbow, unit_vectors(target))
        d = _bone(skel, shoulder, elbow)
        P.turn(elbow, _toward(d, FRONT, 110 * c ** 1.5))
        if wrist is not None:
            P.turn(wrist, _rot(rng.normal(size=3), 25 * rng.uniform()))
    yaw, pitch, side_bend, head_yaw, head_pitch = rng.uniform(-1, 1, size=5)
    pitch = 8 + 12 * pitch if legs == "crouch" else 8 * pitch
    spine = [roles[r] for r in ("Spine", "Chest", "UpperChest") if r in roles] or [roles.get("Hips")]
    for j in spine:
        P.turn(j, _rot(UP, 30 * yaw / len(spine)) @ _rot(LEFT, pitch / len(spine)) @ _rot(FRONT, 8 * side_bend / len(spine)))
    neck = [roles[r] for r in ("Neck", "Head") if r in roles]
    for j in neck:
        P.turn(j, _rot(UP, 45 * head_yaw / len(neck)) @ _rot(LEFT, 20 * head_pitch / len(neck)))
    info.update({"spine_yaw": round(float(30 * yaw), 1), "head_yaw": round(float(45 * head_yaw), 1)})
    named = set(roles.values())
    curl = 60 * rng.uniform()
    for side in ("Left", "Right"):
        hand = roles.get(f"{side}Hand")
        if hand is None:
            continue
        for j in _subtree(skel, hand):  # the fingers curl toward a palm that faces down
            if j not in named:
                P.turn(j, _rot(-FRONT if side == "Left" else FRONT, curl / 3))
                named.add(j)
    # joints between named ones (twist halves, a pelvis bone before the thigh) stay as they are,
    # so that every level of detail of a body takes the same pose; the joints past the named
    # ones (toes, face, tongue) turn a little
    above_named = np.zeros(len(skel), bool)
    for j in named:
        k = int(skel.parents[j])
        while k >= 0 and not above_named[k]:
            above_named[k] = True
            k = int(skel.parents[k])
    for j in range(len(skel)):
        if j not in named and not above_named[j] and skel.parents[j] >= 0:
            P.turn(j, _rot(jitter.normal(size=3), 8 * jitter.uniform()))
    return P.R, info


@dataclass
class Chain:
    """Joints from a branch (or the root) to a leaf, and where the chain points."""

    joints: list[int]
    kind: str  # "leg", "side", "tail", "neck", "other"


def limb_chains(skel: Skeleton) -> list[Chain]:
    """The chains of the tree: from each child of a branching joint (or of the root) down the
    single-child joints to the end, classified by where the end lies from the start."""
    kids = [skel.children(j) for j in range(len(skel))]
    size = max(float(np.ptp(skel.positions, axis=0).max()), 1e-9)
    floor = skel.positions[:, 1].min()
    chains = []
    starts = [int(c) for j in range(len(skel)) if len(kids[j]) != 1 or j == skel.root for c in kids[j]]
    for s in starts:
        joints = [skel.parents[s], s]
        while len(kids[joints[-1]]) == 1:
            joints.append(int(kids[joints[-1]][0]))
        joints = [int(j) for j in joints]
        p = skel.positions[joints]
        d = p[-1] - p[0]
        length = np.linalg.norm(d)
        if length < 0.05 * size or len(joints) < 3:
            kind = "other"
        elif p[-1, 1] - floor < 0.05 * size < p[0, 1] - p[-1, 1]:  # comes down to the ground: a spider's too
            kind = "leg"
        elif abs(d[0]) > 0.6 * length:
            kind = "side"
        elif -d[2] > 0.6 * length:
            kind = "tail"
        elif d[2] > 0.4 * length or d[1] > 0.6 * length:
            kind = "neck"
        else:
            kind = "other"
        chains.append(Chain(joints, kind))
    return chains


def creature_pose(skel: Skeleton, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """(J,3,3) local rotations of a pose by limb chains, and what was drawn."""
    P = _Pose(skel)
    chains = limb_chains(skel)
    phase = rng.uniform(0, 2 * np.pi)
    swing = 10 + 20 * rng.uniform()
    fold = rng.uniform() < 0.5
    kinds = {}
    for ch in chains:
        kinds[ch.kind] = kinds.get(ch.kind, 0) + 1
        base, rest = ch.joints[1], ch.joints[2:-1]
        d = _bone(skel, base, ch.joints[2]) if len(ch.joints) > 2 else UP
        if ch.kind == "leg":
            p = skel.positions[base]
            offset = (np.pi if p[0] < 0 else 0.0) + (np.pi if p[2] < np.median(skel.positions[:, 2]) else 0.0)
            angle = swing * np.sin(phase + offset)  # a trot: diagonal legs in phase
            P.turn(base, _toward(d, FRONT, angle))
            for j in rest[:2]:
                P.turn(j, _toward(d, rng.choice([-1.0, 1.0]) * FRONT, 30 * rng.uniform() * (1 + np.cos(phase + offset)) / 2))
        elif ch.kind == "side":
            P.turn(base, _toward(d, UP, -40 + 90 * rng.uniform()))
            back = 60 + 60 * rng.uniform() if fold else 25 * rng.uniform()
            for j in rest[:2]:
                P.turn(j, _toward(_bone(skel, j, ch.joints[ch.joints.index(j) + 1]), -FRONT, back / 2))
        elif ch.kind in ("tail", "neck"):
            axis = unit_vectors(np.cross(d, rng.choice([UP, LEFT]))) * rng.choice([-1.0, 1.0])
            total = (20 + 50 * rng.uniform()) if ch.kind == "tail" else (10 + 35 * rng.uniform())
            for j in [base, *rest]:  # a smooth bend: the whole chain turns by ``total`` degrees
                P.turn(j, _rot(axis, total / (1 + len(rest))))
        else:
            for j in [base, *rest]:
                P.turn(j, _rot(rng.normal(size=3), 15 * rng.uniform()))
    return P.R, {"chains": kinds, "gait_phase": round(float(phase), 3), "wings_folded": bool(fold)}


def bones_outside(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton) -> float:
    """Share of points sampled along the bones that lie outside the mesh (winding number < 0.5)."""
    size = float(np.ptp(vertices, axis=0).max())
    pts = sample_bones(skel, 0.01 * size)
    if len(pts) == 0:
        return 0.0
    wn = igl.fast_winding_number(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64), pts)
    return float(np.mean(wn < 0.5))


def bones_in_far_parts(vertices: np.ndarray, skel: Skeleton) -> float:
    """Share of points sampled inside the bones (:data:`FAR_PART_SAMPLES` a bone, its ends left
    out, where parts meet) whose nearest vertex the rig's weights (``skel.weights``, (V,J)) give
    mostly to a joint :data:`FAR_PART_HOPS` or more bones from both of the bone's joints: a bone
    through another part (an upper arm through the head, a forearm in the pelvis), which a
    layered, open game mesh's self-intersection does not show."""
    child = np.flatnonzero(skel.parents >= 0)
    if not len(child) or skel.weights is None:
        return 0.0
    parent = skel.parents[child]
    t = np.linspace(0.1, 0.9, FAR_PART_SAMPLES)
    p = skel.positions
    pts = (p[parent][:, None] + t[None, :, None] * (p[child] - p[parent])[:, None]).reshape(-1, 3)
    owner = np.asarray(skel.weights[: len(vertices)].argmax(axis=1)).ravel()
    nearest = owner[cKDTree(vertices).query(pts)[1]]
    hops = tree_hops(skel)
    c, q = np.repeat(child, FAR_PART_SAMPLES), np.repeat(parent, FAR_PART_SAMPLES)
    return float(np.mean(np.minimum(hops[c, nearest], hops[q, nearest]) >= FAR_PART_HOPS))


def repose(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton, seed, tries: int = 4
           ) -> tuple[np.ndarray, Skeleton, dict] | None:
    """A plausible pose of the character (see the module), on the ground as at rest: (posed (V,3)
    vertices, posed skeleton with the same weights, info), or None when ``tries`` poses all
    break the mesh. ``seed``: a sequence of ints (one body's poses are the same at every level)."""
    # the body's roles only: fingers, named or not, curl with the hand's subtree, so that a level
    # whose finger names say which finger (game_engine's index_01_l) poses as one whose do not
    roles = {r: j for r, j in profile_joints(skel.names, skel.parents).items() if r in PROFILE}
    humanoid = names_a_humanoid(roles)
    rest_inter = self_intersection(vertices, faces)
    rest_out = bones_outside(vertices, faces, skel)
    rest_far = bones_in_far_parts(vertices, skel)
    edges = rest_edges(vertices, faces)
    for attempt in range(tries):
        rng = np.random.default_rng([*seed, attempt, 0])
        if humanoid:
            R, info = humanoid_pose(skel, roles, rng, np.random.default_rng([*seed, attempt, 1]))
        else:
            R, info = creature_pose(skel, rng)
        G = forward_kinematics(skel, R)
        v = linear_blend(vertices, skel.weights[: len(vertices)], G, fallback=skel.root)
        s = Skeleton(skel.names, posed_joints(skel, G), skel.parents, skel.weights)
        drop = v[:, 1].min() - vertices[:, 1].min()  # back onto the ground (a crouch sinks)
        v[:, 1] -= drop
        s = s.with_positions(s.positions - [0.0, drop, 0.0])
        inter, out, far = self_intersection(v, faces), bones_outside(v, faces, s), bones_in_far_parts(v, s)
        stretch = edge_stretch(vertices, faces, v[None], edges=edges)
        if (inter <= rest_inter + MAX_SELF_INTERSECTION and out <= rest_out + MAX_BONES_OUTSIDE
                and far <= rest_far + MAX_FAR_BONES and stretch <= MAX_STRETCH):
            return v, s, {"kind": "humanoid" if humanoid else "chains", "tries": attempt + 1,
                          "self_intersection": round(inter, 4), "bones_outside": round(out, 4),
                          "bones_in_far_parts": round(far, 4), "stretch": round(stretch, 5)} | info
    return None


def pose_dataset(root: Path, splits: list[str] | None = None, copies: int = 1, seed: int = 0,
                 replace: bool = False) -> dict:
    """Write ``copies`` posed copies of every model of ``splits`` (default: those of val and test
    the dataset has) into the RigNet-layout dataset
    at ``root`` (``<id>_posed<k>``, beside the rest pose), and for every split of its split.json
    whose models were posed, a ``<split>_posed`` split of the copies. One body (meta ``body``,
    else the model) gets the same pose draws at every level of detail. Resumable; ``replace``
    poses again (and drops the copies of those models that are now rejected). Returns per split:
    posed, rejected (every try broke the mesh), no_weights (models without skin weights, not
    posed), and the mean tries."""
    from ..io.dataset import RigDataset

    data = RigDataset(root)
    splits = splits or [s for s in ("val", "test") if s in data.splits]  # None: the held-out ones it has
    meta_file = root / "meta.json"
    doc = json.loads(meta_file.read_text()) if meta_file.is_file() else {"models": {}}
    models = doc.setdefault("models", {})
    split_doc = dict(data.splits)
    report = {}
    for split in splits:
        ids = [i for i in data.ids(split) if "_posed" not in i]
        done, rejected, tries, unweighted = [], [], [], []
        for mid in progress(ids, desc=f"posing {split}", unit="model"):
            for k in range(copies):
                pid = f"{mid}_posed{k}"
                if replace:
                    models.pop(pid, None)
                    data.mesh_path(pid).unlink(missing_ok=True)
                    data.rig_path(pid).unlink(missing_ok=True)
                elif pid in models and data.mesh_path(pid).is_file() and data.rig_path(pid).is_file():
                    done.append(pid)
                    tries.append(models[pid]["pose"]["tries"])
                    continue
                mesh, skel = data.load(mid)
                if skel.weights is None or not skel.weights.nnz:  # nothing to pose it by
                    unweighted.append(mid)
                    break
                body = str(models.get(mid, {}).get("body", mid))
                got = repose(np.asarray(mesh.vertices), np.asarray(mesh.faces), skel,
                             [seed, zlib.crc32(body.encode()), k])
                if got is None:
                    rejected.append(pid)
                    continue
                v, s, info = got
                write_text_atomic(data.mesh_path(pid),
                                  format_obj(v, mesh.faces, comment=f"{mid} posed by volskel (seed {seed}, copy {k})"))
                write_text_atomic(data.rig_path(pid), format_rignet(s))
                models[pid] = dict(models.get(mid, {})) | {"posed_from": mid, "pose": info}
                done.append(pid)
                tries.append(info["tries"])
        report[split] = {"models": len(ids), "posed": len(done), "rejected": len(rejected), "no_weights": len(unweighted),
                         "rejection_rate": round(len(rejected) / max((len(ids) - len(unweighted)) * copies, 1), 4),
                         "mean_tries": round(float(np.mean(tries)), 2) if tries else None}
    write_text_atomic(meta_file, json.dumps(doc, indent=0))
    write_text_atomic(root / "split.json", json.dumps(with_posed_splits(split_doc, models), indent=0))
    return report


def with_posed_splits(split_doc: dict[str, list[str]], models: dict[str, dict]) -> dict[str, list[str]]:
    """``split_doc`` with, for each split whose models have posed copies (``models``' meta
    entries with ``posed_from``), a ``<split>_posed`` split of them, in place of any it had; the
    copies themselves are taken out of the rest-pose splits (a dataset rebuilt after posing reads
    them from its meta like any model)."""
    posed_of = {}
    for pid, m in models.items():
        if "posed_from" in m:
            posed_of.setdefault(m["posed_from"], []).append(pid)
    out = {}
    for name, ids in split_doc.items():
        if name.endswith("_posed"):
            continue
        out[name] = [i for i in ids if "posed_from" not in models.get(i, {})]
        copies_of = sorted(p for i in out[name] for p in posed_of.get(i, []))
        if copies_of:
            out[f"{name}_posed"] = copies_of
    return out

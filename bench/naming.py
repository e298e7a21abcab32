"""Label accuracy of the joint namer per body plan, on procedural characters whose true body
parts are known from the generator's joint names.

    python bench/naming.py [--count 20]
    python bench/naming.py --rigs OUT/ --dataset data/zeroad --split test   # predicted rigs


For every plan, ``--count`` characters (rest pose, before skinning) are labelled by
``volskel.skeleton.naming.label_joints`` from their joints alone. A joint is *right* when its
label is its true part, *unsure* when it has no label, *wrong* otherwise (a part the generator
does not name, e.g. a wing or a fin, is right only when unlabelled). Also printed: the share of
humanoid plans named with the humanoid profile, and of those, joints whose name is the true one.

With ``--rigs`` (RigNet .txt rigs written by ``volskel predict`` for the characters of a
dataset split) it scores the names users get: each predicted joint takes the part of the nearest
reference joint (by the artists' joint names, see ``REFERENCE_PARTS``; joints further than 10% of
the character's size from any reference joint are not scored), and its own part is read back from
its name. Printed per category, with the share of humanoid-named rigs.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.data.synth.creature import Creature  # noqa: E402
from volskel.data.synth.plans import PLANS  # noqa: E402
from volskel.skeleton.naming import label_joints, name_joints, reroot  # noqa: E402

# generator joint name -> true part ("" = a part the namer has no word for)
TRUE_PARTS = [
    (r"^arm\d", "leg"),  # an octopus's arms end on the ground and carry it: legs, for the namer
    (r"wing|_fin_|antenna|claw|trunk", ""),
    (r"shoulder|upperarm|forearm|hand|finger", "arm"),
    (r"leg", "leg"),
    (r"tail", "tail"),
    (r"^neck|^head", "head"),
    (r"spine|hips|pelvis|chest|body|torso|thorax|abdomen|mantle", "torso"),
]
HUMANOID_PLANS = ("humanoid", "humanoid_fingers", "ape", "biped_tail", "robot_humanoid")


def true_part(name: str) -> str:
    return next((part for pattern, part in TRUE_PARTS if re.search(pattern, name)), "")


def creature(plan: str, index: int):
    c = Creature(np.random.default_rng([7, index]))
    PLANS[plan](c)
    names = list(c.names)
    pos = np.array(c.positions, float)
    parents = np.array(c.parents, np.int64)
    # extraction roots the tree at the joint on the plane nearest the body's centre: do the same
    central = np.flatnonzero(np.abs(pos[:, 0]) < 1e-9)
    root = central[np.argmin(np.linalg.norm(pos[central] - pos.mean(axis=0), axis=1))]
    return names, pos, reroot(parents, int(root))


def mirror_of(pos: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """(J,) each joint's mirror image across x = 0, as symmetric extraction pairs them: itself
    within ``tolerance`` (× the rig's size) of the plane, else the joint nearest its reflection
    (the generator draws some left and right lengths apart, so pairs are near, not exact)."""
    tol = tolerance * np.ptp(pos, axis=0).max()
    d = np.linalg.norm(pos[:, None] * [-1, 1, 1] - pos[None], axis=-1)
    off = np.abs(pos[:, 0]) > tol
    d[:, ~off] = np.inf  # a joint off the plane pairs with a joint off the plane
    return np.where(off, d.argmin(axis=1), np.arange(len(pos)))


# artists' joint names (0 A.D.) -> part; a quadruped's front "arm" is a leg for the namer
REFERENCE_PARTS = [
    (r"(^|_)ear|jaw|maxila|trunk|feather|wing|horn|(^|_)eye|mane|hair|weapon|prop", ""),
    (r"tail", "tail"),
    (r"head|neck|cervical", "head"),
    (r"clavicle|upperarm|forearm|hand|finger|shoulder|arm", "arm"),
    (r"thigh|leg|calf|shin|foot|toe|hoof|femur|knee", "leg"),
    (r"spine|pelvis|hip|chest|belly|body|vertebra|butt|root|bip01$|torso|lumbar|dorsal", "torso"),
]
# volskel's names -> part
NAME_PARTS = [
    (r"^chain|_chain", ""), (r"^tail", "tail"), (r"^neck|^head|^Neck$|^Head$", "head"),
    (r"Shoulder|Arm|Hand|_arm", "arm"), (r"Leg|Foot|Toes|_leg", "leg"),
    (r"^root$|^spine|^Hips$|^Spine$|Chest$", "torso"),
]


def part_of(name: str, table, category: str = "") -> str:
    part = next((p for pattern, p in table if re.search(pattern, name, re.IGNORECASE if table is REFERENCE_PARTS else 0)), "")
    return "leg" if part == "arm" and category == "quadruped" else part


def score_rigs(rigs: Path, dataset: Path, split: str) -> None:
    import json

    from volskel.io.dataset import RigDataset
    from volskel.io.rignet import read_rignet

    data = RigDataset(dataset)
    procedural = json.loads((dataset / "meta.json").read_text()).get("source", "").startswith("volskel procedural")
    rows: dict[str, np.ndarray] = {}
    humanoid: dict[str, list[int]] = {}
    for name in data.ids(split):
        path = rigs / f"{name}.txt"
        if not path.is_file():
            continue
        cat = data.category(name)
        if procedural:  # by body plan, with the generator's names as the truth
            cat = json.loads((dataset / "meta" / f"{name}.json").read_text())["body_plan"]
        ref = read_rignet(data.rig_path(name))
        got = read_rignet(path)
        size = np.ptp(ref.positions, axis=0).max()
        d = np.linalg.norm(got.positions[:, None] - ref.positions[None], axis=-1)
        near = d.argmin(axis=1)
        counts = rows.setdefault(cat, np.zeros(3))
        for j, n in enumerate(got.names):
            if d[j, near[j]] > 0.1 * size:
                continue
            truth = true_part(ref.names[near[j]]) if procedural else part_of(ref.names[near[j]], REFERENCE_PARTS, cat)
            mine = part_of(n, NAME_PARTS)
            counts[0 if mine == truth else (1 if mine == "" else 2)] += 1
        h = humanoid.setdefault(cat, [0, 0])
        h[0] += "Hips" in got.names
        h[1] += 1
    print(f"{'category':12s} {'rigs':>4s} {'joints':>6s} {'right':>6s} {'unsure':>6s} {'wrong':>6s}  humanoid-named")
    total = np.zeros(3)
    for cat in sorted(rows):
        c = rows[cat]
        total += c
        share = c / c.sum()
        print(f"{cat:12s} {humanoid[cat][1]:4d} {int(c.sum()):6d} {share[0]:6.1%} {share[1]:6.1%} {share[2]:6.1%}  "
              f"{humanoid[cat][0]}/{humanoid[cat][1]}")
    share = total / total.sum()
    print(f"{'all':12s} {sum(h[1] for h in humanoid.values()):4d} {int(total.sum()):6d} {share[0]:6.1%} {share[1]:6.1%} {share[2]:6.1%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--rigs", type=Path, help="a folder of predicted .txt rigs: score those instead")
    ap.add_argument("--dataset", type=Path, default=Path("data/zeroad"))
    ap.add_argument("--split", default="test")
    args = ap.parse_args()
    if args.rigs:
        score_rigs(args.rigs, args.dataset, args.split)
        return
    print(f"{'plan':24s} {'joints':>6s} {'right':>6s} {'unsure':>6s} {'wrong':>6s}  humanoid-named  true-humanoid-names")
    total = np.zeros(3)
    for plan in sorted(PLANS):
        counts, human, human_right, human_n = np.zeros(3), 0, 0, 0
        for i in range(args.count):
            names, pos, parents = creature(plan, i)
            truth = [true_part(n) for n in names]
            mirror = mirror_of(pos)
            got = label_joints(pos, parents, pos[:, 0], mirror).label
            for t, g in zip(truth, got):
                counts[0 if g == t else (1 if g == "" else 2)] += 1
            new_names, _, _ = name_joints(pos, parents, pos[:, 0], mirror)
            if "Hips" in new_names:
                human += 1
                ok, n = humanoid_truth(names, new_names)
                human_right += ok
                human_n += n
        total += counts
        share = counts / counts.sum()
        hn = f"{human}/{args.count}" if plan in HUMANOID_PLANS or human else ""
        ht = f"{human_right}/{human_n}" if human_n else ""
        print(f"{plan:24s} {int(counts.sum()):6d} {share[0]:6.1%} {share[1]:6.1%} {share[2]:6.1%}  {hn:>14s}  {ht:>19s}")
    share = total / total.sum()
    print(f"{'all':24s} {int(total.sum()):6d} {share[0]:6.1%} {share[1]:6.1%} {share[2]:6.1%}")


# generator name -> the humanoid bone it is
HUMANOID_TRUTH = {"hips": "Hips", "head": "Head", "l_shoulder": "LeftShoulder", "l_upperarm": "LeftUpperArm",
                  "l_forearm": "LeftLowerArm", "l_hand": "LeftHand", "l_leg_hip": "LeftUpperLeg",
                  "l_leg_knee": "LeftLowerLeg", "l_leg_ankle": "LeftFoot", "l_leg_toe_end": "LeftToes_end",
                  "head_end": "Head_end"}


def humanoid_truth(true_names: list[str], got: list[str]) -> tuple[int, int]:
    """(right, checked): of the humanoid bones a generator joint truly is, how many got that name."""
    right = checked = 0
    for t, g in zip(true_names, got):
        want = HUMANOID_TRUTH.get(t) or HUMANOID_TRUTH.get("l_" + t[2:], "").replace("Left", "Right") if t.startswith("r_") else HUMANOID_TRUTH.get(t)
        if want:
            checked += 1
            right += g == want
    return right, checked


if __name__ == "__main__":
    main()

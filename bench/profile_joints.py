"""Where volskel puts the humanoid profile's joints, against the artists' own joints of the same
role, on the real humanoid characters of the datasets.

    python bench/profile_joints.py --dataset data/zeroad --split test --dataset data/stk --split val
    python bench/profile_joints.py ... --posed 8,23,45     # also posed: frames of volskel's walk

With ``--posed``, each humanoid is also posed by its own skin weights (linear blend skinning) in
those frames of volskel's walk retargeted onto its artist's rig (a stride, the arms down and
swinging, the elbows bent, the pelvis turned); the posed artist's joints are the reference.

A character is a humanoid when its artist's rig names both arms and both legs (upper and lower
parts, read through ``volskel.skeleton.aliases``: 0 A.D.'s ``thigh_L``/``forearm_L``, the second
artist set's ``upper_arm.L``/``shin.R``, OpenClonk's ``skeleton_arm_upper.L``) and its dataset
does not label it other than human (OpenClonk's four-legged Wipf names its front legs arms). Each is rigged by the shipped model (rest pose,
default settings). Printed: the share of humanoids whose rig gets the profile, and per profile
joint the distance to the artist's joint of that role in % of the character's height (median,
90th percentile, count), over every named pair. The goal's figures are over the anatomical
joints; the spine's intermediate joints (Spine, Chest, UpperChest) are printed apart: where a rig
puts them is its level of detail, not anatomy (0 A.D.'s artists put ``chest`` at mid-torso, a
long bone below the clavicles; volskel's UpperChest carries the clavicles). The fingers, where
both rigs name them (with ``--detail``, on artists' rigs with five fingers: the humans'
``game_engine``, ``mixamo`` and ``default`` levels), are printed apart too, per finger joint
with both sides together:

    python bench/profile_joints.py --dataset data/humans --split val_mixamo --detail volskel/weights/detail.onnx \
        --granularity reference
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.errors import InputError  # noqa: E402
from volskel.eval.metrics import profile_distances  # noqa: E402
from volskel.io.mesh import load_mesh  # noqa: E402
from volskel.io.rignet import read_rignet  # noqa: E402
from volskel.paths import resolve  # noqa: E402
from volskel.skeleton.aliases import names_a_humanoid, profile_joints  # noqa: E402
from volskel.skeleton.naming import FINGERS, HUMANOID_BONES, HUMANOID_FINGERS, PHALANGES  # noqa: E402

SPINE = ("Spine", "Chest", "UpperChest")


def humanoid(ref) -> bool:
    return names_a_humanoid(profile_joints(ref.names, ref.parents))


def humanoids(datasets: list[str], splits: list[str]):
    """(dataset folder, split, name, artist's rig, mesh) of every humanoid of each split: a rig
    that names both arms and both legs, of a character not labelled otherwise than ``human`` in
    the dataset's meta.json (OpenClonk's four-legged Wipf names its front legs arms)."""
    from volskel.io.dataset import RigDataset

    for folder, split in zip(datasets, splits):
        folder = resolve(folder)  # data/... under $VOLSKEL_HOME, as on the command line
        meta = RigDataset(folder).meta
        for name in json.loads((folder / "split.json").read_text())[split]:
            if meta.get(name, {}).get("category", "human") != "human":
                continue
            ref = read_rignet(folder / "rig_info" / f"{name}.txt")
            if humanoid(ref):
                yield folder, split, name, ref, load_mesh(folder / "obj" / f"{name}.obj")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", action="append", required=True, help="a dataset folder (repeat with --split)")
    ap.add_argument("--split", action="append", required=True, help="its split (train, val, test)")
    ap.add_argument("--json", help="write every character's distances here")
    ap.add_argument("--posed", help="comma-separated frames of the walk to pose each character in")
    ap.add_argument("--detail", help="a detail-stage model (.onnx) added to the coarse tree")
    ap.add_argument("--granularity", choices=("default", "reference"), default="default",
                    help="reference: each character at its artist's rig's own granularity (the level of its fingers)")
    args = ap.parse_args()
    from volskel.data.targets import rig_granularity
    from volskel.defaults import DEFAULT_GRANULARITY
    from volskel.model.runtime import Predictor
    from volskel.pipeline import analyse, run_network_and_extract

    predictor = Predictor(None)
    detail = Predictor(args.detail) if args.detail else None
    frames = [int(f) for f in args.posed.split(",")] if args.posed else []
    if frames:
        from volskel.io.mesh import TriangleMesh
        from volskel.motion.retarget import retarget
        from volskel.motion.walk import walk
        from volskel.skin.pose import pose

        motion = walk()
    rows = []
    for folder, split, name, ref, mesh in humanoids(args.dataset, args.split):
        height = float(np.ptp(mesh.vertices[:, 1]))
        cases = [("rest", mesh, ref)]
        try:  # an artist's rig the walk cannot drive (no hips joint) is measured at rest only
            clip = retarget(ref, motion) if frames else None
        except InputError:
            clip = None
        if clip is not None:
            for f in frames:
                v, posed = pose(mesh.vertices, ref, clip.local_rotations[f], clip.root_translation[f])
                cases.append((f"walk {f}", TriangleMesh(v, mesh.faces), posed))
        for state, m, r in cases:
            feats, plane = analyse(m, predictor.grid)
            g = rig_granularity(feats, r) if args.granularity == "reference" else DEFAULT_GRANULARITY
            pred = run_network_and_extract(feats, plane, predictor, g, detail=detail).skeleton
            named = "LeftUpperArm" in pred.names
            dist = profile_distances(pred, r, height) if named else {}
            rows.append({"set": f"{folder.name}/{split}" + ("" if state == "rest" else " posed"), "name": name,
                         "pose": state, "profile": named, "distances": dist})
            worst = max(dist.items(), key=lambda kv: kv[1]) if dist else ("-", 0.0)
            print(f"{folder.name}/{split:5s} {name:30s} {state:8s} profile {'yes' if named else 'NO ':3s} "
                  f"median {100 * np.median(list(dist.values())) if dist else float('nan'):5.1f}%  "
                  f"worst {worst[0]} {100 * worst[1]:.1f}%", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    sets = sorted({r["set"] for r in rows})
    for s in sets + ["all"]:
        mine = [r for r in rows if s in ("all", r["set"])]
        print(f"\n{s}: {sum(r['profile'] for r in mine)}/{len(mine)} humanoids get the profile")
        all_d = [d for r in mine for k, d in r["distances"].items() if k in HUMANOID_BONES and k not in SPINE]
        if not all_d:
            continue
        print(f"  anatomical joints: median {100 * np.median(all_d):.1f}%, 90th {100 * np.percentile(all_d, 90):.1f}% "
              f"of height ({len(all_d)} pairs; the spine's intermediate joints apart)")
        print("  | joint | median | 90th | n |\n  |---|---|---|---|")
        for role in HUMANOID_BONES:
            d = [r["distances"][role] for r in mine if role in r["distances"]]
            if d:
                print(f"  | {role} | {100 * np.median(d):.1f} | {100 * np.percentile(d, 90):.1f} | {len(d)} |")
        fingers = [(f, p) for f in FINGERS for p in PHALANGES[f]]
        per = {f"{f}{p}": [r["distances"][f"{side}{f}{p}"] for r in mine for side in ("Left", "Right")
                           if f"{side}{f}{p}" in r["distances"]] for f, p in fingers}
        with_fingers = sum(any(k in HUMANOID_FINGERS for k in r["distances"]) for r in mine)
        if any(per.values()):
            print(f"  fingers ({with_fingers}/{len(mine)} characters with named fingers on both rigs):")
            for joint, d in per.items():
                if d:
                    print(f"  | {joint} | {100 * np.median(d):.1f} | {100 * np.percentile(d, 90):.1f} | {len(d)} |")


if __name__ == "__main__":
    main()

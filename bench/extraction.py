"""Extraction rules, measured: each variant of the extraction settings on the validation sets.

    python bench/extraction.py data/zeroad data/synth [--split val] [--limit 40] [--oracle] [--sigma S --threshold T]
                               [--variants NAME,...] [--rigs DIR]

The network runs once per character (or, with --oracle, the maps are rendered from the reference
rig: what the extraction can reach); every variant then re-runs only the extraction and the
scoring. Prints, per dataset, the mean and spread (standard deviation over characters) of the
joint and topology metrics, the mean joint count against the reference's and the extraction time.
``--rigs DIR`` also writes every rig (RigNet text, the input's frame) to DIR/<dataset>/<variant>/<id>.txt,
for ``volskel score DATA DIR/<dataset>/<variant> --split S --bones`` to list its bad bones and detours.
"""

import argparse
import re
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from volskel.eval.metrics import joint_tolerances, score_rig
from volskel.io.dataset import RigDataset
from volskel.io.rignet import write_rignet
from volskel.model.runtime import Predictor
from volskel.pipeline import DEFAULT_GRANULARITY, predict_skeleton, settings_for, shape_query
from volskel.skeleton import extract_skeleton

#: name -> (settings overrides, use the mesh)
VARIANTS = {
    "mask only (no mesh)": ({}, False),
    "mesh bones": ({"drop_outside": "none", "bend": False}, True),
    "+ drop joints in gaps": ({"bend": False}, True),
    "+ bend bones outside (default)": ({}, True),
    "+ drop every joint outside": ({"drop_outside": "all"}, True),
    "drop joints in open parts": ({"open_parts": False}, True),
    "drop tips outside (no pulling)": ({"pull_tips": False}, True),
    "neither: every gap joint dropped": ({"open_parts": False, "pull_tips": False}, True),
    "+ refine": ({"refine": True}, True),
    "refine shift 0.5 voxel": ({"refine": True, "refine_shift": 0.5}, True),
    "refine shift 2 voxels": ({"refine": True, "refine_shift": 2.0}, True),
    "no short-leaf pruning": ({"short_leaf": 0.0}, True),
    "no merging": ({"merge_distance": 0.0}, True),
    "no fork folding": ({"fold_width": 0.0}, True),
}
SHOW = ("cd_j2j", "cd_j2b", "mr_pred", "mr_ref", "iou", "bone_out", "bad_bones", "detour")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--split", default="val")
    ap.add_argument("--limit", type=int, default=40)
    ap.add_argument("--weights")
    ap.add_argument("--granularity", type=float, default=DEFAULT_GRANULARITY)
    ap.add_argument("--oracle", action="store_true", help="maps rendered from the reference rigs")
    ap.add_argument("--variants", help="comma list of variant names (default: all)")
    ap.add_argument("--sigma", type=float, help="soft-NMS width instead of the model's tuned one")
    ap.add_argument("--threshold", type=float, help="soft-NMS threshold instead of the model's tuned one")
    ap.add_argument("--rigs", help="write every variant's rigs under this folder")
    args = ap.parse_args()
    predictor = Predictor(args.weights)
    base = settings_for(predictor, sigma=args.sigma, threshold=args.threshold)
    variants = {k: v for k, v in VARIANTS.items() if not args.variants or k in args.variants.split(",")}
    for root in args.data:
        data = RigDataset(root)
        ids = data.ids(args.split)[: args.limit]
        cached = []
        for mid in ids:
            mesh, ref = data.load(mid)
            pred = predict_skeleton(mesh, predictor, args.granularity, replace(base, threshold=0.99))
            f = pred.features
            jp, bp = pred.joint_prob, pred.bone_prob
            if args.oracle:
                from volskel.data.targets import bone_map, joint_map

                canon = ref.with_positions(f.normalization.to_canonical(ref.positions))
                jp, bp = joint_map(f.grid, canon), bone_map(f.grid, canon)
            v, fa = np.asarray(mesh.vertices), np.asarray(mesh.faces)
            cached.append((pred, jp, bp, ref, v, fa, joint_tolerances(ref, v, fa)))
        print(f"\n## {root} ({args.split}, {len(ids)} characters{', oracle maps' if args.oracle else ''})\n")
        print("| variant | " + " | ".join(SHOW) + " | joints (ref) | extraction s |")
        print("|---" * (len(SHOW) + 3) + "|")
        for name, (over, use_mesh) in variants.items():
            s = replace(base, **over)
            rows, joints, secs = [], [], []
            out = Path(args.rigs) / Path(root).name / re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-") if args.rigs else None
            if out:
                out.mkdir(parents=True, exist_ok=True)
            for mid, (pred, jp, bp, ref, v, fa, tol) in zip(ids, cached):
                f = pred.features
                t0 = time.perf_counter()
                canon = extract_skeleton(jp, bp, f.mask, f.grid, pred.plane, s,
                                         shape_query(f) if use_mesh else None, f.surface if use_mesh else None)
                secs.append(time.perf_counter() - t0)
                skel = canon.with_positions(f.normalization.to_input(canon.positions))
                if out:
                    write_rignet(skel, out / f"{mid}.txt")
                rows.append(score_rig(skel, ref, v, fa, tol).to_dict())
                joints.append((len(skel), len(ref)))
            cells = []
            for k in SHOW:
                x = 100 * np.array([r[k] for r in rows])
                cells.append(f"{x.mean():.2f} ± {x.std():.1f}")
            j = np.array(joints)
            print(f"| {name} | " + " | ".join(cells) + f" | {j[:, 0].mean():.1f} ({j[:, 1].mean():.1f}) | "
                  f"{np.median(secs):.3f} |")


if __name__ == "__main__":
    main()

"""The skin-weight table of docs/evaluation.md: volskel, Blender's automatic weights (bone heat,
when Debian's blender is installed) and the artists' own weights on each set's reference
skeletons, means in % (L1 as is), with the spread over characters of volskel's and bone heat's
precision, L1 and mean deformation (10th-90th percentile).

    python bench/skin_table.py [--sets data/zeroad:test,data/stk:val,data/synth:val:20] [--json out.json]

A set is PATH:SPLIT[:FIRST] (FIRST: only the split's first models). About 2 s a model with Blender.
"""

import argparse
import json

import numpy as np

from volskel.eval.skinning import SKIN_COLUMNS, evaluate_skinning
from volskel.io.dataset import RigDataset

COLUMNS = ("skin_prec", "skin_rec", "skin_l1", "deform_mean", "deform_max", "stretch", "bleed", "torso_arm",
           "influences", "top_weight", "unweighted")
PERCENT = {"skin_prec", "skin_rec", "deform_mean", "deform_max", "stretch", "bleed", "torso_arm", "unweighted"}
SPREAD = ("skin_prec", "skin_l1", "deform_mean")
assert set(COLUMNS) <= set(SKIN_COLUMNS), "a column the skinning evaluation does not score"


def cell(metric: str, x) -> str:
    if x is None:
        return "–"
    return f"{100 * x:.2f}" if metric in PERCENT else f"{x:.3f}" if metric == "skin_l1" else f"{x:.2f}"


def spread(per_model: dict, metric: str) -> str:
    vals = np.array([r[metric] for r in per_model.values() if r.get(metric) is not None])
    if not len(vals):
        return "–"
    lo, hi = np.percentile(vals, [10, 90])
    return f"{cell(metric, lo)}–{cell(metric, hi)}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default="data/zeroad:test,data/stk:val,data/synth:val:20")
    ap.add_argument("--methods", default="volskel,bone-heat,reference")
    ap.add_argument("--json")
    args = ap.parse_args()
    out = {}
    print("| set (models) | method | " + " | ".join(c for c in COLUMNS) + " | artists' stretch | no solution | "
          + " | ".join(f"{m} p10–p90" for m in SPREAD) + " |")
    print("|" + "---|" * (len(COLUMNS) + 5 + len(SPREAD)))
    for spec in args.sets.split(","):
        path, split, *first = spec.split(":")
        data = RigDataset(path)
        ids = data.ids(split)[: int(first[0])] if first else None
        r = evaluate_skinning(data, split, args.methods.split(","), ids=ids, show_progress=False)
        out[spec] = {m: {"mean": s["mean"], "count": s["count"], "no_solution": s["no_solution"],
                         "with_unweighted": s["with_unweighted"], "failures": s["failures"]}
                     for m, s in r["methods"].items()}
        for name, s in r["methods"].items():
            m = s["mean"]
            print(f"| {path} {split} ({s['count']}) | {name} | " + " | ".join(cell(c, m.get(c)) for c in COLUMNS)
                  + f" | {cell('stretch', m.get('stretch_ref'))} | {s['no_solution']} | "
                  + " | ".join(spread(s["per_model"], c) for c in SPREAD) + " |", flush=True)
        for note in r["notes"]:
            print(f"*{note}*")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()

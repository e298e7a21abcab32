"""Does the granularity control change the level of detail? The model's joint count per character
at a sweep of granularity values, and at each reference rig's own value.

    python bench/granularity.py data/zeroad data/stk data/synth [--split val] [--limit 40] [--weights W] [--detail D]

Features and symmetry are computed once per character; the network and the extraction run once
per value. Prints, per dataset, each character's counts and three shares (the model issue's
goals): counts that never rise from the finest to the coarsest value, a finest ÷ coarsest count
of at least 2, and a count at the reference's own granularity within 20% of the reference's.
Then the rigs' mean scores at the default granularity and at each reference's own: what the
control gives when it is set to the artist's level of detail (the granularity ablation's question).
"""

import argparse

import numpy as np

from volskel.data.targets import rig_granularity
from volskel.defaults import DEFAULT_GRANULARITY
from volskel.eval.metrics import joint_tolerances, score_rig
from volskel.io.dataset import RigDataset
from volskel.model.runtime import Predictor
from volskel.pipeline import analyse, run_network_and_extract

SWEEP = (0.005, 0.01, 0.02, 0.04, 0.08)
SCORES = ("cd_j2j", "mr_pred", "mr_ref", "iou", "bad_bones", "detour")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--split", default="val")
    ap.add_argument("--limit", type=int, default=40)
    ap.add_argument("--weights")
    ap.add_argument("--detail", help="a detail-stage model to add to the coarse tree")
    args = ap.parse_args()
    predictor = Predictor(args.weights)
    detail = Predictor(args.detail) if args.detail else None
    print(f"granularity sweep {SWEEP}; weights {args.weights or 'shipped'}")
    for root in args.data:
        data = RigDataset(root)
        ids = data.ids(args.split)[: args.limit]
        monotone, ranged, matched = [], [], []
        scores = {"default g": [], "reference's g": []}
        print(f"\n{root} {args.split} ({len(ids)} characters)")
        print(f"  {'character':<28s} " + " ".join(f"{g:>6}" for g in SWEEP) + "   ref g   at ref   ref")
        for mid in ids:
            mesh, ref = data.load(mid)
            feats, plane = analyse(mesh, predictor.grid)
            rigs = {g: run_network_and_extract(feats, plane, predictor, g, detail=detail).skeleton
                    for g in dict.fromkeys((*SWEEP, DEFAULT_GRANULARITY))}
            counts = [len(rigs[g]) for g in SWEEP]
            g_ref = rig_granularity(feats, ref)
            at_ref = run_network_and_extract(feats, plane, predictor, g_ref, detail=detail).skeleton
            v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
            tol = joint_tolerances(ref, v, f)
            for key, rig in zip(scores, (rigs[DEFAULT_GRANULARITY], at_ref)):
                scores[key].append({**score_rig(rig, ref, v, f, tol).to_dict(), "joints": len(rig)})
            monotone.append(all(b <= a for a, b in zip(counts, counts[1:])))
            ranged.append(counts[0] >= 2 * counts[-1])
            matched.append(abs(len(at_ref) - len(ref)) <= 0.2 * len(ref))
            print(f"  {mid[:28]:<28s} " + " ".join(f"{n:>6d}" for n in counts) + f"  {g_ref:6.4f}  {len(at_ref):6d}  {len(ref):4d}")
        print(f"  never rising {np.mean(monotone):.0%}, finest/coarsest >= 2 {np.mean(ranged):.0%}, "
              f"within 20% of the reference at its own g {np.mean(matched):.0%}")
        for key, rows in scores.items():
            print(f"  at the {key + ':':<15s} " + ", ".join(f"{k} {100 * np.mean([r[k] for r in rows]):.2f}" for k in SCORES)
                  + f" (%), {np.mean([r['joints'] for r in rows]):.1f} joints")


if __name__ == "__main__":
    main()

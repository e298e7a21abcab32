"""What the detail stage can reach: the skeletons of perfect maps (the reference rig's own
targets, ``eval.oracle``) through the extraction, with and without the detail cubes, beside the
shipped model's coarse tree with and without perfect cubes.

    python bench/detail_oracle.py data/humans data/zeroad data/stk --split val --limit 40

Rows per dataset and group (a human's artist level, or the category): CD-J2J, MR-ref, IoU (%) and
joints (predicted / reference), mean over the rigs, each at the shipped extraction settings.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.eval.metrics import score_rig  # noqa: E402
from volskel.eval.oracle import OracleNet  # noqa: E402
from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.model.runtime import Predictor  # noqa: E402
from volskel.pipeline import analyse, run_network_and_extract  # noqa: E402

KEYS = ("cd_j2j", "mr_ref", "iou")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", nargs="+")
    ap.add_argument("--split", default="val")
    ap.add_argument("--limit", type=int, default=40)
    ap.add_argument("--size", type=int, default=32, help="voxels per cube edge")
    args = ap.parse_args()
    model = Predictor(None)
    for root in args.data:
        data = RigDataset(root)
        rows = []
        last = (None, None)
        for mid in data.ids(args.split)[: args.limit]:
            mesh, ref = data.load(mid)
            key = data.mesh_path(mid)
            feats, plane = last[1] if last[0] == key else analyse(mesh, model.grid)
            last = (key, (feats, plane))
            canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
            coarse = OracleNet(canon, feats.grid, model.extraction)
            cubes = OracleNet(canon, None, size=args.size)
            g = float(data.meta.get(mid, {}).get("granularity", 0.02) or 0.02)
            runs = {"oracle": run_network_and_extract(feats, plane, coarse, g),
                    "oracle + oracle cubes": run_network_and_extract(feats, plane, coarse, g, detail=cubes),
                    "shipped": run_network_and_extract(feats, plane, model, g),
                    "shipped + oracle cubes": run_network_and_extract(feats, plane, model, g, detail=cubes)}
            m = data.meta.get(mid, {})
            for name, pred in runs.items():
                s = score_rig(pred.skeleton, ref, mesh.vertices, mesh.faces).to_dict()
                rows.append({"group": m.get("level", m.get("category", "other")), "run": name,
                             "joints": len(pred.skeleton), "ref": len(ref)} | {k: s[k] for k in KEYS})
        print(f"\n{root} {args.split} ({len({r['group'] for r in rows})} groups), at each rig's granularity")
        print("| group | run | n | CD-J2J | MR-ref | IoU | joints / ref |\n|---|---|---|---|---|---|---|")
        for group in sorted({r["group"] for r in rows}) + ["all"]:
            for name in runs:
                mine = [r for r in rows if r["run"] == name and group in ("all", r["group"])]
                cells = " | ".join(f"{100 * np.mean([r[k] for r in mine]):.1f}" for k in KEYS)
                print(f"| {group} | {name} | {len(mine)} | {cells} | "
                      f"{np.mean([r['joints'] for r in mine]):.0f} / {np.mean([r['ref'] for r in mine]):.0f} |")


if __name__ == "__main__":
    main()

"""The shipped model on a dataset's split, rest pose and posed copies side by side, per level of
detail (the humans) or per category: the baseline the model issue measures against.

    python bench/set_baseline.py data/humans --split val --json humans_val.json
    python bench/set_baseline.py data/zeroad --split test
    python bench/set_baseline.py data/humans --weights runs/cpu-48-humans/best.pt --granularity reference

``--weights``: a model other than the shipped one (a checkpoint, best.pt or an exported .onnx).
``--detail``: a detail-stage model added to the coarse tree (``pipeline.add_detail``).
``--granularity reference``: predict each rig at its own granularity (the paper's definition,
measured on the mesh) instead of the default 0.02: what the control gives when it is set to the
artist's level of detail.

One prediction per distinct mesh (the levels of a human body share theirs), default settings;
each is scored against every rig of that mesh. Printed per group: mean and, in brackets, the
10th-90th percentiles over characters, of CD-J2J (% of the longest bounding-box side), MR-pred,
MR-ref, IoU (%), bad bones, detour (% of bones), and the joint counts (predicted / reference).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.eval.metrics import score_rig  # noqa: E402
from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.io.rignet import read_rignet  # noqa: E402

SHOWN = (("cd_j2j", "CD-J2J"), ("mr_pred", "MR-pred"), ("mr_ref", "MR-ref"), ("iou", "IoU"),
         ("bad_bones", "bad bones"), ("detour", "detour"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data")
    ap.add_argument("--split", default="val")
    ap.add_argument("--json", help="write every model's scores here")
    ap.add_argument("--limit", type=int, help="only the first N meshes of each pose")
    ap.add_argument("--weights", help="model weights (default: the shipped model)")
    ap.add_argument("--granularity", default="default",
                    help="default (0.02), reference (each rig's own), or a number for every mesh")
    ap.add_argument("--detail", help="a detail-stage model (.onnx, or a run's best.pt) to add to the coarse tree")
    args = ap.parse_args()
    from volskel.data.targets import rig_granularity
    from volskel.defaults import DEFAULT_GRANULARITY
    from volskel.model.runtime import Predictor
    from volskel.pipeline import analyse, run_network_and_extract

    data = RigDataset(args.data)
    predictor = Predictor(args.weights)
    detail = Predictor(args.detail) if args.detail else None
    # one granularity for every mesh; reference mode sets each rig's own below
    g = DEFAULT_GRANULARITY if args.granularity in ("default", "reference") else float(args.granularity)
    rows = []
    for pose, split in (("rest", args.split), ("posed", f"{args.split}_posed")):
        if split not in data.splits:
            print(f"(no {split} split: run volskel data pose {args.data} --splits {args.split})")
            continue
        by_mesh: dict[str, list[str]] = {}
        for mid in data.ids(split):
            by_mesh.setdefault(hashlib.sha1(data.mesh_path(mid).read_bytes()).hexdigest(), []).append(mid)
        meshes = list(by_mesh.values())[: args.limit]
        t0 = time.perf_counter()
        for ids in meshes:
            mesh, _ = data.load(ids[0])
            feats, plane = analyse(mesh, predictor.grid)
            if args.granularity != "reference":
                pred = run_network_and_extract(feats, plane, predictor, g, detail=detail).skeleton
            for mid in ids:
                ref = read_rignet(data.rig_path(mid), n_vertices=len(mesh.vertices))
                if args.granularity == "reference":
                    g = rig_granularity(feats, ref)
                    g = g if np.isfinite(g) else DEFAULT_GRANULARITY
                    pred = run_network_and_extract(feats, plane, predictor, g, detail=detail).skeleton
                m = data.meta.get(mid, {})
                s = score_rig(pred, ref, mesh.vertices, mesh.faces).to_dict()
                rows.append({"id": mid, "pose": pose, "group": m.get("level", m.get("category", "other")),
                             "joints_pred": len(pred), "joints_ref": len(ref), "granularity": g} | s)
        print(f"{pose}: {len(meshes)} meshes in {time.perf_counter() - t0:.0f} s", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    groups = sorted({r["group"] for r in rows})
    print(f"\n{args.data} {args.split}, weights {args.weights or 'shipped'}, detail {args.detail or 'none'}, "
          f"{args.granularity} granularity:"
          " mean [10th-90th percentile]")
    print("| group | pose | n | " + " | ".join(n for _, n in SHOWN) + " | joints pred / ref |")
    print("|---|---|---|" + "---|" * len(SHOWN) + "---|")
    for g in groups + ["all"]:
        for pose in ("rest", "posed"):
            mine = [r for r in rows if r["pose"] == pose and g in ("all", r["group"])]
            if not mine:
                continue
            cells = []
            for key, _ in SHOWN:
                x = 100 * np.array([r[key] for r in mine])
                cells.append(f"{x.mean():.1f} [{np.percentile(x, 10):.1f}-{np.percentile(x, 90):.1f}]")
            jp, jr = np.mean([r["joints_pred"] for r in mine]), np.mean([r["joints_ref"] for r in mine])
            print(f"| {g} | {pose} | {len(mine)} | " + " | ".join(cells) + f" | {jp:.0f} / {jr:.0f} |")


if __name__ == "__main__":
    main()

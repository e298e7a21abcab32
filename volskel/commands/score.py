"""``volskel score DATA PRED_DIR``: metrics of predicted RigNet rigs against a dataset."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def score_predictions(data, pred_dir: Path, split: str | None = None, progress=True) -> dict:
    """Score ``pred_dir/<id>.txt`` for every model of the RigDataset ``data`` (or one split).

    Returns {"mean": {metric: value}, "per_model": {id: {...}}, "failures": [{"id", "reason"}]};
    a missing or unreadable prediction is a failure scored with the worst values.
    """
    from ..errors import VolskelError
    from ..eval.metrics import METRICS, RigScore, score_rig
    from ..io.rignet import read_rignet
    from ..util import progress as bar

    per_model, failures = {}, []
    ids = data.ids(split)
    for model_id in bar(ids, desc="scoring", unit="model", disable=None if progress else True):
        mesh, ref = data.load(model_id)
        p = pred_dir / f"{model_id}.txt"
        try:
            pred = read_rignet(p)
            s = score_rig(pred, ref, mesh.vertices, mesh.faces)
            row = s.to_dict() | {"joints_pred": len(pred), "joints_ref": len(ref)}
        except VolskelError as exc:
            failures.append({"id": model_id, "reason": str(exc)})
            row = RigScore.worst().to_dict() | {"joints_pred": 0, "joints_ref": len(ref), "failed": True}
        row["category"] = data.category(model_id)
        per_model[model_id] = row
    mean = {k: float(np.mean([r[k] for r in per_model.values()])) if per_model else float("nan") for k in METRICS}
    return {"mean": mean, "per_model": per_model, "failures": failures, "count": len(per_model)}


def format_table(result: dict, per_model: bool = True) -> str:
    from ..eval.metrics import METRICS

    head = f"{'model':<28s} {'J':>7s} " + " ".join(f"{m:>8s}" for m in METRICS)
    lines = [head, "-" * len(head)]
    if per_model:
        for mid, r in result["per_model"].items():
            js = f"{r['joints_pred']}/{r['joints_ref']}"
            lines.append(f"{mid[:28]:<28s} {js:>7s} " + " ".join(f"{r[m]:8.4f}" for m in METRICS)
                         + ("  FAILED" if r.get("failed") else ""))
        lines.append("-" * len(head))
    lines.append(f"{'mean (' + str(result['count']) + ' models)':<28s} {'':>7s} "
                 + " ".join(f"{result['mean'][m]:8.4f}" for m in METRICS))
    if result["failures"]:
        lines.append(f"{len(result['failures'])} failed: " + ", ".join(f["id"] for f in result["failures"]))
    return "\n".join(lines)


def cmd_score(args) -> int:
    from ..errors import InputError
    from ..io.dataset import RigDataset
    from ..util import write_text_atomic

    data = RigDataset(args.data)
    pred_dir = Path(args.pred_dir)
    if not pred_dir.is_dir():
        raise InputError(f"no such folder: {pred_dir}")
    result = score_predictions(data, pred_dir, args.split)
    print(format_table(result, per_model=not args.quiet))
    if args.json:
        write_text_atomic(args.json, json.dumps(result, indent=1))
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("score", parents=[common], help="score predicted rigs against a RigNet-layout dataset",
                       description="Score PRED_DIR/<id>.txt (RigNet text) against DATA/rig_info/<id>.txt: "
                                   "CD-J2J, CD-J2B, CD-B2B (/ longest bbox side), MR-pred, MR-ref, joint IoU, "
                                   "precision, recall. Missing predictions count as failures with the worst values.")
    p.add_argument("data", help="dataset folder with obj/ and rig_info/")
    p.add_argument("pred_dir", help="folder of predicted <id>.txt rigs")
    p.add_argument("--split", help="score only this split (split.json or <split>_final.txt)")
    p.add_argument("--json", help="write the scores as JSON (mean, per_model, failures)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the mean row")
    p.set_defaults(func=cmd_score)

"""``volskel score DATA PRED_DIR``: metrics of predicted RigNet rigs against a dataset."""

from __future__ import annotations

import json
from pathlib import Path


def score_predictions(data, pred_dir: Path, split: str | None = None, progress=True, bones: bool = False,
                      skin: bool = False) -> dict:
    """Score ``pred_dir/<id>.txt`` for every model of the RigDataset ``data`` (or one split).

    Returns {"mean": {metric: value}, "per_category": {category: {metric: value, "count"}},
    "per_model": {id: {...}}, "failures": [{"id", "reason"}], "reference": {"bone_out", "bad_bones"}
    (the reference rigs' own means)}; a missing or unreadable prediction is a failure scored with
    the worst values. With ``bones``, each model's row also lists its bad bones and detours
    (:func:`flagged_bones`) under "bones". A prediction with skin lines gets "stretch" (its own
    weights under the skinning metrics' random poses; the mean under "stretch"). With ``skin``,
    "skinning" holds volskel's weights on the reference skeletons against the artists'
    (:func:`volskel.eval.skinning.evaluate_skinning`).
    """
    import numpy as np

    from ..errors import VolskelError
    from ..eval.metrics import METRICS, RigScore, bones_outside, own_stretch, score_rig
    from ..eval.skinning import evaluate_skinning
    from ..io.rignet import read_rignet
    from ..util import progress as bar

    per_model, failures = {}, []
    ids = data.ids(split)
    broken = []
    for model_id in bar(ids, desc="scoring", unit="model", disable=None if progress else True):
        try:
            mesh, ref = data.load(model_id)
        except VolskelError as exc:  # a broken reference: listed, not scored
            broken.append({"id": model_id, "reason": str(exc)})
            continue
        p = pred_dir / f"{model_id}.txt"
        try:
            pred = read_rignet(p, n_vertices=len(mesh.vertices))
            s = score_rig(pred, ref, mesh.vertices, mesh.faces)
            row = s.to_dict() | {"joints_pred": len(pred), "joints_ref": len(ref)}
            if pred.weights is not None and pred.weights.nnz:  # its own weights: no reference to compare
                row["stretch"] = own_stretch(pred, mesh.vertices, mesh.faces)
            if bones:
                row["bones"] = flagged_bones(pred, ref, mesh.vertices, mesh.faces)
        except VolskelError as exc:
            failures.append({"id": model_id, "reason": str(exc)})
            row = RigScore.worst().to_dict() | {"joints_pred": 0, "joints_ref": len(ref), "failed": True}
        row["category"] = data.category(model_id)
        row["ref_bone_out"], row["ref_bad_bones"] = bones_outside(ref, mesh.vertices, mesh.faces)
        per_model[model_id] = row
    rows = list(per_model.values())
    stretched = [r["stretch"] for r in rows if "stretch" in r]
    mean = lambda rs, keys: {k: float(np.mean([r[k] for r in rs])) if rs else None for k in keys}  # noqa: E731
    cats = sorted({r["category"] for r in rows})
    return {"mean": mean(rows, METRICS),
            "per_category": {c: mean([r for r in rows if r["category"] == c], METRICS)
                             | {"count": sum(r["category"] == c for r in rows)} for c in cats},
            "reference": {k: v for k, v in zip(("bone_out", "bad_bones"),
                                                mean(rows, ("ref_bone_out", "ref_bad_bones")).values())},
            "per_model": per_model, "failures": failures, "broken_references": broken, "count": len(per_model),
            "stretch": float(np.mean(stretched)) if stretched else None,
            "skinning": evaluate_skinning(data, split, ["volskel"], show_progress=progress) if skin else None}



def flagged_bones(pred, ref, vertices, faces) -> list[dict]:
    """The bad bones and detours of ``pred`` (both rigs in the mesh's frame), by joint names: each
    {"parent", "child", "length" (/ the longest bbox side), "outside" (share of its samples),
    "bad", "detour", "reference_path" (/ the same side), "near" (the reference joints nearest its
    two ends)}, bad or detour ones only."""
    import numpy as np

    from ..eval.metrics import BAD_BONE_OUTSIDE, bone_outside_fractions, detour_limit, model_scale, reference_paths

    v = np.asarray(vertices, dtype=np.float64)
    scale = model_scale(v, faces)
    b = pred.bones
    if not len(b):
        return []
    outside = bone_outside_fractions(pred, v, faces)
    length = np.linalg.norm(pred.positions[b[:, 0]] - pred.positions[b[:, 1]], axis=1)
    path = reference_paths(pred, ref, scale)
    detour = path > detour_limit(length, scale)
    nearest = np.argmin(np.linalg.norm(pred.positions[:, None] - ref.positions[None], axis=-1), axis=1)
    return [{"parent": pred.names[p], "child": pred.names[c], "length": float(length[k] / scale),
             "outside": float(outside[k]), "bad": bool(outside[k] > BAD_BONE_OUTSIDE), "detour": bool(detour[k]),
             "reference_path": float(path[k] / scale), "near": [ref.names[nearest[p]], ref.names[nearest[c]]]}
            for k, (p, c) in enumerate(b) if outside[k] > BAD_BONE_OUTSIDE or detour[k]]


def format_bones(result: dict) -> str:
    """Each model's flagged bones, one line each (models without any are left out)."""
    lines = ["bad bones (more than 25% outside the mesh) and detours (the reference tree joins the ends "
             "by a path longer than 2 x the bone + 5%); lengths in % of the longest bbox side:"]
    for mid, r in result["per_model"].items():
        flagged = r.get("bones") or []
        if not flagged:
            continue
        lines.append(f"  {mid}")
        for f in flagged:
            kind = "+".join(k for k in ("bad", "detour") if f[k])
            lines.append(f"    {kind:<10s} {f['parent']} -> {f['child']}: {100 * f['length']:.1f}% long, "
                         f"{100 * f['outside']:.0f}% outside, reference path {100 * f['reference_path']:.1f}% "
                         f"({f['near'][0]} .. {f['near'][1]})")
    if len(lines) == 1:
        lines.append("  none")
    return "\n".join(lines)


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
    if not result["count"]:
        lines.append("no models")
        return "\n".join(lines)
    lines.append(f"{'mean (' + str(result['count']) + ' models)':<28s} {'':>7s} "
                 + " ".join(f"{result['mean'][m]:8.4f}" for m in METRICS))
    ref = result["reference"]
    lines.append(f"reference rigs: bone_out {ref['bone_out']:.4f}, bad_bones {ref['bad_bones']:.4f}")
    if result["failures"]:
        lines.append(f"{len(result['failures'])} failed: " + ", ".join(f["id"] for f in result["failures"]))
    if result.get("broken_references"):
        lines.append("not scored (broken reference): " + ", ".join(f"{b['id']} ({b['reason']})"
                                                               for b in result["broken_references"]))
    return "\n".join(lines)


def cmd_score(args) -> int:
    from ..errors import InputError
    from ..io.dataset import RigDataset
    from ..util import write_text_atomic

    from ..paths import resolve

    data = RigDataset(args.data)
    pred_dir = resolve(args.pred_dir)
    if not pred_dir.is_dir():
        raise InputError(f"no such folder: {pred_dir}")
    result = score_predictions(data, pred_dir, args.split, bones=args.bones, skin=args.skin)
    print(format_table(result, per_model=not args.quiet))
    if result["stretch"] is not None:
        print(f"predicted weights: {100 * result['stretch']:.2f}% of edges stretched > 2x under random poses")
    if result["skinning"]:
        from ..eval.skinning import skin_table

        print(skin_table(result["skinning"]))
    if args.bones:
        print(format_bones(result))
    if args.json:
        write_text_atomic(args.json, json.dumps(result, indent=1))
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("score", parents=[common], help="score predicted rigs against a RigNet-layout dataset",
                       description="Score PRED_DIR/<id>.txt (RigNet text) against DATA/rig_info/<id>.txt: "
                                   "CD-J2J, CD-J2B, CD-B2B (/ longest bbox side), MR-pred, MR-ref, joint IoU, "
                                   "precision, recall, and the topology metrics bone_out (share of bone length "
                                   "outside the mesh), bad_bones (bones > 25% outside) and detour (bones whose ends "
                                   "the reference tree joins by a far longer path); the reference rigs' own "
                                   "bone_out and bad_bones too. Missing predictions count as failures with the "
                                   "worst values.")
    p.add_argument("data", help="dataset folder with obj/ and rig_info/")
    p.add_argument("pred_dir", help="folder of predicted <id>.txt rigs")
    p.add_argument("--split", help="score only this split (split.json or <split>_final.txt)")
    p.add_argument("--json", help="write the scores as JSON (mean, per_model, failures)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the mean row")
    p.add_argument("--bones", action="store_true",
                   help="also list each model's bad bones and detours by joint names (and in --json)")
    p.add_argument("--skin", action="store_true",
                   help="also score volskel's skin weights on the reference skeletons against the artists' "
                        "(influence precision/recall, L1, deformation under random poses, stretch, bleed)")
    p.set_defaults(func=cmd_score)

"""Tune the extraction settings (soft-NMS σ and stop threshold) of a model on validation data.

The network runs once per model; every (σ, t) pair then re-runs only the extraction and the
scoring. Objective: among the settings whose share of bad bones (bones more than 25% outside the
mesh) is no higher than the reference rigs' own on the same characters, the lowest mean CD-J2J
(the field's headline metric); among the settings within 5% of it, the one with the highest joint
IoU — CD-J2J alone barely penalizes surplus joints, IoU does, so this picks the accurate setting
with a sensible joint count, and never one whose fewer, longer bones cut through the air.
Before all that, a setting's joint count must be within 25% of the reference rigs', as the
geometric mean over datasets of each one's ratio of mean joint counts: on the seated STK drivers
CD-J2J keeps falling as joints multiply, and without the bound the pick had 2–5× the artists'
joints there (docs/training.md). Not on every dataset: at the one granularity tuned for, no setting
is within 25% on both 0 A.D. and STK (STK's artists rig coarser at the same thickness, a
difference g cannot express), so the bound balances the sources instead.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from ..util import progress, write_text_atomic

SIGMAS = (1.5, 2.0, 2.5, 3.5, 4.5, 5.5, 7.0)
THRESHOLDS = (0.005, 0.013, 0.03, 0.06, 0.1, 0.2, 0.35, 0.5, 0.65)


def tune_extraction(datasets: list, split: str, predictor, granularity: float = 0.02, limit: int | None = None,
                    sigmas=SIGMAS, thresholds=THRESHOLDS) -> dict:
    """Grid search of (sigma, threshold) over one split of several RigDatasets (at most ``limit``
    models each). Metrics are averaged per dataset, then over datasets, so each dataset weighs the
    same however many models it has: a large procedural validation set does not outvote the
    artist-rigged one. Returns {"best": {...}, "table": [...], ...}."""
    from ..pipeline import predict_skeleton, shape_query
    from ..skeleton import ExtractionSettings, extract_skeleton
    from .metrics import bones_outside, joint_tolerances, score_rig

    items = [(d, i) for d in datasets for i in d.ids(split)[:limit]]
    cached = []
    for data, model_id in progress(items, desc="network", unit="model"):
        mesh, ref = data.load(model_id)
        pred = predict_skeleton(mesh, predictor, granularity, ExtractionSettings(threshold=0.99))
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        cached.append((datasets.index(data), pred, ref, v, f, joint_tolerances(ref, v, f)))
    table = []
    for sigma, t in progress(list(itertools.product(sigmas, thresholds)), desc="settings", unit="setting"):
        s = ExtractionSettings(sigma=sigma, threshold=t)
        scores = []
        for _, pred, ref, v, f, tol in cached:
            f_ = pred.features
            canon = extract_skeleton(pred.joint_prob, pred.bone_prob, f_.mask, f_.grid, pred.plane, s, shape_query(f_),
                                     f_.surface)
            skel = canon.with_positions(pred.features.normalization.to_input(canon.positions))
            scores.append(score_rig(skel, ref, v, f, tol).to_dict() | {"joints": len(skel), "ref_joints": len(ref)})
        which = [c[0] for c in cached]
        row = {"sigma": sigma, "threshold": t} | mean_over_datasets(scores, which)
        row["per_dataset"] = {str(datasets[d].root): mean_over_datasets([x for x, w in zip(scores, which) if w == d],
                                                                        [d] * which.count(d))
                              for d in sorted(set(which))}
        table.append(row)
    which = [c[0] for c in cached]
    ref_bad = mean_over_datasets([{"bad_bones": bones_outside(c[2], c[3], c[4])[1]} for c in cached], which)["bad_bones"]
    best = pick_best(table, max_bad_bones=ref_bad)
    return {"best": best, "table": table, "split": split, "models": len(items), "granularity": granularity,
            "reference_bad_bones": ref_bad}


def mean_over_datasets(scores: list[dict], dataset: list[int]) -> dict:
    """Mean of each metric per dataset (``dataset[i]`` is score i's), then the mean of those."""
    which = np.asarray(dataset)
    return {k: float(np.mean([np.mean([x[k] for x, w in zip(scores, which) if w == d]) for d in np.unique(which)]))
            for k in scores[0]}


JOINT_COUNT_RATIO = 1.25  # the most a setting's joint count may differ from the reference's, as a factor


def joint_count_ratio(row: dict) -> float:
    """The row's mean joint count over the reference rigs', per dataset, as the geometric mean
    over its datasets (1.0: equal; 2.0: twice as many; 0.5: half). Without per-dataset counts: 1.0."""
    sets = [r for r in row.get("per_dataset", {}).values() if r.get("ref_joints")]
    return float(np.exp(np.mean([np.log(max(r["joints"], 1.0) / r["ref_joints"]) for r in sets]))) if sets else 1.0


def pick_best(table: list[dict], slack: float = 0.05, max_bad_bones: float | None = None,
              joint_ratio: float | None = JOINT_COUNT_RATIO) -> dict:
    """The row of highest joint IoU among those whose CD-J2J is within ``slack`` of the lowest,
    considering only rows whose joint count is within a factor ``joint_ratio`` of the reference's
    (``joint_count_ratio``; if none is, the nearest row's) and then only rows with at most
    ``max_bad_bones`` bad bones (all rows if none has)."""
    if joint_ratio is not None:
        errors = [abs(np.log(joint_count_ratio(r))) for r in table]
        bound = max(np.log(joint_ratio), min(errors))
        table = [r for r, e in zip(table, errors) if e <= bound + 1e-12]
    if max_bad_bones is not None:
        ok = [r for r in table if r["bad_bones"] <= max_bad_bones + 1e-12]
        table = ok or table
    lowest = min(r["cd_j2j"] for r in table)
    near = [r for r in table if r["cd_j2j"] <= lowest * (1 + slack)]
    return max(near, key=lambda r: (r["iou"], -r["cd_j2j"]))


def save_tuned(model_path: Path, result: dict) -> None:
    """Record the best settings in the model's JSON (``extraction``) so every runtime uses them."""
    meta_path = model_path.with_suffix(".json")
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    meta["extraction"] = {"sigma": result["best"]["sigma"], "threshold": result["best"]["threshold"]}
    meta["extraction_tuning"] = {k: result[k] for k in ("split", "models", "granularity", "reference_bad_bones")} | {
        k: result["best"][k] for k in ("cd_j2j", "mr_ref", "iou", "bad_bones")} | {
        "per_dataset": {d: {k: r[k] for k in ("cd_j2j", "mr_ref", "iou", "bad_bones", "joints", "ref_joints")}
                        for d, r in result["best"]["per_dataset"].items()}}
    write_text_atomic(meta_path, json.dumps(meta, indent=1))

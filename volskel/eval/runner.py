"""Run skeletonization methods over a dataset and score them: ``volskel eval``."""

from __future__ import annotations

import json
import signal
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..io.rignet import write_rignet
from ..rig import Skeleton
from ..util import progress, write_text_atomic
from .metrics import METRICS, RigScore, joint_tolerances, score_rig

BASELINES = ("mcf", "thinning", "volskel-euclidean")
#: The reference rig scored as a method: its own bone_out and bad_bones (game meshes are layered
#: and open, so artist bones leave the surface too); its joint metrics are exact by definition.
REFERENCE = "reference"


@contextmanager
def time_limit(seconds: float):
    """Raise TimeoutError when the block runs longer than ``seconds`` (Unix main thread)."""
    def fire(signum, frame):
        raise TimeoutError(f"over {seconds:g} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def make_method(name: str, predictor=None, granularity: float = 0.02):
    """A function (mesh, reference) -> Skeleton in the mesh's frame, for a method name."""
    if name == REFERENCE:
        return lambda mesh, ref: Skeleton(ref.names, ref.positions, ref.parents)
    if name in ("mcf", "thinning"):
        from . import baselines

        fn = baselines.mcf_skeleton if name == "mcf" else baselines.thinning_skeleton
        return lambda mesh, ref: fn(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    if predictor is None:
        raise ValueError(f"method {name} needs a model")
    from ..pipeline import predict_skeleton, settings_for

    mst = "euclidean" if name.endswith("-euclidean") else "bone"
    settings = settings_for(predictor, mst=mst)
    return lambda mesh, ref: predict_skeleton(mesh, predictor, granularity, settings).skeleton


def summarize(per_model: dict, failures: list, seconds: list) -> dict:
    rows = list(per_model.values())
    cats = sorted({r["category"] for r in rows})
    # None (JSON null), not NaN, when there is nothing to average
    agg = lambda f, rs: {m: float(f([r[m] for r in rs])) if rs else None for m in METRICS}  # noqa: E731
    return {"mean": agg(np.mean, rows), "median": agg(np.median, rows),
            "per_category": {c: agg(np.mean, [r for r in rows if r["category"] == c]) | {"count": sum(r["category"] == c for r in rows)}
                             for c in cats},
            "failures": failures, "seconds_per_model": float(np.mean(seconds)) if seconds else None,
            "count": len(rows), "per_model": per_model}


def evaluate(data, split: str | None, methods: list[str], out: Path, predictor=None, granularity: float = 0.02,
             timeout: float = 300.0, pictures: bool = True, names: dict | None = None) -> dict:
    """Evaluate ``methods`` on every model of ``data`` (a RigDataset) or one split.

    Writes ``out/<method>/pred/<id>.txt`` (RigNet text), ``out/<method>/png/<id>.png`` (reference
    green, prediction blue, mesh grey; front and side) and returns {"methods": {name: summary}}.
    A method that fails, crashes or times out on a model scores the worst values and is listed.
    """
    from ..viz import save_rig_preview

    names = names or {}
    runners = {m: make_method(m, predictor, granularity) for m in methods}
    per = {m: {} for m in methods}
    fails = {m: [] for m in methods}
    secs = {m: [] for m in methods}
    from ..errors import VolskelError

    broken = []
    for model_id in progress(data.ids(split), desc="evaluating", unit="model"):
        try:
            mesh, ref = data.load(model_id)
        except VolskelError as exc:  # a broken reference is not any method's failure: listed, not scored
            broken.append({"id": model_id, "reason": str(exc)})
            continue
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        tol = joint_tolerances(ref, v, f)
        cat = data.category(model_id)
        for m in methods:
            label = names.get(m, m)
            t0 = time.perf_counter()
            try:
                with time_limit(timeout):
                    pred = runners[m](mesh, ref)
                dt = time.perf_counter() - t0
                score = score_rig(pred, ref, v, f, tol).to_dict() | {"joints_pred": len(pred)}
            except Exception as exc:  # a failure of the method, scored as the worst
                dt = time.perf_counter() - t0
                pred = None
                fails[m].append({"id": model_id, "reason": f"{type(exc).__name__}: {str(exc)[:160]}"})
                score = RigScore.worst().to_dict() | {"joints_pred": 0, "failed": True}
            secs[m].append(dt)
            per[m][model_id] = score | {"category": cat, "joints_ref": len(ref), "seconds": dt}
            if pred is not None:
                write_rignet(pred, out / label / "pred" / f"{model_id}.txt")
                if pictures:
                    _picture(save_rig_preview, out / label / "png" / f"{model_id}.png", v, f, pred, ref,
                             f"{model_id} ({cat}) · {label}: {len(pred)} joints, reference {len(ref)}")
    return {"methods": {names.get(m, m): summarize(per[m], fails[m], secs[m]) for m in methods},
            "dataset": str(data.root), "split": split, "broken_references": broken}


def _picture(save, path, v, f, pred: Skeleton, ref: Skeleton, title: str) -> None:
    from ..io.normalize import fit_normalization

    n = fit_normalization(v, f)  # draw in the canonical frame so every picture reads the same way
    save(path, n.to_canonical(v), f, pred.with_positions(n.to_canonical(pred.positions)),
         ref.with_positions(n.to_canonical(ref.positions)), title)


LABELS = {"cd_j2j": "CD-J2J", "cd_j2b": "CD-J2B", "cd_b2b": "CD-B2B", "mr_pred": "MR-pred", "mr_ref": "MR-ref",
          "iou": "IoU", "prec": "Prec", "rec": "Rec", "bone_out": "bone out", "bad_bones": "bad bones",
          "detour": "detour"}
LOWER_IS_BETTER = ("cd_j2j", "cd_j2b", "cd_b2b", "bone_out", "bad_bones", "detour")


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.2f}"


def markdown_table(results: dict, stat: str = "mean") -> str:
    """A Markdown table of one statistic per method (distances and rates in %)."""
    head = "| method | " + " | ".join(LABELS[m] + (" ↓" if m in LOWER_IS_BETTER else " ↑") for m in METRICS) + \
           " | failures | s/model |"
    lines = [head, "|" + "---|" * (len(METRICS) + 3)]
    for name, r in results["methods"].items():
        vals = " | ".join(_pct(r[stat][m]) for m in METRICS)
        secs = f"{r['seconds_per_model']:.2f}" if r.get("seconds_per_model") is not None else "–"  # `volskel score` has no timing
        lines.append(f"| {name} | {vals} | {len(r['failures'])} | {secs} |")
    return "\n".join(lines)


def category_table(results: dict, metric: str = "cd_j2j") -> str:
    cats = sorted({c for r in results["methods"].values() for c in r["per_category"]})
    lines = [f"| method ({LABELS[metric]}, %) | " + " | ".join(f"{c} ({next(iter(results['methods'].values()))['per_category'].get(c, {}).get('count', 0)})" for c in cats) + " |",
             "|" + "---|" * (len(cats) + 1)]
    for name, r in results["methods"].items():
        lines.append(f"| {name} | " + " | ".join(_pct(r['per_category'].get(c, {}).get(metric)) for c in cats) + " |")
    return "\n".join(lines)


def compare_table(paths: list[str]) -> str:
    """Side-by-side means of several results.json files (methods prefixed by the file's stem)."""
    merged = {"methods": {}}
    tags = [Path(p).parent.name or Path(p).stem for p in paths]
    for i, p in enumerate(paths):
        r = json.loads(Path(p).read_text())
        tag = tags[i] if tags.count(tags[i]) == 1 else f"{i + 1}.{tags[i]}"
        for name, v in r["methods"].items():
            merged["methods"][f"{tag}:{name}"] = v
    return markdown_table(merged)


def write_report(results: dict, out: Path) -> None:
    write_text_atomic(out / "results.json", json.dumps(results, indent=1))
    md = [f"# Evaluation on {results['dataset']} ({results['split'] or 'all'} split)", ""]
    if results["methods"]:
        md += ["Means over models; distances in % of the reference bounding box's longest side, rates in %.", "",
               markdown_table(results), "", "Medians:", "", markdown_table(results, "median"), "",
               "CD-J2J per category:", "", category_table(results), "", "MR-ref per category:", "",
               category_table(results, "mr_ref"), "", "Bad bones per category:", "", category_table(results, "bad_bones"),
               ""]
    if results.get("skinning"):
        from .skinning import skin_report

        md += skin_report(results["skinning"])
    for name, r in results["methods"].items():
        if r["failures"]:
            md.append(f"Failures of {name}: " + ", ".join(f"{x['id']} ({x['reason']})" for x in r["failures"]))
    if results.get("broken_references"):
        md.append("Not scored (broken reference): " + ", ".join(f"{x['id']} ({x['reason']})"
                                                              for x in results["broken_references"]))
    write_text_atomic(out / "results.md", "\n".join(md) + "\n")

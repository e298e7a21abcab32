"""Skin weights scored with the reference skeleton as input, so only the weights differ:
volskel's geodesic binding, Blender's automatic weights (bone heat) and the artists' own weights
(their stretch under the same poses), per model, mean and per category."""

from __future__ import annotations

import time

import numpy as np

from ..rig import Skeleton
from ..util import progress
from .metrics import SKIN_METRICS, SKIN_WORST, random_pose_transforms, skin_scores

#: The skinning methods ``volskel eval --skin`` knows. "reference" scores the artists' weights
#: against themselves: its row says what the poses do to the artists' own skin (stretch).
SKIN_METHODS = ("volskel", "bone-heat", "reference")
#: Columns of the skinning tables: SKIN_METRICS and the artists' own stretch.
SKIN_COLUMNS = SKIN_METRICS + ("stretch_ref",)


def skin_method(name: str, settings=None):
    """A function (mesh, bare skeleton, reference weights) -> ((V,J) weights, notes dict)."""
    if name == "volskel":
        from ..skin import skin_mesh

        return lambda mesh, skel, ref_w: (skin_mesh(mesh, skel, settings=settings).weights, {})
    if name == "bone-heat":
        from .bone_heat import bone_heat_weights

        def heat(mesh, skel, ref_w):
            W, info = bone_heat_weights(np.asarray(mesh.vertices), np.asarray(mesh.faces), skel)
            return W, {k: info[k] for k in ("no_solution", "unweighted")}
        return heat
    if name == "reference":
        return lambda mesh, skel, ref_w: (ref_w, {})
    raise ValueError(f"unknown skinning method {name!r} (have: {', '.join(SKIN_METHODS)})")


def available_skin_methods(methods) -> tuple[list[str], list[str]]:
    """(the methods that can run here, a note per one that cannot)."""
    from .bone_heat import blender_available

    run, notes = [], []
    for m in methods:
        if m == "bone-heat" and not blender_available():
            notes.append("bone-heat skipped: blender is not installed (apt-get install blender python3-numpy)")
        else:
            run.append(m)
    return run, notes


def summarize_skin(per_model: dict, failures: list) -> dict:
    rows = list(per_model.values())

    def agg(rs):
        out = {}
        for m in SKIN_COLUMNS:
            vals = [r[m] for r in rs if r.get(m) is not None]
            out[m] = float(np.mean(vals)) if vals else None
        return out

    cats = sorted({r["category"] for r in rows})
    return {"mean": agg(rows), "per_category": {c: agg([r for r in rows if r["category"] == c])
                                                | {"count": sum(r["category"] == c for r in rows)} for c in cats},
            "per_model": per_model, "failures": failures, "count": len(rows),
            "no_solution": sum(bool(r.get("no_solution")) for r in rows),
            "with_unweighted": sum((r.get("unweighted") or 0) > 0 for r in rows)}


def evaluate_skinning(data, split: str | None, methods, settings=None, ids=None, show_progress: bool = True) -> dict:
    """Every skinning method on every model of ``data`` (a RigDataset; ``ids`` to choose models)
    with the reference skeleton, weights stripped, as input. A method that fails on a model scores
    :data:`SKIN_WORST` and is listed. Returns {"methods": {name: summary}, "notes": [...]}."""
    from ..errors import VolskelError

    run, notes = available_skin_methods(methods)
    runners = {m: skin_method(m, settings) for m in run}
    per = {m: {} for m in run}
    fails = {m: [] for m in run}
    ids = data.ids(split) if ids is None else ids
    for model_id in progress(ids, desc="skinning", unit="model", disable=None if show_progress else True):
        try:
            mesh, ref = data.load(model_id)
        except VolskelError:
            continue  # the joint evaluation lists broken references
        if ref.weights is None or not ref.weights.nnz:
            continue
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        bare = Skeleton(ref.names, ref.positions, ref.parents)
        poses = random_pose_transforms(bare)
        for m in run:
            t0 = time.perf_counter()
            try:
                W, info = runners[m](mesh, bare, ref.weights)
                row = skin_scores(W, ref.weights, bare, v, f, poses) | info
            except Exception as exc:  # a failure of the method: the worst values, listed
                fails[m].append({"id": model_id, "reason": f"{type(exc).__name__}: {str(exc)[:160]}"})
                row = dict(SKIN_WORST) | {"failed": True}
            per[m][model_id] = row | {"category": data.category(model_id), "seconds": time.perf_counter() - t0,
                                      "vertices": len(v), "joints": len(ref)}
    return {"methods": {m: summarize_skin(per[m], fails[m]) for m in run}, "notes": notes}


SKIN_LABELS = {"skin_prec": "prec ↑", "skin_rec": "rec ↑", "skin_l1": "L1 ↓", "deform_mean": "deform mean ↓",
               "deform_max": "deform max ↓", "stretch": "stretch ↓", "stretch_ref": "artists' stretch",
               "bleed": "bleed ↓", "hand_leg": "hand→leg ↓", "torso_arm": "torso→arm ↓",
               "unweighted": "unweighted ↓", "influences": "influences", "top_weight": "top weight"}
_RATIOS = ("skin_prec", "skin_rec", "deform_mean", "deform_max", "stretch", "stretch_ref", "bleed", "hand_leg",
           "torso_arm", "unweighted")


def _cell(metric: str, x) -> str:
    if x is None:
        return "–"
    return f"{100 * x:.2f}" if metric in _RATIOS else f"{x:.2f}"


def skin_table(skinning: dict, stat: str = "mean") -> str:
    """Markdown: one row per skinning method (rates and distances in %, L1 in 0..2)."""
    lines = ["| method | " + " | ".join(SKIN_LABELS[m] for m in SKIN_COLUMNS) + " | failures | no solution | "
             "with unweighted |", "|" + "---|" * (len(SKIN_COLUMNS) + 4)]
    for name, r in skinning["methods"].items():
        lines.append(f"| {name} | " + " | ".join(_cell(m, r[stat][m]) for m in SKIN_COLUMNS)
                     + f" | {len(r['failures'])} | {r['no_solution']} | {r['with_unweighted']}/{r['count']} |")
    return "\n".join(lines + [f"*{n}*" for n in skinning.get("notes", [])])


def skin_category_table(skinning: dict, metric: str = "deform_mean") -> str:
    cats = sorted({c for r in skinning["methods"].values() for c in r["per_category"]})
    first = next(iter(skinning["methods"].values()), {"per_category": {}})
    lines = [f"| method ({SKIN_LABELS[metric]}) | " + " | ".join(
        f"{c} ({first['per_category'].get(c, {}).get('count', 0)})" for c in cats) + " |", "|" + "---|" * (len(cats) + 1)]
    for name, r in skinning["methods"].items():
        lines.append(f"| {name} | " + " | ".join(_cell(metric, r["per_category"].get(c, {}).get(metric)) for c in cats)
                     + " |")
    return "\n".join(lines)


def skin_report(skinning: dict) -> list[str]:
    """The results.md lines of a skinning evaluation."""
    md = ["## Skin weights on the reference skeleton", "",
          "Influences above 1% weight; L1 of the per-vertex weight vectors (0..2); deformation: vertex distance "
          "between linear blend skinning with the method's and the artists' weights under 10 fixed random poses "
          "(every joint up to 30°), % of the longest bbox side; stretch: edges made > 2× longer by those poses; "
          "bleed: vertices with > 0.1 weight on a joint ≥ 3 bones from every joint the artists weight them to; "
          "hand→leg: artists' arm vertices with > 0.1 leg weight; torso→arm: vertices without artists' arm "
          "weight with > 0.2 arm weight. Shares in %.", "", skin_table(skinning), "",
          "Deformation error per category:", "", skin_category_table(skinning), "",
          "Precision per category:", "", skin_category_table(skinning, "skin_prec"), ""]
    for name, r in skinning["methods"].items():
        if r["failures"]:
            md.append(f"Skinning failures of {name}: " + ", ".join(f"{x['id']} ({x['reason']})" for x in r["failures"]))
    return md

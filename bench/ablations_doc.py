"""Write docs/ablations.md from `bench/ablations.sh`'s evaluations and training logs.

    python bench/ablations_doc.py OUT RUNS docs/

OUT holds ``<run>/<set>/results.json`` (``volskel eval --out``), RUNS the runs' folders with their
``log.csv``. Means with the spread over characters (standard deviation), then each ablation's
paired difference to the full network on the same characters, with a bootstrap 95% interval: the
sets are small (tens of characters), so a difference inside its interval does not rank two runs.
"""

import csv
import json
import sys
from pathlib import Path

import numpy as np

from volskel.eval.runner import LABELS, LOWER_IS_BETTER

REFERENCE_RUN = "ablation-full"
RUNS = {  # run folder -> what it changes; the order of the table
    "ablation-full": "full: 4 modules, 5 channels, granularity input",
    "ablation-1-module": "1 module",
    "ablation-2-modules": "2 modules",
    "ablation-sdf-only": "SDF channel only",
    "ablation-no-granularity": "no granularity input",
    "ablation-full-seed1": "full, another seed",  # the yardstick: two trainings of one recipe
}
EUCLIDEAN = "volskel-euclidean"  # ablation-full's maps, the MST on Euclidean length (the paper's MST ablation)
EUCLIDEAN_LABEL = "full, Euclidean MST"
SETS = {"zeroad": "0 A.D. test split", "stk": "STK validation split"}
COLUMNS = ["cd_j2j", "cd_j2b", "cd_b2b", "mr_pred", "mr_ref", "iou", "bad_bones", "detour"]
PAIRED = ["cd_j2j", "mr_ref", "iou", "detour"]
BOOTSTRAP = 4000
READING = "## Reading"  # the page's hand-written part, from this heading on, is kept when the tables are rewritten


def training_log(log: Path) -> tuple[int, float, float] | None:
    """(step, last module's validation loss) of the row with the lowest validation loss in a run's
    log.csv (the step of its ``best.pt``, which the evaluation exports), and the median seconds a
    training step took (10-step rows without a validation)."""
    rows = list(csv.DictReader(log.open())) if log.is_file() else []
    validated = [r for r in rows if r.get("val_loss")]
    if not validated:
        return None
    best = min(validated, key=lambda r: float(r["val_loss"]))
    module = max(int(k[5:]) for k in best if k.startswith("val_m") and k[5:].isdigit() and best[k])
    steps = [(float(b["time"]) - float(a["time"])) / 10 for a, b in zip(rows, rows[1:])
             if int(b["step"]) - int(a["step"]) == 10 and not b.get("val_loss")]
    return int(best["step"]), float(best[f"val_m{module}"]), float(np.median(steps)) if steps else float("nan")


def paired_interval(diff: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    """Mean of per-character differences and its bootstrap 95% interval."""
    means = diff[rng.integers(0, len(diff), (BOOTSTRAP, len(diff)))].mean(axis=1)
    return float(diff.mean()), *(float(q) for q in np.percentile(means, [2.5, 97.5]))


def tuned(run_dir: Path) -> str:
    """'σ / t' that `volskel tune --save` wrote into the run's model.json, '–' without one."""
    p = run_dir / "model.json"
    x = json.loads(p.read_text()).get("extraction") if p.is_file() else None
    return f"{x['sigma']:g} / {x['threshold']:g}" if x else "–"


def set_tables(out: Path, key: str, losses: dict, settings: dict, speed: dict) -> list[str]:
    rows = {}  # label -> per_model dict
    for run, label in RUNS.items():
        p = out / run / key / "results.json"
        if not p.is_file():
            continue
        methods = json.loads(p.read_text())["methods"]
        rows[label] = methods[run]
        if run == REFERENCE_RUN and EUCLIDEAN in methods:
            rows[EUCLIDEAN_LABEL] = methods[EUCLIDEAN]
    if not rows:
        return []
    ref_label = RUNS[REFERENCE_RUN]
    first = next(iter(rows.values()))["per_model"]
    ids = sorted(first)
    ref_joints = np.mean([first[i]["joints_ref"] for i in ids])
    lines = [f"### {SETS[key]} ({len(ids)} characters, {ref_joints:.1f} reference joints on average)", "",
             "Mean ± standard deviation over characters, in %; joints is the mean count per rig.", "",
             "| run | val loss | σ / t | "
             + " | ".join(f"{LABELS[m]} {'↓' if m in LOWER_IS_BETTER else '↑'}" for m in COLUMNS)
             + " | joints | failures | s/step |",
             "|" + "---|" * (len(COLUMNS) + 6)]
    for label, r in rows.items():
        per = r["per_model"]
        cells = []
        for m in COLUMNS:
            x = 100 * np.array([per[i][m] for i in ids])
            cells.append(f"{x.mean():.2f} ± {x.std():.2f}")
        joints = np.mean([per[i]["joints_pred"] for i in ids])
        loss = losses.get(label)
        loss = "–" if loss is None else f"{loss:.4f}"
        lines.append(f"| {label} | {loss} | {settings.get(label, '–')} | " + " | ".join(cells)
                     + f" | {joints:.1f} | {len(r['failures'])} | {speed.get(label, float('nan')):.2f} |")
    if ref_label in rows:
        rng = np.random.default_rng(0)
        ref = rows[ref_label]["per_model"]
        lines += ["", "Paired difference to the full network on the same characters (mean [bootstrap 95% interval], "
                      "percentage points; an interval that excludes 0 is a difference over these characters):", "",
                  "| run | " + " | ".join(f"Δ {LABELS[m]}" for m in PAIRED) + " |",
                  "|" + "---|" * (len(PAIRED) + 1)]
        for label, r in rows.items():
            if label == ref_label:
                continue
            cells = []
            for m in PAIRED:
                d = 100 * np.array([r["per_model"][i][m] - ref[i][m] for i in ids])
                mean, lo, hi = paired_interval(d, rng)
                cells.append(f"{mean:+.2f} [{lo:+.2f}, {hi:+.2f}]")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines + [""]


def main(out: str, runs: str, docs: str) -> None:
    out, runs = Path(out), Path(runs)
    losses, steps, speed = {}, set(), {}
    settings = {label: tuned(runs / run) for run, label in RUNS.items()}
    for run, label in RUNS.items():
        v = training_log(runs / run / "log.csv")
        if v:
            steps.add(v[0])
            losses[label], speed[label] = v[1], v[2]
    for d in (losses, settings, speed):  # the Euclidean MST runs on the full network's maps
        if RUNS[REFERENCE_RUN] in d:
            d[EUCLIDEAN_LABEL] = d[RUNS[REFERENCE_RUN]]
    step = "/".join(str(s) for s in sorted(steps)) or "?"
    lines = ["# Ablations", "",
             f"The paper's ablations at equal training: each configuration (`volskel/train/configs/ablation-*.toml`) "
             f"trained on the same data and schedule (0 A.D. train ×3 and 4,000 synthetic characters at 48³, "
             f"batch 2) to step 3000; the weights of its lowest validation loss (step {step}) exported to ONNX, "
             "tuned (σ, t of the extraction) on the 0 A.D. and synthetic validation splits and evaluated with "
             "onnxruntime on two sets none of them trains or tunes on. "
             "The reference is `ablation-full`, the full network on the same data; *full, Euclidean MST* is its maps "
             "with the MST on Euclidean bone length instead of −Σ log P_bone (the paper's MST ablation); *full, "
             "another seed* is the same recipe trained again from another initialization and data order, so its "
             "difference to the full network is what two trainings of one config differ by: a smaller difference "
             "does not rank two configs, whatever its bootstrap interval (which sees the characters, not the "
             "training). *val loss* is "
             "the last module's masked BCE (joints + bones) on the validation shards at that step; *σ / t* the "
             "extraction's smoothing (voxels) and threshold the tuning chose for the run; *s/step* the median "
             "time of a training step (batch 2, bf16, 2 threads of a 2-core AVX-512 EPYC VM whose speed drifts). "
             "Regenerate with `VOLSKEL_HOME=DIR OUT=DIR/out/ablations bash bench/ablations.sh` (resumable; about "
             "1.3 h of data, then 15 min to 1.3 h of training per run and 5 min of tuning and evaluation on that "
             "machine), which ends by running this page's script, `bench/ablations_doc.py`.", ""]
    for key in SETS:
        lines += set_tables(out, key, losses, settings, speed)
    page = Path(docs) / "ablations.md"
    old = page.read_text() if page.is_file() else ""
    reading = old[old.index(READING):] if READING in old else READING + "\n\n(to be written from the tables)\n"
    page.write_text("\n".join(lines) + "\n" + reading)
    print(f"wrote {page}")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])

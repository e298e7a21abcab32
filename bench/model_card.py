"""Write volskel/weights/MODEL.md: what the shipped model is, how it was trained, how it scores.

    python bench/model_card.py SCORE_JSON EVAL_RESULTS_JSON RUN_DIR [RUN_DIR ...]

SCORE_JSON: `volskel score --json` of the shipped model's predictions on the 0 A.D. test split;
EVAL_RESULTS_JSON: `volskel eval --method all` on the same split (for the baselines' rows);
RUN_DIR: the training runs (config.json, log.csv) in the order they ran, the last one the shipped
model's (a fine-tune names the run it starts from in its config's ``init``).
"""

from __future__ import annotations

import csv
import json
import platform
import sys
from pathlib import Path

from volskel.eval.runner import markdown_table
from volskel.train.config import CONFIG_DIR, TrainConfig

WEIGHTS = Path(__file__).resolve().parents[1] / "volskel" / "weights"
#: What the first stage below started from (update when a shipped model starts a new lineage).
LINEAGE = ("Model v2 (2026-12-17): model v1 — `cpu-48` from random weights, 10,000 steps, 1.8 h of bf16 on a "
           "2-core AMX-BF16 CPU, validation loss 3.681; `git show a6fc50c:volskel/weights/model.pt` — fine-tuned "
           "for the granularity control (docs/granularity.md).")
CURVE_METRICS = (("cd_j2j", "CD-J2J"), ("mr_ref", "MR-ref"), ("iou", "IoU"), ("joints", "joints"))


def training_log(run: Path, last_step: int | None = None) -> tuple[float, list[dict]]:
    """(hours of training up to last_step, the validation rows of log.csv). Gaps over 2 min between
    log rows are stops (the run was resumed) and do not count; a resumed step overwrites the earlier row."""
    rows = [r for r in csv.DictReader((run / "log.csv").open()) if last_step is None or int(r["step"]) <= last_step]
    seconds, prev, val = 0.0, None, {}
    for r in rows:
        t = float(r["time"])
        if prev is not None and 0 < t - prev < 120:
            seconds += t - prev
        prev = t
        if r["val_loss"]:
            val[int(r["step"])] = r
    return seconds / 3600, [val[s] for s in sorted(val)]


def _toml(name: str) -> dict:
    import tomllib

    p = CONFIG_DIR / f"{name}.toml"
    return tomllib.loads(p.read_text()) if p.is_file() else {}


def learning_curve(cfg: dict, rows: list[dict]) -> str:
    """Markdown: validation loss and the skeleton metrics of each validation folder, per validation step."""
    sets = [Path(v).name for v in cfg["val"]]
    sets = [s for s in sets if rows and f"{s}_cd_j2j" in rows[0]]
    head = "| step | val loss | " + " | ".join(f"{s}: {' / '.join(l for _, l in CURVE_METRICS)}" for s in sets) + " |"
    lines = [head, "|" + "---|" * (2 + len(sets))]
    for r in rows:
        cells = [" / ".join(f"{float(r[f'{s}_{k}']):.1f}" if r.get(f"{s}_{k}") else "–" for k, _ in CURVE_METRICS)
                 for s in sets]
        lines.append(f"| {int(r['step']):,} | {float(r['val_loss']):.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stage_text(run: Path, last: bool, step: int) -> str:
    cfg = json.loads((run / "config.json").read_text())
    toml = _toml(cfg["name"])
    # the config's own values over TrainConfig's defaults; init as written (load_config would
    # resolve it to this machine's path)
    train = {k: f.default for k, f in TrainConfig.__dataclass_fields__.items()} | toml.get("train", {})
    data = toml.get("data", {})
    hours, rows = training_log(run, step if last else None)
    steps = step if last else int(rows[-1]["step"]) if rows else train["steps"]
    repeat = data.get("repeat") or [1] * len(cfg["train"])
    mix = ", ".join(f"`{Path(d).name}` ×{k}" for d, k in zip(cfg["train"], repeat))
    init = train.get("init")
    return f"""### `{cfg['name']}` ({steps:,} steps, {hours:.1f} h)

Config `volskel/train/configs/{cfg['name']}.toml`; starts from {f'`{init}`' if init else 'random weights'};
trains on {mix} (per epoch); batch {train['batch_size']}, Adam, lr {train['lr']:g} with
{train['warmup_steps']} warm-up steps and cosine decay; granularity encoding
`{cfg['net'].get('granularity_encoding', 'raw')}`. Validation every {train['val_every']:,} steps: the
loss over up to {train['val_limit']} samples, the skeleton metrics (in %, at each sample's own g) over the
first {train['val_metrics_limit']} characters of each folder.

{learning_curve(cfg, rows)}
"""


def main(score_json: Path, eval_json: Path, runs: list[Path]) -> None:
    meta = json.loads((WEIGHTS / "model.json").read_text())
    last = json.loads((runs[-1] / "config.json").read_text())
    score = json.loads(score_json.read_text())
    methods = json.loads(eval_json.read_text())["methods"]
    rows = {"volskel (`volskel score`)": score}
    rows.update({k: v for k, v in methods.items() if k != "volskel"})
    net = meta["net"]
    stages = "\n".join(stage_text(r, i == len(runs) - 1, meta["step"]) for i, r in enumerate(runs))
    text = f"""# The shipped model

`model.onnx` (onnxruntime, the base install, or OpenVINO, `volskel[openvino]`) and `model.pt` (its
PyTorch twin, used when torch is installed and pays for its import), with `model.json` (network
and extraction settings).

| | |
|---|---|
| network | the paper's stacked hourglass: {net['modules']} modules, widths {net['widths']}, grid {net['grid']}³, norm `{net['norm']}`, granularity encoding `{net.get('granularity_encoding', 'raw')}`, {last['params']:,} parameters |
| config | `volskel/train/configs/{meta['config']}.toml` (step {meta['step']:,}), the last of the stages below |
| hardware | {platform.machine()} CPUs, 2 cores, no GPU; bf16 autocast where the CPU has AMX-BF16 or AVX512-BF16, fp32 where it does not (`amp = "auto"`) |
| validation loss | {meta['val_loss']:.3f} (sum over the {net['modules']} modules of the masked BCE, joints + bones) |
| extraction | σ = {meta['extraction']['sigma']} voxels, threshold {meta['extraction']['threshold']} ({meta.get('extraction_tuning', {}).get('note', '`volskel tune` on the validation splits')}) |

## Training

{LINEAGE}

{stages}
## 0 A.D. test split ({score['count']} characters)

Distances (in %) are divided by the longest side of the character's bounding box, rates in %; MR tolerance is
half the local shape diameter at the reference joint, inside meaning |winding number| ≥ 0.5 (orientation-free);
bone out / bad bones / detour are the topology metrics of `volskel score` (see docs/results.md); *reference* is
the artists' rigs scored as a method. Granularity 0.02 (the default). Reproduce with `bench/ship_model.sh`.

{markdown_table({"methods": rows})}
"""
    (WEIGHTS / "MODEL.md").write_text(text)
    print(text)


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), [Path(p) for p in sys.argv[3:]])

"""Write volskel/weights/MODEL.md: what the shipped model is, how it was trained, how it scores.

    python bench/model_card.py RUN_DIR SCORE_JSON EVAL_RESULTS_JSON

RUN_DIR: the training run (config.json, log.csv); SCORE_JSON: `volskel score --json` of the shipped
model's predictions on the 0 A.D. test split; EVAL_RESULTS_JSON: `volskel eval --method all` on the
same split (for the baselines' rows).
"""

from __future__ import annotations

import csv
import json
import platform
import sys
from pathlib import Path

from volskel.eval.runner import markdown_table

WEIGHTS = Path(__file__).resolve().parents[1] / "volskel" / "weights"


def training_log(run: Path, last_step: int) -> tuple[float, list[tuple[int, float]]]:
    """(hours of training up to last_step, [(step, validation loss)]). Gaps over 2 min between
    log rows are stops (the run was resumed several times) and do not count."""
    rows = [r for r in csv.DictReader((run / "log.csv").open()) if int(r["step"]) <= last_step]
    seconds, prev, val = 0.0, None, {}
    for r in rows:
        t = float(r["time"])
        if prev is not None and 0 < t - prev < 120:
            seconds += t - prev
        prev = t
        if r["val_loss"]:
            val[int(r["step"])] = float(r["val_loss"])  # a resumed step overwrites the earlier row
    return seconds / 3600, sorted(val.items())


def main(run: Path, score_json: Path, eval_json: Path) -> None:
    meta = json.loads((WEIGHTS / "model.json").read_text())
    cfg = json.loads((run / "config.json").read_text())
    hours, val = training_log(run, meta["step"])
    score = json.loads(score_json.read_text())
    methods = json.loads(eval_json.read_text())["methods"]
    rows = {"volskel (`volskel score`)": score}
    rows.update({k: v for k, v in methods.items() if k != "volskel"})
    net = meta["net"]
    text = f"""# The shipped model

`model.onnx` (onnxruntime, the base install) and `model.pt` (its PyTorch twin, used when torch is
installed: bf16 on CPU is ~5x faster here), with `model.json` (network and extraction settings).

| | |
|---|---|
| network | the paper's stacked hourglass: {net['modules']} modules, widths {net['widths']}, grid {net['grid']}³, norm `{net['norm']}`, {cfg['params']:,} parameters |
| config | `volskel/train/configs/{meta['config']}.toml` |
| training data | {', '.join(cfg['train'])} (0 A.D. train split ×5 augmentations repeated 3×, plus procedural creatures with augmentation) |
| validation data | {', '.join(cfg['val'])} |
| steps | {meta['step']:,} (batch 2, Adam, lr 1e-3 with warm-up and cosine decay; resumed several times) |
| wall time | {hours:.1f} h of training |
| hardware | {platform.machine()} CPU, 2 cores, bf16 autocast, channels_last_3d; no GPU |
| validation loss | {meta['val_loss']:.3f} (sum over the {net['modules']} modules of the masked BCE, joints + bones) |
| extraction | σ = {meta['extraction']['sigma']} voxels, threshold {meta['extraction']['threshold']} (tuned on the validation splits with `volskel tune`) |

Validation loss during training (step: loss): {', '.join(f'{s}: {v:.3f}' for s, v in val)}.

## 0 A.D. test split ({score['count']} characters)

Distances (in %) are divided by the longest side of the character's bounding box, rates in %; MR tolerance is the
local shape diameter at the reference joint. Reproduce with `bench/ship_model.sh`.

{markdown_table({"methods": rows})}
"""
    (WEIGHTS / "MODEL.md").write_text(text)
    print(text)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]))

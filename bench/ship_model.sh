#!/usr/bin/env bash
# Put a trained run into the package and measure it (run from the repo root):
#   bench/ship_model.sh runs/cpu-48/best.pt
# exports model.onnx (+ model.json) and model.pt into volskel/weights, tunes the extraction on the
# validation splits, and evaluates volskel and the baselines on the 0 A.D. test split.
set -euo pipefail
CKPT=${1:-runs/cpu-48/best.pt}
v=.venv/bin/volskel
H=${VOLSKEL_HOME:-.}      # where data/ lives
$v export-onnx "$CKPT" -o volskel/weights/model.onnx
.venv/bin/python - "$CKPT" <<'PY'
import sys, torch
s = torch.load(sys.argv[1], map_location="cpu", weights_only=False)
keep = {k: s[k] for k in ("model", "net", "step", "val_loss", "config", "channels") if k in s}
torch.save(keep, "volskel/weights/model.pt")
PY
$v tune data/zeroad data/synth --split val --limit 40 --weights volskel/weights/model.onnx --save
$v eval data/zeroad --split test --method all --out out/eval-zeroad-test
.venv/bin/python bench/results_doc.py out/eval-zeroad-test docs
# MODEL.md scores the shipped model the way a user would: `volskel predict` on the test meshes, then `volskel score`
rm -rf out/test-obj out/test-pred && mkdir -p out/test-obj
.venv/bin/python -c "import json; print('\n'.join(json.load(open('$H/data/zeroad/split.json'))['test']))" |
  while read -r id; do ln -s "$(cd "$H" && pwd)/data/zeroad/obj/$id.obj" out/test-obj/; done
$v predict out/test-obj -o out/test-pred --format txt
$v score data/zeroad out/test-pred --split test --json out/test-score.json
.venv/bin/python bench/model_card.py "$(dirname "$CKPT")" out/test-score.json out/eval-zeroad-test/results.json

#!/usr/bin/env bash
# Put a trained run into the package and measure it (run from the repo root):
#   bench/ship_model.sh runs/cpu-48-thickness/best.pt [EARLIER_RUN_DIR ...]
# exports model.onnx (+ model.json) and model.pt into volskel/weights, tunes the extraction on the
# validation splits (TUNE=0: keeps the shipped model's extraction settings), evaluates volskel and
# the baselines on the 0 A.D. test split and writes MODEL.md (the earlier runs are the stages the
# checkpoint's run was fine-tuned from, in order).
set -euo pipefail
CKPT=${1:-runs/cpu-48/best.pt}
shift || true
v=.venv/bin/volskel
H=${VOLSKEL_HOME:-.}      # where data/ lives
old=$(mktemp)
trap 'rm -f "$old"' EXIT
cp volskel/weights/model.json "$old"
$v export-onnx "$CKPT" -o volskel/weights/model.onnx
if [ "${TUNE:-1}" = 0 ]; then
  .venv/bin/python - "$old" <<'PY'
import json, sys
old = json.load(open(sys.argv[1]))
new = json.load(open("volskel/weights/model.json"))
new.update({k: old[k] for k in ("extraction", "extraction_tuning") if k in old})
json.dump(new, open("volskel/weights/model.json", "w"), indent=1)
PY
fi
.venv/bin/python - "$CKPT" <<'PY'
import sys, torch
s = torch.load(sys.argv[1], map_location="cpu", weights_only=False)
keep = {k: s[k] for k in ("model", "net", "step", "val_loss", "config", "channels") if k in s}
torch.save(keep, "volskel/weights/model.pt")
PY
[ "${TUNE:-1}" = 0 ] || $v tune data/zeroad data/stk data/synth --split val --limit 40 --weights volskel/weights/model.onnx --save
$v eval data/zeroad --split test --method all --out out/eval-zeroad-test
.venv/bin/python bench/results_doc.py out/eval-zeroad-test docs
# MODEL.md scores the shipped model the way a user would: `volskel predict` on the test meshes, then `volskel score`
rm -rf out/test-obj out/test-pred && mkdir -p out/test-obj
.venv/bin/python -c "import json; print('\n'.join(json.load(open('$H/data/zeroad/split.json'))['test']))" |
  while read -r id; do ln -s "$(cd "$H" && pwd)/data/zeroad/obj/$id.obj" out/test-obj/; done
$v predict out/test-obj -o out/test-pred --format txt
$v score data/zeroad out/test-pred --split test --json out/test-score.json
.venv/bin/python bench/model_card.py out/test-score.json out/eval-zeroad-test/results.json "$@" "$(dirname "$CKPT")"

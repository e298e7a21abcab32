#!/usr/bin/env bash
# An equal-time pair of training runs side by side, one torch thread each, then both scored after
# extraction on every validation set and for the granularity control: the comparisons issue 13
# asks for (the width: cmp-width-8 against cmp-width-12, the default; the grid: cmp-grid-48
# against cmp-grid-64). The configs' step counts make the two runs fill the same time on an
# AMX-BF16 CPU; on another CPU measure both loops' steps side by side first (bench/train_step.py).
#   bench/equal_time_pair.sh [CONFIG_A CONFIG_B]
# Needs the datasets and the shards the configs read (bench/build_training_data.sh, GRID=48)
# under $VOLSKEL_HOME. Resumable: rerun it after an interruption; each run continues from its
# checkpoint (a finished one only reloads). Logs and scores go to out/pair-A-B/.
set -euo pipefail
A=${1:-cmp-width-8}
B=${2:-cmp-width-12}
v=volskel; py=python3
[ -x .venv/bin/volskel ] && v=.venv/bin/volskel && py=.venv/bin/python
H=${VOLSKEL_HOME:-.}      # where data/ and runs/ live (volskel resolves data/... and runs/... there)
OUT=out/pair-$A-$B
mkdir -p "$OUT"

train() {  # one config on one thread, from its checkpoint when it has one
  local resume=()
  [ -f "$H/runs/$1/checkpoint.pt" ] && resume=(--resume)
  OMP_NUM_THREADS=1 $v train "$1" "${resume[@]}" >>"$OUT/$1.train.log" 2>&1
}
train "$A" & a=$!
train "$B" & b=$!
wait $a
wait $b
for c in "$A" "$B"; do
  $v export-onnx "runs/$c/best.pt" -o "runs/$c/model.onnx"
  $v tune data/zeroad data/stk data/synth --split val --limit 20 --weights "runs/$c/model.onnx" --save \
    | tee "$OUT/$c.tune.txt"
  $py bench/granularity.py data/zeroad data/stk data/synth --limit 20 --weights "runs/$c/model.onnx" \
    | tee "$OUT/$c.granularity.txt"
done
echo "logs and scores in $OUT; each run's learning curve (validation metrics per step) in runs/<config>/log.csv"

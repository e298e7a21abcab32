#!/usr/bin/env bash
# The paper's ablations at equal steps: each configuration (volskel/train/configs/ablation-*.toml)
# trained on the same data and schedule, stopped at STEP, tuned on the validation splits and
# evaluated on the 0 A.D. test split and the STK validation split like the full model. The
# reference is ablation-full: the full network on the same data (cpu-48 has STK rigs besides).
#
# Resumable over sessions: the data (data/zeroad, data/synth 0..3999 and its last 200, the 48³
# shards) is built once, a run stopped early continues from its checkpoint, a finished one is
# kept. Run state lives under VOLSKEL_HOME (data/, runs/); the tables go to OUT (default
# out/ablations). THREADS (default: all cores) caps the threads of each step.
# Bash reads a script while it runs it: run a copy if the checkout may change meanwhile.
set -euo pipefail
STEP=${STEP:-3000}
OUT=${OUT:-out/ablations}
v=volskel; [ -x .venv/bin/volskel ] && v=.venv/bin/volskel
py=python3; [ -x .venv/bin/python ] && py=.venv/bin/python
H=${VOLSKEL_HOME:-.}      # where data/ and runs/ live (volskel resolves data/... and runs/... there)
[ -n "${THREADS:-}" ] && export OMP_NUM_THREADS=$THREADS MKL_NUM_THREADS=$THREADS

# data: what the ablation configs read (bench/build_training_data.sh builds the STK shards too)
[ -d "$H/data/zeroad" ] || $v data zeroad --out data/zeroad
$v data synth --count 4000 --seed 0 --out data/synth           # train: 0..3999 (kept if there)
$v data synth --start 9800 --count 200 --seed 0 --out data/synth  # val: the last 200
$v data build data/zeroad --split train --grid 48 --augment 5 --out data/shards/zeroad-48-train
$v data build data/zeroad --split val --grid 48 --out data/shards/zeroad-48-val
$v data build data/synth --split val --grid 48 --out data/shards/synth-48-val
$v data build data/synth --split train --limit 4000 --grid 48 --augment 1 --out data/shards/synth-48

step_of() {  # the step a run's checkpoint reached, 0 when it has none
  [ -f "$1" ] || { echo 0; return; }
  $py -c "import sys, torch; print(torch.load(sys.argv[1], map_location='cpu', weights_only=False)['step'])" "$1"
}

# the last, the full recipe with another seed: how far two trainings of one config land apart
runs=(ablation-full ablation-1-module ablation-2-modules ablation-sdf-only ablation-no-granularity ablation-full-seed1)
for a in "${runs[@]}"; do  # each run trained, then evaluated, so an interrupted sitting leaves whole rows
  at=$(step_of "$H/runs/$a/checkpoint.pt")
  if [ "$at" -eq 0 ]; then rm -f "$H/runs/$a/log.csv"; $v train $a --stop-at $STEP  # no rows of a killed start
  elif [ "$at" -lt "$STEP" ]; then $v train $a --resume --stop-at $STEP
  fi
  [ -f "$OUT/$a/stk/results.json" ] && continue
  $v export-onnx runs/$a/best.pt -o runs/$a/model.onnx
  $v tune data/zeroad data/synth --split val --limit 15 --weights runs/$a/model.onnx --save
  methods=volskel; [ $a = ablation-full ] && methods=volskel,volskel-euclidean  # the paper's MST ablation
  $v eval data/zeroad --split test --method $methods --weights runs/$a/model.onnx --name $a --no-pictures \
    --backend onnx --out "$OUT/$a/zeroad"
  $v eval data/stk --split val --method $methods --weights runs/$a/model.onnx --name $a --no-pictures \
    --backend onnx --out "$OUT/$a/stk"
done
for set in zeroad stk; do
  $v eval --compare "$OUT/ablation-full/$set/results.json" "$OUT"/ablation-[12ns]*/$set/results.json \
    "$OUT/ablation-full-seed1/$set/results.json"
done
$py bench/ablations_doc.py "$OUT" "$H/runs" docs  # the tables of docs/ablations.md; its "Reading" is kept

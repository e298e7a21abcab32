#!/usr/bin/env bash
# The paper's ablations at equal steps (the cpu-48 schedule, stopped at STEP), each evaluated on the
# 0 A.D. test split like the full model; the reference is cpu-48's own best.pt at STEP
# (runs/cpu-48/snap-step$STEP.pt, saved during the main run).
set -euo pipefail
STEP=${STEP:-3000}
v=.venv/bin/volskel
H=${VOLSKEL_HOME:-.}      # where runs/ lives
for a in ablation-1-module ablation-2-modules ablation-sdf-only ablation-no-granularity; do
  [ -f "$H/runs/$a/best.pt" ] || $v train $a --stop-at $STEP
  $v export-onnx runs/$a/best.pt -o runs/$a/model.onnx
  $v tune data/zeroad data/synth --split val --limit 15 --weights runs/$a/model.onnx --save
  $v eval data/zeroad --split test --method volskel --weights runs/$a/model.onnx --name $a --no-pictures --out out/ablations/$a
done
$v export-onnx runs/cpu-48/snap-step$STEP.pt -o runs/cpu-48/snap-step$STEP.onnx
$v tune data/zeroad data/synth --split val --limit 15 --weights runs/cpu-48/snap-step$STEP.onnx --save
$v eval data/zeroad --split test --method volskel,volskel-euclidean --weights runs/cpu-48/snap-step$STEP.onnx \
  --name full-4-modules --no-pictures --out out/ablations/full
$v eval --compare out/ablations/full/results.json out/ablations/*/results.json

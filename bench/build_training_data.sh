#!/usr/bin/env bash
# Build everything the shipped model trains on (run from the repo root; data/ and runs/ are ignored).
# Prints each build's throughput. Resumable: rerun after an interruption.
set -euo pipefail
GRID=${GRID:-48}
SYNTH=${SYNTH:-4000}      # synthetic characters used for training (0 .. SYNTH-1)
AUG=${AUG:-5}             # augmented variants per 0 A.D. character (paper: 5)
v=volskel; [ -x .venv/bin/volskel ] && v=.venv/bin/volskel
H=${VOLSKEL_HOME:-.}      # where data/ lives (volskel resolves data/... there too)
[ -d "$H/data/zeroad" ] || $v data zeroad --out data/zeroad
[ -d "$H/data/stk" ] || $v data stk --out data/stk
[ -d "$H/data/synth" ] || $v data synth --count 10000 --seed 0 --out data/synth
# a view of the synthetic set for train (first SYNTH) and validation (last 200), as RigNet layouts
python3 - "$SYNTH" "$H" <<'PY'
import json, os, sys
n, home = int(sys.argv[1]), sys.argv[2]
meta = json.load(open(f"{home}/data/synth/meta.json"))["models"]
ids = sorted(meta)
json.dump({"train": ids[:n], "val": ids[-200:], "test": []}, open(f"{home}/data/synth/split.json", "w"))
PY
$v data build data/zeroad --split train --grid $GRID --augment $AUG --out data/shards/zeroad-$GRID-train
$v data build data/zeroad --split val --grid $GRID --out data/shards/zeroad-$GRID-val
$v data build data/stk --split train --grid $GRID --augment $AUG --out data/shards/stk-$GRID-train
$v data build data/stk --split val --grid $GRID --out data/shards/stk-$GRID-val
$v data build data/synth --split val --grid $GRID --out data/shards/synth-$GRID-val
$v data build data/synth --split train --grid $GRID --augment 1 --out data/shards/synth-$GRID

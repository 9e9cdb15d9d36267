#!/usr/bin/env bash
# Tables 5.5-5.8 at the thesis's scale on the fast deep engine (engine=fast, the default):
# pendulum S = 3, E = 100, N = 400; lunar lander S = 3, E = 1000, N = 1000; every row. The
# lockstep launcher trains each table's 12 sessions (4 rows x 3) in shared stacks, one per
# core. Wall time is logged to $RAW/wall.txt; the results go to results/deep/fast/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/deep_fast}
DIR=results/deep/fast
mkdir -p "$RAW"
t0=$(date +%s)
$BIN/ctrl-bench run experiment=table5_5 hydra/launcher=lockstep out=$RAW/table5_5
t1=$(date +%s)
$BIN/ctrl-bench run experiment=table5_7 hydra/launcher=lockstep out=$RAW/table5_7
t2=$(date +%s)
echo "table5_5 $((t1 - t0)) s, table5_7 $((t2 - t1)) s, total $((t2 - t0)) s" | tee "$RAW/wall.txt"
$BIN/python results/pack_runs.py "$RAW" "$DIR/runs" > /dev/null
bash results/build_deep.sh

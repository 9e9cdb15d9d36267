#!/usr/bin/env bash
# Tables 5.5-5.8 at the thesis's scale: DQN and CT-DQN (omega 0.01, 0.05, 0.1), S = 3;
# pendulum E = 100, N = 400 (minutes); lunar lander E = 1000, N = 1000 (hours of CPU: one job
# per (row, session), two at a time on two cores; rerunning resumes finished sessions).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/deep}
$BIN/ctrl-bench run experiment=table5_5 engine=gym out=$RAW/table5_5  # the reference engine
for s in 0 1 2; do  # session-major: every row gets its session 0 first
  $BIN/ctrl-bench run experiment=table5_7 session=$s engine=gym out=$RAW/table5_7
done
$BIN/python results/pack_runs.py "$RAW" results/deep/runs > /dev/null
bash results/build_deep.sh

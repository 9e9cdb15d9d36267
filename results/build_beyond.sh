#!/usr/bin/env bash
# The tables of the beyond-the-thesis studies from the runs in results/beyond/*/runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
for study in cartpole mountaincar; do
  runs=results/beyond/$study/runs
  [ -d "$runs" ] || continue
  $BIN/ctrl-bench table study --runs $runs --output results/beyond/$study/table.md
  $BIN/ctrl-bench table study --runs $runs --format csv --output results/beyond/$study/table.csv
done
# equal tuning (results/beyond/tuned/RULES.md): the reruns of each agent's best setting
if [ -d results/beyond/tuned/runs ]; then
  runs=results/beyond/tuned/runs
  $BIN/ctrl-bench table study --runs $runs --baseline dqn --output results/beyond/tuned/table.md
  $BIN/ctrl-bench table study --runs $runs --baseline dqn --format csv \
    --output results/beyond/tuned/table.csv
  $BIN/python results/beyond/tuned/verdict.py
fi
# continuous control (results/reproduce_continuous.sh): every row against SAC, and against TD3
for study in pendulum lunar; do
  runs=results/beyond/continuous/$study/runs
  [ -d "$runs" ] || continue
  for base in sac td3; do
    $BIN/ctrl-bench table study --runs $runs --baseline $base \
      --output results/beyond/continuous/$study/table_$base.md
    $BIN/ctrl-bench table study --runs $runs --baseline $base --format csv \
      --output results/beyond/continuous/$study/table_$base.csv
  done
done
for study in pendulum lunar; do
  runs=results/beyond/continuous/$study/runs
  [ -d "$runs" ] || continue
  $BIN/ctrl-bench plot study --runs $runs --output results/beyond/continuous/$study/returns.png
done

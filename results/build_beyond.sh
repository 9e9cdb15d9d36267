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

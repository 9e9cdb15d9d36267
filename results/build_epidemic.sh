#!/usr/bin/env bash
# Table 6.2 from the packed runs in results/epidemic/runs/: one table per reading of the
# thesis's gaps (parameter set x C_min, and the authors' second cost term).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/epidemic
for runs in $DIR/runs/*/; do
  name=$(basename "$runs")
  $BIN/ctrl-bench table 6.2 --runs "$runs" --paper --output $DIR/table6_2_$name.md
  $BIN/ctrl-bench table 6.2 --runs "$runs" --format csv --output $DIR/table6_2_$name.csv
done

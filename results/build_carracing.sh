#!/usr/bin/env bash
# Tables 5.9-5.10 and Figure 5.12 from the car-racing runs in results/deep/runs/ (what is there).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/carracing
for scale in table5_9_reduced table5_9; do
  runs=results/deep/runs/$scale
  [ -d "$runs" ] || continue
  suffix=${scale#table5_9}
  note='**Full scale**: S = 2, E = 500, N = 1000, greedy snapshot after 250 episodes (as the thesis).'
  [ "$suffix" = _reduced ] && note='**Reduced scale**: S = 2, E = 30 (thesis 500), N = 1000, greedy snapshot after 15 episodes (thesis 250), the 30 fixed evaluation tracks; runs in results/deep/runs/table5_9_reduced/.'
  for t in 5.9 5.10; do
    $BIN/ctrl-bench table $t --runs $runs --paper --output $DIR/table${t/./_}$suffix.md
    printf '%s\n\n%s' "$note" "$(cat $DIR/table${t/./_}$suffix.md)" > $DIR/table${t/./_}$suffix.md
    $BIN/ctrl-bench table $t --runs $runs --format csv --output $DIR/table${t/./_}$suffix.csv
  done
  $BIN/ctrl-bench plot 5.12 --runs $runs --output $DIR/fig5_12$suffix.png
done

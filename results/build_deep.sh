#!/usr/bin/env bash
# Tables 5.5-5.8 and Figures 5.8-5.10 from the runs in results/deep/runs/ (what is there).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/deep
for t in 5.5 5.6 5.7 5.8; do
  runs=$DIR/runs/table5_5
  case $t in 5.7|5.8) runs=$DIR/runs/table5_7 ;; esac
  [ -d "$runs" ] || continue
  $BIN/ctrl-bench table $t --runs $runs --paper --output $DIR/table${t/./_}.md
  $BIN/ctrl-bench table $t --runs $runs --format csv --output $DIR/table${t/./_}.csv
done
[ -d $DIR/runs/table5_5 ] && $BIN/ctrl-bench plot 5.8 --runs $DIR/runs/table5_5 --output $DIR/fig5_8.png
[ -d $DIR/runs/table5_7 ] && $BIN/ctrl-bench plot 5.10 --runs $DIR/runs/table5_7 --output $DIR/fig5_10.png
$BIN/ctrl-bench plot 5.9 --output $DIR/fig5_9.png

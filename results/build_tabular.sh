#!/usr/bin/env bash
# Tables 5.1-5.4 (Markdown, CSV) and Figures 5.6-5.7 from the runs in results/tabular/runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/tabular
for t in 5.1 5.2 5.3 5.4; do
  runs=$DIR/runs/table5_1
  case $t in 5.2|5.4) runs=$DIR/runs/table5_2 ;; esac
  $BIN/ctrl-bench table $t --runs $runs --paper --output $DIR/table${t/./_}.md
  $BIN/ctrl-bench table $t --runs $runs --format csv --output $DIR/table${t/./_}.csv
done
$BIN/ctrl-bench plot 5.6 --runs $DIR/runs/table5_1 --output $DIR/fig5_6.png
$BIN/ctrl-bench plot 5.7 --runs $DIR/runs/table5_1 --output $DIR/fig5_7.png

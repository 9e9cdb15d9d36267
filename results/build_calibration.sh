#!/usr/bin/env bash
# The calibration's tables from the committed results/tabular/calibration/ (what is there).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/tabular/calibration
[ -f $DIR/screening.csv ] || { echo "no $DIR/screening.csv"; exit 0; }
# the calibration study reads the folder: screening.csv (screening.json names the grid) and
# candidates.csv where the reruns are there
$BIN/ctrl-bench table calibration --runs $DIR --output $DIR/calibration.md
[ -d $DIR/heldout/runs ] || exit 0
for t in 5.1 5.2 5.3 5.4; do
  runs=$DIR/heldout/runs/table5_1
  case $t in 5.2|5.4) runs=$DIR/heldout/runs/table5_2 ;; esac
  $BIN/ctrl-bench table $t --runs $runs --paper --output $DIR/heldout/table${t/./_}.md
  $BIN/ctrl-bench table $t --runs $runs --format csv --output $DIR/heldout/table${t/./_}.csv
done
$BIN/python results/calibration_heldout.py --output $DIR/heldout.md

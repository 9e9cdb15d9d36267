#!/usr/bin/env bash
# Figures 5.2-5.5 and the claims table of the herding study from results/herding/runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/herding
[ -d $DIR/runs ] || { echo "no herding runs in $DIR/runs"; exit 0; }
for f in 5.2 5.3 5.4 5.5; do
  $BIN/ctrl-bench plot $f --runs $DIR/runs --output $DIR/fig${f/./_}.png
done
$BIN/ctrl-bench table herding --runs $DIR/runs --output $DIR/claims.md
# the herding search of calibration/PROTOCOL.md, from its committed stage CSVs
if [ -f $DIR/calibration/stage1.csv ]; then
  $BIN/python results/herding_search.py render --output $DIR/calibration/search.md
fi

#!/usr/bin/env bash
# Tables 5.5-5.8 and Figures 5.8-5.10 from the runs in results/deep/runs/ (the reference
# engine) and results/deep/fast/runs/ (the fast deep engine), what is there; the engine check.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
build() {
  local DIR=$1
  for t in 5.5 5.6 5.7 5.8; do
    runs=$DIR/runs/table5_5
    case $t in 5.7|5.8) runs=$DIR/runs/table5_7 ;; esac
    [ -d "$runs" ] || continue
    $BIN/ctrl-bench table $t --runs $runs --paper --output $DIR/table${t/./_}.md
    $BIN/ctrl-bench table $t --runs $runs --format csv --output $DIR/table${t/./_}.csv
  done
  [ -d $DIR/runs/table5_5 ] && $BIN/ctrl-bench plot 5.8 --runs $DIR/runs/table5_5 --output $DIR/fig5_8.png
  [ -d $DIR/runs/table5_7 ] && $BIN/ctrl-bench plot 5.10 --runs $DIR/runs/table5_7 --output $DIR/fig5_10.png
  return 0
}
build results/deep
$BIN/ctrl-bench plot 5.9 --output results/deep/fig5_9.png
[ -d results/deep/fast/runs ] && build results/deep/fast
if [ -d results/deep/engine_check/runs ]; then
  more=()  # further root seeds, pooled with the first
  for seed in 21 22; do
    [ -d results/deep/engine_check/runs_seed$seed ] && more+=(--runs results/deep/engine_check/runs_seed$seed)
  done
  $BIN/python results/deep_engine_check.py --runs results/deep/engine_check/runs "${more[@]}" \
    --output results/deep/engine_check.md
  $BIN/python results/provenance.py results/deep/engine_check \
    --title "the deep engines' statistical check (results/deep/engine_check.md)" \
    > results/deep/engine_check/PROVENANCE.md
fi
exit 0

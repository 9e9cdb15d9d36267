#!/usr/bin/env bash
# Table 6.2 from the packed runs in results/epidemic/runs/, one table per reading of the
# thesis's gaps (parameter set x C_min, the authors' second cost term); Figures 6.3-6.4.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/epidemic
for runs in $DIR/runs/*/; do
  name=$(basename "$runs")
  $BIN/ctrl-bench table 6.2 --runs "$runs" --paper --output $DIR/table6_2_$name.md
  $BIN/ctrl-bench table 6.2 --runs "$runs" --format csv --output $DIR/table6_2_$name.csv
done
R=$DIR/runs/identified_cmin0.05  # the figures: the config's default reading (its runs keep daily.csv)
$BIN/ctrl-bench plot 6.3 --runs $R --output $DIR/fig6_3.png
$BIN/ctrl-bench plot 6.4 --runs $R --output $DIR/fig6_4.png

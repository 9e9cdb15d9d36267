#!/usr/bin/env bash
# Figures 4.1, 4.2 and the claims table of Section 4.3.1 from the run in results/mpql/run/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/mpql
$BIN/ctrl-bench plot 4.1 --runs $DIR/run --output $DIR/fig4_1.png
$BIN/ctrl-bench plot 4.2 --runs $DIR/run --output $DIR/fig4_2.png
$BIN/ctrl-bench table mpql --runs $DIR/run --output $DIR/claims.md
$BIN/ctrl-bench table mpql --runs $DIR/run --format csv --output $DIR/claims.csv

#!/usr/bin/env bash
# The tutor-quality study's table, figure and verdict from results/beyond/tutor_quality/runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/beyond/tutor_quality
[ -d $DIR/runs ] || { echo "no tutor-quality runs in $DIR/runs"; exit 0; }
$BIN/python results/tutor_quality.py --output $DIR/README.md

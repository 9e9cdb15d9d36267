#!/usr/bin/env bash
# The herding study of 5.4.1 (Figures 5.2-5.5 and the claims): the tutor alone, QL after
# E = 5000 episodes, CTQL after E = 200; S sessions each (default 3), one herder, one target.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/herding}
S=${S:-3}
DIR=results/herding
$BIN/ctrl-bench run env=herding algo=tutor sessions=$S episodes=5 out=$RAW/tutor
$BIN/ctrl-bench run env=herding algo=ctql sessions=$S episodes=200 out=$RAW/ctql
$BIN/ctrl-bench run env=herding algo=ql sessions=$S episodes=5000 out=$RAW/ql
$BIN/python results/pack_runs.py "$RAW" "$DIR/runs" > /dev/null
bash results/build_herding.sh

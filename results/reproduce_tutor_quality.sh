#!/usr/bin/env bash
# What tutor quality buys (results/beyond/tutor_quality/): CT-DQN (omega 0.05) on the lunar lander
# at Table 5.7's scale under three more tutors (the thesis's with its vertical gains at 0.5x and
# 0.25x, gymnasium's heuristic), on the fast deep engine; then each of the four tutors alone, 100
# episodes. The thesis's tutor and DQN are Table 5.7's fast-engine rows (results/deep/fast/runs/).
# About 25 minutes on 2 cores; a rerun resumes. Wall time goes to $RAW/wall.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/tutor_quality}
DIR=results/beyond/tutor_quality
mkdir -p "$RAW"
t0=$(date +%s)
$BIN/ctrl-bench run experiment=tutor_quality hydra/launcher=lockstep out=$RAW/ctdqn
t1=$(date +%s)
$BIN/ctrl-bench run -m env=lunar algo=tutor sessions=1 episodes=100 \
  tutor=lunar,lunar_vertical_0.5,lunar_vertical_0.25,lunar_heuristic out=$RAW/alone
t2=$(date +%s)
echo "ctdqn $((t1 - t0)) s, alone $((t2 - t1)) s" | tee "$RAW/wall.txt"
$BIN/python results/pack_runs.py "$RAW/ctdqn" "$DIR/runs/ctdqn" > /dev/null
$BIN/python results/pack_runs.py "$RAW/alone" "$DIR/runs/alone" > /dev/null
bash results/build_tutor_quality.sh

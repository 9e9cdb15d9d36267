#!/usr/bin/env bash
# Beyond the thesis: CartPole-v1 (LQR tutor) and MountainCar-v0 (energy-pumping tutor), each
# CT-DQN (omega 0.1 and 0.5) vs DQN vs the tutor alone vs random, S = 5 (about 20 minutes each
# on 2 cores; a rerun resumes finished sessions). Trains into runs/beyond/, packs into
# results/beyond/, builds the tables.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/beyond}
for study in cartpole mountaincar; do
  $BIN/ctrl-bench run experiment=beyond_$study engine=gym out=$RAW/$study
  $BIN/ctrl-bench run experiment=beyond_$study algo=ctdqn omega=0.5 engine=gym out=$RAW/$study  # a heavier tutor
  $BIN/python results/pack_runs.py "$RAW/$study" results/beyond/$study/runs > /dev/null
done
bash results/build_beyond.sh

#!/usr/bin/env bash
# The fast deep engine's statistical check against the reference: DQN on the deep pendulum,
# reward (3.9), E = 100, N = 400, on engine=gym (stable-baselines3) and engine=fast. Root seed
# 20, S = 30 (its sessions 0-9 are the S = 10 check); then root seed 21, 30 more sessions per
# engine, and root seed 22, 60 more, pooled with the first (S = 120).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/engine_check}
RAW21=${RAW21:-runs/engine_check2}
RAW22=${RAW22:-runs/engine_check3}
DIR=results/deep/engine_check
for engine in gym fast; do
  $BIN/ctrl-bench run env=pendulum env.reward=gym algo=dqn sessions=30 episodes=100 steps=400 \
    seed=20 engine=$engine out=$RAW/$engine
  $BIN/ctrl-bench run env=pendulum env.reward=gym algo=dqn sessions=30 episodes=100 steps=400 \
    seed=21 engine=$engine out=$RAW21/$engine
  $BIN/ctrl-bench run env=pendulum env.reward=gym algo=dqn sessions=60 episodes=100 steps=400 \
    seed=22 engine=$engine out=$RAW22/$engine
done
$BIN/python results/pack_runs.py "$RAW" "$DIR/runs" > /dev/null
$BIN/python results/pack_runs.py "$RAW21" "$DIR/runs_seed21" > /dev/null
$BIN/python results/pack_runs.py "$RAW22" "$DIR/runs_seed22" > /dev/null
$BIN/python results/deep_engine_check.py --runs $DIR/runs --runs $DIR/runs_seed21 \
  --runs $DIR/runs_seed22 \
  --output results/deep/engine_check.md

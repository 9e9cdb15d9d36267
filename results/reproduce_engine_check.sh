#!/usr/bin/env bash
# The fast deep engine's statistical check against the reference: DQN on the deep pendulum,
# reward (3.9), S = 30 (its sessions 0-9 are the S = 10 check), E = 100, N = 400, on engine=gym (stable-baselines3) and engine=fast.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/engine_check}
DIR=results/deep/engine_check
for engine in gym fast; do
  $BIN/ctrl-bench run env=pendulum env.reward=gym algo=dqn sessions=30 episodes=100 steps=400 \
    seed=20 engine=$engine out=$RAW/$engine
done
$BIN/python results/pack_runs.py "$RAW" "$DIR/runs" > /dev/null
$BIN/python results/deep_engine_check.py --runs $DIR/runs --output results/deep/engine_check.md

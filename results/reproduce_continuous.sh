#!/usr/bin/env bash
# Beyond DQN, continuous control: SAC and TD3, tutored (omega 0.1) and not, beside the tutor alone
# and random, S = 5, on the pendulum with gymnasium's continuous torque (experiment=
# continuous_pendulum) and on LunarLanderContinuous (experiment=continuous_lunar). Trains into
# runs/continuous/, packs into results/beyond/continuous/, builds the tables. Wall times go to
# $RAW/<study>/wall.txt. STUDIES picks the studies (default: both); a rerun resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/continuous}
for study in ${STUDIES:-pendulum lunar}; do
  mkdir -p "$RAW/$study"
  t0=$(date +%s)
  $BIN/ctrl-bench run experiment=continuous_$study out=$RAW/$study
  echo "continuous_$study $(( $(date +%s) - t0 )) s" | tee "$RAW/$study/wall.txt"
  $BIN/python results/pack_runs.py "$RAW/$study" results/beyond/continuous/$study/runs > /dev/null
done
bash results/build_beyond.sh

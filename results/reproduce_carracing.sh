#!/usr/bin/env bash
# Tables 5.9-5.10 and Figure 5.12: DQN and CT-DQN (omega = 0.05) on car racing from pixels.
#   SCALE=full (default): the thesis's S = 2, E = 500, N = 1000, snapshot after 250 episodes;
#     about 50 CPU-hours here (two jobs sharing the 2 cores took 32-40 min per 25 episodes
#     each: 11.8-13.4 h a session), 4 (row, session) jobs two at a time (session 0 of both rows
#     first); every session saves a checkpoint every 25 episodes, so rerunning this script
#     resumes where it stopped. Sessions part-way at the end of a sitting are carried to the next
#     as packed checkpoints committed under results/carracing/checkpoints/
#     (results/carry_checkpoints.py): this script puts them back first; pack them again before
#     stopping:
#       python results/carry_checkpoints.py pack runs/deep/table5_9 \
#         results/carracing/checkpoints/table5_9
#   SCALE=reduced: S = 2, E = 30, N = 1000, snapshot after 15 episodes (the thesis's ratio);
#     about an hour on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/deep}
case ${SCALE:-full} in
  full) if [ -d results/carracing/checkpoints ]; then
          $BIN/python results/carry_checkpoints.py unpack results/carracing/checkpoints/table5_9 \
            "$RAW/table5_9"
        fi
        $BIN/ctrl-bench run experiment=table5_9 out=$RAW/table5_9 ;;
  reduced) $BIN/ctrl-bench run experiment=table5_9 episodes=30 algo.snapshot_episode=15 \
             checkpoint_every=5 out=$RAW/table5_9_reduced ;;
  *) echo "SCALE must be full or reduced" >&2; exit 2 ;;
esac
$BIN/python results/pack_runs.py "$RAW" results/deep/runs > /dev/null
$BIN/ctrl-bench run -m env=carracing algo=tutor,random sessions=1 episodes=1 out=$RAW/baselines
$BIN/python results/carracing_baselines.py --runs $RAW/baselines --out results/carracing
bash results/build_carracing.sh

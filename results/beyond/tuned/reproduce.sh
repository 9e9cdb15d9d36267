#!/usr/bin/env bash
# Does CT-DQN's gain survive equal tuning? (results/beyond/tuned/RULES.md): the two searches,
# in parallel, then the best of each rerun at S = 10 with fresh seeds; packed with provenance.
set -euo pipefail
cd "$(dirname "$0")/../../.."
BIN=${BIN:-.venv/bin}
R=${R:-runs/tuned}
DEST=results/beyond/tuned
B=(env=gym env.id=CartPole-v1 tutor=cartpole_lqr env.steps=500 env.goal_return=475.0
   'env.error=[2]' env.settle_radius=0.05 episodes=150 'env.dqn.net_arch=[256,256]'
   env.dqn.buffer_size=100000 env.dqn.batch_size=64 env.dqn.gamma=0.99)
mkdir -p "$R"
t0=$SECONDS
$BIN/ctrl-bench tune --space conf/tune/cartpole_ctdqn.yaml --study tuned_ctdqn --out $R/ctdqn \
  --trials 16 --sessions 2 --seed 0 --pruner none algo=ctdqn "${B[@]}" > $R/ctdqn.log 2>&1 &
$BIN/ctrl-bench tune --space conf/tune/cartpole_dqn.yaml --study tuned_dqn --out $R/dqn \
  --trials 16 --sessions 2 --seed 0 --pruner none algo=dqn "${B[@]}" > $R/dqn.log 2>&1 &
wait
echo "$(( SECONDS - t0 )) s: the two searches (16 trials of S = 2 each, in parallel)" > $R/wall.txt
for a in ctdqn dqn; do
  best=$($BIN/ctrl-bench tune --best --study tuned_$a --out $R/$a)
  echo "best $a: $best" >> $R/wall.txt
  t0=$SECONDS
  eval "$BIN/ctrl-bench run algo=$a ${B[*]@Q} $best sessions=10 seed=2026 out=$R/rerun/$a"
  echo "$(( SECONDS - t0 )) s: rerun $a, S = 10, seed 2026" >> $R/wall.txt
done
$BIN/python results/pack_runs.py $R/rerun $DEST/runs > /dev/null
for a in ctdqn dqn; do
  cp $R/$a/tuned_$a.db $DEST/tuned_$a.db
  cp $R/$a/tune.html $DEST/tune_$a.html 2>/dev/null || true
done
cp $R/wall.txt $DEST/wall.txt
$BIN/python results/provenance.py $DEST/runs --title results/beyond/tuned/runs \
  --wall $R/wall.txt > $DEST/PROVENANCE.md

#!/usr/bin/env bash
# The claims ledger's runs (results/claims/RULES.md, section 5), one study at a time, each
# resumable: a rerun of this script continues every run folder where it stopped. A study's
# finished runs are packed into results/claims/runs/<study>/ with their PROVENANCE.md.
#   STUDIES="table5_1 table5_2" bash results/reproduce_claims.sh     (default: every study)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
R=${R:-runs/claims}
DEST=results/claims/runs
STUDIES=${STUDIES:-table5_1 table5_2 mpql tutors_pendulum epidemic tutors_lander herding table5_5 tutor_quality table5_7 table5_7_gym}

timed() {  # study, then the command: its wall seconds appended to the study's wall.txt
  local study=$1; shift
  mkdir -p "$R/$study"
  local t0=$SECONDS
  "$@"
  echo "$(( SECONDS - t0 )) s: $*" >> "$R/$study/wall.txt"
}

pack() {  # the study's finished runs, and their provenance with the sitting's wall times
  local study=$1
  $BIN/python results/pack_runs.py "$R/$study" "$DEST/$study" > /dev/null
  $BIN/python results/provenance.py "$DEST/$study" --title "results/claims/runs/$study" \
    --wall "$R/$study/wall.txt" > "$DEST/$study/PROVENANCE.md"
}

for study in $STUDIES; do
  case $study in
    table5_1) timed $study $BIN/ctrl-bench run experiment=table5_1 sessions=60 seed=101 out=$R/table5_1 ;;
    table5_2) timed $study $BIN/ctrl-bench run experiment=table5_2 sessions=60 seed=102 out=$R/table5_2 ;;
    mpql) timed $study $BIN/ctrl-bench run experiment=mpql sessions=36 seed=103 out=$R/mpql ;;
    tutors_pendulum) timed $study $BIN/ctrl-bench run -m env=pendulum env.reward=prize \
        algo=tutor,random sessions=36 episodes=100 steps=400 seed=107 out=$R/tutors_pendulum ;;
    table5_5) timed $study $BIN/ctrl-bench run experiment=table5_5 hydra/launcher=lockstep \
        sessions=250 seed=104 checkpoint_every=25 out=$R/table5_5 ;;
    table5_7)
      for b in 0 1 2 3 4; do
        timed $study $BIN/ctrl-bench run -m experiment=table5_7 hydra/launcher=lockstep \
          sessions=55 seed=105 checkpoint_every=100 \
          session=$(seq -s, $((11*b)) $((11*b+10))) out=$R/table5_7
      done ;;
    table5_7_gym) timed $study $BIN/ctrl-bench run -m experiment=table5_7 engine=gym sessions=10 \
        seed=105 session=0,1,2,3,4,5,6,7,8,9 row=dqn,ctdqn_0.05 out=$R/table5_7_gym ;;
    tutor_quality) timed $study $BIN/ctrl-bench run experiment=tutor_quality \
        hydra/launcher=lockstep sessions=10 seed=105 checkpoint_every=100 \
        out=$R/tutor_quality ;;  # checkpoints: RULES.md section 7, 2026-12-21
    tutors_lander) timed $study $BIN/ctrl-bench run -m env=lunar algo=tutor sessions=1 \
        episodes=100 seed=105 tutor=lunar,lunar_vertical_0.5,lunar_vertical_0.25,lunar_heuristic \
        out=$R/tutors_lander ;;
    herding)
      timed $study $BIN/ctrl-bench run env=herding algo=tutor sessions=20 episodes=5 seed=106 out=$R/herding/tutor
      timed $study $BIN/ctrl-bench run env=herding algo=ctql sessions=20 episodes=200 seed=106 out=$R/herding/ctql
      timed $study $BIN/ctrl-bench run env=herding algo=ql sessions=20 episodes=5000 seed=106 out=$R/herding/ql ;;
    epidemic)
      timed $study $BIN/ctrl-bench run experiment=table6_2 env.params=identified seed=108 \
        hydra.sweeper.params.tutor=epidemic_lockdown out=$R/epidemic/identified_cmin0.05/lockdown
      for c in 0.05 0.1; do
        timed $study $BIN/ctrl-bench run -m experiment=table6_2 env.params=identified seed=108 \
          tutor=epidemic_regional,epidemic_national tutor.c_min=$c \
          out=$R/epidemic/identified_cmin$c/intermittent
      done ;;
    *) echo "unknown study: $study" >&2; exit 2 ;;
  esac
  pack $study
done

#!/usr/bin/env bash
# Chapter 6 at 10,000 samples per scenario, for every reading of the thesis's gaps: the
# parameter set (identified / thesis Table 6.1), C_min (0.05 the text, 0.10 the authors'
# simulator), and the authors' second cost term. About 2 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/epidemic}
for params in identified thesis; do
  $BIN/ctrl-bench run experiment=table6_2 env.params=$params \
    hydra.sweeper.params.tutor=epidemic_lockdown out=$RAW/${params}_cmin0.05/lockdown
  for cmin in 0.05 0.1; do
    $BIN/ctrl-bench run -m experiment=table6_2 env.params=$params \
      tutor=epidemic_regional,epidemic_national tutor.c_min=$cmin out=$RAW/${params}_cmin$cmin/intermittent
  done
  cp -r $RAW/${params}_cmin0.05/lockdown $RAW/${params}_cmin0.1/  # lockdown has no C_min
done
$BIN/ctrl-bench run -m experiment=table6_2 env.params=identified env.cost_terms=2 \
  tutor=epidemic_regional,epidemic_national tutor.c_min=0.1 out=$RAW/identified_cmin0.1_cost2/intermittent
cp -r $RAW/identified_cmin0.05/lockdown $RAW/identified_cmin0.1_cost2/
for d in $RAW/*/; do
  daily=$([ "$(basename "$d")" = identified_cmin0.05 ] && echo --daily || true)  # the figures'
  $BIN/python results/pack_runs.py "$d" results/epidemic/runs/$(basename "$d") $daily > /dev/null
done
bash results/build_epidemic.sh

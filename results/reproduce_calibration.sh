#!/usr/bin/env bash
# The calibration of results/tabular/calibration/PROTOCOL.md: the screening of the declared grid
# (768 settings x 2 rewards, S = 2, seed 1), the 5 best at the thesis's scale (S = 10, seed 2),
# and the held-out test: every row of Tables 5.1-5.4 with the chosen setting (S = 10, seed 3).
# Resumable: the two calibrate stages skip what their CSVs hold. About 30 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/tabular/calibration
GRID=conf/calibration/pendulum_ql.yaml
RAW=${RAW:-runs/calibration}
$BIN/ctrl-bench calibrate run --grid $GRID --out $DIR/screening.csv --sessions 2 --seed 1
$BIN/ctrl-bench calibrate run --grid $GRID --out $DIR/candidates.csv --sessions 10 --seed 2 \
  --top 5 --from $DIR/screening.csv
read -r -a CHOSEN <<< "$($BIN/ctrl-bench calibrate best --grid $GRID --results $DIR/candidates.csv)"
rm -rf "$RAW"
t0=$(date +%s.%N)
$BIN/ctrl-bench run experiment=table5_1 seed=3 "${CHOSEN[@]}" out=$RAW/table5_1
$BIN/ctrl-bench run experiment=table5_2 seed=3 "${CHOSEN[@]}" out=$RAW/table5_2
t1=$(date +%s.%N)
rm -rf $DIR/heldout/runs
$BIN/python results/pack_runs.py "$RAW" "$DIR/heldout/runs" > /dev/null
bash results/build_calibration.sh
wall=$(python3 -c "print(f'{$t1 - $t0:.1f}')")
cat > $DIR/PROVENANCE.md <<TXT
# Provenance of results/tabular/calibration/

- protocol: \`PROTOCOL.md\`, committed before any calibration run (\`git log --follow PROTOCOL.md\`)
- command: \`make reproduce-calibration\` (= \`bash results/reproduce_calibration.sh\`)
- screening: \`ctrl-bench calibrate run --grid $GRID --out $DIR/screening.csv --sessions 2 --seed 1\`;
  its command, commit, machine and wall time in \`screening.json\`
- candidates: \`ctrl-bench calibrate run ... --sessions 10 --seed 2 --top 5 --from $DIR/screening.csv\`
  (\`candidates.json\`)
- held-out: \`ctrl-bench run experiment=table5_1 seed=3 ${CHOSEN[*]}\` and the same with
  experiment=table5_2, packed under \`heldout/runs/\` (each run's \`run.json\`); wall ${wall} s
- commit: $(git rev-parse HEAD)$( [ -z "$(git status --porcelain --untracked-files=no -- . ":!results")" ] || echo " (with local changes)")
- date: $(date -u +%Y-%m-%dT%H:%M:%SZ)
- machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores
- rebuild every table here from what is committed: \`make tables\`
TXT

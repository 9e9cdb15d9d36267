#!/usr/bin/env bash
# The minimal-performance Q-learning study of Section 4.3.1 at the thesis's scale
# (S = 10, E = 1000, N = 1500), then Figures 4.1, 4.2 and the claims table in results/mpql/.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/reproduce_mpql}
DIR=results/mpql
rm -rf "$RAW"
t0=$(date +%s.%N)
$BIN/ctrl-bench run experiment=mpql out=$RAW
t1=$(date +%s.%N)
$BIN/python results/pack_runs.py "$RAW" "$DIR/run" > /dev/null
bash results/build_mpql.sh
wall=$(python3 -c "print(f'{$t1 - $t0:.1f}')")
cat > $DIR/PROVENANCE.md <<TXT
# Provenance of results/mpql/

- command: \`bash results/reproduce_mpql.sh\`, i.e. \`ctrl-bench run experiment=mpql out=$RAW\`
- commit: $(git rev-parse HEAD)$( [ -z "$(git status --porcelain --untracked-files=no -- . ":!results")" ] || echo " (with local changes)")
- date: $(date -u +%Y-%m-%dT%H:%M:%SZ)
- wall time of the training: ${wall} s
- machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, $(free -g | awk '/Mem:/{print $2}') GiB
- scale: S = 10 sessions, E = 1000 episodes, N = 1500 steps, engine = fast
- the design (c_in, c_exit, ...) is in \`run/run.json\` under \`design\`
- rebuild the figures and the claims table from what is committed: \`bash results/build_mpql.sh\`
TXT
echo "mpql study done in ${wall} s"

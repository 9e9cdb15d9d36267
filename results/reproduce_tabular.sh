#!/usr/bin/env bash
# Full-scale reproduction of Tables 5.1-5.4: S = 10, E = 10,000, N = 400, every row of both
# tables (13 runs, about 520 million environment steps), then pack and rebuild the tables.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
RAW=${RAW:-runs/reproduce}
DIR=results/tabular
rm -rf "$RAW"
t0=$(date +%s.%N)
$BIN/ctrl-bench run experiment=table5_1 out=$RAW/table5_1
$BIN/ctrl-bench run experiment=table5_2 out=$RAW/table5_2
t1=$(date +%s.%N)
$BIN/python results/pack_runs.py "$RAW" "$DIR/runs" > /dev/null
bash results/build_tabular.sh
wall=$(python3 -c "print(f'{$t1 - $t0:.1f}')")
cat > $DIR/PROVENANCE.md <<TXT
# Provenance of results/tabular/

- command: \`make reproduce\` (= \`bash results/reproduce_tabular.sh\`), i.e.
  \`ctrl-bench run experiment=table5_1 out=$RAW/table5_1\` then
  \`ctrl-bench run experiment=table5_2 out=$RAW/table5_2\`
- commit: $(git rev-parse HEAD)$( [ -z "$(git status --porcelain --untracked-files=no -- . ":!results")" ] || echo " (with local changes)")
- date: $(date -u +%Y-%m-%dT%H:%M:%SZ)
- wall time of both experiments (training, 13 runs x 10 sessions): ${wall} s
- machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, $(free -g | awk '/Mem:/{print $2}') GiB
- scale: S = 10 sessions, E = 10,000 episodes, N = 400 steps, engine = fast
- per run: \`runs/<table>/row=<row>/run.json\` holds the exact command, versions and wall time
- rebuild the tables and figures from what is committed: \`make tables\`
TXT
echo "reproduction done in ${wall} s"

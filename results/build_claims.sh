#!/usr/bin/env bash
# The claims ledger (results/claims/RULES.md): every claim's verdict at the thesis's S (the
# committed runs under results/) and at the settling S (results/claims/runs/), as Markdown and
# as the tidy CSV. Byte for byte reproducible: the bootstrap intervals draw from fixed seeds.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
DIR=results/claims
[ -d $DIR/runs ] || { echo "no claims runs in $DIR/runs"; exit 0; }
$BIN/ctrl-bench table claims --runs results --output $DIR/CLAIMS.md
$BIN/ctrl-bench table claims --runs results --format csv --output $DIR/CLAIMS.csv

#!/usr/bin/env bash
# Regenerate the Floquet-vs-CxA figures of docs/floquet.md and the JSON behind its numbers:
# figures/floquet_vs_cxa_{A,B}.png (with friction) and figures/floquet_vs_cxa_{A,B}_nofr.png,
# each beside a .json (not committed). 12-25 minutes on 2 cores: with friction every orbit
# is integrated at 6400 RK4 steps per period (the resolution the friction layer needs).
# Finished chunks are kept under figures/.checkpoints, so an interrupted run resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
for case in A B; do
  for friction in "" "--no-friction"; do
    suffix=""
    [ -n "$friction" ] && suffix="_nofr"
    echo "case $case ${friction:-with friction}" >&2
    $PY -m jaxosc.floquet --case "$case" $friction --compare-cxa \
      --omega-min 0.8 --omega-max 1.8 --out figures --json \
      > "figures/floquet_vs_cxa_${case}${suffix}.json"
  done
done

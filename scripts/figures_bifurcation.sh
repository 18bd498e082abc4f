#!/usr/bin/env bash
# Regenerate the bifurcation diagrams committed under figures/ (under a minute each on 2 cores):
#   figures/bifurcation_A.png   paper Fig. bif4: case A, forward 1.15 -> 1.70, backward -> 0.90
#   figures/bifurcation_B.png   paper Fig. bif2: case B, forward 1.11 -> 1.15, backward -> 1.00
# with the command's defaults (100 steps per direction, 100 transient + 50 recorded periods per
# step, 200 steps per period, lambda_1 at every step). The .npz data and .pdf copies are written
# beside them (not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
mkdir -p figures
for case in A B; do
    /usr/bin/env time -f "case $case: %e s wall" $PY -m jaxosc.bifurcation --case "$case" \
        --out figures
done

#!/usr/bin/env bash
# Regenerate the CxA frequency-response figures committed under figures/ (a few minutes on
# 2 cores):
#   figures/frequency_response_A.png     case A, with and without friction (paper Fig.
#                                        diff_mass_analytical)
#   figures/frequency_response_B.png     case B, with and without friction, zoom near the
#                                        pitchfork (paper Fig. same_mass_analytical)
#   figures/frequency_response_A_rk.png  case A without friction against the RK sweep up and down
#   figures/frequency_response_B_rk.png  case B without friction against the RK sweep
#   figures/frequency_response_{A,B}_friction_rk.png   the same with friction
# The JSON of every run (branches, special points, RK sweeps, the --check of the stability
# labels against the full equations) is kept in figures/*.json (not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p figures
FR="$PY -m jaxosc.frequency_response --max-step 0.01 --out $TMP --json --no-checkpoint"

$FR --case A --compare-friction > figures/frequency_response_A.json
cp "$TMP/frequency_response_A.png" figures/frequency_response_A.png

$FR --case B --compare-friction --zoom 1.0,1.15 > figures/frequency_response_B.json
cp "$TMP/frequency_response_B.png" figures/frequency_response_B.png

# the paper's comparison figures: omega stepped up and down with the state carried over,
# 100 + 50 periods a step, each sweep started on the stable CxA state at its first frequency
# (from rest the up sweep would wait for the instability to grow from round-off, and with
# friction the sticking rest state never leaves); --check simulates every branch segment.
for CASE in A B; do
    if [ $CASE = A ]; then RANGE=1.0,1.74; POINTS=38; else RANGE=1.05,1.3; POINTS=51; fi
    for FRICTION in "--no-friction" ""; do
        TAG=$CASE${FRICTION:+_nofriction}
        $FR --case $CASE $FRICTION --compare-rk --sweep-range $RANGE --points $POINTS --check \
            > "figures/frequency_response_${TAG}_rk.json"
    done
done
cp "$TMP/frequency_response_A_nofriction_rk.png" figures/frequency_response_A_rk.png
cp "$TMP/frequency_response_B_nofriction_rk.png" figures/frequency_response_B_rk.png
cp "$TMP/frequency_response_A_rk.png" figures/frequency_response_A_friction_rk.png
cp "$TMP/frequency_response_B_rk.png" figures/frequency_response_B_friction_rk.png

#!/usr/bin/env bash
# Regenerate every figure the README shows (tens of minutes on 2 cores): runs each topic's script.
set -euo pipefail
cd "$(dirname "$0")/.."
for script in figures_bifurcation.sh figures_cxa.sh figures_lyapunov.sh figures_floquet.sh \
               figures_identify.sh figures_harmonic.sh figures_stability_chart.sh; do
    if [ -x "scripts/$script" ] || [ -f "scripts/$script" ]; then
        echo "== $script" >&2
        bash "scripts/$script"
    fi
done

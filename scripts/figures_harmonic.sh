#!/usr/bin/env bash
# Regenerate figures/harmonic_convergence.png (docs/harmonic.md): the main fold of case A with
# friction against the number of harmonics H (1, 3, 5, 7, 9; N = 4096 AFT samples), beside the
# shooting/Floquet fold, and the first-harmonic amplitudes there; the JSON behind it goes to
# figures/harmonic_convergence.json (not committed). A few minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
$PY benchmarks/harmonic_convergence.py --fold-only --figure figures/harmonic_convergence.png \
  > figures/harmonic_convergence.json

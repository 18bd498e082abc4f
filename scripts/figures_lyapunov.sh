#!/usr/bin/env bash
# Regenerate the Lyapunov and basin figures committed under figures/ (about 6 minutes on 2 cores):
#   figures/basins_B.png            case B basins at omega = 1.09 (200 x 200, 300 periods)
#   figures/lyapunov_map.png        lambda_1 over (omega, q), case B, 100 x 100
#   figures/lyapunov_convergence_B.png   lambda_1 against n for the paper's four case B orbits
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p figures

$PY -m jaxosc.basins --case B --omega 1.09 --grid 200 --out "$TMP" --json > "$TMP/basins.json"
cp "$TMP/basins_B_w1.09.png" figures/basins_B.png

$PY -m jaxosc.lyapunov --case B --ic 0.99,0.88,1.1,0 --transient 100 --periods 500 \
    --map omega=1.0:1.15:100,q=0.1:0.4:100 --out "$TMP" --json > "$TMP/map.json"
cp "$TMP/lyapunov_map_B_omega_q.png" figures/lyapunov_map.png

$PY - "$TMP" <<'PYEOF'
import sys

import numpy as np

import jaxosc

jaxosc.use_cpu_devices()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
from jaxosc._cli import save_figure  # noqa: E402
from jaxosc.plotting import plot_lyapunov_convergence  # noqa: E402

points = [(1.09, (0.20, 0.98, 0.56, 0.045)), (1.10, (0.75, 0.25, 0.11, 0.79)),
          (1.11, (0.99, 0.88, 1.1, 0.0)), (1.125, (0.99, 0.88, 1.1, 0.0))]
params = jaxosc.case_params("B").replace(omega=np.array([w for w, _ in points]))
res = jaxosc.lyapunov_exponents(params, np.array([y for _, y in points]), transient=100,
                                periods=3000, steps_per_period=800, strobe=True)
parts, labels = [], []
for i, (w, _) in enumerate(points):
    one = jaxosc.Lyapunov(exponents=res.exponents[i], running=res.running[i],
                          divergence=res.divergence[i], period=res.period[i],
                          status=res.status[i], final=res.final[i], strobe=res.strobe[i])
    motion, k = jaxosc.classify_motion(np.asarray(res.strobe[i]), float(res.lle[i]))
    parts.append(one)
    labels.append(f"$\\omega$ = {w:g}: {motion}, $\\lambda_1$ = {float(res.lle[i]):.2e}")
fig = plot_lyapunov_convergence(parts, labels=labels, title="case B (paper Figs larg2-larg5)")
save_figure(fig, "figures", "lyapunov_convergence_B", formats=("png",))
PYEOF
echo "wrote figures/basins_B.png figures/lyapunov_map.png figures/lyapunov_convergence_B.png"

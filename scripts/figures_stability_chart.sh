#!/usr/bin/env bash
# Regenerate figures/stability_chart_B.png: case B without friction, omega in [0.9, 1.3],
# q in [0, 0.5], the curves over a 32 x 32 LLE map (300 periods, 800 steps per period).
# Pass --no-orbits as the first argument to skip the full-equation curves.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p figures
$PY -m jaxosc.stability_chart --case B --no-friction --lle-map 32 --periods 300 "$@" \
    --no-checkpoint --out "$TMP" --json > "$TMP/chart.json"
$PY - "$TMP" <<'PYEOF'
import sys

from PIL import Image

src = f"{sys.argv[1]}/stability_chart_B_omega_q_nofr.png"
img = Image.open(src)
img = img.convert("P", palette=Image.Palette.ADAPTIVE, colors=128)  # a small PNG
img.save("figures/stability_chart_B.png", optimize=True)
PYEOF
echo "wrote figures/stability_chart_B.png"

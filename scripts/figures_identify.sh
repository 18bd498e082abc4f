#!/usr/bin/env bash
# Regenerate figures/identify_fit.png: the README's simulate -> identify walkthrough
# (case B, beam speed 33.3 rad/s, 3 s at 200 Hz, 1 % noise, data made with k13 = 8e6).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
$PY -m jaxosc.simulate --case B --beam-speed 33.3 --duration 3 --rate 200 --noise 0.01 \
    --seed 1 --set-physical k13=8e6 --out "$TMP/measured.csv"
$PY -m jaxosc.identify --data "$TMP/measured.csv" --case B --beam-speed 33.3 --fit k13,k15,T \
    --out "$TMP"
cp "$TMP/identify_fit.png" figures/identify_fit.png

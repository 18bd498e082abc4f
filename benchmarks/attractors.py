"""Attractors over a parameter: the command beside the same work done by calling
`basins_of_attraction` once per value.

Both run as whole processes, timed from interpreter start to exit (what a user waits for),
each with its own empty compilation cache (`--warm`: the cache a first, uncounted run of each
left), with the same grid, periods, classification thresholds and steps per period:

- `attractors`: `python -m jaxosc.attractors --case B --range 1.0,1.2 --steps 41 --grid 100`
  (the initial states of several values in one batch, seeds from the neighbours, matching,
  integrity, the data file; no figure);
- `basins_per_value`: one process that calls `jaxosc.basins_of_attraction` at each of the
  same values in turn (the basins only: no seeds, no matching, no integrity);
- `--one-go`: also the command with `--no-settle` (every trajectory integrated the whole
  transient, as before the settling blocks), with the number of grid labels that differ from
  the default run's (`labels_differ`, read from both data files).

    python benchmarks/attractors.py                        # 41 values, 100 x 100 (the target)
    python benchmarks/attractors.py --steps 3 --grid 20    # a quick check
    python benchmarks/attractors.py --out results/attractors.json

Prints one JSON object: the settings, both wall times (and CPU seconds) and their ratio, the
attractors found, the trajectory-steps of the grid and the machine (CPU model, instruction set,
cores, load).
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

BASINS = """
import json, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
from jaxosc.cli._common import setup_jax
setup_jax()
import jaxosc
a = json.loads(sys.argv[1])
values = np.linspace(a["lo"], a["hi"], a["steps"])
found = []
for w in values:
    params = jaxosc.case_params(a["case"], omega=float(w))
    b = jaxosc.basins_of_attraction(
        params, grid=(a["grid"], a["grid"]), transient=a["transient"], periods=a["periods"],
        lle_periods=a["lle_periods"], chunk=a["chunk"],
    )
    found.append(len(b.attractors))
print(json.dumps({"attractors_per_value": found}))
"""


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(cmd, cache: str) -> tuple[float, float, str]:
    """`(wall_s, cpu_s, stdout)` of one whole process (CPU seconds of all its threads: on a
    busy machine they say what the run would take on idle cores)."""
    env = {**os.environ, "JAXOSC_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    cpu, start = _child_cpu(), time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    wall, cpu = time.perf_counter() - start, _child_cpu() - cpu
    if done.returncode != 0:
        raise SystemExit(f"{cmd[:4]} failed ({done.returncode}): {done.stderr[-2000:]}")
    return wall, cpu, done.stdout


def _labels_differ(a: str, b: str) -> int:
    """Grid points whose attractor differs between two data files of the command: the ids
    of one mapped onto the other's by the most common pairing."""
    import numpy as np

    la, lb = np.load(a)["labels"].ravel(), np.load(b)["labels"].ravel()
    pairs, counts = np.unique(np.stack([la, lb]), axis=1, return_counts=True)
    best = {}
    for (x, y), _c in sorted(
        zip(pairs.T.tolist(), counts.tolist(), strict=True), key=lambda t: -t[1]
    ):
        best.setdefault(x, y)
    return int(np.sum(np.array([best[x] for x in la.tolist()]) != lb))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="B")
    parser.add_argument("--range", default="1.0,1.2")
    parser.add_argument("--steps", type=int, default=41)
    parser.add_argument("--grid", type=int, default=100)
    parser.add_argument("--transient", type=int, default=200)
    parser.add_argument("--periods", type=int, default=40)
    parser.add_argument("--lle-periods", type=int, default=150)
    parser.add_argument("--warm", action="store_true", help="time runs with a warm cache")
    parser.add_argument("--skip-basins", action="store_true", help="time the command only")
    parser.add_argument(
        "--one-go", action="store_true", help="also time the command with --no-settle"
    )
    parser.add_argument(
        "--no-symmetry", action="store_true", help="the command integrates the whole grid"
    )
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    lo, hi = (float(x) for x in args.range.split(","))
    load = os.getloadavg()
    periods = ["--transient", str(args.transient), "--periods", str(args.periods)]
    periods += ["--lle-periods", str(args.lle_periods)]
    result = {
        "settings": {
            "case": args.case,
            "range": [lo, hi],
            "steps": args.steps,
            "grid": [args.grid, args.grid],
            "transient": args.transient,
            "periods": args.periods,
            "lle_periods": args.lle_periods,
            "steps_per_period": 200,
            "cache": "warm" if args.warm else "empty",
            "symmetry": not args.no_symmetry,
        },
        "grid_trajectory_steps": args.steps * args.grid**2 * (args.transient + args.periods) * 200,
    }
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "jaxosc.attractors", "--case", args.case]
        cmd += ["--range", args.range, "--steps", str(args.steps), "--grid", str(args.grid)]
        cmd += [*periods, "--no-plot", "--no-checkpoint", "--json", "--out", tmp]
        cmd += ["--no-symmetry"] if args.no_symmetry else []
        cache = os.path.join(tmp, "cache-attractors")
        if args.warm:
            timed(cmd, cache)
        wall, cpu, out = timed(cmd, cache)
        payload = json.loads(out)
        result["attractors"] = {
            "wall_s": wall,
            "cpu_s": cpu,
            "elapsed_s": payload["elapsed_s"],
            "found": len(payload["attractors"]),
            "kinds": [a["kind"] for a in payload["attractors"]],
        }
        if args.one_go:
            out_dir = os.path.join(tmp, "one-go")
            cmd_one = [*cmd[: cmd.index("--out") + 1], out_dir, "--no-settle"]
            cmd_one += cmd[cmd.index("--out") + 2 :]
            cache = os.path.join(tmp, "cache-one-go")
            if args.warm:
                timed(cmd_one, cache)
            wall, cpu, out = timed(cmd_one, cache)
            one = json.loads(out)
            result["attractors_one_go"] = {
                "wall_s": wall,
                "cpu_s": cpu,
                "elapsed_s": one["elapsed_s"],
                "found": len(one["attractors"]),
                "kinds": [a["kind"] for a in one["attractors"]],
                "labels_differ": _labels_differ(payload["files"][0], one["files"][0]),
            }
        if not args.skip_basins:
            spec = {
                "case": args.case,
                "lo": lo,
                "hi": hi,
                "steps": args.steps,
                "grid": args.grid,
                "transient": args.transient,
                "periods": args.periods,
                "lle_periods": args.lle_periods,
                "chunk": 20 * args.grid,  # the basins command's default, 20 rows
            }
            cmd = [sys.executable, "-c", BASINS, json.dumps(spec)]
            cache = os.path.join(tmp, "cache-basins")
            if args.warm:
                timed(cmd, cache)
            wall, cpu, out = timed(cmd, cache)
            result["basins_per_value"] = {"wall_s": wall, "cpu_s": cpu, **json.loads(out)}
            result["ratio"] = wall / result["attractors"]["wall_s"]
    result["machine"] = machine(load)
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

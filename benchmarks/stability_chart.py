"""Time of the stability chart: its pieces, and the whole command end to end.

    python benchmarks/stability_chart.py [--case B] [--no-friction] [--range 0.9,1.3,0,0.5]
        [--command]

Runs `jaxosc.chart.stability_chart` (no LLE map, no full-equation curves) twice in one process
on the CPU: the first call includes compiling (as a first run of the command with an empty
compilation cache), the second is the warm time. Also the process CPU time of each call (on a
shared machine the wall time includes other people's work). Prints one JSON object with the
CPU model, instruction set and load (`_common.machine`).

With `--command`, first the whole command `python -m jaxosc.stability_chart --case B --json`
(every curve type: rest-state tongues, CxA curves and the full equations' fold, branch-point,
torus and period-doubling curves; no LLE map) in a fresh process with an empty compilation
cache (`JAXOSC_CACHE_DIR` set to a new directory): its wall and CPU time and curve counts.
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

import jax

jax.config.update("jax_enable_x64", True)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402

from jaxosc.chart import stability_chart  # noqa: E402
from jaxosc.model._params import case_params  # noqa: E402


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def whole_command(args, box):
    """The command end to end in a fresh process, empty compilation cache."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "jaxosc.stability_chart", "--case", args.case,
                "--range", ",".join(repr(b) for b in box), "--json", "--no-checkpoint",
                "--no-plot", "--out", tmp]  # fmt: skip
        if args.no_friction:
            argv.append("--no-friction")
        env = dict(os.environ, JAXOSC_CACHE_DIR=os.path.join(tmp, "cache"))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        w = time.perf_counter()
        run = subprocess.run(argv, capture_output=True, text=True, env=env, check=True)
        wall = time.perf_counter() - w
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    payload = json.loads(run.stdout)
    counts = {}
    for c in payload["curves"]:
        key = f"{c['type']}/{c['source']}"
        counts[key] = counts.get(key, 0) + 1
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(f"command: {wall:.1f} s wall, {cpu:.1f} s CPU", file=sys.stderr)
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "curves": counts,
        "codim2_points": len(payload["codim2_points"]),
        "notes": payload.get("notes", []),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="B")
    ap.add_argument("--no-friction", action="store_true")
    ap.add_argument("--range", default="0.9,1.3,0,0.5")
    ap.add_argument("--command", action="store_true", help="also time the whole command")
    args = ap.parse_args()
    load0 = os.getloadavg()
    box = tuple(float(v) for v in args.range.split(","))
    params = case_params(args.case, omega=1.0, friction=not args.no_friction)
    result = {"case": args.case, "friction": not args.no_friction, "range": box}
    if args.command:
        result["command"] = whole_command(args, box)
    for label in ("first", "warm"):
        chart, wall, cpu = timed(lambda: stability_chart(params, ("omega", "q"), box))
        counts = {}
        for c in chart.curves:
            key = f"{c.kind}/{c.source}"
            counts[key] = counts.get(key, 0) + 1
        result[label] = {
            "wall_s": wall,
            "cpu_s": cpu,
            "curves": counts,
            "points": int(sum(len(c.points) for c in chart.curves)),
        }
        print(f"{label}: {wall:.1f} s wall, {cpu:.1f} s CPU", file=sys.stderr)
    result["machine"] = machine(load0)
    print(json.dumps(result))


if __name__ == "__main__":
    main()

"""Time of the stability chart's own pieces: the rest state's tongue edges and the CxA curves.

    python benchmarks/stability_chart.py [--case B] [--no-friction] [--range 0.9,1.3,0,0.5]

Runs `jaxosc.chart.stability_chart` (no LLE map, no full-equation curves) twice in one process
on the CPU: the first call includes compiling (as a first run of the command with an empty
compilation cache), the second is the warm time. Also the process CPU time of each call (on a
shared machine the wall time includes other people's work). Prints one JSON object with the
CPU model, instruction set and load (`_common.machine`).
"""

import argparse
import json
import os
import sys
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="B")
    ap.add_argument("--no-friction", action="store_true")
    ap.add_argument("--range", default="0.9,1.3,0,0.5")
    args = ap.parse_args()
    load0 = os.getloadavg()
    box = tuple(float(v) for v in args.range.split(","))
    params = case_params(args.case, omega=1.0, friction=not args.no_friction)
    result = {"case": args.case, "friction": not args.no_friction, "range": box}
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

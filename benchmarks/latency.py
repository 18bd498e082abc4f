"""Time to result: the README's commands as a user runs them, cold and warm, beside numba.

Each command runs in fresh interpreters, `rounds` times with an empty cache directory (cold:
no compiled program, no stored program) and `rounds` times with the cache a first, uncounted
run left (warm), cold and warm alternating (their order swapped every round), so a machine
that slows down or speeds up during the benchmark shifts both alike. Every run is timed as a
whole process (`wall_s`: interpreter start to exit, what a user waits for) and reports, from
its own `--timings` (on stderr; no `--json`, which a user need not ask for), the seconds spent
tracing, lowering and compiling (or loading) its programs, and the command's "computed in" time
where it prints one (the computation, compile included).
The numba `prange` script doing the brute-force command's integration (benchmarks/
_numba_rk4.py: import, JIT compile, integrate) runs in the same rounds, between the commands.

    python benchmarks/latency.py                 # quickstart, brute force, harmonic balance
    python benchmarks/latency.py --all           # and the stability chart, Floquet branches
    python benchmarks/latency.py --rounds 5 --out results/latency.json
    python benchmarks/latency.py --base /tmp/base   # beside another revision's checkout
                                                 # (git worktree add /tmp/base REV)

Prints one JSON object (medians and every run) with the machine: CPU model, instruction set,
cores, load average before and after.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine

import jaxosc

HERE = Path(__file__).resolve().parent
BRUTE = [
    "bifurcation", "--case", "B", "--mode", "brute", "--omega-min", "1.0", "--omega-max",
    "1.15", "--points", "8192", "--transient", "100", "--periods", "50", "--no-lyapunov",
    "--no-plot",
]  # fmt: skip
COMMANDS = {
    "quickstart": ["bifurcation", "--case", "A"],
    "brute_force": BRUTE,
    "harmonic_balance": ["harmonic_balance", "--case", "A", "--no-plot"],
}
MORE = {
    "stability_chart": ["stability_chart", "--case", "B", "--no-plot"],
    "floquet_continue": ["floquet", "--case", "A", "--continue", "--no-plot"],
}
SPP = 200  # the brute-force command's steps per period


_TIMINGS = re.compile(
    r"timings: ([\d.]+) s wall; (\d+) programs traced ([\d.]+) s, lowered ([\d.]+) s, "
    r"compiled or loaded ([\d.]+) s \((\d+) from the cache\)"
)
_ELAPSED = re.compile(r"computed in ([\d.]+) s")


def run_command(argv, cache: str, out: str, tree: str | None = None) -> dict:
    """One fresh process, as a user runs it (a summary on stdout, no JSON): its wall time and,
    from `--timings` on stderr, its tracing, lowering and compiling. `tree`: the checkout whose
    jaxosc runs (default this one)."""
    env = {**os.environ, "JAXOSC_CACHE_DIR": cache, "PYTHONPATH": tree or str(HERE.parent)}
    cmd = [sys.executable, "-m", f"jaxosc.{argv[0]}", *argv[1:], "--out", out, "--timings"]
    if argv[0] == "bifurcation":
        cmd.append("--no-checkpoint")
    t = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {done.stderr.strip().splitlines()[-1]}")
    found = _TIMINGS.search(done.stderr)
    elapsed = _ELAPSED.search(done.stdout + done.stderr)
    keys = ("process_s", "programs_traced", "trace_s", "lower_s", "compile_s", "cache_hits")
    parsed = {k: float(v) for k, v in zip(keys, found.groups(), strict=True)} if found else {}
    return {"wall_s": wall, "elapsed_s": float(elapsed.group(1)) if elapsed else None, **parsed}


def run_numba() -> dict:
    """The numba script of the brute-force command's integration, whole process."""
    P = _param_vector(jaxosc.case_params("B"))
    script = [
        sys.executable, str(HERE / "_numba_rk4.py"), "--params", json.dumps(P.tolist()),
        "--points", "8192", "--steps", str(150 * SPP), "--spp", str(SPP),
    ]  # fmt: skip
    t = time.perf_counter()
    done = subprocess.run(script, capture_output=True, text=True, check=True)
    return {"wall_s": time.perf_counter() - t, **json.loads(done.stdout)}


def _param_vector(p):
    from throughput import param_vector

    return param_vector(p)


def _median(runs, key):
    values = [r[key] for r in runs if r.get(key) is not None]
    return float(statistics.median(values)) if values else None


def summarize(runs) -> dict:
    keys = ("wall_s", "elapsed_s", "trace_s", "lower_s", "compile_s")
    return {f"median_{k}": _median(runs, k) for k in keys} | {"runs": runs}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="cold and warm runs each (3)")
    parser.add_argument("--all", action="store_true", help="also the slower commands")
    parser.add_argument("--only", default=None, help="comma-separated command labels")
    parser.add_argument("--out", default=None, help="also write the JSON to this file")
    parser.add_argument(
        "--base",
        default=None,
        metavar="DIR",
        help="a checkout of another revision (git worktree add DIR REV): its commands run in "
        "the same rounds, alternating with this checkout's, reported under 'base'",
    )
    args = parser.parse_args(argv)
    commands = {**COMMANDS, **(MORE if args.all else {})}
    if args.only:
        commands = {k: v for k, v in commands.items() if k in args.only.split(",")}
    load = os.getloadavg()
    trees = {"this": None} | ({"base": str(Path(args.base).resolve())} if args.base else {})
    results = {
        (tree, name): {"command": " ".join(v), "cold": [], "warm": []}
        for tree in trees
        for name, v in commands.items()
    }
    numba = []
    with tempfile.TemporaryDirectory() as tmp:
        warm_cache = {key: os.path.join(tmp, f"warm-{key[0]}-{key[1]}") for key in results}
        for (tree, name), cache in warm_cache.items():  # prime the warm caches (not counted)
            run_command(commands[name], cache, os.path.join(tmp, "out"), trees[tree])
        for r in range(args.rounds):
            order = ("cold", "warm") if r % 2 == 0 else ("warm", "cold")
            for name, argv in commands.items():
                for kind in order:
                    for tree in trees if r % 2 == 0 else list(trees)[::-1]:
                        key = (tree, name)
                        fresh = os.path.join(tmp, f"c{r}-{tree}-{name}")
                        cache = warm_cache[key] if kind == "warm" else fresh
                        res = run_command(argv, cache, os.path.join(tmp, "out"), trees[tree])
                        results[key][kind].append(res)
                        print(
                            f"round {r}: {tree} {name} {kind} {res['wall_s']:.2f} s",
                            file=sys.stderr,
                        )
            numba.append(run_numba())
            print(f"round {r}: numba script {numba[-1]['wall_s']:.2f} s", file=sys.stderr)
    out = {"machine": machine(load), "rounds": args.rounds, "jaxosc": jaxosc.__version__}
    numba_wall = float(np.median([n["wall_s"] for n in numba]))
    out["numba_brute_script"] = {"median_wall_s": numba_wall, "runs": numba}
    if args.base:
        out["base"] = {"tree": trees["base"]}
    for (tree, name), res in results.items():
        entry = {"command": res["command"]}
        for kind in ("cold", "warm"):
            entry[kind] = summarize(res[kind])
        if name == "brute_force":
            for kind in ("cold", "warm"):
                entry[kind]["numba_script_over_wall"] = numba_wall / entry[kind]["median_wall_s"]
        if tree == "this":
            out[name] = entry
        else:
            out["base"][name] = entry
    text = json.dumps(out, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()

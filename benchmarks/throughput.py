"""Batched fixed-step RK4 throughput: jaxosc against numba `prange`, side by side in one run.

    python benchmarks/throughput.py [--json] [--sizes 1,64,1024,...] [--quick] [--no-cli]

Case B, omega spread over [1.0, 1.15], 200 steps per period, float64, every implementation
integrating the identical classical RK4 steps from the same initial state. Sections of the one
JSON object printed on stdout:

- `rows`: trajectory-steps per second against the batch size N for jaxosc over all local
  devices and on one device; numba `prange` as a user first writes it (cos 2wt at every stage,
  `u**3`, `u**5`: what a user first writes), and numba tuned like jaxosc (the same rotation
  recurrence, Horner springs, one 1/sqrt per friction term); the ratios, compile times, and
  where jaxosc saturates;
- `observables`: the cost of each on-line observable relative to the plain step (maxima,
  stroboscopic samples and RMS; one tangent vector; everything) on all devices and on one;
- `float32`: the plain step in float32, and its error against float64;
- `bound` (a reference rate, not a bound): the operations of one step; the rate of the 8
  `rsqrt` and 4 divisions the step held before `jaxosc._fastmath`, alone, measured on this
  machine (`sqrt_div_kernel`), and jaxosc's peak as a multiple of it. The step no longer
  issues those operations that way (its `rsqrt` is `_fastmath`'s, the divisions are folded
  away), so it can run faster than this rate (multiples above 1 are expected); the
  `fastmath` variant times the same count of operations as the step now issues them;
- `cli_brute`: `python -m jaxosc.bifurcation --mode brute` end to end (its own `elapsed_s`,
  compile included, and the wall time of the whole command: start-up, the CxA overlay, the
  files) against numba running the same work (RK4 with the tangent vector, the event-located
  maxima and the RMS amplitudes; `benchmarks/bifurcation.py`'s kernel), and against numba's
  plain steps (`--brute-flags=--no-lyapunov` times the command without λ1, `--brute-plot`
  with its figure).

Timings are best-of-k wall-clock times (the observables: medians of interleaved rounds, the
ratios of nearby runs); the process CPU time is reported too, since the machine may be shared
(`machine` records the CPU, its instruction set and the load average). The numba kernels run
with denormals flushed to zero, as XLA's CPU runtime does (`fp_environment`; `--ieee` times
the kernels again with IEEE denormals, which slow down trajectories decaying to rest).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import fp_environment, machine
from _numba_rk4 import numba_kernels

import jaxosc

jaxosc.use_cpu_devices()  # before any JAX computation: every core a device, 512-bit vectors

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

SPP = 200
Y0 = (0.99, 0.88, 1.1, 0.0)


def step_operations():
    """Floating-point operations of one RK4 step, counted from the formulas of `_eom`.

    Per evaluation of the accelerations: k = p + q c (2), x = alpha v (2), x^2 + 1 (4), the two
    friction values x r (2), u1 - u2 (1), the two quintic springs in Horner form (2 x 5), mu k
    (1), and the two sums of four terms (2 x 6): 34 flops, 2 square roots, 2 divisions (r =
    1/sqrt(x^2 + 1)). Four evaluations, three stage states y + c h k (3 x 4 x 2), the update
    y + h/6 (k1 + 2 k2 + 2 k3 + k4) (4 x 8), the rotation of (cos, sin) (2 x 6).
    """
    per_eval = 2 + 2 + 4 + 2 + 1 + 10 + 1 + 12
    flops = 4 * per_eval + 3 * 4 * 2 + 4 * 8 + 2 * 6
    return {"flops": flops, "sqrt": 8, "div": 8}


def sqrt_div_kernel(n, steps, devices=None, fastmath=False):
    """The square roots and divisions of `steps` RK4 steps and nothing else, on `n` lanes.

    The compiled jaxosc step holds 8 `rsqrt` (the friction laws of the four stages) and 4
    divisions (the stored stage derivatives, see `_schemes.materializer`); this kernel does
    exactly those per lane and step, in one fused loop with a multiply-add each to keep them
    dependent, sharded over the devices like the engine: the rate at which this machine and
    XLA issue them. It is a reference rate, not a bound: the step as compiled now uses
    `jaxosc._fastmath` (its `rsqrt` a vector square root and division on CPUs without
    AVX-512, its `keep` a division LLVM folds away), so the step itself can run faster than
    the plain kernel. With `fastmath`, the same operations as the step now issues them.
    """
    from jaxosc._fastmath import keep, rsqrt
    from jaxosc.engine._shard import map_batch

    def fn(x, one):
        def body(_, x):
            for i in range(8):
                x = 0.5 * x + (rsqrt if fastmath else jax.lax.rsqrt)(x * x + 1.0)
                if i % 2:
                    x = keep(x) if fastmath else x / one
            return x

        return jax.lax.fori_loop(0, steps, body, x)

    x0 = jnp.linspace(0.1, 1.0, n)

    def go():
        return jax.block_until_ready(map_batch(fn, (x0, jnp.asarray(1.0)), devices=devices))

    return go


def param_vector(p):
    names = (
        "mu",
        "p",
        "q",
        "kappa13",
        "kappa15",
        "kappa21",
        "kappa23",
        "kappa25",
        "zeta1",
        "zeta2",
        "sigma1",
        "sigma2",
        "alpha",
    )
    return np.array([float(getattr(p, k)) for k in names])


def timed(fn, repeats):
    """Best-of-`repeats` wall and process-CPU seconds of `fn()`."""
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def jax_runner(n, periods, devices=None, dtype=None, **kw):
    """A closure running `jaxosc.integrate` on the benchmark batch of `n` trajectories."""
    params = jaxosc.case_params("B").replace(omega=np.linspace(1.0, 1.15, n))
    y0 = np.broadcast_to(np.asarray(Y0), (n, 4))
    kw.setdefault("strobe", False)

    def go():
        sol = jaxosc.integrate(
            params, y0, periods=periods, steps_per_period=SPP, devices=devices, dtype=dtype, **kw
        )
        return jax.block_until_ready(sol)

    return go


def engine_rows(sizes, repeats, min_work, ieee=False):
    P = param_vector(jaxosc.case_params("B"))
    nb_cos, nb_rot = numba_kernels()
    nb_cos(np.array(Y0), np.array([1.0, 1.1]), P, 10, SPP)  # compile
    nb_rot(np.array(Y0), np.array([1.0, 1.1]), P, 10, SPP)
    rows = []
    for n in sizes:
        # At least `min_work` steps per run, but at most a million per trajectory (small N).
        periods = max(2, math.ceil(min(min_work, n * 1e6) / (n * SPP)))
        steps = periods * SPP
        omegas = np.linspace(1.0, 1.15, n)
        row = {"n": n, "periods": periods, "trajectory_steps": n * steps}
        for name, dev in (("jaxosc", None), ("jaxosc_1_device", 1)):
            go = jax_runner(n, periods, devices=dev)
            t = time.perf_counter()
            go()
            first = time.perf_counter() - t
            wall, cpu = timed(go, repeats)
            row[f"{name}_steps_per_s"] = n * steps / wall
            row[f"{name}_cpu_s"] = cpu
            row[f"{name}_compile_s"] = max(first - wall, 0.0)
        for name, kern in (("numba_prange_cos", nb_cos), ("numba_prange_rotation", nb_rot)):
            wall, cpu = timed(
                lambda k=kern, o=omegas, s=steps: k(np.array(Y0), o, P, s, SPP), repeats
            )
            row[f"{name}_steps_per_s"] = n * steps / wall
            row[f"{name}_cpu_s"] = cpu
            if ieee:  # the same kernel with IEEE denormals (what it costs a baseline)
                wall, _ = timed(
                    lambda k=kern, o=omegas, s=steps: k(np.array(Y0), o, P, s, SPP, False), repeats
                )
                row[f"{name}_ieee_denormals_steps_per_s"] = n * steps / wall
        final = np.asarray(jax_runner(n, periods)().final)
        row["max_abs_difference_vs_numba"] = float(
            np.max(np.abs(final - nb_rot(np.array(Y0), omegas, P, steps, SPP)))
        )
        best_numba = max(
            row["numba_prange_cos_steps_per_s"], row["numba_prange_rotation_steps_per_s"]
        )
        row["ratio_vs_numba_cos"] = row["jaxosc_steps_per_s"] / row["numba_prange_cos_steps_per_s"]
        row["ratio_vs_best_numba"] = row["jaxosc_steps_per_s"] / best_numba
        rows.append(row)
        print(
            f"N={n}: jaxosc {row['jaxosc_steps_per_s'] / 1e6:.1f} M/s, numba "
            f"{row['numba_prange_cos_steps_per_s'] / 1e6:.1f} (cos) / "
            f"{row['numba_prange_rotation_steps_per_s'] / 1e6:.1f} (rotation) M/s",
            file=sys.stderr,
            flush=True,
        )
    return rows


def observables(n, periods, rounds):
    configs = {
        "plain": {},
        "maxima": {"maxima": 8},
        "maxima_strobe_rms": {"maxima": 8, "strobe": True, "rms": True},
        "rms": {"rms": True},
        "tangent": {"lyapunov": 1},
        "all": {"maxima": 8, "strobe": True, "rms": True, "lyapunov": 1},
    }
    out = {"n": n, "periods": periods}
    for label, dev in (("all_devices", None), ("one_device", 1)):
        runners = {k: jax_runner(n, periods, devices=dev, **kw) for k, kw in configs.items()}
        compile_s = {}
        for k, go in runners.items():
            t = time.perf_counter()
            go()
            compile_s[k] = time.perf_counter() - t
        walls = {k: [] for k in runners}
        cpus = {k: [] for k in runners}
        for _ in range(rounds):  # interleaved, so load changes hit every variant alike
            for k, go in runners.items():
                wall, cpu = timed(go, 1)
                walls[k].append(wall)
                cpus[k].append(cpu)
        res = {}
        for k in runners:
            # Medians: on a shared machine the fastest of k runs is an outlier as often as not
            # (seen 25 % below the median), the median of interleaved rounds is stable.
            ratio = np.array(walls[k]) / np.array(walls["plain"])
            res[k] = {
                "steps_per_s": n * periods * SPP / np.median(walls[k]),
                "cost_vs_plain": float(np.median(walls[k]) / np.median(walls["plain"])),
                "cost_vs_plain_quartiles_per_round": np.percentile(ratio, [25, 75]).tolist(),
                "cpu_cost_vs_plain": float(np.median(cpus[k]) / np.median(cpus["plain"])),
                "first_call_s": compile_s[k],
            }
        out[label] = res
    return out


def float32_section(n, periods, rounds):
    go64 = jax_runner(n, periods)
    go32 = jax_runner(n, periods, dtype="float32")
    go64(), go32()
    walls = {go64: [], go32: []}
    for _ in range(rounds):  # interleaved rounds, medians (as in `observables`)
        for go in walls:
            walls[go].append(timed(go, 1)[0])
    w64, w32 = (float(np.median(walls[go])) for go in (go64, go32))
    p = jaxosc.case_params("A", omega=1.15)
    y0 = (0.55, 0.22, 1.1, -1.1)
    s64 = jaxosc.integrate(p, y0, periods=300, rms=True)
    s32 = jaxosc.integrate(p, y0, periods=300, rms=True, dtype="float32")
    err = np.max(np.abs(np.asarray(s32.strobe, float) - np.asarray(s64.strobe)), axis=1)
    return {
        "n": n,
        "float64_steps_per_s": n * periods * SPP / w64,
        "float32_steps_per_s": n * periods * SPP / w32,
        "speedup": w64 / w32,
        "periodic_orbit": "case A, omega 1.15, (0.55, 0.22, 1.1, -1.1), 300 periods",
        "strobe_error_first_50_periods": float(err[:50].max()),
        "strobe_error_last_100_periods": float(err[-100:].max()),
        "amplitude_relative_error": float(
            np.max(np.abs(np.asarray(s32.amplitude, float) / np.asarray(s64.amplitude) - 1))
        ),
    }


def cli_brute(points, transient, periods, flags=(), plot=False, overlay_rounds=0):
    """The brute-force diagram command end to end, against numba doing the same work.

    Run in fresh interpreters: with an empty compilation cache (compile included), again with
    the cache the first run left (`JAXOSC_CACHE_DIR`), with an empty cache and XLA's own
    compiler options for the batch program (`JAXOSC_XLA_OPTIONS=default`), and with an empty
    cache and the CxA overlay in a low-priority worker process instead of the command's thread
    (`JAXOSC_OVERLAY=process`). Both the command's own
    `elapsed_s` (the time-domain computation, compile included) and the wall time of the whole
    command (interpreter start, imports, the CxA overlay, writing the files) are reported.
    `flags`: extra flags of the command (e.g. `--no-lyapunov`); `plot`: draw the figure too
    (without it the command runs with `--no-plot`). `overlay_rounds`: that many rounds more of
    the overlay's two places (thread, worker process) in alternating order, empty caches, with
    their medians (`overlay_alternating`): single cold runs scatter by ±20 % on a busy machine.
    """
    cmd = [
        sys.executable,
        "-m",
        "jaxosc.bifurcation",
        "--case",
        "B",
        "--mode",
        "brute",
        "--points",
        str(points),
        "--transient",
        str(transient),
        "--periods",
        str(periods),
        *(() if plot else ("--no-plot",)),
        "--json",
        "--no-checkpoint",
        *flags,
    ]
    runs, walls = {}, {}

    def run_command(run_env):
        """One run of the command in a fresh interpreter: `(wall_s, its JSON)`."""
        t = time.perf_counter()
        done = subprocess.run(
            cmd + ["--out", tmp], capture_output=True, text=True, check=True, env=run_env
        )
        return time.perf_counter() - t, json.loads(done.stdout)

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "JAXOSC_CACHE_DIR": os.path.join(tmp, "cache")}
        # The third run: empty cache again, the batch program compiled with XLA's own options
        # instead of jaxosc's (`JAXOSC_XLA_OPTIONS=default`), the same results to the bit.
        xla = {
            **env,
            "JAXOSC_CACHE_DIR": os.path.join(tmp, "cache_xla"),
            "JAXOSC_XLA_OPTIONS": "default",
        }
        # The fourth: empty cache, the overlay in its worker process (`JAXOSC_OVERLAY=process`),
        # the same overlay to the bit.
        process = {
            **env,
            "JAXOSC_CACHE_DIR": os.path.join(tmp, "cache_process"),
            "JAXOSC_OVERLAY": "process",
        }
        for label, run_env in (
            ("cold_cache", env),
            ("warm_cache", env),
            ("cold_cache_xla_default_options", xla),
            ("cold_cache_overlay_process", process),
        ):
            walls[label], runs[label] = run_command(run_env)
        alternating = {"thread": [], "process": []}
        for r in range(overlay_rounds):
            for mode in ("thread", "process") if r % 2 == 0 else ("process", "thread"):
                run_env = {
                    **env,
                    "JAXOSC_CACHE_DIR": os.path.join(tmp, f"cache_{mode}_{r}"),
                    "JAXOSC_OVERLAY": mode,
                }
                wall, data = run_command(run_env)
                alternating[mode].append((wall, data["elapsed_s"]))
    brute = runs["cold_cache"]["brute"]
    steps = runs["cold_cache"]["trajectory_steps"]
    same = runs["cold_cache_xla_default_options"]["brute"] == brute
    out = {
        "command": " ".join(cmd[1:]),
        "trajectory_steps": steps,
        "xla_default_options_same_result": same,
        "overlay_process_same_result": all(
            runs["cold_cache_overlay_process"].get(k) == runs["cold_cache"].get(k)
            for k in ("brute", "cxa")
        ),
    }
    if overlay_rounds:
        out["overlay_alternating"] = {
            "rounds": overlay_rounds,
            **{
                mode: {
                    "wall_s": [w for w, _ in v],
                    "elapsed_s": [e for _, e in v],
                    "median_wall_s": float(np.median([w for w, _ in v])),
                    "median_elapsed_s": float(np.median([e for _, e in v])),
                }
                for mode, v in alternating.items()
            },
        }
    for label, data in runs.items():
        out[label] = {
            "elapsed_s": data["elapsed_s"],
            "wall_s": walls[label],
            "steps_per_s": steps / data["elapsed_s"],
        }
    P = param_vector(jaxosc.case_params("B"))
    nb_cos, _ = numba_kernels()
    omegas = np.linspace(1.00, 1.15, points)
    nb_cos(np.array(Y0), omegas[:2], P, 10, SPP)
    wall, _ = timed(lambda: nb_cos(np.array(Y0), omegas, P, (transient + periods) * SPP, SPP), 1)
    out["numba_plain_steps_s"] = wall
    # The same kernel as a script run from a fresh interpreter: import, compile and integrate
    # (numba caches nothing between runs here), the end-to-end counterpart of the wall time.
    script = [
        sys.executable,
        str(Path(__file__).with_name("_numba_rk4.py")),
        "--params",
        json.dumps(P.tolist()),
        "--points",
        str(points),
        "--steps",
        str((transient + periods) * SPP),
        "--spp",
        str(SPP),
    ]
    t = time.perf_counter()
    done = subprocess.run(script, capture_output=True, text=True, check=True)
    out["numba_plain_script_wall_s"] = time.perf_counter() - t
    out["numba_plain_script"] = json.loads(done.stdout)
    for label, data in runs.items():
        out[label]["ratio_vs_numba_plain_steps"] = wall / data["elapsed_s"]
        out[label]["wall_ratio_vs_numba_plain_steps"] = wall / walls[label]
        out[label]["wall_ratio_vs_numba_plain_script"] = (
            out["numba_plain_script_wall_s"] / walls[label]
        )
    for mode in ("thread", "process") if overlay_rounds else ():
        alt = out["overlay_alternating"][mode]
        alt["median_elapsed_ratio_vs_numba_plain_steps"] = wall / alt["median_elapsed_s"]
        alt["median_wall_ratio_vs_numba_plain_steps"] = wall / alt["median_wall_s"]
    if "--no-lyapunov" in flags:
        return out  # the same-work kernel below carries the tangent
    sweeps = _bifurcation_numba()
    if sweeps is not None:
        params = jaxosc.case_params("B", omega=1.1)
        kernel = sweeps(params)
        y0 = np.broadcast_to(np.asarray(Y0), (points, 4)).copy()
        kernel(y0[:2], omegas[:2, None].copy(), 1, 1, 8, 2)  # compile
        t = time.perf_counter()
        amp, final, lle, _ = kernel(y0, omegas[:, None].copy(), transient, periods, SPP, 8)
        out["numba_same_work_s"] = time.perf_counter() - t
        for label, data in runs.items():
            out[label]["ratio_vs_numba_same_work"] = out["numba_same_work_s"] / data["elapsed_s"]
            out[label]["wall_ratio_vs_numba_same_work"] = out["numba_same_work_s"] / walls[label]
        ours = np.array([np.nan if v is None else v for v in brute["lle"]], dtype=float)
        both = np.isfinite(ours) & np.isfinite(lle[:, 0])
        diff = np.abs(ours[both] - lle[both, 0])
        # Chaotic trajectories part ways at round-off, and so do their finite-time exponents.
        out["lle_difference_vs_numba"] = {
            "median": float(np.median(diff)),
            "fraction_below_1e-6": float(np.mean(diff < 1e-6)),
        }
    return out


def _bifurcation_numba():
    path = Path(__file__).with_name("bifurcation.py")
    if not path.exists():
        return None
    import importlib.util

    spec = importlib.util.spec_from_file_location("_bench_bifurcation", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
        return module.numba_sweeps
    except Exception:  # noqa: BLE001 (another script: use it only if it loads)
        return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="(always JSON; kept for symmetry)")
    parser.add_argument("--sizes", default="1,16,256,1024,2048,4096,8192,16384,65536")
    parser.add_argument("--repeats", type=int, default=3, help="best of k (3)")
    parser.add_argument(
        "--min-work", type=float, default=4e7, help="trajectory-steps per timed run at least (4e7)"
    )
    parser.add_argument(
        "--rounds",
        type=int,
        default=15,
        help="interleaved rounds of the observables section, median (15)",
    )
    parser.add_argument("--quick", action="store_true", help="small sizes, one repeat")
    parser.add_argument(
        "--ieee", action="store_true", help="time the numba kernels with IEEE denormals too"
    )
    parser.add_argument("--no-cli", action="store_true", help="skip the command end to end")
    parser.add_argument(
        "--sections",
        default="rows,observables,float32,cli",
        help="which sections to run (rows,observables,float32,cli)",
    )
    parser.add_argument(
        "--brute-points",
        type=int,
        default=8192,
        help="grid points of the brute-force command (8192)",
    )
    parser.add_argument(
        "--brute-flags",
        default="",
        help="extra flags of the brute-force command, comma-separated (e.g. --no-lyapunov)",
    )
    parser.add_argument(
        "--brute-plot", action="store_true", help="let the brute-force command draw its figure"
    )
    parser.add_argument(
        "--overlay-rounds",
        type=int,
        default=0,
        help="alternating rounds of the CxA overlay in a thread and in a worker process (0)",
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes, args.repeats, args.min_work, args.brute_points = "1,1024,4096", 1, 4e6, 1024
    sizes = [int(s) for s in args.sizes.split(",")]
    load0 = os.getloadavg()
    result = {
        "benchmark": "throughput",
        "case": "B",
        "steps_per_period": SPP,
        "dtype": "float64",
        "timing": f"best of {args.repeats}, wall clock (process CPU time alongside); "
        f"observables: medians of {args.rounds} interleaved rounds",
        "device": [str(d) for d in jax.local_devices()],
        "backend": jax.default_backend(),
        "machine": None,  # filled in at the end (load average before and after)
        "floating_point": fp_environment(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "versions": {"jax": jax.__version__, "jaxosc": jaxosc.__version__},
    }
    sections = set(args.sections.split(","))
    if args.no_cli:
        sections.discard("cli")
    if "rows" in sections:
        _rows_section(result, sizes, args)
    n_obs = 4096 if not args.quick else 1024
    if "observables" in sections:
        result["observables"] = observables(
            n_obs, 20 if not args.quick else 4, args.rounds if not args.quick else 2
        )
    if "float32" in sections:
        result["float32"] = float32_section(
            n_obs, 20 if not args.quick else 4, args.rounds if not args.quick else 2
        )
    if "cli" in sections:
        flags = [f for f in args.brute_flags.split(",") if f]
        result["cli_brute"] = cli_brute(
            args.brute_points, 100, 50, flags, args.brute_plot, args.overlay_rounds
        )
    result["machine"] = machine(load0)
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


def _rows_section(result, sizes, args):
    rows = engine_rows(sizes, args.repeats, args.min_work, ieee=args.ieee)
    result["rows"] = rows
    big = [r for r in rows if r["n"] >= 1024]
    result["min_ratio_vs_numba_cos_n_ge_1024"] = min(
        (r["ratio_vs_numba_cos"] for r in big), default=None
    )
    result["min_ratio_vs_best_numba_n_ge_1024"] = min(
        (r["ratio_vs_best_numba"] for r in big), default=None
    )
    peak = max(rows, key=lambda r: r["jaxosc_steps_per_s"])
    result["saturation"] = {
        "peak_steps_per_s": peak["jaxosc_steps_per_s"],
        "at_n": peak["n"],
        "first_n_within_10_percent": next(
            r["n"] for r in rows if r["jaxosc_steps_per_s"] >= 0.9 * peak["jaxosc_steps_per_s"]
        ),
    }
    ops = step_operations()
    measured = {}
    for label, dev in (("all_devices", None), ("one_device", 1)):
        n, steps = 4096, max(100, int(args.min_work / 4096))
        go = sqrt_div_kernel(n, steps, dev)
        go()
        measured[label] = n * steps / timed(go, args.repeats)[0]
    go = sqrt_div_kernel(n, steps, None, fastmath=True)
    go()
    measured["fastmath"] = n * steps / timed(go, args.repeats)[0]
    result["bound"] = {
        **ops,
        "sqrt_div_bound_steps_per_s": measured["all_devices"],
        "sqrt_div_bound_one_device_steps_per_s": measured["one_device"],
        "fraction_of_sqrt_div_bound": peak["jaxosc_steps_per_s"] / measured["all_devices"],
        "sqrt_div_bound_note": "a reference rate, not a bound (the key names are kept): "
        "measured in this run, the 8 rsqrt and 4 divisions the step held before "
        "jaxosc._fastmath, alone, on 4096 lanes (sqrt_div_kernel); the step now issues them "
        "through _fastmath (the divisions folded away) and may run faster than this rate",
        "sqrt_div_fastmath_bound_steps_per_s": measured["fastmath"],
        "fraction_of_sqrt_div_fastmath_bound": peak["jaxosc_steps_per_s"] / measured["fastmath"],
    }


if __name__ == "__main__":
    main()

"""`python -m jaxosc.sweep`: sqrt(2)*RMS amplitudes against omega, sweeping up and/or down.

The paper's "RK sweep" (Sec. 4.1): omega stepped from --omega-min to --omega-max (up) or back
(down), the state carried from step to step with the excitation phase kept continuous; at each
step --transient periods are discarded and the amplitudes taken over --periods periods. Both
directions start from --ic and run as one batch.

Without --omega-min/--omega-max the sweep starts where `bifurcation` starts, on the case's
large-amplitude motion: both directions from the case's bifurcation state at --omega-start (A:
1.15 from (0.55, 0.22, 1.1, -1.1), up to 1.70 and down to 0.90; B: 1.11 from (0.99, 0.88, 1.1,
0), up to 1.15 and down to 1.00). With a range and no --omega-start, the up sweep starts at
--omega-min and the down sweep at --omega-max.
"""

import sys
import time

import numpy as np

from .._errors import InputError, status_counts
from ._common import (
    _is_oscillator,
    add_devices_flag,
    check_budget,
    check_positive_int,
    cli_main,
    emit_json,
    failed_note,
    log,
    make_parser,
    name_suffix,
    needs_range,
    open_checkpoint,
    output_dir,
    params_from_args,
    parse_float,
    parse_ic,
    progress,
    save_figure,
    say,
    setup_devices,
    system_defaults,
    system_from_args,
    wants_plot,
    write_data,
)

STATUS_NAMES = ("ok", "diverged", "nonfinite", "overflow")
# A step is at rest when both sqrt(2)*RMS amplitudes are below this (the classifier's rest_tol).
REST_AMPLITUDE = 1e-3


def build_parser():
    parser = make_parser("sweep", __doc__, fixed_step=True)
    parser.add_argument(
        "--omega-min", default=None, help="lowest frequency (default: the case's, A 0.90, B 1.00)"
    )
    parser.add_argument(
        "--omega-max", default=None, help="highest frequency (default: the case's, A 1.70, B 1.15)"
    )
    parser.add_argument(
        "--omega-start",
        default=None,
        help="where both sweeps start (default: the case's, A 1.15, B 1.11, "
        "without a range; with one, each sweep starts at its end)",
    )
    parser.add_argument("--points", type=int, default=51, help="frequency steps per direction (51)")
    parser.add_argument(
        "--direction",
        default="both",
        choices=("up", "down", "both"),
        help="sweep up, down or both (default)",
    )
    parser.add_argument(
        "--transient", type=int, default=100, help="discarded periods per step (100)"
    )
    parser.add_argument("--periods", type=int, default=50, help="recorded periods per step (50)")
    parser.add_argument(
        "--chunk", type=int, default=10, help="steps per compiled chunk (progress, checkpoints; 10)"
    )
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished chunks for resuming"
    )
    add_devices_flag(parser)
    return parser


def _frequencies(args, defaults, system=None) -> tuple[float, float, dict]:
    """`(omega_min, omega_max, {"up": start, "down": start})` from the flags and the case (or
    the System's `frequency_range` and default frequency)."""
    ranged = args.omega_min is not None or args.omega_max is not None
    if defaults["omega_down"] is None and (args.omega_min is None or args.omega_max is None):
        raise needs_range(system, "--omega-min and --omega-max")
    lo = parse_float(
        defaults["omega_down"] if args.omega_min is None else args.omega_min,
        "--omega-min",
        positive=True,
    )
    hi = parse_float(
        defaults["omega_up"] if args.omega_max is None else args.omega_max,
        "--omega-max",
        positive=True,
    )
    if not lo < hi:
        raise InputError(f"--omega-min ({lo:g}) must be below --omega-max ({hi:g})")
    if args.omega_start is None and ranged:
        return lo, hi, {"up": lo, "down": hi}
    start = parse_float(
        defaults["omega_start"] if args.omega_start is None else args.omega_start,
        "--omega-start",
        positive=True,
    )
    if not lo <= start <= hi:
        raise InputError(
            f"--omega-start ({start:g}) must lie in [--omega-min, --omega-max] = [{lo:g}, {hi:g}]"
        )
    return lo, hi, {"up": start, "down": start}


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    devices = setup_devices(args)
    from ..analyses._bifurcation import PAPER_DEFAULTS
    from ..analyses._sweep import frequency_sweep
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    case = _check_case(args.case)
    system = system_from_args(args)
    defaults = PAPER_DEFAULTS[case] if system == OSCILLATOR else system_defaults(system)
    lo, hi, starts = _frequencies(args, defaults, system)
    points = check_positive_int(args.points, "--points", minimum=2)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=1)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    chunk = check_positive_int(args.chunk, "--chunk")
    y0 = parse_ic(args.ic, default=defaults["ic"], system=system)
    params = params_from_args(args, omega=lo)
    pdict = system.params_dict(params)
    case = case if system == OSCILLATOR else type(system).__name__
    ndir = 2 if args.direction == "both" else 1
    check_budget(
        args,
        steps=ndir * points * (transient + periods) * spp,
        memory=ndir * points * periods * 4 * 8.0,
    )
    out = output_dir(args)
    directions = ("up", "down") if args.direction == "both" else (args.direction,)
    for d in directions:
        end = hi if d == "up" else lo
        if starts[d] == end:
            raise InputError(
                f"--omega-start ({starts[d]:g}) leaves nothing to sweep {d}: it "
                f"must lie strictly between --omega-min and --omega-max"
            )
    omegas = np.stack([np.linspace(starts[d], hi if d == "up" else lo, points) for d in directions])
    settings = {
        "ic": y0,
        "omega_min": lo,
        "omega_max": hi,
        "points": points,
        "directions": directions,
        "transient": transient,
        "periods": periods,
        "steps_per_period": spp,
        "method": args.method,
        "chunk": chunk,
    }
    if starts != {"up": lo, "down": hi}:  # keys of the old settings stay as they were
        settings["omega_start"] = starts["up"]
    ckpt = open_checkpoint(args, out, "sweep", {"case": case, "params": pdict, **settings})
    t0 = time.perf_counter()
    with progress(points, "sweep") as bar:
        res = frequency_sweep(
            params,
            np.stack([y0] * len(directions)),
            omegas,
            transient=transient,
            periods=periods,
            steps_per_period=spp,
            method=args.method,
            chunk=chunk,
            progress=bar,
            checkpoint=ckpt,
            devices=devices,
            system=system,
        )
    elapsed = time.perf_counter() - t0
    results = {d: res.select(i) for i, d in enumerate(directions)}
    payload = {}
    arrays = {}
    for d, r in results.items():
        payload[d] = {
            "omega": r.value,
            "amplitude_u1": r.amplitude[:, 0],
            "amplitude_u2": r.amplitude[:, 1] if r.amplitude.shape[1] > 1 else None,
            "status": [STATUS_NAMES[int(s)] for s in r.status],
            "status_counts": status_counts(r.status),
        }
        rest = int(np.sum(np.all(np.asarray(r.amplitude) < REST_AMPLITUDE, axis=1)))
        payload[d].update(steps_at_rest=rest, all_at_rest=rest == len(r.value))
        if rest == len(r.value):
            log(
                f"warning: the {d} sweep stayed at rest at all {rest} steps (a1, a2 < "
                f"{REST_AMPLITUDE:g}): start it on a motion with --ic or --omega-start, e.g. "
                "the case's defaults (no --omega-min/--omega-max)"
            )
        arrays.update(
            {
                f"{d}_omega": r.value,
                f"{d}_amplitude": r.amplitude,
                f"{d}_final": r.final,
                f"{d}_status": r.status,
            }
        )
    stem = f"sweep_{case}" + name_suffix(args)
    meta = {
        "command": "sweep",
        "case": case,
        "params": pdict,
        "settings": settings,
        "elapsed_s": elapsed,
    }
    files = [str(write_data(out / f"{stem}.npz", arrays, meta))]
    if wants_plot(args, system) and not _is_oscillator(system):
        from ..plots import plot_system_sweep

        fig = plot_system_sweep(results.get("up"), results.get("down"), system=system)
        files += save_figure(fig, out, stem)
    elif wants_plot(args, system):
        from ..plots import plot_sweep

        friction = "no friction" if args.no_friction else "with friction"
        fig = plot_sweep(
            results.get("up"),
            results.get("down"),
            title=f"case {case}, {friction}: sweeps from "
            + ("" if starts["up"] != starts["down"] else f"omega = {starts['up']:g}, ")
            + f"{np.asarray(y0).tolist()}"
            + failed_note(results),
        )
        files += save_figure(fig, out, stem)
    ckpt.finish()
    payload["files"] = files
    payload["elapsed_s"] = elapsed
    payload["resumed_chunks"] = ckpt.resumed
    if args.json:
        emit_json(payload)
    else:
        for d, r in results.items():
            a = np.asarray(r.amplitude)
            k = int(np.nanargmax(a[:, 0])) if np.any(np.isfinite(a[:, 0])) else 0
            bad = status_counts(r.status)
            a2 = f" (a2 = {a[k, 1]:.4f})" if a.shape[1] > 1 else ""
            say(
                f"{d}: {points} steps {r.value[0]:g} -> {r.value[-1]:g}; largest a1 = "
                f"{a[k, 0]:.4f}{a2} at omega = {r.value[k]:.4f}; "
                f"steps at rest (a1 < 1e-3): {int(np.sum(a[:, 0] < 1e-3))}"
                + (
                    f"; {bad['diverged'] + bad['nonfinite']} steps failed"
                    if bad["diverged"] + bad["nonfinite"]
                    else ""
                )
            )
        log(f"computed in {elapsed:.1f} s (compile included)")
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

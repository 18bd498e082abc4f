"""`python -m jaxosc.lyapunov`: the largest Lyapunov exponent (or spectrum) and its convergence.

One trajectory: lambda_1 against the number of forcing periods n (paper Figs larg1-larg5), the
full spectrum with --spectrum (checked against the averaged divergence), and the motion label.
With --map NAME=LO:HI:N,NAME=LO:HI:N: the largest exponent over a grid of two parameters from
the same initial state, in checkpointed chunks. Exponents are per unit tau unless --per-period.
Defaults follow the paper's case B chaotic orbit (omega = 1.125 from (0.99, 0.88, 1.1, 0)).
"""

import sys
import time

import numpy as np

from .._errors import InputError
from ..model._cases import CASE_STATE, ORBIT_OMEGA
from ._common import (
    _is_oscillator,
    add_classify_flags,
    add_devices_flag,
    check_budget,
    check_positive_int,
    classify_options_from_args,
    cli_main,
    context,
    emit_json,
    log,
    make_parser,
    name_suffix,
    open_checkpoint,
    output_dir,
    params_from_args,
    parse_float,
    parse_ic,
    progress,
    save_figure,
    say,
    setup_devices,
    system_from_args,
    time_unit,
    wants_plot,
    write_data,
)

DEFAULTS = {c: (ORBIT_OMEGA[c], CASE_STATE[c]) for c in CASE_STATE}
# 800 steps per period: the friction's zero-velocity spikes (alpha = 1000) are far shorter than
# a step; under-resolved, they make case B lock onto spurious long-period orbits (omega = 1.10:
# period 14 at 200 steps; omega = 1.11: period 197 at 400 steps after ~1500 periods; docs).
DEFAULT_STEPS = 800
STATUS = ["ok", "diverged", "nonfinite", "overflow"]


def parse_map(text, names=None) -> dict:
    """`"omega=1.0:1.15:100,q=0.1:0.4:100"` → `{"omega": array, "q": array}` (rows first);
    `names`: the parameters allowed (default the oscillator's)."""
    from ..model._params import PARAM_NAMES

    known = PARAM_NAMES if names is None else names

    axes = {}
    for item in str(text).split(","):
        name, _, spec = item.partition("=")
        name = name.strip()
        if name not in known:
            raise InputError(f"--map: unknown parameter {name!r}; known: {', '.join(known)}")
        parts = spec.split(":")
        if len(parts) != 3:
            raise InputError(f"--map expects NAME=LO:HI:N, got {item!r}")
        lo = parse_float(parts[0], f"--map {name} LO")
        hi = parse_float(parts[1], f"--map {name} HI")
        try:
            count = int(parts[2])
        except ValueError:
            raise InputError(f"--map {name} N must be an integer, got {parts[2]!r}") from None
        if count < 1 or (count > 1 and not hi > lo):
            raise InputError(f"--map {name}: need N >= 1 and LO < HI, got {spec!r}")
        if name in axes:
            raise InputError(f"--map names {name!r} twice")
        axes[name] = np.linspace(lo, hi, count)
    if len(axes) != 2:
        raise InputError(f"--map needs exactly two parameters, got {len(axes)}")
    return axes


def build_parser():
    parser = make_parser("lyapunov", __doc__, fixed_step=True)
    parser.set_defaults(steps_per_period=DEFAULT_STEPS)
    for action in parser._actions:
        if action.dest == "steps_per_period":
            action.help = f"fixed steps per excitation period (default {DEFAULT_STEPS})"
    parser.add_argument("--omega", default=None, help="forcing frequency (default: per case)")
    parser.add_argument("--transient", type=int, default=100, help="discarded periods (100)")
    parser.add_argument("--periods", type=int, default=1000, help="averaged periods (1000)")
    parser.add_argument(
        "--spectrum", action="store_true", help="all four exponents (--system: all of them)"
    )
    parser.add_argument(
        "--per-period",
        action="store_true",
        help="report exponents per excitation period T instead of per unit tau",
    )
    parser.add_argument(
        "--map",
        default=None,
        metavar="NAME=LO:HI:N,NAME=LO:HI:N",
        help="LLE map over two parameters (any --set name or omega)",
    )
    parser.add_argument("--chunk", type=int, default=2000, help="map points per batch (2000)")
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished map chunks for resuming"
    )
    add_classify_flags(parser)
    add_devices_flag(parser)
    return parser


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    args.devices = setup_devices(args)
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    case = _check_case(args.case)
    omega0, ic0 = DEFAULTS[case]
    omega = omega0 if args.omega is None else parse_float(args.omega, "--omega", positive=True)
    system = system_from_args(args)
    y0 = parse_ic(args.ic, default=ic0, system=system)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=2)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    if args.method not in ("rk4", "rk8"):
        raise InputError(f"--method {args.method}: Lyapunov exponents need rk4 or rk8")
    params = params_from_args(args, omega=omega)
    if system != OSCILLATOR:
        case, omega = type(system).__name__, float(system.frequency_of(params))
    options = classify_options_from_args(args)
    settings = {
        "ic": y0,
        "transient": transient,
        "periods": periods,
        "steps_per_period": spp,
        "method": args.method,
    }
    if args.map is None:
        check_budget(
            args,
            steps=(transient + periods) * spp * (5 if args.spectrum else 2),
            memory=periods * 8 * 8.0,
        )
    out = output_dir(args)
    if args.map is not None:
        return _run_map(args, case, params, y0, settings, out)
    return _run_single(args, case, params, omega, y0, settings, options, out)


def _run_single(args, case, params, omega, y0, settings, options, out):
    from ..analyses._classify import classify_motion, lle_batch_error, strobe_dimension
    from ..analyses._lyapunov import kaplan_yorke_dimension, lyapunov_exponents
    from ..model._system import velocity_components

    system = system_from_args(args)
    pdict = system.params_dict(params)
    k = system.dim if args.spectrum else 1
    res = lyapunov_exponents(
        params,
        y0,
        exponents=k,
        transient=settings["transient"],
        periods=settings["periods"],
        steps_per_period=settings["steps_per_period"],
        method=args.method,
        strobe=True,
        system=system,
    )
    status = int(res.status)
    period = float(res.period)
    scale = period if args.per_period else 1.0
    exps = np.asarray(res.exponents) * scale
    running = np.asarray(res.running)[:, 0] * scale
    strobe = np.asarray(res.strobe)
    lle = float(np.asarray(res.lle))
    lle_error = float(lle_batch_error(np.asarray(res.running)[:, 0]))
    vel = velocity_components(system)
    motion, kk = (
        ("diverged", None)
        if status in (1, 2)
        else classify_motion(strobe, lle, lle_error=lle_error, velocities=vel, **options)
    )
    payload = {
        "case": case,
        "omega": omega,
        "lle": float(exps[0]),
        "units": "1/period" if args.per_period else f"1/{time_unit(system_from_args(args))}",
        "lle_per_tau": lle,
        "lle_per_period": lle * period,
        "lle_error": lle_error * scale,
        "convergence": {"n": np.arange(1, running.size + 1), "lle": running},
        "motion": motion,
        "period": kk,
        "strobe_dimension": strobe_dimension(strobe),
        "status": STATUS[status],
    }
    if args.spectrum:
        # Descending, as a spectrum is read; the QR columns need not come out in that order
        # (near-equal exponents, finite records). "lle" stays the first column's, whose running
        # mean is "convergence".
        exps = np.sort(exps)[::-1]
        payload["spectrum"] = exps
        payload["spectrum_sum"] = float(np.sum(exps))
        payload["divergence"] = float(res.divergence) * scale  # NaN: the system gives no trace
        payload["kaplan_yorke_dimension"] = kaplan_yorke_dimension(exps)
    stem = f"lyapunov_{case}_w{omega:g}" + name_suffix(args)
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                {
                    "running": np.asarray(res.running),
                    "strobe": strobe,
                    "exponents": np.sort(np.asarray(res.exponents))[::-1],
                },
                {
                    "command": "lyapunov",
                    "case": case,
                    "params": pdict,
                    "settings": settings,
                    "result": payload,
                },
            )
        )
    ]
    system = system_from_args(args)
    if wants_plot(args, system):
        from ..plots import plot_lyapunov_convergence, plot_system_lyapunov

        if _is_oscillator(system):
            title = f"case {case}, $\\omega$ = {omega:g}: {motion}"
            fig = plot_lyapunov_convergence(res, per_period=args.per_period, title=title)
        else:
            title = f"{system.title}, {system.frequency} = {omega:g}: {motion}"
            fig = plot_system_lyapunov(res, system, per_period=args.per_period, title=title)
        files += save_figure(fig, out, stem)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        say(
            f"{context(system, case, omega)}: lambda_1 = {payload['lle']:.6g} {payload['units']} "
            f"({motion}{f', period {kk}' if kk else ''})"
        )
        if args.spectrum:
            say(
                f"spectrum = {np.array2string(exps, precision=6)}, sum = {np.sum(exps):.6g}, "
                f"averaged divergence = {payload['divergence']:.6g}"
            )
        log("wrote " + ", ".join(files))


def _run_map(args, case, params, y0, settings, out):
    from ..analyses._lyapunov import lyapunov_map

    system = system_from_args(args)
    pdict = system.params_dict(params)
    axes = parse_map(args.map, system.param_names)
    chunk = check_positive_int(args.chunk, "--chunk")
    settings = {**settings, "map": {k: v for k, v in axes.items()}, "chunk": chunk, "params": pdict}
    ckpt = open_checkpoint(args, out, "lyapunov-map", settings)
    n = int(np.prod([v.size for v in axes.values()]))
    check_budget(
        args,
        steps=n * (settings["transient"] + settings["periods"]) * settings["steps_per_period"] * 2,
        memory=min(n, chunk) * settings["periods"] * 8 * 8.0,
    )
    start = time.perf_counter()
    with progress(n, "LLE map") as bar:
        result = lyapunov_map(
            params,
            y0,
            axes,
            transient=settings["transient"],
            periods=settings["periods"],
            steps_per_period=settings["steps_per_period"],
            method=args.method,
            chunk=chunk,
            checkpoint=ckpt,
            progress=bar,
            devices=args.devices,
            system=system,
        )
    elapsed = time.perf_counter() - start
    lle = result.lle * (result.period if args.per_period else 1.0)
    names = result.names
    payload = {
        "case": case,
        "map": {"axes": {names[0]: result.axes[0], names[1]: result.axes[1]}, "lle": lle},
        "units": "1/period" if args.per_period else f"1/{time_unit(system_from_args(args))}",
        "diverged": int(np.sum((result.status == 1) | (result.status == 2))),
        "elapsed_s": elapsed,
        "resumed_chunks": ckpt.resumed,
    }
    stem = f"lyapunov_map_{case}_{names[0]}_{names[1]}" + name_suffix(args)
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                {
                    names[0]: result.axes[0],
                    names[1]: result.axes[1],
                    "lle": lle,
                    "status": result.status,
                },
                {
                    "command": "lyapunov",
                    "case": case,
                    "params": pdict,
                    "settings": settings,
                    "units": payload["units"],
                    "elapsed_s": elapsed,
                },
            )
        )
    ]
    if wants_plot(args, system):
        from ..plots import plot_lyapunov_map, plot_system_lyapunov_map

        if _is_oscillator(system):
            fig = plot_lyapunov_map(result, per_period=args.per_period, title=f"case {case}")
        else:
            fig = plot_system_lyapunov_map(result, system, per_period=args.per_period)
        files += save_figure(fig, out, stem)
    ckpt.finish()
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        say(
            f"LLE map {names[0]} x {names[1]} ({result.lle.shape[0]} x {result.lle.shape[1]}) "
            f"in {elapsed:.1f} s; lambda_1 from {np.nanmin(lle):.4g} to {np.nanmax(lle):.4g} "
            f"{payload['units']}"
        )
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

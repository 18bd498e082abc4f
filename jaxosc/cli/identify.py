"""`python -m jaxosc.identify`: k13, k15, T (and c, k11) from measured cart displacements.

Reads a time-series CSV (`t,x1,x2` in s, m, m) or a sweep CSV (`Omega,amp1,amp2,direction`),
or both (`--data` and `--sweep-data`, fitted jointly with `--weights`), and/or measured sweep
jumps (`--jumps`, `beam_speed,omega_jump_down,omega_jump_up`, fitted through the CxA folds),
and fits the chosen
Table 1 quantities by Levenberg–Marquardt through the integrator, with multiple shooting.
Prints estimates with Gauss–Newton standard errors; draws the fit against the data and the
residuals.

Example: `python -m jaxosc.identify --data measured.csv --case B --beam-speed 33.3
--fit k13,k15,T --json`
"""

import hashlib
import sys

import numpy as np

from .._errors import InputError
from ._common import (
    ORBIT_DEFAULT_IC,
    check_budget,
    check_positive_int,
    cli_main,
    emit_json,
    log,
    make_parser,
    open_checkpoint,
    output_dir,
    parse_assignments,
    parse_float,
    parse_ic,
    physical_from_args,
    progress,
    save_figure,
    say,
    setup_jax,
    wants_plot,
    write_data,
)


def build_parser():
    parser = make_parser("identify", __doc__, fixed_step=True)
    parser.set_defaults(steps_per_period=100)
    parser.add_argument("--data", default=None, help="measured CSV (time series or sweep)")
    parser.add_argument(
        "--jumps",
        default=None,
        metavar="FILE",
        help="measured jump frequencies (CSV beam_speed,omega_jump_down,omega_jump_up), "
        "alone or with --data/--sweep-data",
    )
    parser.add_argument(
        "--jump-weight",
        default="1",
        help="joint fit: weight of the jump residuals (1)",
    )
    parser.add_argument(
        "--jump-range",
        default="0.6,2.2",
        metavar="LO,HI",
        help="non-dimensional omega range in which the CxA jump points are located (0.6,2.2)",
    )
    parser.add_argument(
        "--jump-correction",
        default="none",
        choices=("none", "sweep"),
        help="sweep: correct the CxA jump points by their offset from sweeps of the full "
        "equations at the starting values and again at the estimate (none)",
    )
    parser.add_argument("--sweep-data", default=None, help="sweep CSV fitted jointly")
    parser.add_argument(
        "--beam-speed",
        default=None,
        help="beam angular velocity Omega of the record, rad/s (default: the "
        "file's beam_speed metadata)",
    )
    parser.add_argument(
        "--fit",
        default=None,
        help="unknowns among k13 k15 T c k11 (default k13,k15,T); with --system, NAME1,NAME2 of "
        "its parameters (required)",
    )
    parser.add_argument(
        "--start",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="starting value of a fitted quantity (SI; default: the case's Table 1 value)",
    )
    parser.add_argument(
        "--set-physical",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="known Table 1 quantities that differ from the case (SI)",
    )
    parser.add_argument(
        "--segments",
        type=int,
        default=None,
        help="multiple-shooting segments (default: one per 2 excitation "
        "periods; 1 = single shooting)",
    )
    parser.add_argument(
        "--fix-ic",
        action="store_true",
        help="hold the initial state at --ic instead of estimating it",
    )
    parser.add_argument(
        "--weights",
        default="1,1",
        help="joint fit: weights of the time series and of the sweep (1,1)",
    )
    parser.add_argument(
        "--sweep-ic",
        default=None,
        metavar="u1,v1,u2,v2",
        help="model sweep start state (default: the file's y0, else the case's orbit state)",
    )
    parser.add_argument(
        "--transient",
        type=int,
        default=None,
        help="model sweep: discarded periods per speed (default: file, 60)",
    )
    parser.add_argument(
        "--periods",
        type=int,
        default=None,
        help="model sweep: recorded periods per speed (default: file, 20)",
    )
    parser.add_argument("--max-steps", type=int, default=200, help="solver steps (200)")
    parser.add_argument(
        "--no-checkpoint",
        action="store_true",
        help="do not keep finished solver rounds in OUT/.checkpoints",
    )
    return parser


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    return h.hexdigest()[:16]


def _check_model_flags(args, names):
    if args.set:
        raise InputError("identify works in SI units: use --set-physical NAME=VALUE, not --set")
    if args.spring != "poly":
        raise InputError("identify fits the polynomial spring (k13, k15): --spring must be poly")
    if args.method not in ("rk4", "rk8"):
        raise InputError(f"identify needs a fixed-step method (rk4 or rk8), got {args.method}")
    if args.no_friction and "T" in names:
        raise InputError("cannot fit T with --no-friction (T is held at zero)")


def _sweep_options(args, curves, case, spp):
    meta = curves.meta
    y0 = parse_ic(args.sweep_ic, default=meta.get("y0", ORBIT_DEFAULT_IC[case]))
    transient = args.transient if args.transient is not None else int(meta.get("transient", 60))
    periods = args.periods if args.periods is not None else int(meta.get("periods", 20))
    return dict(
        y0=tuple(float(v) for v in y0),
        steps_per_period=spp,
        transient=check_positive_int(transient, "--transient", minimum=0),
        periods=check_positive_int(periods, "--periods", minimum=1),
    )


def _check_size(args, series_list, names, spp, max_steps) -> None:
    """The dense Jacobian (residuals × unknowns) and the solver's integration steps, before any
    work: a long record with its many shooting segments can need far more than the machine has."""
    from ..inverse._identify import default_segments

    rows = unknowns = periods = 0
    for data, beam_speed, _ in series_list:
        k = args.segments if args.segments is not None else default_segments(data, beam_speed)
        rows += 2 * data.t.size
        unknowns += 4 * int(k)
        periods += float(data.t[-1] - data.t[0]) * beam_speed / (2 * np.pi)
    unknowns += len(names)
    check_budget(
        args, steps=max_steps * unknowns * periods * spp, memory=3 * 8.0 * rows * unknowns
    )  # Jacobian, its scaled copy, the SVD


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..inverse._identify import check_fit_names, identify_parameters
    from ..inverse._measurements import SweepCurves, TimeSeries, read_measurements, read_sweep
    from ..model._params import _check_case

    if args.system is not None:
        return _main_system(args)
    case = _check_case(args.case)
    names = check_fit_names("k13,k15,T" if args.fit is None else args.fit)
    _check_model_flags(args, names)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=8)
    max_steps = check_positive_int(args.max_steps, "--max-steps")
    phys = physical_from_args(args)
    if args.no_friction:
        phys = phys.set_tied(T=0.0)
    start = parse_assignments(args.start, "--start")
    weights = [parse_float(w, "--weights", positive=True) for w in args.weights.split(",")]
    if len(weights) != 2:
        raise InputError(f"--weights expects two numbers w_series,w_sweep, got {args.weights!r}")
    if args.data is None and args.jumps is None:
        raise InputError("give --data FILE or --jumps FILE (or both)")
    if args.data is None and args.sweep_data is not None:
        raise InputError("--sweep-data needs --data (a time series); give the sweep as --data")
    jumps = _read_jumps(args) if args.jumps is not None else None
    data = read_measurements(args.data) if args.data is not None else None
    series, curves = (data, None) if isinstance(data, TimeSeries) else (None, data)
    if args.sweep_data is not None:
        if curves is not None:
            raise InputError("--data is already a sweep file; give a time series with it")
        curves = read_sweep(args.sweep_data)
    series_list, sweeps, beam_speed, initial_state = [], [], None, None
    if series is not None:
        text = args.beam_speed if args.beam_speed is not None else series.meta.get("beam_speed")
        if text is None:
            raise InputError("--beam-speed is required (the data file does not record it)")
        beam_speed = parse_float(text, "--beam-speed", positive=True)
        series_list.append((series, beam_speed, weights[0] if curves is not None else 1.0))
        if args.ic is not None:
            wn, d1 = float(phys.omega_n), float(phys.delta1)
            initial_state = parse_ic(args.ic) * d1 * np.array([1, wn, 1, wn])
        elif args.fix_ic:
            raise InputError("--fix-ic needs --ic")
    if isinstance(curves, SweepCurves):
        sweeps.append(
            (
                curves,
                weights[1] if series is not None else 1.0,
                _sweep_options(args, curves, case, spp),
            )
        )
    jump_list = []
    if jumps is not None:
        jump_list.append(
            (
                jumps,
                parse_float(args.jump_weight, "--jump-weight", positive=True),
                _jump_options(args, jumps, spp),
            )
        )
    _check_size(args, series_list, names, spp, max_steps)
    out = output_dir(args)
    # The key: every flag and the whole content of the data files (`open_checkpoint`), and the
    # values read from them.
    settings = {
        "data": _digest(*(a for s in series_list for a in (s[0].t, s[0].x))),
        "sweep": None if curves is None else _digest(curves.omega, curves.amplitude),
        "meta": [s[0].meta for s in series_list] + [getattr(curves, "meta", None)],
        "beam_speed": beam_speed,
        "physical": phys.to_dict(),
        "start": start,
        "weights": weights,
        "jumps": None if jumps is None else _digest(*jumps.values.values(), jumps.beam_speed),
    }
    checkpoint = open_checkpoint(args, out, "identify", settings)
    with progress(max_steps, "identify") as bar:
        fit = identify_parameters(
            phys,
            series=series_list,
            sweeps=sweeps,
            jumps=jump_list,
            fit=names,
            start=start,
            segments=args.segments,
            steps_per_period=spp,
            method=args.method,
            friction=args.friction_law if not args.no_friction else "none",
            initial_state=initial_state,
            fit_initial_state=not args.fix_ic,
            max_steps=max_steps,
            checkpoint=checkpoint,
            progress=bar,
        )
    payload = fit_payload(fit)
    payload.update(case=case, beam_speed=beam_speed)
    if jumps is not None:
        payload["jumps"] = fit.jumps["jumps0"]
    files = _write_outputs(fit, out, args, payload)
    checkpoint.finish()
    payload["files"] = files
    if args.json:
        for line in fit.warnings:
            log(f"warning: {line}")
        emit_json(payload)
    else:
        for n in fit.names:
            say(
                f"{n:>4} = {fit.estimates[n]:.6g} +- {fit.errors[n]:.3g} "
                f"(start {payload['start'][n]:.6g})"
            )
        say(f"{fit.message} after {fit.iterations} steps; cost {fit.cost:.6g}")
        for line in fit.warnings:  # part of the result: beside the estimates they qualify
            say(f"warning: {line}")
        log("wrote " + ", ".join(files))


# The paper's flags that have no meaning for a user's System (its physical units, sweeps of
# the apparatus and the CxA jump points), refused with --system.
_PAPER_ONLY = (
    ("--jumps", "jumps"),
    ("--sweep-data", "sweep_data"),
    ("--set-physical", "set_physical"),
    ("--beam-speed", "beam_speed"),
    ("--sweep-ic", "sweep_ic"),
    ("--transient", "transient"),
    ("--periods", "periods"),
)


def _main_system(args):
    """`identify --system FILE.py:NAME --fit NAME1,NAME2 --data FILE.csv`: the System's own
    parameters from a record of its state components (`inverse/_system_fit.py`)."""
    from ..inverse._system_fit import fit_state_series, read_state_series
    from ._common import foreign_system, params_from_args, parse_set

    for flag, dest in _PAPER_ONLY:
        if getattr(args, dest) not in (None, [], False):
            raise InputError(
                f"{flag} belongs to the paper's apparatus (physical units), not to --system "
                f"{args.system}"
            )
    if args.jump_correction != "none" or args.weights != "1,1" or args.jump_weight != "1":
        raise InputError(f"joint and jump fits are the paper's, not --system {args.system}")
    system = foreign_system(args)
    if system is None:
        raise InputError("identify --system needs a System other than the paper's oscillator")
    if args.fit is None:
        raise InputError(
            "identify --system needs --fit NAME1,NAME2 (of " + ", ".join(system.param_names) + ")"
        )
    names = [n.strip() for n in args.fit.split(",") if n.strip()]
    if args.data is None:
        raise InputError(
            "identify --system needs --data FILE.csv (columns t," + ",".join(system.names) + ")"
        )
    if args.method not in ("rk4", "rk8"):
        raise InputError(f"identify needs a fixed-step method (rk4 or rk8), got {args.method}")
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=8)
    max_steps = check_positive_int(args.max_steps, "--max-steps")
    params = params_from_args(args)
    start = parse_set(args.start, system.param_names)
    for n in start:
        if n not in names:
            raise InputError(f"--start {n}: {n} is not fitted (--fit)")
    data = read_state_series(args.data, system)
    y0 = None
    if args.ic is not None:
        y0 = parse_ic(args.ic, system=system)
    elif args.fix_ic:
        raise InputError("--fix-ic needs --ic")
    elif system.initial_state is not None:
        y0 = np.asarray(system.initial_state, float)
    T = float(system.period(params))
    span = float(data.t[-1] - data.t[0])
    if args.segments is None:
        segments = max(1, min(len(data.t) // 4, round(span / (2 * T))))
    else:
        segments = check_positive_int(args.segments, "--segments")
    unknowns = len(names) + (0 if args.fix_ic else system.dim * segments)
    check_budget(
        args,
        steps=max_steps * unknowns * (span / T) * spp,
        memory=3 * 8.0 * data.values.size * unknowns,
    )
    out = output_dir(args)
    fit = fit_state_series(
        system,
        params,
        data,
        names,
        start=start,
        y0=y0,
        fix_ic=args.fix_ic,
        segments=segments,
        steps_per_period=spp,
        method=args.method,
        max_steps=max_steps,
    )
    payload = fit.to_json(system)
    payload["start"] = {n: float(start.get(n, np.asarray(getattr(params, n)))) for n in fit.names}
    payload["system"] = system.title
    arrays = {"t": fit.t, "data": fit.data, "prediction": fit.prediction,
              "correlation": fit.correlation}  # fmt: skip
    meta = {
        "command": "identify",
        "system": args.system,
        "params": system.params_dict(params),
        "fit": list(fit.names),
        "result": payload,
    }
    files = [str(write_data(out / "identify.npz", arrays, meta))]
    if wants_plot(args, system):
        from ..plots import plot_state_fit

        files += save_figure(plot_state_fit(fit, system), out, "identify_fit")
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        for n in fit.names:
            say(
                f"{n} = {fit.estimates[n]:.6g} +- {fit.std_errors[n]:.3g} "
                f"(start {payload['start'][n]:.6g})"
            )
        word = "converged" if fit.converged else "not converged"
        say(f"{word} after {fit.iterations} steps; cost {fit.cost:.6g}")
        log("wrote " + ", ".join(files))
    return 0


def _read_jumps(args):
    from ..inverse._measurements import read_jumps

    return read_jumps(args.jumps)


def _jump_options(args, jumps, spp) -> dict:
    parts = str(args.jump_range).split(",")
    if len(parts) != 2:
        raise InputError(f"--jump-range expects LO,HI, got {args.jump_range!r}")
    lo = parse_float(parts[0], "--jump-range LO", positive=True)
    hi = parse_float(parts[1], "--jump-range HI", positive=True)
    if not hi > lo:
        raise InputError(f"--jump-range needs LO < HI, got {args.jump_range!r}")
    options = {"omega_range": (lo, hi)}
    if args.jump_correction == "sweep":
        meta = jumps.meta
        options["correction"] = dict(
            transient=check_positive_int(
                args.transient if args.transient is not None else meta.get("transient", 60),
                "--transient",
                minimum=0,
            ),
            periods=check_positive_int(
                args.periods if args.periods is not None else meta.get("periods", 20),
                "--periods",
                minimum=1,
            ),
            # the data's own resolution where the file records it
            steps_per_period=int(meta.get("steps_per_period", spp)),
            step=float(meta.get("sweep_step", 0.25)),
            # default: launched on the averaged upper branch (a fixed state may miss it once
            # the parameters move)
            y0=None if args.sweep_ic is None else tuple(float(v) for v in parse_ic(args.sweep_ic)),
        )
    return options


def fit_payload(fit) -> dict:
    """The JSON keys of docs/cli.md (`estimates`, `std_errors`, `cost`, `iterations`, `converged`)
    plus correlations, warnings and the estimated initial state."""
    corr = {
        f"{a},{b}": fit.correlation_of(a, b)
        for i, a in enumerate(fit.names)
        for b in fit.names[i + 1 :]
    }
    return {
        "estimates": fit.estimates,
        "std_errors": fit.errors,
        "cost": fit.cost,
        "iterations": fit.iterations,
        "converged": fit.converged,
        "relative_std_errors": {n: fit.errors[n] / fit.estimates[n] for n in fit.names},
        "correlation": corr,
        "start": {n: float(v) for n, v in zip(fit.names, fit.start, strict=True)},
        "initial_state": fit.initial_state,
        "noise_std": fit.noise_std,
        "segments": fit.segments,
        "message": fit.message,
        "warnings": list(fit.warnings),
    }


def _write_outputs(fit, out, args, payload) -> list[str]:
    arrays = {
        "t": fit.t,
        "x_data": fit.x_data,
        "x_fit": fit.x_fit,
        "covariance": fit.covariance,
        "correlation": fit.correlation,
    }
    for key, table in fit.jumps.items():
        for name, entry in table.items():
            if isinstance(entry, dict):
                for part in ("measured", "fitted", "sd", "offset"):
                    arrays[f"{key}_{name}_{part}"] = np.asarray(entry[part])
    for key, curves in fit.sweep.items():
        for name in ("omega", "data", "fit"):
            arrays[f"{key}_{name}"] = curves[name]
        arrays[f"{key}_up"] = curves["direction"] == "up"
    files = [
        str(
            write_data(
                out / "identify.npz",
                arrays,
                {
                    "command": "identify",
                    "argv": sys.argv[1:],
                    "settings": vars(args),
                    "fit": list(fit.names),
                    "physical": fit.phys.to_dict(),
                    "result": payload,
                },
            )
        )
    ]
    if not args.no_plot and (fit.t.size or fit.sweep):  # jump data alone: no figure
        from ..plots import plot_fit, plot_residuals

        files += save_figure(plot_fit(fit), out, "identify_fit")
        files += save_figure(plot_residuals(fit), out, "identify_residuals")
    return files


if __name__ == "__main__":
    sys.exit(main())

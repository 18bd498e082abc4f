"""`python -m jaxosc.simulate`: synthetic measurements in SI units, as a displacement sensor on
each cart would record them (time-series CSV `t,x1,x2`), optionally with up/down amplitude
sweeps over beam speeds (sweep CSV `Omega,amp1,amp2,direction`) and/or the jump frequencies
of such sweeps (jump CSV `beam_speed,omega_jump_down,omega_jump_up`). Metadata go in `#`
lines.

Example: `python -m jaxosc.simulate --case B --beam-speed 33.3 --duration 3 --rate 200
--noise 0.01 --seed 1 --set-physical k13=8e6 --out measured.csv`
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from .._errors import InputError
from ..io._results import environment
from ._common import (
    ORBIT_DEFAULT_IC,
    check_positive_int,
    cli_main,
    emit_json,
    log,
    make_parser,
    outputs,
    parse_float,
    parse_ic,
    parse_set,
    physical_from_args,
    progress,
    say,
    setup_jax,
)

TABLE1_SYMBOLS = ("k13", "k15", "T", "c", "k11")


def parse_range(text: str, flag: str):
    """`LO:HI:N` → `np.linspace(LO, HI, N)` with 0 < LO < HI and N >= 2."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise InputError(f"{flag} expects LO:HI:N, got {text!r}")
    lo = parse_float(parts[0], f"{flag} LO", positive=True)
    hi = parse_float(parts[1], f"{flag} HI", positive=True)
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f"{flag} N must be an integer, got {parts[2]!r}") from None
    if not hi > lo or n < 2:
        raise InputError(f"{flag} needs LO < HI and N >= 2, got {text!r}")
    return np.linspace(lo, hi, n)


def build_parser():
    parser = make_parser("simulate", __doc__)
    parser.set_defaults(method="dopri8", out="measurements.csv", steps_per_period=None)
    for action in parser._actions:
        if action.dest == "steps_per_period":
            action.help = (
                "steps per excitation period of the --sweep curves (default 400); "
                "the record is integrated by --method (dopri8 chooses its own steps, "
                "rk4 and rk8 take 200 per period)"
            )
    parser.add_argument(
        "--beam-speed",
        default=None,
        help="beam angular velocity Omega, rad/s (required without --system)",
    )
    parser.add_argument(
        "--duration",
        default=None,
        help="record length in s (3); with --system in its time unit (default 10 forcing periods)",
    )
    parser.add_argument(
        "--rate",
        default=None,
        help="sampling rate in Hz (200); with --system samples per unit time (default 50 per "
        "forcing period)",
    )
    parser.add_argument(
        "--measure",
        default=None,
        metavar="NAME[,NAME...]",
        help="with --system: the state components recorded (default those with maxima: the "
        "positions)",
    )
    parser.add_argument("--noise", default="0.01", help="noise std / RMS of each cart (0.01)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the noise (0)")
    parser.add_argument(
        "--set-physical",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a Table 1 quantity (SI): k11 k13 k15 c T set both "
        "carts; m1 m2 k_xi k_eta delta1 F_MO d k21 k23 k25 c1 c2 T1 T2 "
        "alpha",
    )
    parser.add_argument(
        "--sweep",
        default=None,
        metavar="LO:HI:N",
        help="also simulate amplitude sweeps over N beam speeds (rad/s)",
    )
    parser.add_argument("--sweep-direction", default="both", choices=("up", "down", "both"))
    parser.add_argument(
        "--sweep-out", default=None, help="sweep CSV path (default: OUT with _sweep before .csv)"
    )
    parser.add_argument(
        "--transient",
        type=int,
        default=60,
        help="sweep: discarded excitation periods per speed (60)",
    )
    parser.add_argument(
        "--periods", type=int, default=20, help="sweep: recorded excitation periods per speed (20)"
    )
    parser.add_argument(
        "--jumps",
        default=None,
        metavar="LO:HI:N",
        help="also write the jump frequencies of up/down sweeps over N beam speeds (rad/s), "
        "both launched at --beam-speed",
    )
    parser.add_argument(
        "--jump-vary",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="one jump row per value of a Table 1 quantity (SI), e.g. m1=4.55,5.5,6.5",
    )
    parser.add_argument(
        "--jump-noise", default="0", help="Gaussian noise added to each jump frequency, rad/s (0)"
    )
    parser.add_argument(
        "--jump-amplitudes",
        action="store_true",
        help="also write the cart-1 amplitudes before the jumps (with --noise)",
    )
    parser.add_argument(
        "--jumps-out", default=None, help="jump CSV path (default: OUT with _jumps before .csv)"
    )
    return parser


def _parse_vary(items) -> dict:
    from ..inverse._measurements import _config_names

    out = {}
    for item in items:
        name, sep, values = str(item).partition("=")
        name = name.strip()
        if not sep or not values.strip():
            raise InputError(f"--jump-vary expects NAME=V1,V2,..., got {item!r}")
        if name not in _config_names():
            raise InputError(f"--jump-vary: unknown Table 1 quantity {name!r}")
        if name in out:
            raise InputError(f"--jump-vary names {name} twice")
        out[name] = [parse_float(v, f"--jump-vary {name}") for v in values.split(",")]
    sizes = {len(v) for v in out.values()}
    if len(sizes) > 1:
        raise InputError("every --jump-vary needs the same number of values")
    return out


def _csv_path(text: str) -> Path:
    path = Path(text)
    if path.is_dir():
        path = path / "measurements.csv"
    if not path.parent.exists():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InputError(f"cannot create {str(path.parent)!r}: {err.strerror}") from None
    try:  # fail before the simulation, not after it
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".write-test-"):
            pass
    except OSError as err:
        raise InputError(f"cannot write to {str(path.parent)!r}: {err.strerror}") from None
    return path


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..inverse._measurements import write_jumps, write_sweep, write_time_series
    from ..inverse._synthetic import (
        simulate_jump_measurements,
        simulate_measurements,
        simulate_sweep_measurements,
    )
    from ..model._params import _check_case, apply_overrides, to_nondimensional

    if args.system is not None:
        return _main_system(args)
    if args.measure is not None:
        raise InputError("--measure names components of a --system (the paper's CSV is t,x1,x2)")
    case = _check_case(args.case)
    if args.beam_speed is None:
        raise InputError("--beam-speed is required (rad/s)")
    omega_beam = parse_float(args.beam_speed, "--beam-speed", positive=True)
    duration = parse_float(
        "3" if args.duration is None else args.duration, "--duration", positive=True
    )
    rate = parse_float("200" if args.rate is None else args.rate, "--rate", positive=True)
    noise = parse_float(args.noise, "--noise", nonnegative=True)
    seed = check_positive_int(args.seed, "--seed", minimum=0)
    y0 = parse_ic(args.ic, default=ORBIT_DEFAULT_IC[case])
    phys = physical_from_args(args)
    base = to_nondimensional(phys, 1.0, friction=args.friction_law, spring=args.spring)
    if args.no_friction:
        base = base.without_friction()
    changed = parse_set(args.set)
    base = apply_overrides(base, changed) if changed else base.check()
    omega_n = float(phys.omega_n)
    truth = {
        s: float(np.asarray(getattr(phys, {"T": "T1", "c": "c1"}.get(s, s))))
        for s in TABLE1_SYMBOLS
    }
    meta = {
        "jaxosc": "simulate",
        "case": case,
        "beam_speed": omega_beam,
        "omega": omega_beam / omega_n,
        "omega_n": omega_n,
        "ic": y0,
        "true": truth,
        "friction": not args.no_friction,
        "spring": args.spring,
        "set": changed,
        "environment": environment(),
    }
    spp = args.steps_per_period
    if spp is not None:
        spp = check_positive_int(spp, "--steps-per-period", minimum=4)
    params = base.replace(omega=omega_beam / omega_n)
    out = _csv_path(args.out)
    sweep_path = None
    if args.sweep is not None:
        speeds = parse_range(args.sweep, "--sweep")
        transient = check_positive_int(args.transient, "--transient", minimum=0)
        periods = check_positive_int(args.periods, "--periods", minimum=1)
        sweep_path = (
            Path(args.sweep_out) if args.sweep_out else out.with_name(out.stem + "_sweep.csv")
        )
    jump_path = None
    if args.jumps is not None:
        jump_speeds = parse_range(args.jumps, "--jumps")
        if len(jump_speeds) < 3:
            raise InputError("--jumps needs N >= 3 beam speeds")
        vary = _parse_vary(args.jump_vary)
        jump_noise = parse_float(args.jump_noise, "--jump-noise", nonnegative=True)
        transient = check_positive_int(args.transient, "--transient", minimum=0)
        periods = check_positive_int(args.periods, "--periods", minimum=1)
        jump_path = (
            Path(args.jumps_out) if args.jumps_out else out.with_name(out.stem + "_jumps.csv")
        )
    elif args.jump_vary or args.jumps_out or args.jump_amplitudes:
        raise InputError("--jump-vary, --jump-amplitudes and --jumps-out need --jumps LO:HI:N")
    data, _ = simulate_measurements(
        params,
        phys,
        y0,
        duration=duration,
        rate=rate,
        noise=noise,
        seed=seed,
        method=args.method,
        meta=meta,
    )
    curves = None
    if sweep_path is not None:
        n = len(speeds) * (2 if args.sweep_direction == "both" else 1)
        with progress(n, "sweep") as bar:
            curves, _ = simulate_sweep_measurements(
                base,
                phys,
                speeds,
                directions=args.sweep_direction,
                y0=y0,
                transient=transient,
                periods=periods,
                steps_per_period=spp or 400,
                noise=noise,
                seed=seed + 1,
                progress=bar,
                meta={k: v for k, v in meta.items() if k not in ("beam_speed", "omega")},
            )
    jumps = None
    if jump_path is not None:
        rows = len(next(iter(vary.values()))) if vary else 1
        with progress(rows, "jumps") as bar:
            jumps, _ = simulate_jump_measurements(
                phys,
                jump_speeds,
                omega_beam,
                configs=vary,
                friction=not args.no_friction,
                friction_law=args.friction_law,
                spring=args.spring,
                overrides=changed,
                y0=y0,
                transient=transient,
                periods=periods,
                steps_per_period=spp or 400,
                jump_noise=jump_noise,
                amplitudes=args.jump_amplitudes,
                noise=noise,
                seed=seed + 2,
                progress=bar,
                meta={k: v for k, v in meta.items() if k not in ("beam_speed", "omega")},
            )
    files = [str(write_time_series(out, data, outputs=outputs()))]
    if curves is not None:
        files.append(str(write_sweep(sweep_path, curves, outputs=outputs())))
    if jumps is not None:
        files.append(str(write_jumps(jump_path, jumps, outputs=outputs())))
    payload = {
        "files": files,
        "samples": len(data.t),
        "duration": duration,
        "rate": rate,
        "noise": noise,
        "noise_std": data.meta["noise_std"],
        "seed": args.seed,
        "beam_speed": omega_beam,
        "omega": omega_beam / omega_n,
        "true": truth,
        "sweep_points": 0 if curves is None else len(curves.omega),
    }
    if jumps is not None:
        payload["jump_rows"] = jumps.rows
        payload["jumps"] = {k: v.tolist() for k, v in jumps.values.items()}
    if args.json:
        emit_json(payload)
    else:
        say(
            f"case {case}, beam speed {omega_beam:g} rad/s (omega = {omega_beam / omega_n:.4f}), "
            f"{len(data.t)} samples at {rate:g} Hz, noise {noise:g}"
        )
        log("wrote " + ", ".join(files))


def _main_system(args):
    """`simulate --system FILE.py:NAME`: a record `t,NAME,...` of the System's state
    components (what `identify --system` reads)."""
    from ..inverse._system_fit import simulate_state_series, write_state_series
    from ._common import foreign_system, params_from_args

    paper = (
        ("--beam-speed", args.beam_speed),
        ("--set-physical", args.set_physical),
        ("--sweep", args.sweep),
        ("--jumps", args.jumps),
        ("--jump-vary", args.jump_vary),
        ("--jump-amplitudes", args.jump_amplitudes),
        ("--sweep-out", args.sweep_out),
        ("--jumps-out", args.jumps_out),
    )
    for flag, given in paper:
        if given:
            raise InputError(
                f"{flag} belongs to the paper's apparatus, not to --system {args.system}"
            )
    system = foreign_system(args)
    if system is None:
        raise InputError("simulate --system needs a System other than the paper's oscillator")
    params = params_from_args(args)
    T = float(system.period(params))
    duration = (
        10 * T if args.duration is None else parse_float(args.duration, "--duration", positive=True)
    )
    rate = 50 / T if args.rate is None else parse_float(args.rate, "--rate", positive=True)
    noise = parse_float(args.noise, "--noise", nonnegative=True)
    seed = check_positive_int(args.seed, "--seed", minimum=0)
    y0 = parse_ic(args.ic, system=system)
    measure = None
    if args.measure is not None:
        measure = [n.strip() for n in args.measure.split(",") if n.strip()]
        if not measure or len(set(measure)) != len(measure):
            raise InputError("--measure expects distinct NAME[,NAME...]")
    spp = 400 if args.steps_per_period is None else args.steps_per_period
    spp = check_positive_int(spp, "--steps-per-period", minimum=4)
    if args.method not in ("rk4", "rk8", "dopri8"):
        raise InputError(f"simulate --system integrates with rk4 or rk8, got {args.method}")
    method = "rk8" if args.method == "dopri8" else args.method
    out = _csv_path(args.out)
    truth = system.params_dict(params)
    meta = {
        "jaxosc": "simulate",
        "system": args.system,
        "params": truth,
        "ic": y0,
        "environment": environment(),
    }
    data = simulate_state_series(
        system, params, y0, duration=duration, rate=rate, measure=measure, noise=noise,
        seed=seed, steps_per_period=spp, method=method, meta=meta,
    )  # fmt: skip
    files = [str(write_state_series(out, data, outputs=outputs()))]
    payload = {
        "files": files,
        "samples": len(data.t),
        "duration": duration,
        "rate": rate,
        "noise": noise,
        "noise_std": data.meta["noise_std"],
        "seed": seed,
        "measured": list(data.names),
        "true": truth,
        "system": system.title,
    }
    if args.json:
        emit_json(payload)
    else:
        say(
            f"{system.title}: {len(data.t)} samples of {', '.join(data.names)} over {duration:g} "
            f"at {rate:g} per unit time, noise {noise:g}"
        )
        log("wrote " + ", ".join(files))
    return 0


if __name__ == "__main__":
    sys.exit(main())

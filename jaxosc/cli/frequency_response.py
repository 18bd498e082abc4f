"""`python -m jaxosc.frequency_response`: CxA steady states by continuation, with stability.

The averaged (complex averaging, CxA) amplitude-frequency response of paper Sec. 3-4: every
branch over --omega-min..--omega-max, solid stable / dashed unstable, folds, branch points and
Hopf points located (paper Figs diff_mass_analytical, same_mass_analytical). --compare-friction
overlays the response with the opposite friction setting, --zoom LO,HI adds zoomed panels,
--compare-rk overlays the time-domain sweep (sqrt(2)*RMS, up and down: the paper's comparison
figures), --check simulates the full equations started on every branch segment and reports
whether they agree with the averaged stability labels.
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np

from .._errors import InputError, status_counts
from ..model._cases import CASE_STATE
from ._common import (
    check_budget,
    check_positive_int,
    cli_main,
    emit_json,
    figure_context,
    gradient_request,
    gradient_text,
    log,
    make_parser,
    open_checkpoint,
    output_dir,
    params_from_args,
    parse_float,
    parse_ic,
    progress,
    save_figure,
    say,
    setup_jax,
    write_data,
)
from .harmonic_balance import (
    add_overlay_flag,
    check_overlay,
    overlay as hb_overlay,
    response_arrays as hb_arrays,
)

# Initial states of the RK sweeps: the paper's bifurcation-diagram states (docs/cli.md).
SWEEP_IC = CASE_STATE


def build_parser():
    parser = make_parser("frequency_response", __doc__)
    parser.add_argument("--omega-min", default="0.8", help="lowest frequency (0.8)")
    parser.add_argument("--omega-max", default="1.8", help="highest frequency (1.8)")
    parser.add_argument(
        "--friction-average",
        default="sign",
        choices=("sign", "law"),
        help="averaged friction term: the analytic Coulomb (sign) term of the "
        "paper, or the simulated law f(alpha v) averaged by quadrature",
    )
    parser.add_argument("--max-step", default="0.025", help="largest arclength step (0.025)")
    parser.add_argument(
        "--compare-friction",
        action="store_true",
        help="also compute and overlay the opposite friction setting",
    )
    parser.add_argument(
        "--zoom", default=None, metavar="LO,HI", help="add panels zoomed to this frequency range"
    )
    parser.add_argument(
        "--ic-omega",
        default=None,
        help="with --ic: simulate --transient periods at this frequency and "
        "start a continuation from the resulting state",
    )
    parser.add_argument(
        "--compare-rk",
        action="store_true",
        help="overlay the phase-continuous RK sweep, up and down",
    )
    parser.add_argument("--points", type=int, default=51, help="RK sweep steps (51)")
    parser.add_argument(
        "--transient",
        type=int,
        default=100,
        help="discarded periods per sweep step / simulation (100)",
    )
    parser.add_argument(
        "--periods", type=int, default=50, help="recorded periods per sweep step / simulation (50)"
    )
    parser.add_argument(
        "--sweep-range",
        default=None,
        metavar="LO,HI",
        help="frequency range of the RK sweeps (default: --omega-min,--omega-max)",
    )
    parser.add_argument(
        "--sweep-start",
        default="cxa",
        choices=("cxa", "ic"),
        help="start each sweep on the stable CxA state (largest a1) at its first frequency, "
        "falling back to --sweep-ic where there is none (cxa, default), or always at --sweep-ic",
    )
    parser.add_argument(
        "--sweep-ic",
        default=None,
        metavar="u1,v1,u2,v2",
        help="initial state of a sweep not started on the CxA branch (default: the "
        "bifurcation-diagram state of the case)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="simulate the full equations from each branch segment and "
        "compare with the stability labels",
    )
    parser.add_argument(
        "--check-samples",
        type=int,
        default=3,
        help="--check samples per branch segment of one stability label (3)",
    )
    parser.add_argument(
        "--check-transient",
        type=int,
        default=300,
        help="discarded periods of the --check simulations (300)",
    )
    parser.add_argument(
        "--gradients",
        nargs="?",
        const="",
        default=None,
        metavar="NAME[,NAME...]",
        help="add d omega/d NAME and d(a1, a2)/d NAME to every special point (implicit "
        "differentiation); names as --set takes them, or physical ones (k13, T, c, m1, ...); "
        "the Table 1 symbols k11, k13, k15, c, T are one value for both carts, as in Table 1 "
        "(d/d k13 moves k13 and k23 together); k21, k23, k25, c1, c2, T1, T2 are one cart's",
    )
    parser.add_argument(
        "--no-checkpoint",
        action="store_true",
        help="do not keep finished sweep chunks for resuming",
    )
    add_overlay_flag(parser)
    return parser


def _range(text, what):
    parts = str(text).split(",")
    if len(parts) != 2:
        raise InputError(f"{what} expects LO,HI, got {text!r}")
    lo, hi = (parse_float(p, what, positive=True) for p in parts)
    if not lo < hi:
        raise InputError(f"{what}: LO must be below HI, got {text!r}")
    return lo, hi


def _check_payload(chk) -> list[dict]:
    return [
        {
            "branch": int(chk.branch[i]),
            "omega": float(chk.omega[i]),
            "amplitude_cxa": chk.amplitude_cxa[i].tolist(),
            "amplitude_sim": chk.amplitude_sim[i].tolist(),
            "stable_cxa": bool(chk.stable_cxa[i]),
            "growth_rate": float(chk.growth[i]),
            "motion": chk.motion[i],
            "stays_on_branch": bool(chk.stays[i]),
            "agree": bool(chk.agree[i]),
        }
        for i in range(len(chk.omega))
    ]


@dataclasses.dataclass(frozen=True)
class _Options:
    """The checked flags of one run (`_options`)."""

    case: str
    lo: float
    hi: float
    max_step: float
    zoom: tuple | None
    points: int
    transient: int
    periods: int
    check_transient: int
    check_samples: int
    spp: int
    hb_harmonics: object
    params: object
    grad_names: object
    physical: object
    settings: object
    out: Path
    ic: np.ndarray
    sweep_range: tuple


def _options(args) -> _Options:
    """Every flag checked, before any work (one line and exit 2 for a bad one)."""
    from ..continuation._core import Settings
    from ..model._params import _check_case

    if getattr(args, "system", None) is not None:
        raise InputError(
            "frequency_response solves the paper's averaged (CxA) equations, not --system "
            f"{args.system}; continue a System's periodic orbits with floquet --continue"
        )
    case = _check_case(args.case)
    lo = parse_float(args.omega_min, "--omega-min", positive=True)
    hi = parse_float(args.omega_max, "--omega-max", positive=True)
    if not lo < hi:
        raise InputError(f"--omega-min ({lo:g}) must be below --omega-max ({hi:g})")
    max_step = parse_float(args.max_step, "--max-step", positive=True)
    if max_step > 0.2:
        raise InputError(f"--max-step must be at most 0.2, got {max_step:g}")
    zoom = None if args.zoom is None else _range(args.zoom, "--zoom")
    points = check_positive_int(args.points, "--points", minimum=2)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=2)
    check_transient = check_positive_int(args.check_transient, "--check-transient", minimum=0)
    check_samples = check_positive_int(args.check_samples, "--check-samples")
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    if args.compare_rk:  # two sweeps of --points steps; a few dozen numbers kept per step
        check_budget(
            args,
            steps=2.0 * points * (transient + periods) * spp,
            memory=2.0 * points * 8 * (64 + 4 * periods),
        )
    hb_harmonics = check_overlay(args)
    params = params_from_args(args, omega=lo)
    grad_names, physical = gradient_request(args, case)
    out = output_dir(args)
    # The RK sweep's flags are checked now, not after the continuation has run.
    ic = parse_ic(args.sweep_ic, default=SWEEP_IC[case])
    sweep_range = (
        (lo, hi) if args.sweep_range is None else _range(args.sweep_range, "--sweep-range")
    )
    if args.ic is not None and args.ic_omega is None:
        raise InputError("--ic needs --ic-omega (the frequency at which to simulate it)")
    if args.ic is None and args.ic_omega is not None:
        raise InputError("--ic-omega needs --ic")
    return _Options(
        case, lo, hi, max_step, zoom, points, transient, periods, check_transient,
        check_samples, spp, hb_harmonics, params, grad_names, physical,
        Settings(max_step=max_step, step=min(0.01, max_step)), out, ic, sweep_range,
    )  # fmt: skip


def _seeds(args, o: _Options) -> list:
    """`(z, omega)` of `--ic` simulated `--transient` periods at `--ic-omega` (else none)."""
    if args.ic is None:
        return []
    from ..averaging._cxa import cxa_from_state
    from ..engine._adaptive import integrate

    w0 = parse_float(args.ic_omega, "--ic-omega", positive=True)
    y0 = parse_ic(args.ic)
    sol = integrate(
        o.params.replace(omega=w0),
        y0,
        transient=o.transient,
        periods=1,
        steps_per_period=o.spp,
        method=args.method,
    )
    return [(np.asarray(cxa_from_state(np.asarray(sol.final), w0)), w0)]


def _responses(args, o: _Options, seeds):
    """The response, and with `--compare-friction` the one of the opposite friction setting."""
    from ..averaging._response import frequency_response_branches

    bar = progress(0, "branches")

    def tell(msg):
        bar.update(1)
        log(msg)

    def response_for(p, label=None):
        report = tell if label is None else (lambda msg: tell(f"{label}: {msg}"))
        return frequency_response_branches(
            p, o.lo, o.hi, friction=args.friction_average, settings=o.settings, seeds=seeds,
            log=report,
        )  # fmt: skip

    label = ("friction " + ("off" if args.no_friction else "on")) if args.compare_friction else None
    response = response_for(o.params, label)
    other = None
    if args.compare_friction:
        flipped = (
            o.params.without_friction()
            if not args.no_friction
            else params_from_args(_with_friction(args), omega=o.lo)
        )
        other = response_for(flipped, "friction " + ("on" if args.no_friction else "off"))
    bar.close()
    return response, other


def _summary(args, o: _Options, response, other, grads):
    """The JSON payload and the data file's arrays of the response(s)."""
    from ..averaging._response import response_arrays, summarize_response

    payload = {
        "case": o.case,
        "friction": not args.no_friction,
        "friction_average": args.friction_average,
        "omega_min": o.lo,
        "omega_max": o.hi,
        **summarize_response(response, grads),
    }
    if other is not None:
        payload["other"] = {"friction": args.no_friction, **summarize_response(other)}
    arrays = response_arrays(response)
    if other is not None:
        arrays.update(response_arrays(other, prefix="other_"))
    return payload, arrays


def _rk_sweep(args, o: _Options, payload, arrays):
    """`--compare-rk`: the time-domain sweeps up and down (into `payload` and `arrays`)."""
    from ..analyses._sweep import frequency_sweep
    from ..averaging._check import stable_cxa_state

    s_lo, s_hi = o.sweep_range
    grid = np.linspace(s_lo, s_hi, o.points)
    starts, how = [], {}
    for key, w in (("up", s_lo), ("down", s_hi)):
        y = stable_cxa_state(o.params, w, friction=args.friction_average)
        use = args.sweep_start == "cxa" and y is not None
        starts.append(y if use else o.ic)
        how[key] = "cxa" if use else "ic"
    y0 = np.stack(starts)
    ckpt = open_checkpoint(
        args,
        o.out,
        "frequency_response",
        {
            "case": o.case,
            "params": o.params.to_dict(),
            "starts": y0,
            "omega_min": s_lo,
            "omega_max": s_hi,
            "points": o.points,
            "transient": o.transient,
            "periods": o.periods,
            "steps_per_period": o.spp,
            "method": args.method,
        },
    )
    bar = progress(o.points, "RK sweep")
    res = frequency_sweep(
        o.params,
        y0,
        np.stack([grid, grid[::-1]]),
        transient=o.transient,
        periods=o.periods,
        steps_per_period=o.spp,
        method=args.method,
        progress=bar,
        checkpoint=ckpt,
    )
    bar.close()
    sweep = {"up": res.select(0), "down": res.select(1)}
    payload["rk_start"] = {
        k: {"from": how[k], "state": y.tolist()} for k, y in zip(("up", "down"), y0, strict=True)
    }
    payload["rk"] = {
        key: {
            "omega": np.asarray(r.omega).tolist(),
            "amplitude_u1": np.asarray(r.amplitude[:, 0]).tolist(),
            "amplitude_u2": np.asarray(r.amplitude[:, 1]).tolist(),
            "status_counts": status_counts(r.status),
        }
        for key, r in sweep.items()
    }
    for key, r in sweep.items():
        arrays[f"rk_{key}_omega"] = np.asarray(r.omega)
        arrays[f"rk_{key}_amplitude"] = np.asarray(r.amplitude)
    ckpt.finish()
    return sweep


def _simulation_check(args, o: _Options, response, payload, arrays) -> None:
    """`--check`: the full equations simulated from every branch segment."""
    from ..averaging._check import check_by_simulation

    chk = check_by_simulation(
        o.params,
        response,
        per_segment=o.check_samples,
        transient=o.check_transient,
        periods=o.periods,
        steps_per_period=o.spp,
        method=args.method,
    )
    payload["simulation_check"] = _check_payload(chk)
    arrays["check_omega"] = chk.omega
    arrays["check_amplitude_sim"] = chk.amplitude_sim
    arrays["check_agree"] = chk.agree


def _write_files(args, o: _Options, payload, arrays, plot) -> list[str]:
    """The data file and (unless `--no-plot`) the figure; `plot`: the figure's arguments."""
    stem = f"frequency_response_{o.case}"
    if args.no_friction and not args.compare_friction:
        stem += "_nofriction"
    if args.compare_rk:
        stem += "_rk"
    meta = {
        "command": "frequency_response",
        "case": o.case,
        "params": o.params.to_dict(),
        "result": payload,
        "settings": {
            "friction_average": args.friction_average,
            "max_step": o.max_step,
            "zoom": o.zoom,
        },
    }
    files = [str(write_data(o.out / f"{stem}.npz", arrays, meta))]
    if not args.no_plot:
        from ..plots import plot_frequency_response

        on = not args.no_friction
        names = ("friction" if on else "no friction", "no friction" if on else "friction")
        fig = plot_frequency_response(
            **plot,
            zoom=o.zoom,
            labels=names,
            title=f"{figure_context(o.case, o.params)}: CxA frequency response",
        )
        files += save_figure(fig, o.out, stem)
    return files


def _say_summary(o: _Options, payload) -> None:
    """The human-readable result (without `--json`)."""
    for result in (payload, payload.get("other")):
        if result is None:
            continue
        say(
            f"case {o.case}, friction {'on' if result['friction'] else 'off'}"
            + (" (--compare-friction)" if result is not payload else "")
            + f": {len(result['branches'])} branches"
        )
        for sp in result["special_points"]:
            say(
                f"  {sp['type']:12s} omega = {sp['omega']:.6f}  a1 = {sp['a1']:.4f}  "
                f"a2 = {sp['a2']:.4f}"
            )
            if "gradients" in sp:
                say("    " + gradient_text(sp))
    for row in payload.get("simulation_check", []):
        label = "stable" if row["stable_cxa"] else "unstable"
        verdict = "agrees" if row["agree"] else "DISAGREES"
        say(
            f"  check omega = {row['omega']:.4f}: CxA {label}, "
            f"simulation {row['motion']}, {verdict}"
        )
    log("wrote " + ", ".join(payload["files"]))


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..averaging._response import special_point_gradients

    o = _options(args)
    response, other = _responses(args, o, _seeds(args, o))
    grads = None
    if o.grad_names is not None:
        grads = special_point_gradients(response, o.params, o.grad_names, o.physical)
    payload, arrays = _summary(args, o, response, other, grads)
    sweep = _rk_sweep(args, o, payload, arrays) if args.compare_rk else None
    if args.check:
        _simulation_check(args, o, response, payload, arrays)
    hb = None
    if o.hb_harmonics is not None:
        hb, payload["hb"] = hb_overlay(o.params, o.lo, o.hi, o.hb_harmonics, max_step=o.max_step)
        if hb is not None:
            arrays.update(hb_arrays(hb, prefix="hb_"))
    plot = {"response": response, "other": other, "sweep": sweep, "hb": hb, "gradients": grads}
    payload["files"] = _write_files(args, o, payload, arrays, plot)
    if args.json:
        emit_json(payload)
    else:
        _say_summary(o, payload)


def _with_friction(args):
    import copy

    flipped = copy.copy(args)
    flipped.no_friction = False
    return flipped


if __name__ == "__main__":
    sys.exit(main())

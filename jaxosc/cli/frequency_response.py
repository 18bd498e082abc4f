"""`python -m jaxosc.frequency_response`: CxA steady states by continuation, with stability.

The averaged (complex averaging, CxA) amplitude-frequency response of paper Sec. 3-4: every
branch over --omega-min..--omega-max, solid stable / dashed unstable, folds, branch points and
Hopf points located (paper Figs diff_mass_analytical, same_mass_analytical). --compare-friction
overlays the response with the opposite friction setting, --zoom LO,HI adds zoomed panels,
--compare-rk overlays the time-domain sweep (sqrt(2)*RMS, up and down: the paper's comparison
figures), --check simulates the full equations started on every branch segment and reports
whether they agree with the averaged stability labels.
"""

import sys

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


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..averaging._cxa import cxa_from_state
    from ..averaging._response import (
        frequency_response_branches,
        response_arrays,
        special_point_gradients,
        summarize_response,
    )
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
    settings = Settings(max_step=max_step, step=min(0.01, max_step))
    out = output_dir(args)
    # The RK sweep's flags are checked now, not after the continuation has run.
    ic = parse_ic(args.sweep_ic, default=SWEEP_IC[case])
    s_lo, s_hi = (lo, hi) if args.sweep_range is None else _range(args.sweep_range, "--sweep-range")

    seeds = []
    if args.ic is not None:
        if args.ic_omega is None:
            raise InputError("--ic needs --ic-omega (the frequency at which to simulate it)")
        from ..engine._adaptive import integrate

        w0 = parse_float(args.ic_omega, "--ic-omega", positive=True)
        y0 = parse_ic(args.ic)
        sol = integrate(
            params.replace(omega=w0),
            y0,
            transient=transient,
            periods=1,
            steps_per_period=spp,
            method=args.method,
        )
        seeds.append((np.asarray(cxa_from_state(np.asarray(sol.final), w0)), w0))
    elif args.ic_omega is not None:
        raise InputError("--ic-omega needs --ic")

    bar = progress(0, "branches")

    def tell(msg):
        bar.update(1)
        log(msg)

    def response_for(p, label=None):
        report = tell if label is None else (lambda msg: tell(f"{label}: {msg}"))
        return frequency_response_branches(
            p, lo, hi, friction=args.friction_average, settings=settings, seeds=seeds, log=report
        )

    label = ("friction " + ("off" if args.no_friction else "on")) if args.compare_friction else None
    response = response_for(params, label)
    other = None
    if args.compare_friction:
        flipped = (
            params.without_friction()
            if not args.no_friction
            else params_from_args(_with_friction(args), omega=lo)
        )
        other = response_for(flipped, "friction " + ("on" if args.no_friction else "off"))
    bar.close()
    friction_on = not args.no_friction
    grads = (
        None
        if grad_names is None
        else special_point_gradients(response, params, grad_names, physical)
    )
    payload = {
        "case": case,
        "friction": friction_on,
        "friction_average": args.friction_average,
        "omega_min": lo,
        "omega_max": hi,
        **summarize_response(response, grads),
    }
    if other is not None:
        payload["other"] = {"friction": not friction_on, **summarize_response(other)}
    arrays = response_arrays(response)
    if other is not None:
        arrays.update(response_arrays(other, prefix="other_"))

    sweep = None
    if args.compare_rk:
        from ..analyses._sweep import frequency_sweep
        from ..averaging._check import stable_cxa_state

        grid = np.linspace(s_lo, s_hi, points)
        starts, how = [], {}
        for key, w in (("up", s_lo), ("down", s_hi)):
            y = stable_cxa_state(params, w, friction=args.friction_average)
            use = args.sweep_start == "cxa" and y is not None
            starts.append(y if use else ic)
            how[key] = "cxa" if use else "ic"
        y0 = np.stack(starts)
        ckpt = open_checkpoint(
            args,
            out,
            "frequency_response",
            {
                "case": case,
                "params": params.to_dict(),
                "starts": y0,
                "omega_min": s_lo,
                "omega_max": s_hi,
                "points": points,
                "transient": transient,
                "periods": periods,
                "steps_per_period": spp,
                "method": args.method,
            },
        )
        bar = progress(points, "RK sweep")
        res = frequency_sweep(
            params,
            y0,
            np.stack([grid, grid[::-1]]),
            transient=transient,
            periods=periods,
            steps_per_period=spp,
            method=args.method,
            progress=bar,
            checkpoint=ckpt,
        )
        bar.close()
        sweep = {"up": res.select(0), "down": res.select(1)}
        payload["rk_start"] = {
            k: {"from": how[k], "state": y.tolist()}
            for k, y in zip(("up", "down"), y0, strict=True)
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

    if args.check:
        from ..averaging._check import check_by_simulation

        chk = check_by_simulation(
            params,
            response,
            per_segment=check_samples,
            transient=check_transient,
            periods=periods,
            steps_per_period=spp,
            method=args.method,
        )
        payload["simulation_check"] = _check_payload(chk)
        arrays["check_omega"] = chk.omega
        arrays["check_amplitude_sim"] = chk.amplitude_sim
        arrays["check_agree"] = chk.agree

    hb = None
    if hb_harmonics is not None:
        hb, payload["hb"] = hb_overlay(params, lo, hi, hb_harmonics, max_step=max_step)
        if hb is not None:
            arrays.update(hb_arrays(hb, prefix="hb_"))

    stem = f"frequency_response_{case}"
    if args.no_friction and not args.compare_friction:
        stem += "_nofriction"
    if args.compare_rk:
        stem += "_rk"
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                arrays,
                {
                    "command": "frequency_response",
                    "case": case,
                    "params": params.to_dict(),
                    "result": payload,
                    "settings": {
                        "friction_average": args.friction_average,
                        "max_step": max_step,
                        "zoom": zoom,
                    },
                },
            )
        )
    ]
    if not args.no_plot:
        from ..plots import plot_frequency_response

        names = (
            "friction" if friction_on else "no friction",
            "no friction" if friction_on else "friction",
        )
        fig = plot_frequency_response(
            response,
            other=other,
            sweep=sweep,
            zoom=zoom,
            labels=names,
            title=f"{figure_context(case, params)}: CxA frequency response",
            hb=hb,
            gradients=grads,
        )
        files += save_figure(fig, out, stem)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        for result in (payload, payload.get("other")):
            if result is None:
                continue
            say(
                f"case {case}, friction {'on' if result['friction'] else 'off'}"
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
        log("wrote " + ", ".join(files))


def _with_friction(args):
    import copy

    flipped = copy.copy(args)
    flipped.no_friction = False
    return flipped


if __name__ == "__main__":
    sys.exit(main())

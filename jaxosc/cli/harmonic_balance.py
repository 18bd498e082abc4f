"""`python -m jaxosc.harmonic_balance`: periodic responses by multi-harmonic balance (HB).

H harmonics of the response frequency, the nonlinear forces by alternating frequency-time
(AFT) with --samples points per period, continuation in omega from the averaged (CxA)
branches, stability by Hill's method, folds, branch points, Neimark-Sacker and period-doubling
points located. Solid stable, dashed unstable; a1, a2 are first-harmonic amplitudes.
With --system FILE.py:NAME, the same for any System from its first-order vector field
(every state component's harmonics), continued in its frequency or --param over --range,
started from motions integrated at the window's ends.
"""

import sys

import numpy as np

from .._errors import InputError
from ..io._results import write_data
from ._common import (
    check_positive_int,
    cli_main,
    emit_json,
    figure_context,
    foreign_system,
    log,
    make_parser,
    output_dir,
    params_from_args,
    parse_float,
    save_figure,
    setup_jax,
)

# Forcing periods integrated before a System's starting motion is sampled (`--settle`).
SETTLE = 100


def build_parser():
    parser = make_parser("harmonic_balance", __doc__, time_domain=False)
    parser.add_argument("--harmonics", type=int, default=5, help="harmonics H (5)")
    parser.add_argument(
        "--samples",
        type=int,
        default=None,
        help="AFT samples per response period (default: 4096 with friction, "
        "16(2H+1) rounded up to a power of two without; docs/harmonic.md)",
    )
    parser.add_argument(
        "--multiplier-tol",
        default=None,
        metavar="TOL",
        help="error allowed in the Hill multipliers' moduli: points of the response are solved "
        "again with twice the samples and the change is reported as the multipliers' error, "
        "resolved when at most TOL (default 1e-4; 0: no check)",
    )
    parser.add_argument(
        "--refine-samples",
        action="store_true",
        help="while the multipliers' error is above --multiplier-tol, compute the response "
        "again at twice the samples (at most twice: 4 times the default N; not with --samples)",
    )
    parser.add_argument("--omega-min", default=None, help="lowest frequency (0.8)")
    parser.add_argument("--omega-max", default=None, help="highest frequency (1.8)")
    parser.add_argument(
        "--range",
        dest="param_range",
        default=None,
        metavar="LO,HI",
        help="the window of the continued parameter (instead of --omega-min/--omega-max; "
        "with --system default its frequency_range)",
    )
    parser.add_argument(
        "--system",
        default=None,
        metavar="FILE.py:NAME",
        help="harmonic balance of this System's first-order field instead of the paper's "
        "oscillator (FILE.py:NAME or package.module:NAME); --set then takes its parameters",
    )
    parser.add_argument(
        "--param",
        default=None,
        metavar="NAME",
        help="with --system: the parameter continued in (default its frequency)",
    )
    parser.add_argument(
        "--ic",
        default=None,
        metavar="Y1,Y2,...",
        help="with --system: the state the starting motions are integrated from (default its "
        "initial_state, else zeros)",
    )
    parser.add_argument(
        "--period",
        type=int,
        default=None,
        metavar="K",
        help="with --system: responses of period K forcing periods (H harmonics of omega/K; "
        "default 1)",
    )
    parser.add_argument(
        "--settle",
        type=int,
        default=None,
        help=f"with --system: forcing periods integrated before the starting motion is sampled "
        f"(default {SETTLE})",
    )
    parser.add_argument("--max-step", default="0.025", help="largest arclength step (0.025)")
    parser.add_argument(
        "--switch-depth", type=int, default=1, help="levels of branch switching (1)"
    )
    parser.add_argument("--compare-cxa", action="store_true", help="overlay the CxA branches")
    parser.add_argument(
        "--subharmonics",
        action="store_true",
        help="also the branches of period 2T (2H harmonics of omega/2), started at the "
        "period-doubling points and at the 2T tongue edges of the rest state",
    )
    return parser


def summarize(response) -> dict:
    """The JSON of `frequency_response` from a `HarmonicResponse`."""
    branches = [
        {
            "omega": b.parameter.tolist(),
            "a1": b.amplitudes[:, 0].tolist(),
            "a2": b.amplitudes[:, 1].tolist(),
            "stable": b.stable.tolist(),
            "ends": list(b.status),
            "spectral_radius": np.max(np.abs(b.multipliers), axis=1).tolist(),
        }
        for b in response.branches
    ]
    points = [
        {
            "type": sp.kind,
            "omega": sp.parameter,
            "a1": sp.a1,
            "a2": sp.a2,
            "branch": i,
            "multipliers": [[float(m.real), float(m.imag)] for m in sp.multipliers],
        }
        for i, sp in response.special_points()
    ]
    return {
        "branches": branches,
        "special_points": points,
        "trivial": {
            "omega": np.asarray(response.trivial_parameter).tolist(),
            "stable": np.asarray(response.trivial_stable).tolist(),
        },
        "harmonics": response.problem.harmonics,
        "samples": response.problem.samples,
    }


def response_arrays(response, prefix: str = "") -> dict:
    """The arrays of a `HarmonicResponse` for a data file (`prefix` e.g. "hb_")."""
    arrays = {f"{prefix}trivial_omega": response.trivial_parameter}
    for i, b in enumerate(response.branches):
        arrays[f"{prefix}branch{i}_omega"] = b.parameter
        arrays[f"{prefix}branch{i}_z"] = b.z
        arrays[f"{prefix}branch{i}_stable"] = b.stable
        arrays[f"{prefix}branch{i}_multipliers"] = b.multipliers
    return arrays


def add_overlay_flag(parser) -> None:
    """`--hb H`: the harmonic-balance overlay of `frequency_response` and `bifurcation`."""
    parser.add_argument(
        "--hb",
        type=int,
        default=None,
        metavar="H",
        help="overlay the harmonic-balance branches with H harmonics (Hill stability), "
        'and add them to the JSON ("hb") and the data file (hb_ keys)',
    )


def check_overlay(args):
    """The `--hb` value checked (None when not given); bad values exit 2 before any work."""
    if args.hb is None:
        return None
    H = check_positive_int(args.hb, "--hb")
    if H > 64:
        raise InputError(f"--hb must be at most 64, got {H}")
    return H


def overlay(params, lo: float, hi: float, harmonics: int, *, max_step: float = 0.025):
    """`(response, payload)` of the HB overlay over `lo..hi`, or `(None, None)` with a one-line
    warning when it fails: the overlay must never cost the figure it is added to."""
    try:
        from ..harmonic import harmonic_response, make_problem

        friction = bool(
            np.any(np.asarray(params.sigma1) > 0) or np.any(np.asarray(params.sigma2) > 0)
        )
        problem = make_problem(harmonics, friction=friction)
        response = harmonic_response(problem, params, (lo, hi), max_step=max_step)
        return response, summarize(response)
    except Exception as err:  # reported; the main result is still written
        log(f"warning: HB overlay skipped: {type(err).__name__}: {err}".splitlines()[0])
        return None, None


def parse_range(text, flag: str = "--range", positive: bool = True):
    """`"LO,HI"` → `(lo, hi)` with lo < hi (both positive with `positive`)."""
    parts = [p for p in str(text).replace(" ", "").split(",")]
    if len(parts) != 2 or any(p == "" for p in parts):
        raise InputError(f"{flag} expects LO,HI, got {text!r}")
    lo, hi = (parse_float(p, flag, positive=positive) for p in parts)
    if not lo < hi:
        raise InputError(f"{flag} must have LO below HI, got {text!r}")
    return lo, hi


def _numerics(args):
    """`(max_step, H, depth, tol)` from the flags both problems share, checked."""
    from ..harmonic._resolution import MULTIPLIER_TOL

    max_step = parse_float(args.max_step, "--max-step", positive=True)
    if max_step > 0.2:
        raise InputError(f"--max-step must be at most 0.2, got {max_step:g}")
    H = check_positive_int(args.harmonics, "--harmonics")
    if H > 64:
        raise InputError(f"--harmonics must be at most 64, got {H}")
    depth = check_positive_int(args.switch_depth, "--switch-depth", minimum=0)
    if args.samples is not None:
        check_positive_int(args.samples, "--samples")
        if args.samples > 1 << 16:
            raise InputError(f"--samples must be at most 65536, got {args.samples}")
    tol = (
        MULTIPLIER_TOL
        if args.multiplier_tol is None
        else parse_float(args.multiplier_tol, "--multiplier-tol", nonnegative=True)
    )
    return max_step, H, depth, tol


def system_summary(response, system, param: str) -> dict:
    """The JSON of a System's `HarmonicResponse` continued in `param`: per branch the values,
    the first-harmonic amplitude of every state component (`amplitudes`, by name; `a1`, `a2`
    those of the components with maxima, as `floquet` reports them), Hill stability and
    spectral radius; per special point its type, value, amplitudes and multipliers. `omega`
    repeats `value` where `param` is the System's frequency."""
    from ..harmonic import first_harmonic
    from ..plots._system import positions

    is_frequency = param == system.frequency
    comps = positions(system)
    H = response.problem.harmonics

    def named(a):
        return {name: a[..., i].tolist() for i, name in enumerate(system.names)}

    def pair(a):
        return a[..., comps[0]].tolist(), (a[..., comps[1]].tolist() if len(comps) > 1 else None)

    branches = []
    for b in response.branches:
        amp = np.asarray(b.amplitudes)
        a1, a2 = pair(amp)
        entry = {"omega": b.parameter.tolist()} if is_frequency else {}
        entry.update(
            {
                "param": param,
                "value": b.parameter.tolist(),
                "a1": a1,
                "a2": a2,
                "amplitudes": named(amp),
                "stable": b.stable.tolist(),
                "ends": list(b.status),
                "spectral_radius": np.max(np.abs(b.multipliers), axis=1).tolist(),
            }
        )
        branches.append(entry)
    points = []
    for i, sp in response.special_points():
        amp = first_harmonic(sp.z, H)
        a1, a2 = pair(amp)
        point = {"type": sp.kind}
        if is_frequency:
            point["omega"] = sp.parameter
        point.update(
            {
                "param": param,
                "value": sp.parameter,
                "branch": i,
                "a1": a1,
                "a2": a2,
                "amplitudes": named(amp),
                "multipliers": [[float(m.real), float(m.imag)] for m in sp.multipliers],
            }
        )
        points.append(point)
    return {
        "branches": branches,
        "special_points": points,
        "trivial": {
            "value": np.asarray(response.trivial_parameter).tolist(),
            "stable": np.asarray(response.trivial_stable).tolist(),
        },
        "harmonics": H,
        "samples": response.problem.samples,
    }


def run_system(args, system) -> int:
    """`harmonic_balance --system`: the branches of a System's first-order harmonic balance
    over the window of its frequency (or `--param`), started from integrated motions at the
    window's ends and at the parameter's own value."""
    from ..harmonic import harmonic_response
    from ..harmonic._resolution import multiplier_error
    from ..harmonic._system import make_system_problem, time_seed
    from ..model._system import ParamLens
    from ..orbits._continuation import check_param
    from ._common import needs_range, parse_ic

    if args.omega_min is not None or args.omega_max is not None:
        raise InputError("with --system give the window as --range LO,HI")
    max_step, H, depth, tol = _numerics(args)
    params = params_from_args(args)
    param = system.frequency if args.param is None else args.param.strip()
    param = check_param(system, params, param)
    is_frequency = param == system.frequency
    if args.param_range is not None:
        lo, hi = parse_range(args.param_range, positive=is_frequency)
    elif is_frequency and system.frequency_range is not None:
        lo, hi = (float(v) for v in system.frequency_range)
    elif is_frequency:
        raise needs_range(system, "--range LO,HI")
    else:
        raise InputError(f"--param {param} needs its window: --range LO,HI")
    settle = SETTLE if args.settle is None else args.settle
    settle = check_positive_int(settle, "--settle", minimum=0)
    y0 = parse_ic(args.ic, system=system)
    where = ParamLens(param)
    k = 1 if args.period is None else check_positive_int(args.period, "--period")
    if k > 16:
        raise InputError(f"--period must be at most 16, got {k}")
    problem = make_system_problem(system, H, args.samples, period=k)
    out = output_dir(args)
    value = float(np.asarray(getattr(params, param)))
    starts = [lo, hi] + ([value] if lo < value < hi else [])
    seeds = []
    for v in starts:
        p = system.check(system.apply_overrides(params, {param: v}))
        z = time_seed(problem, p, y0, settle=settle)
        if np.all(np.isfinite(z)):
            seeds.append((z, v))
    estimates = []
    while True:
        response = harmonic_response(
            problem,
            params,
            (lo, hi),
            where=where,
            seeds=seeds,
            max_step=max_step,
            switch_depth=depth,
            log=log,
        )
        if not response.branches:
            raise InputError(
                f"no periodic response of {system.title} converged from the motion at "
                f"{param} = " + ", ".join(f"{v:g}" for v in starts)
                + " (try --ic, --settle or more --harmonics)"
            )  # fmt: skip
        if tol == 0:
            break
        estimates.append(multiplier_error(response, params, where=where))
        err = estimates[-1].error
        if not err > tol or not args.refine_samples or args.samples is not None:
            break
        if len(estimates) > 2:
            break
        log(f"N = {problem.samples}: multipliers change by {err:.2g} at twice the samples")
        problem = make_system_problem(system, H, 2 * problem.samples, period=k)
        seeds = [(b.z[len(b.z) // 2], float(b.parameter[len(b.z) // 2])) for b in response.branches]
    error = estimates[-1].error if estimates else float("nan")
    name = type(system).__name__
    payload = {
        "system": system.title,
        "param": param,
        "range": [lo, hi],
        "period": k,
        **system_summary(response, system, param),
        "multiplier_error": error,
        "multipliers_resolved": bool(error <= tol),
        "multiplier_tolerance": tol,
        "resolutions": [e.to_json() for e in estimates],
    }
    stem = (
        f"harmonic_balance_{name}"
        + ("" if is_frequency else f"_{param}")
        + ("" if k == 1 else f"_P{k}")
        + f"_H{H}"
    )
    arrays = {"trivial_value": response.trivial_parameter}
    for i, b in enumerate(response.branches):
        arrays[f"branch{i}_value"] = b.parameter
        arrays[f"branch{i}_z"] = b.z
        arrays[f"branch{i}_stable"] = b.stable
        arrays[f"branch{i}_multipliers"] = b.multipliers
    settings = {"harmonics": H, "samples": problem.samples, "max_step": max_step, "period": k}
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                arrays,
                {
                    "command": "harmonic_balance",
                    "system": args.system,
                    "names": list(system.names),
                    "params": system.params_dict(params),
                    "result": payload,
                    "settings": {**settings, "param": param, "settle": settle},
                },
            )
        )
    ]
    if not args.no_plot:
        from ..plots import plot_system_harmonic

        fig = plot_system_harmonic(response, system, param)
        files += save_figure(fig, out, stem)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        log(
            f"{system.title}, H = {H}, N = {problem.samples}: {len(response.branches)} "
            f"branches in {param} = {lo:g}..{hi:g}; "
            + (
                f"multipliers to {error:.1g} (against N = {2 * problem.samples})"
                if error == error
                else "multiplier error not estimated"
            )
        )
        for sp in payload["special_points"]:
            log(f"  {sp['type']:15s} {param} = {sp['value']:.6f}  a1 = {sp['a1']:.4f}")
        log("wrote " + ", ".join(files))
    return 0


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..harmonic import harmonic_response, make_problem
    from ..model._params import _check_case

    case = _check_case(args.case)
    foreign = foreign_system(
        args,
        refuse=(
            ("--compare-cxa", args.compare_cxa),
            ("--subharmonics", args.subharmonics),
        ),
    )
    if foreign is not None:
        return run_system(args, foreign)
    for flag, given in (
        ("--param", args.param),
        ("--ic", args.ic),
        ("--settle", args.settle),
        ("--period", args.period),
    ):
        if given is not None:
            raise InputError(f"{flag} applies to --system; the oscillator is continued in omega")
    if args.param_range is not None:
        if args.omega_min is not None or args.omega_max is not None:
            raise InputError("give the window either as --range or as --omega-min/--omega-max")
        lo, hi = parse_range(args.param_range)
    else:
        lo = parse_float(
            "0.8" if args.omega_min is None else args.omega_min, "--omega-min", positive=True
        )
        hi = parse_float(
            "1.8" if args.omega_max is None else args.omega_max, "--omega-max", positive=True
        )
    if not lo < hi:
        raise InputError(f"--omega-min ({lo:g}) must be below --omega-max ({hi:g})")
    max_step, H, depth, tol = _numerics(args)
    params = params_from_args(args, omega=lo)
    friction = bool(np.any(np.asarray(params.sigma1) > 0) or np.any(np.asarray(params.sigma2) > 0))
    from ..harmonic._resolution import multiplier_error

    problem = make_problem(H, args.samples, friction=friction)
    out = output_dir(args)
    # the multipliers' error estimated at N; with --refine-samples, N doubled (at most twice,
    # without --samples) while the moduli change by more than the tolerance at twice the samples
    estimates = []
    while True:
        response = harmonic_response(
            problem, params, (lo, hi), max_step=max_step, switch_depth=depth, log=log
        )
        if tol == 0:
            break
        estimates.append(multiplier_error(response, params))
        err = estimates[-1].error
        if not err > tol or not args.refine_samples or args.samples is not None:
            break
        if len(estimates) > 2:
            break
        log(f"N = {problem.samples}: multipliers change by {err:.2g} at twice the samples")
        problem = make_problem(H, 2 * problem.samples, friction=friction)
    error = estimates[-1].error if estimates else float("nan")
    payload = {
        "case": case,
        "friction": not args.no_friction,
        "omega_min": lo,
        "omega_max": hi,
        **summarize(response),
        "multiplier_error": error,
        "multipliers_resolved": bool(error <= tol),
        "multiplier_tolerance": tol,
        "resolutions": [e.to_json() for e in estimates],
    }
    stem = f"harmonic_balance_{case}" + ("_nofriction" if args.no_friction else "") + f"_H{H}"
    arrays = response_arrays(response)
    sub = None
    if args.subharmonics:
        from ..harmonic import subharmonic_response

        sub = subharmonic_response(
            problem, params, (lo, hi), response=response, max_step=max_step, log=log
        )
        payload["subharmonic"] = {"period": sub.problem.period, **summarize(sub)}
        arrays.update(response_arrays(sub, prefix="sub_"))
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                arrays,
                {
                    "command": "harmonic_balance",
                    "case": case,
                    "params": params.to_dict(),
                    "result": payload,
                    "settings": {
                        "harmonics": H,
                        "samples": problem.samples,
                        "max_step": max_step,
                    },
                },
            )
        )
    ]
    if not args.no_plot:
        from ..plots import plot_harmonic_response

        cxa = None
        if args.compare_cxa:
            from ..averaging._response import frequency_response_branches

            cxa = frequency_response_branches(params, lo, hi)
        title = f"{figure_context(case, params)}: harmonic balance, H = {H}"
        fig = plot_harmonic_response(response, cxa=cxa, sub=sub, title=title)
        files += save_figure(fig, out, stem)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        log(
            f"case {case}, H = {H}, N = {problem.samples}: {len(response.branches)} branches; "
            + (
                f"multipliers to {error:.1g} (against N = {2 * problem.samples})"
                if error == error
                else "multiplier error not estimated"
            )
            + ("" if error <= tol or tol == 0 else ", above the tolerance")
        )
        for sp in payload["special_points"] + payload.get("subharmonic", {}).get(
            "special_points", []
        ):
            log(
                f"  {sp['type']:15s} omega = {sp['omega']:.6f}  a1 = {sp['a1']:.4f}  "
                f"a2 = {sp['a2']:.4f}"
            )
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

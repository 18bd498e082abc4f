"""`python -m jaxosc.harmonic_balance`: periodic responses by multi-harmonic balance (HB).

H harmonics of the response frequency, the nonlinear forces by alternating frequency-time
(AFT) with --samples points per period, continuation in omega from the averaged (CxA)
branches, stability by Hill's method, folds, branch points, Neimark-Sacker and period-doubling
points located. Solid stable, dashed unstable; a1, a2 are first-harmonic amplitudes.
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
    log,
    make_parser,
    output_dir,
    params_from_args,
    parse_float,
    save_figure,
    setup_jax,
)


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
    parser.add_argument("--omega-min", default="0.8", help="lowest frequency (0.8)")
    parser.add_argument("--omega-max", default="1.8", help="highest frequency (1.8)")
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


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    from ..harmonic import harmonic_response, make_problem
    from ..model._params import _check_case

    case = _check_case(args.case)
    lo = parse_float(args.omega_min, "--omega-min", positive=True)
    hi = parse_float(args.omega_max, "--omega-max", positive=True)
    if not lo < hi:
        raise InputError(f"--omega-min ({lo:g}) must be below --omega-max ({hi:g})")
    max_step = parse_float(args.max_step, "--max-step", positive=True)
    if max_step > 0.2:
        raise InputError(f"--max-step must be at most 0.2, got {max_step:g}")
    H = check_positive_int(args.harmonics, "--harmonics")
    if H > 64:
        raise InputError(f"--harmonics must be at most 64, got {H}")
    depth = check_positive_int(args.switch_depth, "--switch-depth", minimum=0)
    params = params_from_args(args, omega=lo)
    friction = bool(np.any(np.asarray(params.sigma1) > 0) or np.any(np.asarray(params.sigma2) > 0))
    if args.samples is not None:
        check_positive_int(args.samples, "--samples")
        if args.samples > 1 << 16:
            raise InputError(f"--samples must be at most 65536, got {args.samples}")
    from ..harmonic._resolution import MULTIPLIER_TOL, multiplier_error

    tol = (
        MULTIPLIER_TOL
        if args.multiplier_tol is None
        else parse_float(args.multiplier_tol, "--multiplier-tol", nonnegative=True)
    )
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

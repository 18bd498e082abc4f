"""`python -m jaxosc.floquet`: periodic orbits of the full equations by shooting, Floquet
multipliers, continuation in omega, and the cross-check of the averaged (CxA) stability.

Modes: one orbit from `--ic` at `--omega` (default); `--continue` follows it over
`--omega-min`..`--omega-max` with branch switching at period doublings and branch points;
`--compare-cxa` shoots from every CxA steady state on that range and continues the orbits found,
then lists where the averaged stability and the Floquet stability disagree.
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np

from .._errors import InputError
from ..model._cases import CASE_STATE, ORBIT_OMEGA, PERIODIC_B_OMEGA, PERIODIC_B_STATE
from ._common import (
    check_budget,
    check_positive_int,
    cli_main,
    emit_json,
    figure_context,
    foreign_system,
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
    system_from_args,
    wants_plot,
    write_data,
)

DEFAULTS = {"A": (ORBIT_OMEGA["A"], CASE_STATE["A"]), "B": (PERIODIC_B_OMEGA, PERIODIC_B_STATE)}
# The paper's orbit figures start from these states after a transient of 100 periods; Newton from
# the raw state does not converge for case A (nor for B without friction).
DEFAULT_SETTLE = 100
# Steps per excitation period when --steps-per-period is not given: the friction layer of the
# smoothed law (alpha = 1e3) needs ~6400 RK4 steps for multipliers to ~1e-5 (docs/floquet.md).
AUTO_STEPS = {False: 400, True: 6400}


def build_parser():
    parser = make_parser("floquet", __doc__)
    parser.set_defaults(steps_per_period=None)
    for action in parser._actions:
        if action.dest == "steps_per_period":
            action.help = (
                f"fixed steps per excitation period T = 2 pi/omega (default "
                f"{AUTO_STEPS[True]} with the oscillator's friction, {AUTO_STEPS[False]} "
                "without it or with --system)"
            )
    parser.add_argument("--omega", default=None, help="forcing frequency (default: A 1.15, B 1.09)")
    parser.add_argument(
        "--period",
        type=int,
        default=1,
        help="orbit period k in excitation periods T = 2 pi/omega (default 1)",
    )
    parser.add_argument("--phase", default="0", help="sampling phase, fraction of T (default 0)")
    parser.add_argument(
        "--settle",
        type=int,
        default=None,
        help=f"periods integrated from the guess before Newton (default {DEFAULT_SETTLE} from "
        "the case's default state, 0 with --ic)",
    )
    parser.add_argument(
        "--continue",
        dest="continuation",
        action="store_true",
        help="continue the orbit in --param (default the frequency, omega) over its window",
    )
    parser.add_argument(
        "--param",
        default=None,
        metavar="NAME",
        help="with --continue: the parameter to continue in (any --set name; default the "
        "system's frequency, the oscillator's omega)",
    )
    parser.add_argument(
        "--range",
        dest="param_range",
        default=None,
        metavar="LO,HI",
        help="with --continue: the window of --param (default --omega-min..--omega-max for "
        "the frequency, or the system's frequency_range)",
    )
    parser.add_argument(
        "--compare-cxa",
        action="store_true",
        help="shoot from the CxA branches and compare the stability",
    )
    parser.add_argument("--omega-min", default=None, help="continuation window (default 0.8)")
    parser.add_argument("--omega-max", default=None, help="continuation window (default 1.8)")
    parser.add_argument(
        "--direction",
        default="both",
        choices=("up", "down", "both"),
        help="continuation direction from --omega (default both)",
    )
    parser.add_argument(
        "--max-points", type=int, default=400, help="points per continued branch (default 400)"
    )
    parser.add_argument("--max-step", default="0.03", help="largest arclength step (0.03)")
    parser.add_argument(
        "--switch-depth", type=int, default=1, help="levels of branch switching (0 none; default 1)"
    )
    parser.add_argument(
        "--cxa-points",
        type=int,
        default=60,
        help="CxA points per branch shot from with --compare-cxa (default 60)",
    )
    parser.add_argument(
        "--cxa-friction",
        default="sign",
        choices=("sign", "law"),
        help="CxA friction averaging: sign (the paper's) or law (default sign)",
    )
    parser.add_argument(
        "--gradients",
        nargs="?",
        const="",
        default=None,
        metavar="NAME[,NAME...]",
        help="with --continue: add d omega/d NAME and d(a1, a2)/d NAME to every special point "
        "(implicit differentiation); names as --set takes them, or physical ones (k13, T, c, "
        "m1, ...); the Table 1 symbols k11, k13, k15, c, T are one value for "
        "both carts, as in Table 1 (d/d k13 moves k13 and k23 together); k21, k23, k25, c1, "
        "c2, T1, T2 are one cart's",
    )
    parser.add_argument(
        "--multiplier-tol",
        default=None,
        metavar="TOL",
        help="error allowed in the multipliers' moduli: the orbit is shot again at twice the "
        "steps per period (up to 3 times) until two resolutions agree to TOL; the finest orbit "
        "is reported, --continue and --compare-cxa run at the coarsest resolution within TOL "
        "(default 1e-4; 0: no check)",
    )
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished chunks for resuming"
    )
    return parser


def _settings(args):
    from ..orbits._continuation import OrbitContinuation
    from ..orbits._floquet import Shooting

    spp = args.steps_per_period
    if spp is None:
        # 6400 resolve the oscillator's friction layer; another --system is taken as smooth
        spp = AUTO_STEPS[
            not args.no_friction and args.friction_law != "none" and args.system is None
        ]
    spp = check_positive_int(spp, "--steps-per-period", minimum=4)
    config = Shooting(steps_per_period=spp, method=args.method)
    max_step = parse_float(args.max_step, "--max-step", positive=True)
    cont = OrbitContinuation(
        step=min(0.01, max_step),
        max_step=max_step,
        max_points=check_positive_int(args.max_points, "--max-points", 2),
        max_depth=check_positive_int(args.switch_depth, "--switch-depth", 0),
    )
    return config, cont


def _multipliers_json(mult):
    return [[float(m.real), float(m.imag)] for m in np.asarray(mult)]


def _at(params, system, param, values):
    """`params` with `param` set to `values` (an array along a branch)."""
    if system is None or hasattr(params, "replace"):
        return params.replace(**{param: values})
    return system.apply_overrides(params, {param: values})


def branch_payload(branches, params, config, gradients=None, *, system=None, param="omega"):
    """JSON-ready branches and special points (the parameter's value, amplitudes, stability)
    of `OrbitBranch`es continued in `param` (`"omega"` also where it is the `system`'s
    frequency); with `gradients` (`orbit_special_point_gradients`) each point gains
    `"gradients"`, `"amplitude_gradients"` and `"gradients_reason"`."""
    from ..model._oscillator import OSCILLATOR
    from ..orbits._floquet import orbit_amplitudes

    system = OSCILLATOR if system is None else system
    is_frequency = param == system.frequency
    two = len(system.maxima) > 1

    def column(a, j):
        return a[:, j] if j < a.shape[1] else None

    out, specials = [], []
    for i, br in enumerate(branches):
        amp = orbit_amplitudes(
            _at(params, system, param, br.value),
            br.state,
            period=br.period,
            phase=br.phase,
            steps_per_period=min(config.steps_per_period, 800),
            system=system,
        )
        entry = {"period": br.period, "origin": br.origin, "termination": br.termination}
        if is_frequency:
            entry["omega"] = br.value
        entry.update(
            {
                "param": param,
                "value": br.value,
                "a1": amp["harmonic"][:, 0],
                "a2": column(amp["harmonic"], 1),
                "rms1": amp["rms"][:, 0],
                "rms2": column(amp["rms"], 1),
                "stable": br.stable,
                "spectral_radius": np.abs(br.eigenvalues[:, 0]),
            }
        )
        out.append(entry)
        sps = br.special_points
        if sps:
            harmonic = orbit_amplitudes(
                _at(params, system, param, np.array([sp.value for sp in sps])),
                np.stack([sp.state for sp in sps]),
                period=br.period,
                phase=br.phase,
                steps_per_period=min(config.steps_per_period, 800),
                system=system,
            )["harmonic"]
        for sp, a in zip(sps, harmonic if sps else (), strict=True):
            point = {"type": sp.kind, "branch": i}
            if is_frequency:
                point["omega"] = sp.value
            point.update(
                {
                    "param": param,
                    "value": sp.value,
                    "period": sp.period,
                    "state": sp.state,
                    "a1": float(a[0]),
                    "a2": float(a[1]) if two else None,
                    "multipliers": _multipliers_json(sp.eigenvalues),
                }
            )
            specials.append(point)
    if gradients is not None:
        for entry, g in zip(specials, gradients, strict=True):
            entry["gradients"] = g["gradients"]
            entry["amplitude_gradients"] = g["amplitude_gradients"]
            entry["gradients_reason"] = g["reason"]
    return out, specials


def _range(text, flag):
    parts = [p for p in str(text).replace(" ", "").split(",")]
    if len(parts) != 2 or any(p == "" for p in parts):
        raise InputError(f"{flag} expects LO,HI, got {text!r}")
    lo, hi = (parse_float(p, flag) for p in parts)
    if not lo < hi:
        raise InputError(f"{flag} must have LO below HI, got {text!r}")
    return lo, hi


def _window(args, system, foreign, params, omega):
    """`(param, lo, hi)`: the continued parameter and its window (`--param`, `--range`,
    `--omega-min/--omega-max`, the System's `frequency_range`)."""
    from ..orbits._continuation import check_param

    if args.param is not None and not args.continuation:
        raise InputError("--param needs --continue (it names the parameter to continue in)")
    if args.param_range is not None and not args.continuation:
        raise InputError("--range needs --continue (it is the window of --param)")
    param = system.frequency if args.param is None else args.param.strip()
    if args.continuation:
        param = check_param(system, params, param)
    given = args.omega_min is not None or args.omega_max is not None
    if args.param_range is not None:
        if given:
            raise InputError("give the window either as --range or as --omega-min/--omega-max")
        lo, hi = _range(args.param_range, "--range")
    elif param != system.frequency:
        if args.continuation:
            raise InputError(f"--continue --param {param} needs its window: --range LO,HI")
        lo, hi = 0.8, 1.8
    elif foreign is not None and not given and system.frequency_range is not None:
        lo, hi = (float(v) for v in system.frequency_range)
    elif foreign is not None and not given and args.continuation:
        raise InputError(
            f"--continue needs the window of {param}: --range LO,HI (the system gives no "
            "frequency_range)"
        )
    else:
        lo = parse_float(
            "0.8" if args.omega_min is None else args.omega_min, "--omega-min", positive=True
        )
        hi = parse_float(
            "1.8" if args.omega_max is None else args.omega_max, "--omega-max", positive=True
        )
        if (args.continuation or args.compare_cxa) and not lo < hi:
            raise InputError(f"--omega-min must be below --omega-max, got {lo:g} >= {hi:g}")
    if args.continuation:
        value = float(getattr(params, param))
        if not lo <= value <= hi:
            if param == "omega" and foreign is None and args.param_range is None:
                raise InputError(f"--omega {value:g} is outside --omega-min..--omega-max")
            raise InputError(f"{param} = {value:g} is outside the window {lo:g}..{hi:g}")
    return param, lo, hi


def comparison_arrays(comparison) -> dict:
    """The comparison's per-point arrays for the data file (`seed{i}_*`, `branch{i}_*`)."""
    out = {}
    for i, seed in enumerate(comparison.seeds):
        out.update({f"seed{i}_{k}": np.asarray(v) for k, v in seed.items()})
    for i, (br, amp) in enumerate(zip(comparison.branches, comparison.amplitudes, strict=True)):
        out.update(
            {
                f"branch{i}_omega": br.value,
                f"branch{i}_states": br.state,
                f"branch{i}_multipliers": br.eigenvalues,
                f"branch{i}_amplitude": amp,
            }
        )
    return out


@dataclasses.dataclass(frozen=True)
class _Options:
    """The checked flags of one run (`_options`); `case` and `omega` name the run (a System of
    the user's: its class name and its frequency)."""

    case: str
    omega: float
    system: object
    foreign: object
    y0: np.ndarray
    k: int
    phase: float
    settle: int
    params: object
    param: str
    lo: float
    hi: float
    cxa_points: int
    grad_names: object
    physical: object
    config: object
    cont: object
    mult_tol: float
    pdict: dict
    out: Path


def _options(args) -> _Options:
    """Every flag checked, before any work (one line and exit 2 for a bad one)."""
    from ..model._params import _check_case
    from ..orbits._floquet import MULTIPLIER_TOL

    case = _check_case(args.case)
    omega0, ic0 = DEFAULTS[case]
    omega = omega0 if args.omega is None else parse_float(args.omega, "--omega", positive=True)
    system = system_from_args(args)
    # The CxA comparison is the paper's oscillator's (refused otherwise).
    foreign = foreign_system(args, refuse=(("--compare-cxa", args.compare_cxa),))
    y0 = parse_ic(args.ic, default=ic0, system=system)
    k = check_positive_int(args.period, "--period")
    phase = parse_float(args.phase, "--phase")
    if args.settle is None:
        settle = DEFAULT_SETTLE if args.ic is None else 0
    else:
        settle = check_positive_int(args.settle, "--settle", minimum=0)
    params = params_from_args(args, omega=omega)
    param, lo, hi = _window(args, system, foreign, params, omega)
    cxa_points = check_positive_int(args.cxa_points, "--cxa-points", minimum=2)
    if args.gradients is not None and not args.continuation:
        raise InputError("--gradients needs --continue (it differentiates the special points)")
    grad_names, physical = gradient_request(args, case, system)
    config, cont = _settings(args)
    mult_tol = (
        MULTIPLIER_TOL
        if args.multiplier_tol is None
        else parse_float(args.multiplier_tol, "--multiplier-tol", nonnegative=True)
    )
    # shooting: the settling periods, then about 25 Newton iterates of k periods, each with
    # the state and its dim tangent vectors; the orbit kept for the figure (800 steps/period)
    spp_work = config.steps_per_period
    check_budget(
        args,
        steps=(settle + 25.0 * k) * spp_work * (1 + system.dim),
        memory=8.0 * k * min(spp_work, 800) * system.dim * 4,
    )
    pdict = system.params_dict(params)
    if foreign is not None:
        case, omega = type(system).__name__, float(system.frequency_of(params))
    out = output_dir(args)
    return _Options(
        case, omega, system, foreign, y0, k, phase, settle, params, param, lo, hi, cxa_points,
        grad_names, physical, config, cont, mult_tol, pdict, out,
    )  # fmt: skip


def _orbit(args, o: _Options):
    """The orbit shot from `--ic`, its multipliers resolved: `(orbit at its finest resolution,
    its config, the resolution)` (a continuation runs at the coarsest one within the
    tolerance, `resolution.chosen`)."""
    from ..orbits._floquet import find_periodic_orbit, resolve_multipliers

    orb = find_periodic_orbit(
        o.params, o.y0, period=o.k, phase=o.phase, settle=o.settle, config=o.config,
        system=o.system,
    )  # fmt: skip
    resolution = resolve_multipliers(
        o.params, orb, config=o.config, tol=o.mult_tol, system=o.system
    )
    orb, config = resolution.orbit, resolution.config
    if not orb.converged and not args.continuation:
        log(
            f"shooting from --ic did not converge at omega = {o.omega:g}"
            + (
                "; --settle N integrates N periods first (for an attracting orbit)"
                if o.settle == 0
                else ""
            )
        )
    return orb, config, resolution


def _orbit_payload(o: _Options, orb, config, resolution) -> dict:
    """The JSON of the orbit (before any continuation)."""
    from ..orbits._floquet import orbit_amplitudes

    amp = orbit_amplitudes(
        o.params,
        orb.state[None],
        period=o.k,
        phase=o.phase,
        steps_per_period=min(config.steps_per_period, 800),
        system=o.system,
    )
    return {
        "case": o.case,
        "omega": o.omega,
        "period": o.k,
        "orbit": orb.state,
        "multipliers": _multipliers_json(orb.multipliers),
        # an orbit that did not converge is not an orbit: it has no stability
        "stable": bool(orb.stable) if orb.converged else None,
        "converged": bool(orb.converged),
        "spectral_radius": float(orb.spectral_radius),
        "residual": float(orb.residual),
        "iterations": int(orb.iterations),
        "amplitude": amp["harmonic"][0],
        "phase": o.phase,
        "steps_per_period": config.steps_per_period,
        "method": config.method,
        **resolution.to_json(),
    }


def _nothing_to_continue(args, o: _Options, orb, payload) -> int:
    """A continuation cannot start from an orbit that is not one: an error, not a result."""
    reason = (
        f"the orbit did not converge at omega = {o.omega:g} (residual "
        f"{float(orb.residual):.3g}): nothing to continue; give a better --ic or "
        f"--settle N"
    )
    log(f"error: {reason}")
    if args.json:
        emit_json({**payload, "branches": [], "special_points": [], "error": reason, "files": []})
    return 1


def _continue(args, o: _Options, config, resolution, payload) -> list:
    """`--continue`: the branches from the orbit (resumable), their special points and
    gradients into `payload`."""
    from ..io._checkpoint import run_chunks
    from ..orbits._compare import branch_arrays, branches_from_arrays
    from ..orbits._continuation import continue_periodic_orbits

    cont, work_config = o.cont, resolution.chosen
    direction = {"up": 1, "down": -1, "both": 0}[args.direction]
    key = {
        "params": o.pdict,
        "orbit": resolution.orbit.state,
        "range": [o.lo, o.hi],
        "param": o.param,
        "direction": direction,
        "phase": o.phase,
        "config": repr(work_config),
        "settings": repr(cont),
    }
    store = open_checkpoint(args, o.out, "floquet-continue", key)

    def trace(i, _):
        with progress(cont.max_points * (1 + cont.max_depth), "continuation") as bar:
            found = continue_periodic_orbits(
                o.params,
                resolution.chosen_orbit,
                bounds=(o.lo, o.hi),
                param=o.param,
                phase=o.phase,
                direction=direction,
                config=work_config,
                settings=cont,
                progress=bar,
                system=o.system,
            )
        return branch_arrays(found, [np.zeros((len(b.value), 2)) for b in found]), None

    branches = branches_from_arrays(run_chunks(trace, 1, checkpoint=store)[0])[0]
    grads = None
    if o.grad_names is not None:
        from ..orbits._gradients import orbit_special_point_gradients

        grads = orbit_special_point_gradients(
            branches,
            o.params,
            o.grad_names,
            config=work_config,
            physical=o.physical,
            system=o.system,
            param=o.param,
        )
    payload["param"] = o.param
    payload["branches"], payload["special_points"] = branch_payload(
        branches, o.params, config, grads, system=o.system, param=o.param
    )
    store.finish()
    return branches


def _compare(args, o: _Options, work_config):
    """`--compare-cxa`: orbits shot from the CxA branches and continued, compared."""
    from ..orbits._compare import compare_with_cxa

    return compare_with_cxa(
        o.params,
        o.lo,
        o.hi,
        friction=args.cxa_friction,
        config=work_config,
        settings=o.cont,
        points=o.cxa_points,
        out=o.out,
        log=log,
        checkpoint=lambda command, key: open_checkpoint(args, o.out, command, key),
    )


def _write_files(args, o: _Options, stem, arrays, payload, orb, config, branches, comparison):
    """The data file and (unless `--no-plot`) the figure of what was computed."""
    meta = {
        "command": "floquet",
        "case": o.case,
        "params": o.pdict,
        "settings": {
            "ic": o.y0,
            "period": o.k,
            "phase": o.phase,
            "settle": o.settle,
            "steps_per_period": config.steps_per_period,
            "method": config.method,
            "omega_range": [o.lo, o.hi],
            "param": o.param,
        },
        "result": payload,
    }
    files = [str(write_data(o.out / f"{stem}.npz", arrays, meta))]
    if not wants_plot(args, o.system):
        return files
    from .. import plots as plotting

    context = figure_context(o.case, o.params, o.system)
    own = o.foreign is None
    if comparison is not None:
        fig = plotting.plot_floquet_comparison(comparison, context=context)
    elif branches:
        amps = [
            np.stack([b[key] for key in ("a1", "a2") if b[key] is not None], axis=1)
            for b in payload["branches"]
        ]
        if own and o.param == "omega":
            title = f"{context}: periodic orbits continued from omega = {o.omega:g} (period {o.k})"
            fig = plotting.plot_orbit_branches(branches, amps, title=title)
        else:
            fig = plotting.plot_system_branches(branches, amps, o.system, o.param)
    else:
        from ..orbits._floquet import orbit_trajectory

        ts, ys = orbit_trajectory(
            o.params,
            orb.state,
            period=o.k,
            phase=o.phase,
            steps_per_period=min(config.steps_per_period, 800),
            system=o.system,
        )
        if own:
            fig = plotting.plot_floquet_orbit(orb, ts, ys, context=context)
        else:
            fig = plotting.plot_system_floquet_orbit(orb, ts, ys, o.system)
    return files + save_figure(fig, o.out, stem)


def _say_summary(o: _Options, orb, config, resolution, payload, comparison) -> None:
    """The human-readable result (without `--json`)."""
    state = ", ".join(f"{x:.6g}" for x in orb.state)
    system = o.system
    where = f"case {o.case}, omega" if o.foreign is None else f"{system.title}, {system.frequency}"
    if orb.converged:
        word = "stable" if orb.stable else "unstable"
        err = resolution.error
        if err == err and abs(float(orb.spectral_radius) - 1.0) <= err:
            word += f" (|max| is within its error estimate {err:.1g} of 1)"
        say(
            f"{where} = {o.omega:g}, period {o.k}: converged in "
            f"{int(orb.iterations)} Newton steps, orbit ({state}), {word}"
        )
        say(
            "multipliers: "
            + ", ".join(f"{m:.5g}" for m in orb.multipliers)
            + f" (|max| = {float(orb.spectral_radius):.6f}; "
            + (
                f"moduli to {resolution.error:.1g} at "
                + (
                    f"{config.steps_per_period} steps per period"
                    if config.method in ("rk4", "rk8")
                    else f"ode_rtol {config.ode_rtol:g}"
                )
                if resolution.error == resolution.error
                else "error not estimated"
            )
            + ("" if resolution.resolved or resolution.tol == 0 else ", above the tolerance")
            + ")"
        )
    else:
        say(
            f"{where} = {o.omega:g}, period {o.k}: not converged after "
            f"{int(orb.iterations)} Newton steps (residual {float(orb.residual):.3g}, last "
            f"iterate ({state})): stability undetermined"
        )
    for sp in payload.get("special_points", []):
        say(f"{sp['type']} at {o.param} = {sp['value']:.6f} (period {sp['period']})")
        if "gradients" in sp:
            say("  " + gradient_text(sp))
    if comparison is not None:
        for line in comparison.summary_lines():
            say(line)
    log("wrote " + ", ".join(payload["files"]))


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    setup_jax()
    o = _options(args)
    orb, config, resolution = _orbit(args, o)
    payload = _orbit_payload(o, orb, config, resolution)
    if args.continuation and not orb.converged:
        return _nothing_to_continue(args, o, orb, payload)
    # a continuation writes its branches under their own name, not the single orbit's
    kind = "floquet_branch" if args.continuation else "floquet"
    stem = f"{kind}_{o.case}_w{o.omega:g}" + ("_nofr" if args.no_friction else "")
    arrays = {"orbit": orb.state, "monodromy": orb.monodromy, "multipliers": orb.multipliers}
    branches = _continue(args, o, config, resolution, payload) if args.continuation else []
    comparison = None
    if args.compare_cxa:
        comparison = _compare(args, o, resolution.chosen)
        arrays.update(comparison_arrays(comparison))
        payload["comparison"] = comparison.to_json()
        stem = f"floquet_vs_cxa_{o.case}" + ("_nofr" if args.no_friction else "")
    files = _write_files(args, o, stem, arrays, payload, orb, config, branches, comparison)
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        _say_summary(o, orb, config, resolution, payload, comparison)


if __name__ == "__main__":
    sys.exit(main())

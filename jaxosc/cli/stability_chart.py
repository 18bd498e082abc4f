"""`python -m jaxosc.stability_chart`: the stability chart in two parameters (default omega, q).

Tongue edges of the rest state (Floquet multipliers of the linearisation through -1 or +1),
folds, branch points and Hopf points of the CxA slow flow, and (where jaxosc.orbits provides
them) folds, branch points, torus and period-doubling curves of periodic orbits of the full
equations, each continued over the window; codimension-two points on them; drawn over an LLE
map with --lle-map N. See docs/stability-chart.md.
"""

import dataclasses
import sys
import time

import numpy as np

from .._errors import InputError
from ..model._cases import CASE_STATE
from ._common import (
    add_devices_flag,
    check_budget,
    check_positive_int,
    cli_main,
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
    write_data,
)

DEFAULT_RANGES = {"A": (0.6, 1.8, 0.0, 0.5), "B": (0.9, 1.3, 0.0, 0.5)}
DEFAULT_PLANE = ("omega", "q")
# LLE map: the lyapunov command's initial states and resolution (docs/stability-chart.md)
MAP_IC = CASE_STATE  # the LLE map starts where the lyapunov command does
MAP_STEPS = 800


def parse_plane(text, names) -> tuple:
    """`"omega,q"` → `("omega", "q")`, both names in `names` and different."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or any(not p for p in parts):
        raise InputError(f"--plane needs two parameter names NAME,NAME, got {text!r}")
    for p in parts:
        if p not in names:
            raise InputError(f"--plane: unknown parameter {p!r}; known: {', '.join(names)}")
    if parts[0] == parts[1]:
        raise InputError(f"--plane names {parts[0]!r} twice")
    return tuple(parts)


def parse_range(text) -> tuple:
    """`"W0,W1,Q0,Q1"` → four finite floats with W0 < W1 and Q0 < Q1."""
    parts = str(text).split(",")
    if len(parts) != 4:
        raise InputError(f"--range expects X0,X1,Y0,Y1 (four numbers), got {text!r}")
    x0, x1, y0, y1 = (parse_float(p, "--range value") for p in parts)
    if not (x0 < x1 and y0 < y1):
        raise InputError(f"--range needs X0 < X1 and Y0 < Y1, got {text!r}")
    return x0, x1, y0, y1


def _orbit_curves(params, plane, box, *, system, progress=None, log=None, **options):
    """The full-equation curves from `jaxosc.orbits.orbit_curves` (`options`: its keywords,
    e.g. `max_points`) as `(curves, codim2, notes)`; `((), (), ())` with one logged line where
    they fail (the other curves of the chart are kept)."""
    from ..orbits import orbit_curves

    notes = []
    try:
        curves, codim2 = orbit_curves(
            params, plane, box, system=system, progress=progress, notes=notes, **options
        )
    except Exception as err:  # noqa: BLE001 - the other curves must be written
        if log is not None:
            log(f"warning: full-equation curves failed ({type(err).__name__}: {err}); left out")
        return (), (), ()
    return curves, codim2, tuple(notes)


def chart_title(args, case) -> str:
    """The figure's title: the case (or the system) and the friction."""
    if getattr(args, "system", None) is not None:
        return str(case)
    if args.no_friction or args.friction_law == "none":
        return f"case {case} without friction"
    return f"case {case} with friction ({args.friction_law} law)"


def build_parser():
    parser = make_parser("stability_chart", __doc__, fixed_step=True)
    parser.set_defaults(steps_per_period=MAP_STEPS)
    for action in parser._actions:
        if action.dest == "steps_per_period":
            action.help = f"fixed steps per excitation period of the LLE map (default {MAP_STEPS})"
        if action.dest == "ic":
            action.help = "initial state of the LLE map (default: the lyapunov command's)"
    parser.add_argument(
        "--plane", default="omega,q", metavar="X,Y", help="the two parameters (default omega,q)"
    )
    parser.add_argument(
        "--range",
        default=None,
        metavar="X0,X1,Y0,Y1",
        help="the window (default case A 0.6,1.8,0,0.5; case B 0.9,1.3,0,0.5)",
    )
    parser.add_argument(
        "--lle-map",
        type=int,
        default=None,
        metavar="N",
        help="draw over an N x N LLE map (default none)",
    )
    parser.add_argument("--transient", type=int, default=100, help="LLE map: transient (100)")
    parser.add_argument("--periods", type=int, default=300, help="LLE map: averaged periods (300)")
    parser.add_argument("--chunk", type=int, default=2000, help="LLE map points per batch (2000)")
    parser.add_argument(
        "--no-orbits",
        action="store_true",
        help="skip the full-equation curves (periodic orbits by shooting)",
    )
    parser.add_argument(
        "--max-points",
        type=int,
        default=None,
        metavar="N",
        help="points per side of each full-equation curve (default 150); a side that runs out "
        "inside the window is listed under ends with reason max_points",
    )
    parser.add_argument("--no-cxa", action="store_true", help="skip the CxA curves")
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished pieces for resuming"
    )
    add_devices_flag(parser)
    return parser


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    args.devices = setup_devices(args)
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    system = system_from_args(args)
    oscillator = system == OSCILLATOR
    case = _check_case(args.case) if oscillator else type(system).__name__
    plane = parse_plane(args.plane, system.param_names)
    if args.range is not None:
        box = parse_range(args.range)
    elif oscillator and plane == DEFAULT_PLANE:
        box = DEFAULT_RANGES[case]
    else:
        raise InputError(f"--plane {','.join(plane)}: give the window with --range X0,X1,Y0,Y1")
    params = params_from_args(args)
    for x in box[:2]:
        for y in box[2:]:
            system.check(system.apply_overrides(params, {plane[0]: x, plane[1]: y}))
    n_map = None if args.lle_map is None else check_positive_int(args.lle_map, "--lle-map", 2)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=2)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    chunk = check_positive_int(args.chunk, "--chunk")
    curve_options = {}
    if args.max_points is not None:
        curve_options["max_points"] = check_positive_int(args.max_points, "--max-points", 2)
    y0 = parse_ic(args.ic, default=MAP_IC.get(case), system=system)
    if not args.no_orbits and not oscillator:
        # the orbit curves' continuations start from --ic or the System's initial_state
        from ..orbits._curves import default_guesses

        if args.ic is None and system.initial_state is None:
            raise InputError(
                f"{system.title} has no initial_state: give --ic (the starting state of the "
                "orbit curves' continuations) or --no-orbits"
            )
        curve_options["guesses"] = default_guesses(system, None if args.ic is None else y0)
    if n_map is not None:
        check_budget(args, steps=n_map * n_map * (transient + periods) * spp * 2)
    out = output_dir(args)
    pdict = system.params_dict(params)
    settings = {
        "plane": plane,
        "range": box,
        "params": pdict,
        "orbits": not args.no_orbits,
        "orbit_curve_options": curve_options,
        "cxa": not args.no_cxa,
        "lle_map": n_map,
        "map": {"ic": y0, "transient": transient, "periods": periods, "spp": spp},
        "method": args.method,
    }
    ckpt = open_checkpoint(args, out, "stability-chart", settings)
    start = time.perf_counter()
    notes = []
    orbit_piece = None
    if args.no_orbits:
        notes.append("full-equation curves skipped (--no-orbits)")
    else:
        if oscillator and not args.no_friction and args.friction_law != "none":
            notes.append(
                "with friction the full-equation curves are traced on 400 RK4 steps per "
                "period, which do not resolve the friction layer: they carry small steps "
                "(about 1e-3 in omega) where the fixed-step map jumps (docs/stability-chart.md)"
            )

        def orbit_piece():
            with progress(0, "orbit curves") as bar:
                return _orbit_curves(
                    params, plane, box, system=system, progress=bar, log=log, **curve_options
                )

    from ..chart import stability_chart

    with progress(1 + (not args.no_cxa) + (orbit_piece is not None), "chart pieces") as bar:
        chart = stability_chart(
            params,
            plane,
            box,
            system=system,
            cxa=oscillator and not args.no_cxa,
            orbit_curves=orbit_piece,
            checkpoint=ckpt,
            progress=bar,
            notes=notes,
        )
    curve_s = time.perf_counter() - start
    if n_map is not None:
        from ..analyses._lyapunov import lyapunov_map

        axes = {plane[1]: np.linspace(*box[2:], n_map), plane[0]: np.linspace(*box[:2], n_map)}
        with progress(n_map * n_map, "LLE map") as bar:
            lle = lyapunov_map(
                params,
                y0,
                axes,
                transient=transient,
                periods=periods,
                steps_per_period=spp,
                method=args.method,
                chunk=chunk,
                checkpoint=ckpt,
                progress=bar,
                devices=args.devices,
                system=system,
            )
        chart = dataclasses.replace(chart, lle=lle)
    elapsed = time.perf_counter() - start
    payload = {
        "case": case,
        **chart.to_json(),
        "elapsed_s": elapsed,
        "curves_elapsed_s": curve_s,
        "resumed_chunks": ckpt.resumed,
    }
    from ..chart import curves_to_arrays, ends_to_arrays

    arrays = {**curves_to_arrays(chart.curves, chart.codim2), **ends_to_arrays(chart.ends)}
    if chart.lle is not None:
        arrays.update(
            {
                "lle": chart.lle.lle,
                "lle_status": chart.lle.status,
                "lle_" + plane[0]: chart.lle.axes[1],
                "lle_" + plane[1]: chart.lle.axes[0],
            }
        )
    stem = f"stability_chart_{case}_{plane[0]}_{plane[1]}" + name_suffix(args)
    meta = {
        "command": "stability_chart",
        "case": case,
        "params": pdict,
        "settings": settings,
        "result": {k: v for k, v in payload.items() if k != "curves"},
    }
    files = [str(write_data(out / f"{stem}.npz", arrays, meta))]
    if not args.no_plot:  # a plane of parameters: drawn for any system
        from ..plots import plot_stability_chart

        files += save_figure(plot_stability_chart(chart, title=chart_title(args, case)), out, stem)
    ckpt.finish()
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        kinds = {}
        for c in chart.curves:
            kinds[f"{c.kind} ({c.source})"] = kinds.get(f"{c.kind} ({c.source})", 0) + 1
        listing = ", ".join(f"{n} {k}" for k, n in kinds.items()) or "no curves"
        edge = sum(e.reason == "range" for e in chart.ends)
        capped = chart.capped()
        say(
            f"{chart_title(args, case)}: stability chart {plane[0]} x {plane[1]} in "
            f"{elapsed:.1f} s: {listing}; {len(chart.codim2)} codimension-two points, "
            f"{len(chart.ends)} curve ends ({edge} at the window edge, {len(capped)} at "
            f"max_points, {len(chart.ends) - edge - len(capped)} other), "
            f"{len(chart.notes)} notes"
        )
        for e in capped:
            x, y = (float(v) for v in e.point)
            say(f"  {e.detail} at {plane[0]} = {x:.6g}, {plane[1]} = {y:.6g}")
        for note in chart.notes:
            say("note: " + note)
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

"""`python -m jaxosc.basins`: basins of attraction on a plane of initial states.

A grid of initial states on two state components (--plane u1,u2 by default; the other two from
--ic, default zero), each integrated for --transient + --periods excitation periods in one
sharded batch (rows in checkpointed chunks), labelled by the attractor it reaches: rest, each
distinct periodic orbit (told apart by its stroboscopic points), quasi-periodic, chaotic.
Default: case B at omega = 1.09, where rest and four period-1 attractors coexist.
"""

import sys
import time

import numpy as np

from .._errors import InputError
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
    wants_plot,
    write_data,
)

DEFAULT_OMEGA = {"A": 1.15, "B": 1.09}


def parse_grid(text) -> tuple[int, int]:
    parts = str(text).split(",")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise InputError(f"--grid expects N or NX,NY (integers), got {text!r}") from None
    if len(values) not in (1, 2) or min(values) < 2:
        raise InputError(f"--grid expects N or NX,NY with each >= 2, got {text!r}")
    return (values[0], values[-1])


def parse_range(text) -> tuple[tuple[float, float], tuple[float, float]]:
    parts = str(text).split(",")
    if len(parts) not in (2, 4):
        raise InputError(f"--range expects LO,HI or LO1,HI1,LO2,HI2, got {text!r}")
    vals = [parse_float(p, "--range value") for p in parts]
    pairs = [(vals[0], vals[1]), (vals[-2], vals[-1])]
    for lo, hi in pairs:
        if not hi > lo:
            raise InputError(f"--range needs LO < HI, got {text!r}")
    return tuple(pairs)


def parse_plane(text, system=None) -> tuple[str, str]:
    from ..analyses._basins import STATE_NAMES

    if system is not None and system.names != STATE_NAMES:
        STATE_NAMES = system.names  # noqa: N806
        text = ",".join(STATE_NAMES[:2]) if text is None else text
    names = tuple(p.strip() for p in str("u1,u2" if text is None else text).split(","))
    if len(names) != 2 or names[0] == names[1] or not set(names) <= set(STATE_NAMES):
        raise InputError(
            f"--plane expects two different names of {', '.join(STATE_NAMES)}, got {text!r}"
        )
    return names


def build_parser():
    parser = make_parser("basins", __doc__, fixed_step=True)
    parser.add_argument("--omega", default=None, help="forcing frequency (default: per case)")
    parser.add_argument("--grid", default="200", help="N or NX,NY grid points (200)")
    parser.add_argument(
        "--plane", default=None, help="two state components (u1,u2; --system: its first two)"
    )
    parser.add_argument(
        "--range", default="-1.5,1.5", help="LO,HI for both axes or LO1,HI1,LO2,HI2 (-1.5,1.5)"
    )
    parser.add_argument("--transient", type=int, default=250, help="discarded periods (250)")
    parser.add_argument("--periods", type=int, default=50, help="examined periods (50)")
    parser.add_argument(
        "--lle-periods",
        type=int,
        default=300,
        help="further periods with lambda_1 for non-periodic states (300)",
    )
    parser.add_argument(
        "--cluster-tol",
        type=float,
        default=1e-3,
        help="distance within which two cycles are one attractor (1e-3)",
    )
    parser.add_argument("--chunk-rows", type=int, default=20, help="grid rows per batch (20)")
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished rows for resuming"
    )
    add_classify_flags(parser)
    add_devices_flag(parser)
    return parser


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    devices = setup_devices(args)
    from ..analyses._basins import basins_of_attraction
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    case = _check_case(args.case)
    system = system_from_args(args)
    omega = (
        DEFAULT_OMEGA[case]
        if args.omega is None
        else parse_float(args.omega, "--omega", positive=True)
    )
    grid = parse_grid(args.grid)
    ranges = parse_range(args.range)
    plane = parse_plane(args.plane, system)
    base = parse_ic(args.ic, default=(0.0, 0.0, 0.0, 0.0), system=system)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=6)
    lle_periods = check_positive_int(args.lle_periods, "--lle-periods", minimum=0)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    rows = check_positive_int(args.chunk_rows, "--chunk-rows")
    cluster_tol = parse_float(args.cluster_tol, "--cluster-tol", positive=True)
    if args.method not in ("rk4", "rk8"):
        raise InputError(f"--method {args.method}: basins use the fixed-step rk4 or rk8")
    params = params_from_args(args, omega=omega)
    pdict = system.params_dict(params)
    if system != OSCILLATOR:
        case, omega = type(system).__name__, float(system.frequency_of(params))
    options = classify_options_from_args(args)
    settings = {
        "grid": grid,
        "range": ranges,
        "plane": plane,
        "base": base,
        "transient": transient,
        "periods": periods,
        "lle_periods": lle_periods,
        "steps_per_period": spp,
        "method": args.method,
        "cluster_tol": cluster_tol,
        "chunk_rows": rows,
        "classify": options,
        "params": pdict,
    }
    n = grid[0] * grid[1]
    check_budget(
        args,
        steps=n * ((transient + periods) * spp + 2 * lle_periods * spp),
        memory=min(n, rows * grid[0]) * (periods + lle_periods) * 4 * 8.0 * 3,
    )
    out = output_dir(args)
    ckpt = open_checkpoint(args, out, "basins", settings)
    start = time.perf_counter()
    with progress(grid[0] * grid[1], "basins") as bar:
        result = basins_of_attraction(
            params,
            plane=plane,
            ranges=ranges,
            grid=grid,
            base_state=base,
            transient=transient,
            periods=periods,
            lle_periods=lle_periods,
            steps_per_period=spp,
            method=args.method,
            cluster_tol=cluster_tol,
            chunk=rows * grid[0],
            checkpoint=ckpt,
            devices=devices,
            progress=bar,
            system=system,
            **options,
        )
    elapsed = time.perf_counter() - start
    attractors = [
        {
            "label": a.label,
            "motion": a.motion,
            "period": a.period,
            "amplitude": a.amplitude,
            "fraction": a.fraction,
            "count": a.count,
            "strobe": a.cycle,
            "mirror": a.mirror,
            "lle": a.lle,
        }
        for a in result.attractors
    ]
    payload = {
        "case": case,
        "omega": omega,
        "attractors": attractors,
        "grid": list(grid),
        "plane": ",".join(plane),
        "range": ranges,
        "elapsed_s": elapsed,
        "resumed_chunks": ckpt.resumed,
    }
    stem = f"basins_{case}_w{omega:g}" + name_suffix(args)
    files = [
        str(
            write_data(
                out / f"{stem}.npz",
                {"labels": result.labels, plane[0]: result.axes[0], plane[1]: result.axes[1]},
                {
                    "command": "basins",
                    "case": case,
                    "params": pdict,
                    "settings": settings,
                    "result": payload,
                },
            )
        )
    ]
    if wants_plot(args, system):
        from ..plots import plot_basins, plot_system_basins

        if _is_oscillator(system):
            fig = plot_basins(result, title=f"case {case}, $\\omega$ = {omega:g}")
        else:
            fig = plot_system_basins(result, system)
        files += save_figure(fig, out, stem)
    ckpt.finish()
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        say(
            f"{context(system, case, omega)}: {len(attractors)} attractors on a "
            f"{grid[0]}x{grid[1]} {','.join(plane)} grid in {elapsed:.1f} s"
        )
        for a in result.attractors:
            k = f" period {a.period}" if a.period else ""
            say(
                f"  {a.label}: {a.motion}{k}, amplitude {np.round(a.amplitude, 4).tolist()}, "
                f"fraction {a.fraction:.4f}"
            )
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

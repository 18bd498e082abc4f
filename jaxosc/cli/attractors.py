"""`python -m jaxosc.attractors`: attractors over a parameter, their basin fractions and integrity.

At each value of --param (or each point of a coarse grid of two parameters, --param omega,q) a
grid of initial states on --plane (the other components from --ic, default zero) is integrated
and labelled by the attractor it reaches, as the basins command does, all values in shared
batches, checkpointed per value; seeds from the attractors at the neighbouring values find those
whose basins the grid misses. The attractors are matched across the values (stroboscopic
cycles, amplitudes), mirror twins marked; per attractor and value the basin fraction with its
sampling error, the integrity factor and the global integrity measure. Default: case B,
omega from 1.0 to 1.2 in 41 values, a 100 x 100 grid.
"""

import sys
import time

import numpy as np

from .._errors import InputError
from ._common import (
    add_classify_flags,
    add_devices_flag,
    check_budget,
    check_positive_int,
    classify_options_from_args,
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
    wants_plot,
    write_data,
)
from .basins import parse_grid, parse_plane

DEFAULT_RANGE = {"A": (0.9, 1.7), "B": (1.0, 1.2)}


def parse_param(text, system) -> tuple[str, ...]:
    names = tuple(p.strip() for p in str(text).split(","))
    known = system.param_names
    if len(names) not in (1, 2) or len(set(names)) != len(names) or not all(names):
        raise InputError(f"--param expects NAME or NAME1,NAME2 (two different), got {text!r}")
    for name in names:
        if name not in known:
            raise InputError(f"--param: unknown parameter {name!r}; known: " + ", ".join(known))
    return names


def parse_param_range(text, names) -> list[tuple[float, float]]:
    parts = str(text).split(",")
    if len(parts) != 2 * len(names):
        want = "LO,HI" if len(names) == 1 else "LO1,HI1,LO2,HI2"
        raise InputError(f"--range expects {want} for --param {','.join(names)}, got {text!r}")
    vals = [parse_float(p, "--range value") for p in parts]
    pairs = [(vals[2 * i], vals[2 * i + 1]) for i in range(len(names))]
    for lo, hi in pairs:
        if not hi > lo:
            raise InputError(f"--range needs LO < HI, got {text!r}")
    return pairs


def parse_steps(text, count: int) -> tuple[int, ...]:
    parts = str(text).split(",")
    try:
        steps = [int(p) for p in parts]
    except ValueError:
        raise InputError(f"--steps expects N or N1,N2 (integers), got {text!r}") from None
    if len(steps) == 1:
        steps = steps * count
    if len(steps) != count or min(steps) < 1:
        raise InputError(f"--steps expects {count} integer(s) >= 1, got {text!r}")
    return tuple(steps)


def parse_region(text, flag: str):
    parts = str(text).split(",")
    if len(parts) not in (2, 4):
        raise InputError(f"{flag} expects LO,HI or LO1,HI1,LO2,HI2, got {text!r}")
    vals = [parse_float(p, f"{flag} value") for p in parts]
    pairs = ((vals[0], vals[1]), (vals[-2], vals[-1]))
    for lo, hi in pairs:
        if not hi > lo:
            raise InputError(f"{flag} needs LO < HI, got {text!r}")
    return pairs


def build_parser():
    parser = make_parser("attractors", __doc__, fixed_step=True)
    parser.add_argument("--param", default="omega", help="NAME or NAME1,NAME2 (omega)")
    parser.add_argument(
        "--range",
        default=None,
        help="LO,HI of the parameter, or LO1,HI1,LO2,HI2 of two (default for omega: case A "
        "0.9,1.7, case B 1.0,1.2)",
    )
    parser.add_argument(
        "--steps", default=None, help="values per parameter: N or N1,N2 (41; two: 11)"
    )
    parser.add_argument("--grid", default="100", help="N or NX,NY initial states (100)")
    parser.add_argument(
        "--plane", default=None, help="two state components (u1,u2; --system: its first two)"
    )
    parser.add_argument(
        "--region", default="-1.5,1.5", help="LO,HI of both plane axes or LO1,HI1,LO2,HI2"
    )
    parser.add_argument(
        "--reference",
        default=None,
        help="LO,HI or LO1,HI1,LO2,HI2: region of the global integrity measure (--region)",
    )
    parser.add_argument("--transient", type=int, default=200, help="discarded periods (200)")
    parser.add_argument("--periods", type=int, default=40, help="examined periods (40)")
    parser.add_argument(
        "--lle-periods",
        type=int,
        default=150,
        help="further periods with lambda_1 for non-periodic states (150)",
    )
    parser.add_argument(
        "--cluster-tol",
        type=float,
        default=1e-3,
        help="distance within which two cycles at one value are one attractor (1e-3)",
    )
    parser.add_argument(
        "--match-tol",
        type=float,
        default=0.25,
        help="largest relative distance of one attractor at neighbouring values (0.25)",
    )
    parser.add_argument(
        "--seed-rounds", type=int, default=2, help="rounds of seeds from neighbours (2)"
    )
    parser.add_argument("--batch", type=int, default=65536, help="initial states per batch (65536)")
    parser.add_argument(
        "--map-attractor",
        type=int,
        default=None,
        metavar="ID",
        help="two parameters: the attractor whose fraction is drawn (default: the largest "
        "non-rest one)",
    )
    parser.add_argument(
        "--no-symmetry",
        action="store_true",
        help="integrate the whole grid (default for the oscillator on a symmetric grid: half "
        "of it, the other half as its mirror image)",
    )
    parser.add_argument(
        "--no-settle",
        action="store_true",
        help="integrate every trajectory the whole transient (default: in blocks of --periods, "
        "trajectories settled on a stable cycle or the rest state leave the batch)",
    )
    parser.add_argument(
        "--no-special-points",
        action="store_true",
        help="do not look for the special points nearest to births and deaths (born_near, "
        "dies_near: null)",
    )
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished values for resuming"
    )
    add_classify_flags(parser)
    add_devices_flag(parser)
    return parser


def _nested(x, shape):
    return np.asarray(x).reshape(shape + np.shape(x)[1:])


@cli_main
def main(argv):
    args = build_parser().parse_args(argv)
    devices = setup_devices(args)
    from ..integrity._attractors import continue_attractors
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case

    case = _check_case(args.case)
    system = system_from_args(args)
    oscillator = system == OSCILLATOR
    names = parse_param(args.param, system)
    if args.range is None:
        if not (oscillator and names == ("omega",)):
            raise InputError(f"--range is needed for --param {','.join(names)}")
        ranges = [DEFAULT_RANGE[case]]
    else:
        ranges = parse_param_range(args.range, names)
    steps = parse_steps(args.steps or ("41" if len(names) == 1 else "11"), len(names))
    grid = parse_grid(args.grid)
    region = parse_region(args.region, "--region")
    reference = None if args.reference is None else parse_region(args.reference, "--reference")
    plane = parse_plane(args.plane, system)
    base = parse_ic(args.ic, default=np.zeros(4), system=system)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=6)
    lle_periods = check_positive_int(args.lle_periods, "--lle-periods", minimum=0)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    seed_rounds = check_positive_int(args.seed_rounds, "--seed-rounds", minimum=0)
    batch = check_positive_int(args.batch, "--batch")
    cluster_tol = parse_float(args.cluster_tol, "--cluster-tol", positive=True)
    match_tol = parse_float(args.match_tol, "--match-tol", positive=True)
    options = classify_options_from_args(args)
    axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(ranges, steps, strict=True)]
    set_names = {item.partition("=")[0].strip() for item in args.set}
    clash = sorted(set(names) & set_names)
    if clash:
        raise InputError(f"--set {clash[0]} conflicts with --param {','.join(names)}")
    params = params_from_args(args, omega=float(axes[0][0]) if "omega" in names else None)
    if not oscillator:
        case = type(system).__name__
    friction = (
        oscillator
        and args.friction_law != "none"
        and bool(float(params.sigma1) or float(params.sigma2))
    )
    n_grid = grid[0] * grid[1]
    n_points = int(np.prod(steps))
    # half the grid where the library integrates half of it (the oscillator's mirror symmetry)
    off_plane = [i for i, name in enumerate(system.names) if name not in plane]
    mirrored = (
        oscillator
        and not args.no_symmetry
        and not np.any(base[off_plane])
        and all(lo == -hi for lo, hi in region)
    )
    integrated = n_points * (-(-n_grid // 2) if mirrored else n_grid)
    check_budget(
        args,
        steps=integrated * ((transient + periods) * spp + 2 * lle_periods * spp),
        memory=min(batch, n_points * n_grid) * (periods + lle_periods) * 4 * 8.0 * 3,
        hint="use fewer values, a smaller grid or --batch, fewer periods or steps",
    )
    settings = {
        "param": names,
        "values": axes,
        "grid": grid,
        "region": region,
        "reference": reference,
        "plane": plane,
        "base": base,
        "transient": transient,
        "periods": periods,
        "lle_periods": lle_periods,
        "steps_per_period": spp,
        "method": args.method,
        "cluster_tol": cluster_tol,
        "batch": batch,
        "settle": not args.no_settle,
        "classify": options,
        "params": system.params_dict(params),
    }
    out = output_dir(args)
    ckpt = open_checkpoint(args, out, "attractors", settings)
    start = time.perf_counter()
    with progress(n_points, "attractors") as bar:
        result = continue_attractors(
            params,
            names if len(names) == 2 else names[0],
            axes if len(names) == 2 else axes[0],
            plane=plane,
            region=region,
            grid=grid,
            base_state=base,
            reference=reference,
            transient=transient,
            periods=periods,
            lle_periods=lle_periods,
            steps_per_period=spp,
            method=args.method,
            cluster_tol=cluster_tol,
            match_tol=match_tol,
            seed_rounds=seed_rounds,
            symmetric=False if args.no_symmetry else None,
            batch=batch,
            settle=not args.no_settle,
            special_points=not args.no_special_points,
            checkpoint=ckpt,
            progress=bar,
            devices=devices,
            system=system,
            **options,
        )
    elapsed = time.perf_counter() - start
    shape = result.shape
    attractors = [
        {
            "id": a.id,
            "kind": a.kind,
            "period": a.period,
            "twin_of": a.twin_of,
            "fractions": _nested(a.fractions, shape),
            "errors": _nested(a.errors, shape),
            "integrity_factor": _nested(a.integrity_factor, shape),
            "local_integrity": _nested(a.local_integrity, shape),
            "global_integrity": _nested(a.global_integrity, shape),
            "amplitude": _nested(a.amplitude, shape),
            "born": a.born,
            "dies": a.dies,
            "born_near": _near(a.born_near),
            "dies_near": _near(a.dies_near),
        }
        for a in result.attractors
    ]
    payload = {
        "case": case,
        "friction": friction,
        "param": names[0] if len(names) == 1 else list(names),
        "values": axes[0] if len(names) == 1 else list(axes),
        "attractors": attractors,
        "unclassified": _nested(result.unclassified, shape),
        "grid": list(grid),
        "plane": ",".join(plane),
        "region": result.region,
        "reference": result.reference,
        "integrity_resolution": list(result.resolution),
        "elapsed_s": elapsed,
        "resumed_chunks": ckpt.resumed,
    }
    map_id = None
    if len(names) == 2:
        map_id = _map_attractor(args.map_attractor, result)
        payload["map_attractor"] = map_id
    stem = "attractors_" + f"{case}_" + "_".join(names) + name_suffix(args)
    arrays = {
        "labels": result.labels.reshape(shape + result.labels.shape[1:]),
        "values": result.values,
        plane[0]: result.grid_axes[0],
        plane[1]: result.grid_axes[1],
        "unclassified": _nested(result.unclassified, shape),
    }
    for name, axis in zip(names, axes, strict=True):
        arrays[f"axis_{name}"] = axis
    for key in ("fractions", "errors", "integrity_factor", "local_integrity", "global_integrity"):
        rows = [_nested(getattr(a, key), shape) for a in result.attractors]
        arrays[key] = np.asarray(rows, dtype=float).reshape((len(rows),) + shape)
    meta = {
        "command": "attractors",
        "case": case,
        "params": system.params_dict(params),
        "settings": settings,
        "result": payload,
    }
    files = [str(write_data(out / f"{stem}.npz", arrays, meta))]
    if wants_plot(args, system):
        from ..plots import plot_attractors

        title = f"case {case}, " + ("with friction" if friction else "without friction")
        files += save_figure(plot_attractors(result, title=title, attractor=map_id), out, stem)
    ckpt.finish()
    payload["files"] = files
    if args.json:
        emit_json(payload)
    else:
        say(
            f"case {case}: {len(attractors)} attractors over {n_points} values of "
            f"{','.join(names)} on a {grid[0]}x{grid[1]} {','.join(plane)} grid "
            f"in {elapsed:.1f} s"
        )
        for a in result.attractors:
            k = f" period {a.period}" if a.period else ""
            twin = f", twin of {a.twin_of}" if a.twin_of is not None else ""
            span = ""
            if len(names) == 1:
                span = ", ".join(
                    f"{what} {value:g}" + _near_text(near)
                    for what, value, near in (
                        ("born", a.born, a.born_near),
                        ("dies", a.dies, a.dies_near),
                    )
                    if value is not None
                )
            say(
                f"  {a.id}: {a.kind}{k}{twin}, largest fraction "
                f"{np.nanmax(a.fractions):.4f}" + (f", {span}" if span else "")
            )
        log("wrote " + ", ".join(files))


def _near_text(point) -> str:
    if point is None:
        return ""
    return f" (nearest {point.kind.replace('_', ' ')} at {point.value:.5g}, {point.source})"


def _near(point):
    if point is None:
        return None
    return {
        "kind": point.kind,
        "value": point.value,
        "distance": point.distance,
        "source": point.source,
    }


def _map_attractor(choice, result) -> int | None:
    ids = [a.id for a in result.attractors]
    if choice is not None:
        if choice not in ids:
            raise InputError(f"--map-attractor {choice}: no such attractor (ids {ids})")
        return choice
    others = [a for a in result.attractors if a.kind != "rest"]
    if not others:
        return ids[0] if ids else None
    return max(others, key=lambda a: np.nansum(a.fractions)).id


if __name__ == "__main__":
    sys.exit(main())

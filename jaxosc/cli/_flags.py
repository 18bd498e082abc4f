"""The flag sets commands share: `make_parser` (the flags of every analysis command),
`--timings`, and the motion-classification thresholds."""

import argparse

from ._budget import DEFAULT_MAX_WORK
from ._parsing import _method_type, _Parser, check_positive_int, parse_float


def add_timings_flag(parser) -> None:
    """`--timings`: per compiled program, seconds of tracing, lowering and compiling (stderr,
    and `"timings"` in the JSON; `jaxosc._timings`)."""
    parser.add_argument(
        "--timings",
        action="store_true",
        help="report per compiled program the seconds spent tracing, lowering and compiling "
        '(on stderr and under "timings" in the JSON; or JAXOSC_TIMINGS=1)',
    )


def make_parser(
    name: str, description: str, *, time_domain: bool = True, fixed_step: bool = False
) -> argparse.ArgumentParser:
    """A parser with the flags every analysis command takes (see docs/cli.md).

    With `fixed_step`, `--method` accepts (and `--help` offers) only the fixed-step rk4 and rk8,
    for commands built on the fixed-step kernel; otherwise also the adaptive diffrax solvers.
    """
    from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD
    from ..engine._integrate import FIXED_METHODS, METHODS
    from ..model._params import PARAM_NAMES

    parser = _Parser(prog=f"python -m jaxosc.{name}", description=description)
    parser.add_argument(
        "--case",
        default="A",
        help="parameter set A (m1 = 4.55 kg) or B (m1 = m2 = 8.72 kg); default A",
    )
    parser.add_argument("--no-friction", action="store_true", help="sigma1 = sigma2 = 0")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a non-dimensional parameter (repeatable): " + " ".join(PARAM_NAMES),
    )
    parser.add_argument(
        "--spring",
        default="poly",
        choices=("poly", "rational"),
        help="magnetic spring: fitted quintic (paper) or the rational magnet model itself",
    )
    parser.add_argument(
        "--friction-law",
        default="smooth",
        choices=("smooth", "tanh", "none"),
        help="friction law f(alpha v): x/sqrt(x^2+1) (paper), tanh, none",
    )
    parser.add_argument("--out", default="figures", help="output directory (default figures/)")
    parser.add_argument("--no-plot", action="store_true", help="skip figures")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_timings_flag(parser)
    parser.add_argument(
        "--max-work",
        default=None,
        metavar="STEPS",
        help=f"refuse runs estimated above STEPS integration steps (default "
        f"{DEFAULT_MAX_WORK:.0e}; see docs/long-runs.md)",
    )
    if time_domain:
        parser.add_argument(
            "--system",
            default=None,
            metavar="FILE.py:NAME",
            help="integrate this System instead of the paper's oscillator "
            "(FILE.py:NAME or package.module:NAME); --set, --ic and the "
            "period counts then refer to it",
        )
        parser.add_argument(
            "--ic",
            default=None,
            metavar="u1,v1,u2,v2",
            help="initial state, comma-separated: u1,v1,u2,v2 for the paper's oscillator; "
            "with --system the system's own state components, in the order of its names",
        )
        parser.add_argument(
            "--steps-per-period",
            type=int,
            default=DEFAULT_STEPS_PER_PERIOD,
            help="fixed steps per excitation period T = 2 pi/omega (default %(default)s)",
        )
        methods = FIXED_METHODS if fixed_step else METHODS
        adaptive = [m for m in methods if m not in FIXED_METHODS]
        parser.add_argument(
            "--method",
            default="rk4",
            type=_method_type(methods),
            metavar="{" + ",".join(methods) + "}",
            help="rk4 (default), rk8 (fixed-step 8th order)"
            + (
                ", or adaptive " + " / ".join(adaptive)
                if adaptive
                else "; this command needs a fixed-step method"
            ),
        )
    return parser


def add_classify_flags(parser) -> None:
    """The thresholds of `classify_motion` as flags (shared with the basins command)."""
    from ..analyses._classify import DEFAULTS as D

    group = parser.add_argument_group("motion classification thresholds")
    group.add_argument(
        "--rest-tol",
        type=float,
        default=D["rest_tol"],
        help=f"rest if all |velocities| below this ({D['rest_tol']})",
    )
    group.add_argument(
        "--periodic-tol",
        type=float,
        default=D["periodic_tol"],
        help=f"relative repetition tolerance of the strobe ({D['periodic_tol']})",
    )
    group.add_argument(
        "--max-period",
        type=int,
        default=None,
        help="longest period searched (default: a third of the record tail)",
    )
    group.add_argument(
        "--chaos-tol",
        type=float,
        default=D["chaos_tol"],
        help=f"chaotic if lambda_1 > this, per unit tau ({D['chaos_tol']})",
    )
    group.add_argument(
        "--neutral-tol",
        type=float,
        default=D["neutral_tol"],
        help=f"periodic if lambda_1 < -this ({D['neutral_tol']})",
    )


def classify_options_from_args(args) -> dict:
    opts = {}
    for name in ("rest_tol", "periodic_tol", "chaos_tol", "neutral_tol"):
        opts[name] = parse_float(
            getattr(args, name), "--" + name.replace("_", "-"), nonnegative=True
        )
    if args.max_period is not None:
        opts["max_period"] = check_positive_int(args.max_period, "--max-period")
    return opts

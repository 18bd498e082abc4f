"""`python -m jaxosc.magnet`: least-squares odd-polynomial fit of the rational magnet model.

The magnet law (Eq. 3.2b) and its identified constants are the same in cases A and B, so
`--case` is accepted (and recorded) but changes nothing. The figure always shows both the
degree-3 and the degree-5 fit, so `--degree 3` and `--degree 5` draw the same figure; a model
other than the default (`--F-MO`, `--d`, `--delta`) gets its own file name.
"""

import math
import sys

import numpy as np

from .._errors import InputError
from ._common import (
    _Parser,
    add_timings_flag,
    check_budget,
    cli_main,
    emit_json,
    output_dir,
    parse_float,
    save_figure,
    say,
)


def _stem(args, model) -> str:
    """`magnet_fit` for the default model, else a name that carries the model's constants."""
    changed = [
        f"{key}{value:g}"
        for key, text, value in (
            ("F", args.F_MO, model["F_MO"]),
            ("d", args.d, model["d"]),
            ("delta", args.delta, model["delta"]),
        )
        if text != DEFAULTS[key]
    ]
    return "_".join(["magnet_fit", *changed])


DEFAULTS = {"F": "400.96", "d": "46.628", "delta": "0.02"}


@cli_main
def main(argv):
    parser = _Parser(prog="python -m jaxosc.magnet", description=__doc__)
    parser.add_argument("--degree", type=int, default=5, choices=(3, 5), help="3 or 5 (default 5)")
    add_timings_flag(parser)
    parser.add_argument(
        "--case", default="A", help="A or B: the magnet law is the same in both (default A)"
    )
    parser.add_argument(
        "--F-MO",
        dest="F_MO",
        default=DEFAULTS["F"],
        help="F_MO in N (default 400.96, the identified value in the paper's text)",
    )
    parser.add_argument("--d", default=DEFAULTS["d"], help="d in 1/m (default 46.628)")
    parser.add_argument(
        "--delta", default=DEFAULTS["delta"], help="magnet gap delta in m (default 0.02)"
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=81,
        help="equally spaced fitting samples on [-delta, delta] (default 81)",
    )
    parser.add_argument("--out", default="figures", help="output directory (default figures/)")
    parser.add_argument("--no-plot", action="store_true", help="skip the figure")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    from ..model._magnet import fit_magnet, magnet_force
    from ..model._params import _check_case

    case = _check_case(args.case)

    model = dict(
        F_MO=parse_float(args.F_MO, "--F-MO", positive=True),
        d=parse_float(args.d, "--d", positive=True),
        delta=parse_float(args.delta, "--delta", positive=True),
    )
    # about 16 float64 arrays of --samples values (the samples, the basis, the residuals)
    check_budget(args, memory=16 * 8 * float(args.samples), hint="use fewer --samples")
    fit = fit_magnet(args.degree, samples=args.samples, **model)
    payload = fit.to_dict()
    bad = [k for k, v in payload.items() if isinstance(v, float) and not math.isfinite(v)]
    if bad:  # e.g. a gap so small that the sample powers underflow
        raise InputError(
            f"the fit for --delta {model['delta']:g} m, --d {model['d']:g} 1/m is "
            f"not finite ({', '.join(bad)}); choose a larger gap"
        )
    payload["case"] = case
    payload["slope_at_zero_model"] = float(
        4 * model["F_MO"] * model["d"] * 2 * (1 + model["d"] * model["delta"]) ** -5
    )
    if not args.no_plot:
        from ..plots import plot_magnet

        out = output_dir(args)
        fits = [fit_magnet(deg, samples=args.samples, **model) for deg in (3, 5)]
        x = np.linspace(-model["delta"], model["delta"], 401)
        payload["files"] = save_figure(
            plot_magnet(fits, x, magnet_force(x, **model)), out, _stem(args, model)
        )
    if args.json:
        emit_json(payload)
    else:
        for name, value in payload.items():
            say(f"{name:>20} = {value}")


if __name__ == "__main__":
    sys.exit(main())

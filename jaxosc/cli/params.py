"""`python -m jaxosc.params`: the non-dimensional parameters (Table 2) of a case, from Table 1.

With `--out DIR` the table is also written to DIR/params_<case>.csv (`name,value`, provenance
in `#` lines); without it nothing is written. There is no figure (`--no-plot` changes nothing).
"""

import sys
from pathlib import Path

from ._common import (
    cli_main,
    emit_json,
    log,
    make_parser,
    output_dir,
    outputs,
    params_from_args,
    say,
)

NAMES = (
    "mu",
    "p",
    "q",
    "kappa11",
    "kappa13",
    "kappa15",
    "kappa21",
    "kappa23",
    "kappa25",
    "zeta1",
    "zeta2",
    "sigma1",
    "sigma2",
    "alpha",
)


def write_table(path: Path, payload: dict, settings: dict) -> Path:
    """The parameter table as a CSV, `name,value` (`#` lines: command, version, settings),
    staged with the command's other results."""
    from .._version import __version__
    from ..io._results import writing

    lines = [f"# jaxosc {__version__} params: {settings}", "name,value"]
    lines += [f"{name},{value!r}" for name, value in payload.items() if name != "case"]
    with writing(path, outputs()) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n")
    return path


@cli_main
def main(argv):
    parser = make_parser("params", __doc__, time_domain=False)
    # the table goes to a file only when asked: its default is the terminal
    parser.set_defaults(out=None)
    for action in parser._actions:
        if action.dest == "out":
            action.help = "also write the table to DIR/params_<case>.csv (default: no file)"
            action.metavar = "DIR"
        elif action.dest == "no_plot":
            action.help = "accepted for uniformity; params draws no figure"
    args = parser.parse_args(argv)
    from ._common import setup_jax

    setup_jax()
    from ..model._params import physical_case

    params = params_from_args(args)
    phys = physical_case(args.case)
    values = params.to_dict()
    payload = {"case": args.case.upper(), "omega_n": float(phys.omega_n)}
    for name in NAMES:
        payload[name] = values[name]
    files = []
    if args.out is not None:
        settings = {"case": payload["case"], "set": args.set, "no_friction": args.no_friction}
        path = output_dir(args) / f"params_{payload['case']}.csv"
        files.append(str(write_table(path, payload, settings)))
    if args.json:
        emit_json({**payload, "files": files} if files else payload)
    else:
        for name, value in payload.items():
            say(f"{name:>8} = {value}")
        if files:
            log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

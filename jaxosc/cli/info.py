"""`python -m jaxosc info`: version, devices, instruction set, CPU, XLA flags, cache directory.

Shows what the other commands run on, set up as they set it up (float64, every CPU core a JAX
device, the compilation cache); quote it beside a timing.
"""

import sys

from ._common import _Parser, add_timings_flag, cli_main, emit_json, say, setup_jax


@cli_main
def main(argv):
    parser = _Parser(prog="python -m jaxosc info", description=__doc__)
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_timings_flag(parser)
    args = parser.parse_args(argv)
    setup_jax()
    from .._info import system_info

    info = system_info()
    if args.json:
        emit_json(info)
        return
    for key, value in info.items():
        if isinstance(value, list):
            value = ", ".join(str(v) for v in value)
        say(f"{key:>15}: {value if value not in ('', None) else '(none)'}")


if __name__ == "__main__":
    sys.exit(main())

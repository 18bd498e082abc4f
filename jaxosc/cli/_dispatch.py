"""`jaxosc <command> [flags]`: the list of commands, `jaxosc --help`, and the console script
that hands the command line to `python -m jaxosc.<command>`."""

import os
import sys

from . import _interrupt
from ._output import log

COMMANDS = (
    "params",
    "magnet",
    "orbit",
    "sweep",
    "bifurcation",
    "lyapunov",
    "basins",
    "attractors",
    "frequency_response",
    "floquet",
    "simulate",
    "identify",
    "harmonic_balance",
    "stability_chart",
)


# Commands about the installation rather than the oscillator (no --case, no outputs).
TOOLS = ("info",)


def describe(name: str) -> str:
    """The one-line description of command `name`: the first sentence of its module docstring."""
    import importlib

    doc = (importlib.import_module(f"jaxosc.cli.{name}").__doc__ or "").strip()
    line = " ".join(doc.split("\n\n")[0].split())  # the first paragraph, on one line
    if line.startswith("`") and "`: " in line:
        line = line.split("`: ", 1)[1]
    line = line.split(". ")[0].rstrip(".")
    if len(line) > 76:  # keep one line: drop the parenthesis, then the clauses past 76 characters
        line = line.split(" (")[0]
    while len(line) > 76 and ", " in line:
        line = line.rsplit(", ", 1)[0]
    return line


def usage() -> str:
    """`jaxosc --help`: every command with its one-line description."""
    width = max(len(n) for n in COMMANDS + TOOLS)
    lines = [
        "usage: jaxosc <command> [flags]   (also: python -m jaxosc <command>, "
        "python -m jaxosc.<command>)",
        "",
        "commands:",
    ]
    lines += [f"  {n:<{width}}  {describe(n)}" for n in COMMANDS + TOOLS]
    lines += [
        "",
        "`jaxosc <command> --help` lists the flags of a command; docs/cli.md is the reference.",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    """`jaxosc <command> [flags]`: the console script in front of `python -m jaxosc.<command>`."""
    import importlib

    _interrupt.install_for_commands()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        try:
            print(usage(), flush=True)
        except BrokenPipeError:  # `jaxosc --help | head`: the reader had enough
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # nothing more for the closed pipe
            return 141
        return 0
    name = argv[0].replace("-", "_")
    if name not in COMMANDS + TOOLS:
        log(f"error: unknown command {argv[0]!r}; choose one of {', '.join(COMMANDS + TOOLS)}")
        return 2
    module = importlib.import_module(f"jaxosc.{name}")
    return module.main(argv[1:])

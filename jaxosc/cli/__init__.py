"""The command-line tools: one module per command (parse, call the library, write files) and
their shared machinery, one module per concern, re-exported by `_common`.

The entry points of a command process are here: `main` (the `jaxosc` console script and
`python -m jaxosc`) and `entry(name)` (the `main` of `python -m jaxosc.<name>`). Each installs
the interrupt handler (`_interrupt`) first, before the command's imports, when the process runs
a jaxosc command; importing the package installs nothing.
"""

import importlib


def _install_interrupt_handler() -> None:
    from . import _interrupt

    _interrupt.install_for_commands()


def entry(name: str):
    """The `main(argv=None)` of `jaxosc/<name>.py`: the interrupt handler, then command
    `name`'s own `main` (`jaxosc.cli.<name>`), imported on the first call."""

    def main(argv=None) -> int:
        _install_interrupt_handler()
        return importlib.import_module(f"{__name__}.{name}").main(argv)

    main.__qualname__ = main.__name__ = "main"
    main.__doc__ = f"`python -m jaxosc.{name}`: the command in `jaxosc.cli.{name}`."
    return main


def main(argv=None) -> int:
    """`jaxosc <command> [flags]` (the console script; also `python -m jaxosc`)."""
    _install_interrupt_handler()
    from ._dispatch import main as dispatch

    return dispatch(argv)

"""Reading values from the command line: the parser every command uses (`_Parser`: one-line
errors, negative numbers attached to their flags) and the checked conversions of flag values
(`parse_float`, `parse_set`, `check_positive_int`, `parse_assignments`)."""

import argparse
import math
import re
import sys

import numpy as np

from .._errors import InputError

# A value that starts like a negative number: "-1.5", "-.5", "-1e-3", "-0.2,0.98,0.56,0.045".
_NEGATIVE = re.compile(r"^-\.?\d")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, via cli_main
        raise InputError(f"{self.prog}: {message}")

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._attach_negative_values(args), namespace)

    def _attach_negative_values(self, args: list[str]) -> list[str]:
        """`--ic -0.2,0.98,0.56,0.045` -> `--ic=-0.2,0.98,0.56,0.045`.

        argparse reads a word after a flag that starts with `-` as another flag unless it is a
        plain negative number; lists (`--range -1.5,1.5`) and exponents (`-1e-3`) are not, so
        every value that looks like a negative number is attached to the flag that takes it.
        """
        options = {s: a.nargs != 0 for a in self._actions for s in a.option_strings}
        out: list[str] = []
        for i, arg in enumerate(args):
            if arg == "--":
                return out + args[i:]
            prev = out[-1] if out else ""
            if _NEGATIVE.match(arg) and prev.startswith("-") and "=" not in prev:
                names = [prev] if prev in options else [s for s in options if s.startswith(prev)]
                if len(names) == 1 and options[names[0]] and prev.startswith("--"):
                    out[-1] = f"{prev}={arg}"
                    continue
            out.append(arg)
        return out


def _method_type(methods: tuple[str, ...]):
    """`--method` values: one of `methods`, else a one-line refusal naming what works."""
    from ..engine._integrate import FIXED_METHODS, METHODS

    def check(value: str) -> str:
        if value in methods:
            return value
        if value in METHODS and set(methods) <= set(FIXED_METHODS):
            raise argparse.ArgumentTypeError(
                f"{value!r}: this command needs a fixed-step method, rk4 or rk8"
            )
        raise argparse.ArgumentTypeError(
            f"unknown method {value!r}; choose one of " + ", ".join(methods)
        )

    return check


def parse_set(items, names=None) -> dict[str, float]:
    """`["mu=0.5", ...]` → `{"mu": 0.5}`, validating names (default the oscillator's) and values."""
    from ..model._params import PARAM_NAMES

    known = PARAM_NAMES if names is None else names
    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(f"--set expects NAME=VALUE, got {item!r}")
        name, _, text = item.partition("=")
        name = name.strip()
        if name not in known:
            raise InputError(
                f"unknown parameter name {name!r} in --set; known: " + ", ".join(known)
            )
        out[name] = parse_float(text, f"--set {name}")
    return out


def parse_float(text, what: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite float from `text`, or `InputError` naming `what`."""
    try:
        value = float(str(text).strip())
    except ValueError:
        raise InputError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{what} must be finite, got {text!r}")
    if positive and value <= 0:
        raise InputError(f"{what} must be positive, got {text!r}")
    if nonnegative and value < 0:
        raise InputError(f"{what} must be non-negative, got {text!r}")
    return value


def check_positive_int(value, what: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def parse_assignments(items, flag: str) -> dict[str, float]:
    """`["k13=8e6", "T=1.2,c=15"]` → `{"k13": 8e6, "T": 1.2, "c": 15.0}` (finite values)."""
    out = {}
    for item in items or []:
        for part in str(item).split(","):
            if not part.strip():
                continue
            if "=" not in part:
                raise InputError(f"{flag} expects NAME=VALUE, got {part!r}")
            name, _, text = part.partition("=")
            out[name.strip()] = parse_float(text, f"{flag} {name.strip()}")
    return out

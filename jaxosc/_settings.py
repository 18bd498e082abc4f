"""The environment jaxosc reads: every environment variable, in one place.

No other module of the package touches `os.environ`. The variables are read when the function
that needs one is called (never on import; tests and users may set them between calls), and a
bad value is an `InputError` naming the variable. This module is at the bottom of the package
because the library itself needs some of them wherever it is used from, not only under a
command: the compilation cache and program store (`JAXOSC_CACHE_DIR`, `JAXOSC_STORED`), the
choices made while a program is traced (`JAXOSC_RSQRT`, `JAXOSC_KEEP`, `JAXOSC_XLA_OPTIONS`) and
`XLA_FLAGS`, which `use_cpu_devices` extends before JAX's backend starts.

The variables, by who reads them:

- the library: `JAXOSC_CACHE_DIR` (the compilation cache, default `~/.cache/jaxosc/xla`; empty:
  off; `engine._shard.enable_compilation_cache`), `JAXOSC_STORED` (`0`: no stored programs;
  `_stored`), `JAXOSC_RSQRT`, `JAXOSC_KEEP`, `JAXOSC_XLA_OPTIONS` (how programs are written;
  `_fastmath`, `engine._shard`), `JAXOSC_DEBUG` (`1`: say why a program is not stored), and
  `XLA_FLAGS` and `NPROC`, which `engine.use_cpu_devices` extends or sets (where unset) when
  it is called;
- the commands only (`cli/`): `JAXOSC_TIMINGS`, `JAXOSC_PROGRESS`, `JAXOSC_DEBUG`,
  `JAXOSC_OVERLAY`, `JAXOSC_STALL_WARN`, `JAXOSC_STALL_EXIT`, the multi-process run
  (`JAXOSC_COORDINATOR`, `JAXOSC_NUM_PROCESSES`, `JAXOSC_PROCESS_ID`, `JAXOSC_JOIN_TIMEOUT`;
  passed to `engine.join_processes` as arguments) and `JAXOSC_WORKER_PARENT` (set for a
  worker process). docs/cli.md describes each.
"""

import functools
import os

from ._errors import InputError

# Variables read while a program is traced: they choose how it is written, so they are part of
# a stored program's key (`_stored`).
TRACE_VARIABLES = ("JAXOSC_RSQRT", "JAXOSC_KEEP", "JAXOSC_XLA_OPTIONS")
# A multi-process run joined from the environment (every command then takes part).
DISTRIBUTED_VARIABLES = ("JAXOSC_COORDINATOR", "JAXOSC_NUM_PROCESSES", "JAXOSC_PROCESS_ID")


def flag(name: str, *, strict: bool = True) -> bool:
    """Whether the 0/1 variable `name` is on (unset or empty: off). Another value is an
    `InputError` naming it, or off with `strict=False`."""
    value = os.environ.get(name, "").strip()
    if value in ("", "0", "1"):
        return value == "1"
    if strict:
        raise InputError(f"{name} must be 0 or 1, got {value!r}")
    return False


def choice(name: str, default: str, choices: tuple[str, ...]) -> str:
    """The value of `name`, one of `choices` (unset or empty: `default`), else `InputError`."""
    value = os.environ.get(name, default) or default
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def seconds(name: str, default: float) -> float:
    """A number of seconds >= 0 from `name` (unset or empty: `default`; 0 means off), else
    `ValueError` naming it."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0 or value == float("inf"):
        raise ValueError(f"{name} must be a number of seconds >= 0 (0: off), got {text!r}")
    return value


def debug() -> bool:
    """`JAXOSC_DEBUG=1`: tracebacks of unexpected errors, notes on programs not stored."""
    return flag("JAXOSC_DEBUG", strict=False)


def trace_values() -> tuple[str, ...]:
    """The raw values of `TRACE_VARIABLES` ("" where unset), for the key of a stored program."""
    return tuple(os.environ.get(name, "") for name in TRACE_VARIABLES)


def stored_programs() -> bool:
    """Whether programs may be stored (`JAXOSC_STORED` is not `0`, `false`, `no` or `off`)."""
    return os.environ.get("JAXOSC_STORED", "1").strip() not in ("0", "false", "no", "off")


def cache_directory() -> str | None:
    """`JAXOSC_CACHE_DIR`, else `~/.cache/jaxosc/xla`; `None` when it is set empty (off)."""
    path = os.environ.get("JAXOSC_CACHE_DIR")
    if path is None:
        return os.path.join(os.path.expanduser("~"), ".cache", "jaxosc", "xla")
    return path or None


def xla_flags() -> str:
    """`XLA_FLAGS` ("" when unset)."""
    return os.environ.get("XLA_FLAGS", "")


def set_xla_flags(flags: str) -> None:
    """Set `XLA_FLAGS` to `flags` (an empty string removes it). Only `use_cpu_devices` (an
    explicit call, before JAX's backend starts) does this."""
    if flags:
        os.environ["XLA_FLAGS"] = flags
    else:
        os.environ.pop("XLA_FLAGS", None)


def set_default(name: str, value: str) -> None:
    """Set `name` to `value` unless the environment already chooses (`os.environ.setdefault`)."""
    os.environ.setdefault(name, value)


def join_timeout() -> int:
    """Seconds a process waits for its peers (`JAXOSC_JOIN_TIMEOUT`, default 300)."""
    text = os.environ.get("JAXOSC_JOIN_TIMEOUT", "").strip()
    if not text:
        return 300
    if not text.isdigit() or int(text) < 1:
        raise InputError(
            f"JAXOSC_JOIN_TIMEOUT must be a whole number of seconds >= 1, got {text!r}"
        )
    return int(text)


def distributed() -> tuple | None:
    """`(coordinator, num_processes, process_id)` from `DISTRIBUTED_VARIABLES`, or `None` when
    none is set; `InputError` when only some are, or the numbers are not integers."""
    values = [os.environ.get(name) for name in DISTRIBUTED_VARIABLES]
    if not any(values):
        return None
    if not all(values):
        missing = [n for n, v in zip(DISTRIBUTED_VARIABLES, values, strict=True) if not v]
        raise InputError(f"multi-process run: set {', '.join(missing)} as well")
    try:
        return values[0], int(values[1]), int(values[2])
    except ValueError:
        raise InputError(
            f"{DISTRIBUTED_VARIABLES[1]} and {DISTRIBUTED_VARIABLES[2]} must be integers, "
            f"got {values[1]!r}, {values[2]!r}"
        ) from None


def worker_parent() -> int:
    """The process id a worker was started by (`JAXOSC_WORKER_PARENT`; 0 when unset)."""
    return int(os.environ.get("JAXOSC_WORKER_PARENT", "0") or 0)


def child_environment(drop=(), **values: str) -> dict[str, str]:
    """This process's environment for a child process, less the variables `drop`, with
    `values` set."""
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(values)
    return env


@functools.cache
def cpu_has_avx512() -> bool:
    """Whether this machine's CPU has AVX-512 (`/proc/cpuinfo`; False where it cannot tell):
    it chooses the vector code of $1/\\sqrt{x}$ and the vector width `use_cpu_devices` asks for."""
    try:
        with open("/proc/cpuinfo") as f:
            return " avx512f" in f.read(1 << 16)
    except OSError:
        return False

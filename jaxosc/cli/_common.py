"""Shared command-line machinery: flags, parameter assembly, errors, JSON and file output.

Every `python -m jaxosc.<name>` module builds its parser with `make_parser`, turns the flags
into `Params` with `params_from_args`, and runs under `cli_main`, which maps bad input
(`InputError`) to one line on stderr and exit status 2, and anything unexpected to exit 1.

A command run owns a `Run` (made by `cli_main`, reached with `current_run()`): its result files,
staged by `write_data` / `save_figure` / `outputs()` and renamed into place together once all
are complete (before the JSON is printed); its checkpoints (`open_checkpoint`), removed only
after that; and fd 1 while native libraries might write to it. The library holds none of this.
"""

import argparse
import contextlib
import contextvars
import errno
import json
import math
import os
import re
import signal
import sys
import tempfile
import threading
import traceback
import warnings
from pathlib import Path

import numpy as np

from .. import _settings, _timings
from .._errors import InputError, status_counts
from ..io._results import DataWriter, Outputs, jsonable, write_data as _write_data
from . import _interrupt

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


def setup_jax(devices: int | None = None, *, join: tuple | None = None) -> None:
    """Float64 on, and every CPU core exposed as a JAX device (before JAX initialises).

    Compiled programs are kept on disk (`_shard.enable_compilation_cache`: `JAXOSC_CACHE_DIR`,
    default `~/.cache/jaxosc/xla`), so a command run again skips most of its compile time. With
    `join = (coordinator, num_processes, process_id)`, or else with `JAXOSC_COORDINATOR`,
    `JAXOSC_NUM_PROCESSES`, `JAXOSC_PROCESS_ID` set, this process also joins a multi-host run
    (`_shard.join_processes`, docs/performance.md).
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..engine._shard import enable_compilation_cache, expose_cpu_devices, join_processes

    check_xla_flags()
    expose_cpu_devices(devices)
    enable_compilation_cache(_settings.cache_directory())
    join = _settings.distributed() if join is None else join
    if join is not None:
        join_processes(*join, timeout=_settings.join_timeout())


def check_xla_flags() -> None:
    """Refuse an `XLA_FLAGS` that XLA cannot parse with one line (`InputError`), instead of the
    fatal error and the ninety lines of flag usage XLA prints when its backend starts.

    The flags jaxosc sets itself are known to be sound; any other is tried once in a child
    process (about a second), and a value that passed is remembered in the cache directory."""
    import hashlib
    import subprocess

    import jax

    from ..engine._shard import OWN_XLA_FLAGS

    user = [t for t in _settings.xla_flags().split() if t not in OWN_XLA_FLAGS]
    if not user:
        return
    digest = hashlib.sha256(" ".join(user + [jax.__version__]).encode()).hexdigest()[:32]
    cache = _settings.cache_directory()
    marker = Path(cache, "xla-flags-ok", digest) if cache else None
    if marker is not None and marker.is_file():
        return
    env = _settings.child_environment(XLA_FLAGS=" ".join(user), JAX_PLATFORMS="cpu")
    try:
        done = subprocess.run(
            [sys.executable, "-c", "import jax; jax.devices()"],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
    except (OSError, subprocess.SubprocessError):
        return  # cannot tell: let XLA decide
    if done.returncode != 0:
        lines = [ln for ln in done.stderr.splitlines() if "flag" in ln.lower()]
        reason = next(
            (ln.split("] ", 1)[-1] for ln in lines if "Couldn't" in ln or "Unknown" in ln),
            lines[0].split("] ", 1)[-1] if lines else "XLA could not start with it",
        )
        raise InputError(f"XLA_FLAGS={' '.join(user)!r} is refused by XLA: {reason.strip()}")
    if marker is not None:
        with contextlib.suppress(OSError):
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.write_text(" ".join(user) + "\n")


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


def parse_ic(text, default=None, system=None) -> np.ndarray:
    """`"u1,v1,u2,v2"` → a finite array of 4 floats (or `default` when `text` is None); with a
    foreign `system` its `dim` components, default zeros (`default` is the oscillator's)."""
    names = ("u1", "v1", "u2", "v2") if system is None else system.names
    if system is not None and not _is_oscillator(system) and text is None:
        if system.initial_state is not None:
            return np.asarray(system.initial_state, dtype=float)
        return np.zeros(len(names))
    if text is None:
        return None if default is None else np.asarray(default, dtype=float)
    parts = [p for p in str(text).replace(" ", "").split(",")]
    if len(parts) != len(names) or any(p == "" for p in parts):
        raise InputError(
            f"--ic expects {len(names)} comma-separated numbers {','.join(names)}, got {text!r}"
        )
    return np.array([parse_float(p, "--ic component") for p in parts])


def check_positive_int(value, what: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _is_oscillator(system) -> bool:
    from ..model._oscillator import OSCILLATOR

    return system == OSCILLATOR


def system_from_args(args):
    """The `System` named by `--system` (loaded once), or the paper's oscillator."""
    from ..model._oscillator import OSCILLATOR
    from ..model._system import load_system

    spec = getattr(args, "system", None)
    if spec is None:
        return OSCILLATOR
    if not hasattr(args, "_system"):
        try:
            args._system = load_system(spec)
        except InputError as err:  # the library names the spec; the command names its flag
            text, prefix = str(err), f"system {spec!r}: "
            if not text.startswith(prefix):
                raise
            raise InputError(f"--system: {text[len(prefix) :]}") from None
    return args._system


def foreign_system(args, refuse=()):
    """The `--system` given (or `None`): the oscillator-only flags (`--case`, `--no-friction`,
    `--spring`, `--friction-law`, and the command's own `refuse` pairs `(flag, given)`) are
    refused with exit 2 for it."""
    system = system_from_args(args)
    if _is_oscillator(system):
        return None
    checks = (
        ("--case", args.case.upper() != "A"),
        ("--no-friction", args.no_friction),
        ("--spring", args.spring != "poly"),
        ("--friction-law", args.friction_law != "smooth"),
        *refuse,
    )
    for flag, given in checks:
        if given:
            raise InputError(
                f"{flag} applies to the paper's oscillator, not to --system {args.system}"
            )
    return system


def context(system, case, value) -> str:
    """`"case A, omega = 1.15"` for the oscillator, `"<label>, <frequency> = value"` for a
    System of the user's (summaries and titles)."""
    if system is None or _is_oscillator(system):
        return f"case {case}, omega = {value:g}"
    return f"{system.title}, {system.frequency} = {value:g}"


def time_unit(system) -> str:
    """What exponents are per: `"tau"` (the oscillator's time), else the System's time unit
    (`units["t"]`) or `"time"`."""
    if system is None or _is_oscillator(system):
        return "tau"
    return system.unit("t") or "time"


def system_defaults(system) -> dict:
    """The defaults of a System of the user's, as the commands take the paper's
    (`PAPER_DEFAULTS`): `omega_start` its default frequency (inside `frequency_range` when
    given), `omega_down`/`omega_up` its `frequency_range` (None when it gives none) and `ic`
    its `initial_state` (None: zeros)."""
    f = float(system.frequency_of(system.default_params()))
    ic = None if system.initial_state is None else np.asarray(system.initial_state, float)
    if system.frequency_range is None:
        return {"omega_start": f, "omega_down": None, "omega_up": None, "ic": ic}
    lo, hi = (float(v) for v in system.frequency_range)
    return {"omega_start": min(max(f, lo), hi), "omega_down": lo, "omega_up": hi, "ic": ic}


def needs_range(system, flag: str):
    """The one-line error of a command that needs a frequency range the System does not give."""
    return InputError(
        f"{type(system).__name__} gives no frequency_range: give {flag} (the range of "
        f"{system.frequency})"
    )


def wants_plot(args, system=None) -> bool:
    """Whether to draw the figures (not with `--no-plot`). A `system` of the user's gets the
    figures of `plots/_system.py` (labels from its names), the oscillator the paper's."""
    return not args.no_plot


# Limits checked before any work (docs/long-runs.md): integration steps (one step of one
# trajectory, tangent vectors counted as trajectories) and memory, a fraction of what is free.
DEFAULT_MAX_WORK = 1e11
MEMORY_FRACTION = 0.5


def available_memory() -> int:
    """Bytes of memory available now (`MemAvailable` of /proc/meminfo, else free pages)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 2**63


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.3g} bytes"


def check_budget(
    args,
    *,
    steps: float = 0.0,
    memory: float = 0.0,
    hint: str = "use fewer points, periods or steps, or smaller chunks",
) -> None:
    """Refuse (`InputError`, exit 2) a run whose estimated integration `steps` exceed
    `--max-work` (default `DEFAULT_MAX_WORK`) or whose estimated `memory` (bytes) exceeds
    `MEMORY_FRACTION` of the memory available; one line with the estimate and the limit."""
    text = getattr(args, "max_work", None)
    limit = DEFAULT_MAX_WORK if text is None else parse_float(text, "--max-work", positive=True)
    if steps > limit:
        raise InputError(
            f"this run needs about {float(steps):.3g} integration steps, above the "
            f"limit of {limit:.3g} (raise it with --max-work)"
        )
    free = available_memory()
    if memory > MEMORY_FRACTION * free:
        raise InputError(
            f"this run needs about {_bytes(memory)} of memory, above the limit of "
            f"{_bytes(MEMORY_FRACTION * free)} ({MEMORY_FRACTION:.0%} of the "
            f"{_bytes(free)} available); {hint}"
        )


def params_from_args(args, omega: float | None = None):
    """`Params` from `--case`, `--no-friction`, `--spring`, `--friction-law`, `--set` (and ω).

    With `--system`: that system's default parameters, its frequency set to `omega` only when
    the command's `--omega` was given, then `--set` (its `param_names`)."""
    from ..model._params import apply_overrides, case_params

    system = foreign_system(args)
    if system is not None:
        params = system.default_params()
        changes = parse_set(args.set, system.param_names)
        if omega is not None and getattr(args, "omega", None) is not None:
            changes = {system.frequency: omega, **changes}
        return system.check(system.apply_overrides(params, changes))

    params = case_params(
        args.case,
        omega=1.0 if omega is None else omega,
        friction=not args.no_friction,
        spring=args.spring,
        friction_law=args.friction_law,
    )
    overrides = parse_set(args.set)
    if "omega" in overrides and omega is not None:
        # The command sets omega itself (--omega, its range or its default) and names its files
        # after it: a second, silent source of omega would mislabel the results.
        raise InputError(
            f"--set omega={overrides['omega']:g} conflicts with the frequency this "
            f"command takes from its own flags (omega = {omega:g}); use those"
        )
    return apply_overrides(params, overrides)


def name_suffix(args) -> str:
    """What an output file name adds to `<command>_<case>...` so that variants do not overwrite
    each other: `_nofr` with `--no-friction` (the paper's default, with friction, adds nothing)."""
    return "_nofr" if getattr(args, "no_friction", False) else ""


def figure_context(case: str, params, system=None) -> str:
    """What a figure's title says first: `case A, with friction` (or `no friction` where
    sigma1 = sigma2 = 0) for the paper's oscillator, the system's name for another System."""
    if system is not None and not _is_oscillator(system):
        return getattr(system, "title", None) or type(system).__name__
    sigma = (float(np.asarray(params.sigma1)), float(np.asarray(params.sigma2)))
    return f"case {case}, " + ("no friction" if sigma == (0.0, 0.0) else "with friction")


def output_dir(args) -> Path:
    """The `--out` directory, created if missing; `InputError` if it cannot be written."""
    path = Path(args.out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as err:
        raise InputError(
            f"output directory {str(path)!r} is not writable: {err.strerror}"
        ) from None
    return path


def log(*parts) -> None:
    """A progress, warning or log line on stderr (stdout holds the results)."""
    try:
        print(*parts, file=sys.stderr, flush=True)
    except (BrokenPipeError, ValueError, AttributeError):  # stderr closed: nothing to tell
        pass


def say(*parts) -> None:
    """A line of the human-readable result on stdout (commands print it instead of `--json`).

    Within a command, the result files are put in place first (see `emit_json`)."""
    text = " ".join(str(p) for p in parts) + "\n"
    run = current_run()
    if run is None:
        print(text, end="", file=sys.stdout, flush=True)
        return
    run.commit()
    run.write_stdout(text)


class ProgressBar:
    """A tqdm bar on stderr that is also the progress callback `bar(done, total)` (the one
    convention of the library's chunked computations); `update(n)` advances it by `n`."""

    def __init__(self, total: int, desc: str, disable: bool):
        from tqdm import tqdm

        self._bar = tqdm(total=total, desc=desc, file=sys.stderr, disable=disable, leave=False)

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None and total != self._bar.total:
            self._bar.total = total
        self._bar.update(max(0, int(done) - self._bar.n))

    def update(self, n: int = 1) -> None:
        self._bar.update(n)

    @property
    def n(self) -> int:
        return self._bar.n

    def close(self) -> None:
        self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(total: int, desc: str, *, disable: bool | None = None) -> ProgressBar:
    """A progress bar on stderr (disabled when stderr is not a terminal, unless forced)."""
    if disable is None:
        disable = not sys.stderr.isatty() and not _settings.flag("JAXOSC_PROGRESS", strict=False)
    return ProgressBar(total, desc, disable)


class StdoutClosed(Exception):
    """Whoever read stdout has gone (a closed pipe); the results are on disk already."""


# Exit status when stdout is a closed pipe: 128 + SIGPIPE, what a shell reports for a Unix tool
# ended by SIGPIPE. Nothing is printed and no result file is removed.
CLOSED_STDOUT_STATUS = 128 + signal.SIGPIPE

# The checkpoint key: every flag counts except these (where results go, what is printed, how
# work is spread over processes, the work limit).
_NOT_IN_KEY = frozenset(
    {
        "out",
        "json",
        "no_plot",
        "no_checkpoint",
        "coordinator",
        "num_processes",
        "process_id",
        "max_work",
    }
)
# Flags naming input files: their whole content goes into the checkpoint key.
_FILE_FLAGS = ("data", "sweep_data", "jumps", "system")


def _program_lists(command: str, argv) -> tuple[str, str]:
    """The names under which a run's executables are listed for the next run
    (`_stored.remember`): its command line (without `--out`), then its command."""
    import hashlib

    words, skip = [], False
    for word in argv:
        if skip or word == "--out" or word.startswith("--out="):
            skip = word == "--out"
            continue
        words.append(word)
    digest = hashlib.sha256("\0".join(words).encode()).hexdigest()[:16]
    return f"{command}-{digest}", command


class Run:
    """What one run of a command owns (see the module docstring)."""

    def __init__(self, command: str = "command", argv=()):
        self.outputs = Outputs()
        self.programs = _program_lists(command, argv)  # `_stored.read_ahead` / `remember`
        self.checkpoints: list = []
        self.workers: list = []  # `_worker.Worker`s, stopped when the command ends
        self._saved_stdout: int | None = None

    # -- checkpoints -------------------------------------------------------------------------

    def checkpoint(self, out, command: str, settings: dict, *, enabled: bool = True, args=None):
        """A `Checkpoint` of this run; with `args`, every flag (but `_NOT_IN_KEY`) and the
        content of every input file joins `settings` in the key."""
        from ..io._checkpoint import Checkpoint, file_digest

        settings = dict(settings)
        if args is not None:
            flags = {
                k: v
                for k, v in sorted(vars(args).items())
                if k not in _NOT_IN_KEY and not k.startswith("_")
            }
            for name in _FILE_FLAGS:
                value = flags.get(name)
                if name == "system" and isinstance(value, str):
                    # the System's code wherever it comes from (its file or module and every
                    # module of the user's it imports)
                    from ..model._system import system_source_digest

                    flags[name] = [value, system_source_digest(value)]
                elif isinstance(value, str) and os.path.isfile(value.partition(":")[0]):
                    flags[name] = [value, file_digest(value.partition(":")[0])]
            settings["_flags"] = flags
        ckpt = Checkpoint(out, command, settings, enabled=enabled)
        ckpt.defer = True
        self.checkpoints.append(ckpt)
        return ckpt

    def interrupted_message(self) -> str:
        kept = [c for c in self.checkpoints if c.exists()]
        if not kept:
            return _interrupt.DEFAULT_MESSAGE
        return (
            f"interrupted; finished chunks are kept in {str(kept[-1].dir)!r}: rerun the same "
            "command to resume from them"
        )

    # -- results -----------------------------------------------------------------------------

    def commit(self) -> None:
        """Put every staged result file in place, then remove the finished checkpoints."""
        blocked = _block_sigint()
        try:
            self.outputs.commit()
            for ckpt in self.checkpoints:
                if ckpt.finished:
                    ckpt.remove()
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def discard(self) -> None:
        self.outputs.discard()

    # -- stdout ------------------------------------------------------------------------------

    def hold_stdout(self) -> None:
        """Point fd 1 at stderr, so native libraries (the collectives, XLA) cannot write into
        the JSON on stdout; `emit_json` writes through the saved descriptor."""
        if self._saved_stdout is not None or sys.stdout is None:  # `>&-`: nothing to hold
            return
        try:
            sys.stdout.flush()
            self._saved_stdout = os.dup(1)
            os.dup2(2, 1)
        except (OSError, ValueError):
            self._saved_stdout = None

    def release_stdout(self) -> None:
        if self._saved_stdout is not None:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stdout.flush()
            os.dup2(self._saved_stdout, 1)
            os.close(self._saved_stdout)
            self._saved_stdout = None

    def write_stdout(self, text: str) -> None:
        """Write `text` to the real stdout (fd 1 as the command found it)."""
        if sys.stdout is None:  # started with stdout closed (`>&-`): as a closed pipe
            raise StdoutClosed
        held = self._saved_stdout is not None
        try:
            if held:
                sys.stdout.flush()
                os.dup2(self._saved_stdout, 1)
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            raise StdoutClosed from None
        except OSError as err:
            if err.errno == errno.EPIPE:
                raise StdoutClosed from None
            raise
        finally:
            if held:
                with contextlib.suppress(OSError):
                    os.dup2(2, 1)


def _block_sigint() -> bool:
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        return True
    except (ValueError, OSError):  # not the main thread
        return False


_RUN: contextvars.ContextVar = contextvars.ContextVar("jaxosc_run", default=None)


class Background:
    """`fn(*args)` computed in a daemon thread while the command goes on; `result()` waits.

    XLA compiles and runs without holding the interpreter lock, so a second, independent
    computation (an overlay) traced and compiled here overlaps with the main one on the other
    cores. An exception inside is raised again by `result()`. A command that ends early (an
    error, Ctrl-C) does not wait: its process ends without finishing the thread.
    """

    def __init__(self, fn, *args, **kwargs):
        import threading

        self._value, self._error = None, None
        context = contextvars.copy_context()  # the thread belongs to this command's run
        self._thread = threading.Thread(
            target=context.run,
            args=(self._work, fn, args, kwargs),
            daemon=True,
            name="jaxosc-background",
        )
        self._thread.start()

    def _work(self, fn, args, kwargs):
        try:
            self._value = fn(*args, **kwargs)
        except BaseException as err:  # noqa: BLE001 - handed to result()
            self._error = err

    def running(self) -> bool:
        return self._thread.is_alive()

    def result(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def current_run() -> Run | None:
    """The `Run` of the command running in this context (`None` outside `cli_main`)."""
    return _RUN.get()


def outputs() -> Outputs | None:
    """The running command's `Outputs` (for library writers taking `outputs=`), else `None`."""
    run = current_run()
    return None if run is None else run.outputs


def open_checkpoint(args, out, command: str, settings: dict):
    """The running command's `Checkpoint` (enabled unless `--no-checkpoint`), keyed by
    `settings`, every result-relevant flag and the content of the input files."""
    enabled = not getattr(args, "no_checkpoint", False)
    run = current_run()
    if run is None:
        from ..io._checkpoint import Checkpoint

        return Checkpoint(out, command, settings, enabled=enabled)
    return run.checkpoint(out, command, settings, enabled=enabled, args=args)


def write_data(path, arrays: dict, meta: dict) -> Path:
    """`io.write_data`, staged as one of the running command's result files."""
    return _write_data(path, arrays, meta, outputs=outputs())


def data_writer(path) -> DataWriter:
    """`io.DataWriter` (a data file written in pieces), staged as one of the running command's
    result files; a command that ends before closing it leaves no file."""
    return DataWriter(path, outputs=outputs())


def emit_json(payload: dict, wait=()) -> None:
    """Put the result files in place, then print exactly one JSON object on stdout.

    `wait`: `Background` writes of result files to finish first (the JSON text is made while
    they run)."""
    for job in wait:
        job.result()
    if _timings.TIMINGS.active:
        payload = {**payload, "timings": _timings.TIMINGS.summary()}
    text = json.dumps(jsonable(payload)) + "\n"
    run = current_run()
    if run is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    run.commit()
    run.write_stdout(text)


def save_figure(fig, out: Path, stem: str, formats=("png", "pdf")) -> list[str]:
    """Save `fig` as `out/stem.png` (and `.pdf`), staged with the command's results; returns
    the paths."""
    import matplotlib.pyplot as plt

    from ..io._results import writing

    paths = []
    try:
        # the tight frame measured once for every format (`bbox_inches="tight"` lays the
        # figure out again for each)
        frame = fig.get_tightbbox().padded(plt.rcParams["savefig.pad_inches"])
        for fmt in formats:
            path = Path(out) / f"{stem}.{fmt}"
            with writing(path, outputs()) as tmp:
                fig.savefig(tmp, format=fmt, dpi=130, bbox_inches=frame)
            paths.append(str(path))
    finally:
        plt.close(fig)
    return paths


def _show_warning(message, category, filename, lineno, file=None, line=None):
    log(f"warning: {message}")


def _quiet_stdout() -> None:
    """After a closed pipe: send whatever is still buffered for stdout nowhere."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)


# The on/off environment variables of the commands.
FLAG_VARIABLES = ("JAXOSC_DEBUG", "JAXOSC_PROGRESS", "JAXOSC_TIMINGS")


def _stall_watchdog(run: Run):
    """The running command's `_watchdog.Watchdog` (a stalled command says so, then ends with
    status 1, its staged results discarded and its checkpoints kept)."""
    from . import _watchdog

    def end():
        with contextlib.suppress(Exception):
            run.discard()
        os._exit(_watchdog.STALL_STATUS)

    try:
        return _watchdog.from_environment(end).start()
    except ValueError as err:
        raise InputError(str(err)) from None


def cli_main(fn):
    """Decorator for a command's `main(argv)`: bad input → exit 2 with one line on stderr.

    The command runs with a fresh `Run`. Its result files appear only when all are complete
    (a failed or interrupted run leaves the previous results untouched); Ctrl-C → exit 130
    with a line naming the kept checkpoint; a closed stdout → exit 141, silently, every result
    kept; anything unexpected → exit 1 with one line.
    """

    def wrapper(argv=None) -> int:
        _interrupt.install_for_commands()  # a no-op unless this process runs a jaxosc command
        argv = sys.argv[1:] if argv is None else list(argv)
        run = Run(fn.__module__.rsplit(".", 1)[-1], argv)
        token = _RUN.set(run)
        _interrupt.begin(run.interrupted_message, run.discard)
        code, after = 1, "interrupted after the command ended"
        watchdog = None
        try:
            for name in FLAG_VARIABLES:  # a bad value is refused before any work
                _settings.flag(name)
            watchdog = _stall_watchdog(run)
            if "--timings" in argv or _settings.flag("JAXOSC_TIMINGS"):
                _timings.TIMINGS.start()
            with warnings.catch_warnings():
                # Overflow / NaN warnings are the symptoms of hostile input or of a diverging
                # trajectory, which the commands report (status codes, one error line).
                if not _settings.debug():
                    warnings.simplefilter("ignore", RuntimeWarning)
                warnings.showwarning = _show_warning  # one line each (catch_warnings restores)
                code = fn(argv)
                code = 0 if code is None else int(code)
                if code == 0:
                    from .. import _stored

                    _stored.remember(*run.programs)
                    run.commit()
                    after = "interrupted after the results were written"
        except InputError as err:
            log(f"error: {err}")
            code = 2
        except KeyboardInterrupt:
            _interrupt.handled()
            log(run.interrupted_message())
            code = 130
        except StdoutClosed:
            _quiet_stdout()
            code = CLOSED_STDOUT_STATUS
        except SystemExit as err:  # --help
            code = int(err.code or 0) if isinstance(err.code, int) else 0
        except Exception as err:  # noqa: BLE001
            if _interrupt.pending():  # an interrupt that native code turned into an error
                _interrupt.handled()
                log(run.interrupted_message())
                code = 130
            else:
                if _settings.debug():
                    traceback.print_exc()
                log(
                    f"error: {type(err).__name__}: {err}".splitlines()[0]
                    + " (set JAXOSC_DEBUG=1 for a traceback)"
                )
                code = 1
        finally:
            if watchdog is not None:
                watchdog.stop()
            if _timings.TIMINGS.active:
                _timings.TIMINGS.stop()
                with contextlib.suppress(Exception):
                    for line in _timings.TIMINGS.report():
                        log(line)
            for worker in run.workers:
                worker.stop()
            if code not in (0, CLOSED_STDOUT_STATUS):
                run.discard()
            if not _interrupt.STATE.installed:  # in-process callers get their fd 1 back
                run.release_stdout()
            _interrupt.end(after)
            _RUN.reset(token)
        if _interrupt.STATE.installed:  # a command's process ends here (`_interrupt.exit_now`)
            _interrupt.exit_now(code)
        return code

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    return wrapper


def add_devices_flag(parser: argparse.ArgumentParser) -> None:
    """`--devices` and the multi-host flags of the batch commands (see docs/performance.md)."""
    group = parser.add_argument_group("devices and hosts")
    group.add_argument(
        "--devices",
        type=int,
        default=None,
        metavar="N",
        help="shard the batch over N local devices (default: all; every CPU core is a device)",
    )
    group.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="multi-host run: address of process 0 (jax.distributed); or set JAXOSC_COORDINATOR",
    )
    group.add_argument(
        "--num-processes",
        type=int,
        default=None,
        metavar="N",
        help="multi-host run: number of processes (JAXOSC_NUM_PROCESSES)",
    )
    group.add_argument(
        "--process-id",
        type=int,
        default=None,
        metavar="I",
        help="multi-host run: index of this process, 0..N-1 (JAXOSC_PROCESS_ID)",
    )


def _import_pyplot() -> None:
    from ..plots._common import plt_module

    with contextlib.suppress(Exception):  # the figure's own import reports any failure
        plt_module()


def setup_devices(args) -> int | None:
    """`setup_jax()` for a command built with `add_devices_flag`; returns the checked `--devices`.

    Joins a multi-host run when `--coordinator`, `--num-processes`, `--process-id` (all three)
    are given; every process then runs the same command and gets the same results.
    """
    import jax

    flags = (args.coordinator, args.num_processes, args.process_id)
    if any(f is not None for f in flags) and not all(f is not None for f in flags):
        raise InputError("a multi-host run needs --coordinator, --num-processes and --process-id")
    run = current_run()
    if run is not None:  # the collectives print to fd 1 directly: keep it for the JSON
        run.hold_stdout()
    setup_jax(join=flags if args.coordinator is not None else None)
    if run is not None:  # the executables of its last run, read while the command starts
        from .. import _stored

        _stored.read_ahead(*run.programs)
    if not getattr(args, "no_plot", True):  # matplotlib imported while the command computes
        threading.Thread(target=_import_pyplot, name="jaxosc-pyplot", daemon=True).start()
    if args.devices is None:
        return None
    count = jax.local_device_count()
    devices = check_positive_int(args.devices, "--devices")
    if devices > count:
        raise InputError(f"--devices {devices}: only {count} local devices are available")
    return devices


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
        print(usage())
        return 0
    name = argv[0].replace("-", "_")
    if name not in COMMANDS + TOOLS:
        log(f"error: unknown command {argv[0]!r}; choose one of {', '.join(COMMANDS + TOOLS)}")
        return 2
    module = importlib.import_module(f"jaxosc.{name}")
    return module.main(argv[1:])


# --------------------------------------------------------------------------------------------
# Pieces several commands share.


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


def failed_note(results) -> str:
    """Title suffix counting the diverged / non-finite steps, which the figures leave out."""
    counts = [status_counts(r.status) for r in results.values()]
    bad = sum(c["diverged"] + c["nonfinite"] for c in counts)
    return f"\n{bad} steps diverged or went non-finite (not drawn)" if bad else ""


ORBIT_DEFAULT_IC = {"A": (0.55, 0.22, 1.1, -1.1), "B": (0.99, 0.88, 1.1, 0.0)}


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


def physical_from_args(args):
    """`PhysicalParams` of `--case` with `--set-physical` overrides (Table 1 names tie carts)."""
    from ..model._params import _check_case, physical_case

    phys = physical_case(_check_case(args.case))
    changes = parse_assignments(args.set_physical, "--set-physical")
    if changes:
        phys = phys.set_tied(**changes)
    return phys.check()


def gradient_text(point: dict) -> str:
    """One summary line of a special point's `"gradients"`: `d omega/d q = 0.123, ...` (the
    point's continuation parameter in place of omega where it has one), and why a gradient is
    missing where one is."""
    grads = point.get("gradients") or {}
    of = point.get("param") or "omega"
    parts = [
        f"d {of}/d {name} = {value:.6g}" if value is not None else f"d {of}/d {name}: none"
        for name, value in grads.items()
    ]
    reason = point.get("gradients_reason")
    return ", ".join(parts) + (f" ({reason})" if reason else "")


def gradient_request(args, case, system=None):
    """`(names, physical)` of `--gradients NAME[,NAME...]` (None, None without it): names
    checked (non-dimensional `--set` names and physical Table 1 names), and the map that
    builds the command's `Params` from the physical ones (`--set` applied after it). For a
    `system` other than the oscillator (where the command supports it): its `param_names`,
    no physical map."""
    if args.gradients is None:
        return None, None
    from ..averaging._response import PhysicalMap, check_gradient_names
    from ..model._params import physical_case

    if foreign_system(args) is not None:
        if system is None or _is_oscillator(system):
            raise InputError("--gradients works with the paper's oscillator, not --system")
        from ..orbits._gradients import check_system_gradient_names

        names = [n.strip() for n in args.gradients.split(",") if n.strip()]
        if not names:
            raise InputError(
                "--gradients expects NAME[,NAME...]; known: " + ", ".join(system.param_names)
            )
        return check_system_gradient_names(names, system), None
    names = [n.strip() for n in args.gradients.split(",") if n.strip()]
    if not names:
        from ..averaging._response import GRADIENT_NAMES, PHYSICAL_NAMES

        raise InputError(
            "--gradients expects NAME[,NAME...]; known: "
            + ", ".join(GRADIENT_NAMES + PHYSICAL_NAMES)
        )
    names = check_gradient_names(names)
    physical = PhysicalMap(
        physical_case(case),
        parse_set(args.set),
        friction=not args.no_friction,
        friction_law=args.friction_law,
        spring=args.spring,
    )
    return names, physical

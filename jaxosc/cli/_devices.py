"""Device setup before JAX initialises: float64, every CPU core a device, the compilation cache,
the multi-host join (`setup_jax`, `setup_devices`, `--devices`), and a check of `XLA_FLAGS`."""

import argparse
import contextlib
import sys
import threading
from pathlib import Path

from .. import _settings
from .._errors import InputError
from ._parsing import check_positive_int
from ._run import current_run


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

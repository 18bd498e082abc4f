"""What one run of a command owns (`Run`): its staged result files, its checkpoints and fd 1;
`current_run()` reaches the running one. The library holds none of this."""

import contextlib
import contextvars
import errno
import os
import signal
import sys

from ..io._results import Outputs
from . import _interrupt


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

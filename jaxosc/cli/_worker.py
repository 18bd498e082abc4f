"""A side computation of a command in a worker process at the lowest scheduling priority.

A command's secondary result (the CxA overlay of the bifurcation diagram) is computed while its
main computation runs. In a thread of the same process it shares the cores on equal terms, and
while the main computation runs on every core it slows it down; a thread's priority does not
help, because the two still share the interpreter lock. A separate process at nice 19 takes only
the cycles the command leaves idle (its imports, its tracing and compiling on one core, and the
time after its batch) and yields the cores while the batch runs.

`Worker()` starts `python -m jaxosc.cli._worker` (as soon as the command's flags are parsed, so
that its imports overlap the command's own; a command line refused by the later checks stops it
at once), `submit(target, *args)` sends it `target` (a `"module:function"` name) and the
arguments by pickle on stdin, and `result()` returns the value (or raises `WorkerError` with the
worker's own message). The worker configures JAX as the command did (`setup_jax`: the same
environment, so the same compiled programs and bits), ignores Ctrl-C (the command decides), and
ends with the command: `cli_main` stops it when the command returns (done, failed or
interrupted), and on Linux the kernel kills it with its parent (`PR_SET_PDEATHSIG`) if the
command is killed; elsewhere a worker whose command was killed finishes alone, finds its pipe
closed and exits.

The bifurcation command uses it with `JAXOSC_OVERLAY=process`; its default is a thread, which
needs no second import of JAX and gave the shorter wall time on two cores.
"""

import atexit
import contextlib
import os
import pickle
import signal
import subprocess
import sys

from .. import _settings

NICE = 19


class WorkerError(RuntimeError):
    """The worker's computation raised, or the worker ended without a result."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


class Worker:
    """A low-priority worker process, given one computation by `submit`, its value returned by
    `result()`.

    `preload`: a module the worker imports while it waits for its task. The worker belongs to
    the command run that starts it (`Run.workers`): `cli_main` stops it when the command ends,
    and at the latest the process's exit does.
    """

    def __init__(self, preload: str = ""):
        from ._run import current_run

        self._proc = subprocess.Popen(
            [sys.executable, "-m", "jaxosc.cli._worker", preload],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=_worker_environment(),
        )
        self._stdin, self._proc.stdin = self._proc.stdin, None  # written once, by `submit`
        self._done = None
        run = current_run()
        if run is not None:
            run.workers.append(self)
        atexit.register(self.stop)

    def submit(self, target: str, *args, **kwargs) -> "Worker":
        """Compute `target(*args, **kwargs)` (`target`: `"module:function"`)."""
        payload = pickle.dumps((target, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
        try:
            self._stdin.write(payload)
            self._stdin.close()
        except OSError:  # the worker died; result() says why
            pass
        return self

    def running(self) -> bool:
        return self._done is None and self._proc.poll() is None

    def result(self):
        if self._done is None:
            out, err = self._proc.communicate()
            self._done = (self._proc.returncode, out, err)
        code, out, err = self._done
        try:
            status, *value = pickle.loads(out) if out else ("exit", code)
        except Exception:  # noqa: BLE001 - a torn result is a failed worker
            status, value = "exit", [code]
        if status == "ok":
            return value[0]
        if status == "error":
            raise WorkerError(*value)
        lines = err.decode(errors="replace").strip().splitlines()
        last = f": {lines[-1]}" if lines else ""
        raise WorkerError("WorkerExit", f"worker ended with status {code}{last}")

    def stop(self) -> None:
        """End the worker if it still runs (its result not wanted, or the command ended)."""
        atexit.unregister(self.stop)  # a long session starting many workers keeps none
        with contextlib.suppress(OSError):
            self._stdin.close()  # a worker still waiting for its task ends by itself
        if self._proc.poll() is None:
            with contextlib.suppress(OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait(timeout=5)
        for pipe in (self._proc.stdout, self._proc.stderr):
            with contextlib.suppress(OSError):
                pipe.close()


def _worker_environment() -> dict:
    """The command's environment, less what would make the worker join a multi-process run
    (`jax.distributed`): it computes on its own, like the thread it replaces."""
    return _settings.child_environment(
        drop=_settings.DISTRIBUTED_VARIABLES, JAXOSC_WORKER_PARENT=str(os.getpid())
    )


def _die_with_parent() -> None:
    parent = _settings.worker_parent()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if parent and os.getppid() != parent:  # the command ended before this line
        os._exit(1)


def main() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the command decides what Ctrl-C does
    _die_with_parent()
    with contextlib.suppress(OSError, AttributeError):
        os.nice(NICE)  # before JAX starts its threads: they inherit it
    result = sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but the result on the pipe
    try:
        import importlib

        from ._devices import setup_jax

        setup_jax()  # before the arguments, which may hold JAX arrays
        if len(sys.argv) > 1 and sys.argv[1]:
            importlib.import_module(sys.argv[1])
        try:
            target, args, kwargs = pickle.load(sys.stdin.buffer)
        except EOFError:  # no task: the command did not need this worker
            os._exit(0)
        module, name = target.split(":")
        value = getattr(importlib.import_module(module), name)(*args, **kwargs)
        answer = ("ok", value)
    except Exception as err:  # noqa: BLE001 - handed to the command
        answer = ("error", type(err).__name__, str(err))
    data = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
    with contextlib.suppress(OSError):  # the command may be gone
        result.write(data)
        result.flush()
    os._exit(0)


if __name__ == "__main__":
    main()

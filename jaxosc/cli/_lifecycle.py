"""The run lifecycle: `cli_main` runs a command's `main` with a fresh `Run` and maps its end
(bad input, Ctrl-C, a closed stdout, an unexpected error) to one line and an exit status;
`Background` overlaps a second computation with the command's own."""

import contextlib
import contextvars
import os
import sys
import traceback
import warnings

from .. import _settings, _timings
from .._errors import InputError
from . import _interrupt
from ._output import log
from ._run import _RUN, CLOSED_STDOUT_STATUS, Run, StdoutClosed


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

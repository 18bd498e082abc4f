"""Ctrl-C for the commands: at any moment, exit status 130 and one line on stderr.

Installed by `install_for_commands`, which the command entry points call first, before the
command's imports of JAX, equinox or NumPy (`jaxosc.cli.main`, `jaxosc.cli.entry`, and
`cli._lifecycle.cli_main` for a command started otherwise), and only in a process that runs a
jaxosc command: importing jaxosc installs nothing. While a command runs (`cli_main`), the
first Ctrl-C raises `KeyboardInterrupt` at the next Python instruction, so the runner discards
its half-written results and names the kept checkpoint. Outside a command (imports, the first
compile before the runner starts, the exit after it), and whenever a `KeyboardInterrupt` is
swallowed (an exception in a garbage-collection callback only reaches `sys.unraisablehook`), the
process writes the line itself and ends at once with `os._exit(130)`; a second Ctrl-C does the
same. Only standard-library modules are imported here.
"""

import os
import signal
import sys
import threading

STATUS = 130
DEFAULT_MESSAGE = "interrupted; no finished chunk was checkpointed, so a rerun starts afresh"
# How long a raised KeyboardInterrupt may take to reach the runner before the process ends
# itself (native code can hold the interpreter; a swallowed interrupt never arrives).
GRACE_S = 5.0


class _State:
    installed = False
    count = 0
    message = None  # callable -> the line to print, set by the runner while a command runs
    cleanup = None  # callable run before a forced exit (discard staged results)
    after = None  # the line for an interrupt after the command returned
    announced = False
    timer = None


STATE = _State()


def force_exit() -> None:
    """Write the interrupt line (once) and end the process with status 130, now."""
    with_state = STATE
    try:
        if with_state.cleanup is not None:
            with_state.cleanup()
    except BaseException:  # noqa: BLE001 - nothing may stop the exit
        pass
    if not with_state.announced:
        with_state.announced = True
        try:
            if with_state.message is not None:
                line = with_state.message()
            else:
                line = with_state.after or DEFAULT_MESSAGE
        except BaseException:  # noqa: BLE001
            line = DEFAULT_MESSAGE
        try:
            os.write(2, (line + "\n").encode(errors="replace"))
        except OSError:
            pass
    os._exit(STATUS)


def _on_sigint(signum, frame):
    STATE.count += 1
    if STATE.count > 1 or STATE.message is None:
        force_exit()
    timer = threading.Timer(GRACE_S, force_exit)
    timer.daemon = True
    timer.start()
    STATE.timer = timer
    raise KeyboardInterrupt


def _unraisable(hook):
    def handle(unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt) or (
            unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt)
        ):
            force_exit()
        hook(unraisable)

    return handle


def install() -> None:
    """Take over SIGINT and the unraisable-exception hook for this (command) process."""
    if STATE.installed or threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # started with Ctrl-C ignored (nohup)
        return
    signal.signal(signal.SIGINT, _on_sigint)
    sys.unraisablehook = _unraisable(sys.unraisablehook)
    STATE.installed = True


def running_a_command() -> bool:
    """Whether this process was started as `python -m jaxosc[.<command>]` or the `jaxosc` script."""
    argv = list(getattr(sys, "orig_argv", []))
    if "-m" in argv[1:]:
        i = argv.index("-m", 1)
        target = argv[i + 1] if i + 1 < len(argv) else ""
        return target == "jaxosc" or target.startswith("jaxosc.")
    return os.path.basename(sys.argv[0] if sys.argv else "") == "jaxosc"


def install_for_commands() -> None:
    """`install()` if this process runs a jaxosc command; a library import changes nothing."""
    if running_a_command():
        install()


def begin(message, cleanup) -> None:
    """A command starts: interrupts now raise `KeyboardInterrupt` (see the module docstring)."""
    STATE.message, STATE.cleanup, STATE.count, STATE.announced = message, cleanup, 0, False


def handled() -> None:
    """The runner caught the interrupt and printed its line."""
    if STATE.timer is not None:
        STATE.timer.cancel()
        STATE.timer = None
    STATE.announced = True


def end(after: str) -> None:
    """The command returned: a later interrupt ends the process with line `after`."""
    if STATE.timer is not None:
        STATE.timer.cancel()
        STATE.timer = None
    STATE.message, STATE.cleanup, STATE.after = None, None, after


def exit_now(code: int) -> None:
    """End a command's process with status `code` once the command has returned: run the
    `atexit` handlers, flush stdout and stderr, and `os._exit`.

    The interpreter's own teardown is skipped: during it Python puts SIGINT's default action
    back, so a Ctrl-C there killed the process by the signal (or crashed it half torn down)
    instead of ending it with status 130 and one line; and it would wait for no thread a
    finished command needs (a background computation of a command that ended early may still
    be inside XLA)."""
    import atexit

    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001 - the exit must happen
        pass
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:  # None when the command was started with it closed
                stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def pending() -> bool:
    """Whether Ctrl-C was pressed during the current command."""
    return STATE.count > 0

"""A command that stops making progress says so, and ends instead of waiting for ever.

A computation that deadlocks (in XLA's CPU runtime, say: docs/performance.md, "LAPACK and XLA's
thread pool") leaves the process idle. While a command runs, a daemon thread watches the
process's CPU time: after `JAXOSC_STALL_WARN` seconds (default 60) in which the process used
less than 2 % of a core, it writes one line on stderr; after `JAXOSC_STALL_EXIT` seconds
(default 900) it writes another and ends the process with status 1 (finished chunks stay in
their checkpoint: a rerun resumes from them). `0` turns either off. Only standard-library
modules and `jaxosc._settings` (the environment) are imported here.
"""

import os
import threading
import time

from .. import _settings

STALL_STATUS = 1
# Below this share of one core, the process counts as idle.
IDLE_SHARE = 0.02
DEFAULTS = {"JAXOSC_STALL_WARN": 60.0, "JAXOSC_STALL_EXIT": 900.0}


def stall_seconds(name: str) -> float:
    """The seconds of `name` (a `DEFAULTS` key): a number ≥ 0, else `ValueError` naming it."""
    return _settings.seconds(name, DEFAULTS[name])


class Watchdog:
    """Watches this process's CPU time from a daemon thread between `start()` and `stop()`."""

    def __init__(
        self,
        warn_after: float,
        exit_after: float,
        *,
        interval: float | None = None,
        write=None,
        end=None,
    ):
        self.warn_after, self.exit_after = warn_after, exit_after
        limits = [t for t in (warn_after, exit_after) if t > 0]
        self.interval = interval or (min(5.0, min(limits) / 4) if limits else 5.0)
        self._write = write or (lambda line: os.write(2, (line + "\n").encode(errors="replace")))
        self._end = end or (lambda: os._exit(STALL_STATUS))
        self._stop = threading.Event()
        self._thread = None
        self.warned = False

    def start(self) -> "Watchdog":
        if self.warn_after > 0 or self.exit_after > 0:
            self._thread = threading.Thread(target=self._watch, name="jaxosc-watchdog", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _watch(self) -> None:
        busy_at, cpu_at = time.monotonic(), time.process_time()
        while not self._stop.wait(self.interval):
            now, cpu = time.monotonic(), time.process_time()
            if cpu - cpu_at > IDLE_SHARE * self.interval:
                busy_at, self.warned = now, False
            cpu_at = cpu
            idle = now - busy_at
            if self.warn_after > 0 and idle >= self.warn_after and not self.warned:
                self.warned = True
                self._write(
                    f"jaxosc: no progress for {idle:.0f} s (the process is idle, as in a "
                    "deadlock); Ctrl-C stops it"
                    + (
                        f", and it ends by itself after {self.exit_after:.0f} s idle"
                        if self.exit_after > 0
                        else ""
                    )
                )
            if self.exit_after > 0 and idle >= self.exit_after and not self._stop.is_set():
                self._write(
                    f"error: no progress for {idle:.0f} s: the command was ended (finished "
                    "chunks are kept; JAXOSC_STALL_EXIT sets this limit)"
                )
                self._end()
                return


def from_environment(end=None) -> Watchdog:
    """A `Watchdog` with the limits of `JAXOSC_STALL_WARN` and `JAXOSC_STALL_EXIT`; `end`
    (default: `os._exit(STALL_STATUS)`) ends the process."""
    warn, limit = stall_seconds("JAXOSC_STALL_WARN"), stall_seconds("JAXOSC_STALL_EXIT")
    return Watchdog(warn, limit, end=end)

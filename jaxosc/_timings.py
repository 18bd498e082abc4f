"""Where a command's time goes: tracing, lowering and compiling, per compiled program.

`--timings` on every command (or `JAXOSC_TIMINGS=1`) turns it on (`cli._lifecycle.cli_main`
starts `TIMINGS`): JAX reports each top-level program it traces (`jax.jit` at the outermost
level: the programs a command runs), lowers to MLIR and compiles or loads from the persistent
compilation cache, through `jax.monitoring`;
`Timings` adds them up by program name. The command prints a table on stderr when it ends and
puts the same numbers under `"timings"` in its JSON. Running the programs is not timed one by
one (XLA runs them asynchronously); `other_s` is the rest of the wall time: running them,
imports, host work and writing the results. Threads that compile beside the command (the CxA
overlay of `bifurcation`) add their seconds too, so the parts may add up to more than the wall.
"""

import threading
import time

# When this module was first imported: the start of the command, near enough (the package is
# imported first thing; the interpreter's own start-up, some 30 ms, is before it).
STARTED = time.monotonic()

_TRACE = "/jax/core/compile/jaxpr_trace_duration"
_LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"
_COMPILE = "/jax/core/compile/backend_compile_duration"
_CACHE_HIT = "/jax/compilation_cache/cache_hits"
_FIELDS = {_TRACE: "trace", _LOWER: "lower", _COMPILE: "compile"}


def _name(fun_name: str) -> str:
    """One name per program: JAX names it `f` when tracing, `jit(f)` or `jit_f` after."""
    if fun_name.startswith("jit(") and fun_name.endswith(")"):
        return fun_name[4:-1]
    return fun_name[4:] if fun_name.startswith("jit_") else fun_name


class Timings:
    """Seconds of tracing, lowering and compiling per program name, from `jax.monitoring`."""

    def __init__(self):
        self._lock = threading.Lock()
        self._local = threading.local()
        self.programs: dict[str, dict] = {}
        self.active = False
        self.started = STARTED
        self._started_once = False

    def _entry(self, name: str) -> dict:
        return self.programs.setdefault(
            name,
            {
                "traces": 0,
                "trace_s": 0.0,
                "lower_s": 0.0,
                "compiles": 0,
                "compile_s": 0.0,
                "cache_hits": 0,
            },
        )

    def _on_duration(self, event, duration, **kwargs):
        field = _FIELDS.get(event)
        if field is None or not self.active:
            return
        with self._lock:
            entry = self._entry(_name(str(kwargs.get("fun_name", "?"))))
            entry[f"{field}_s"] += float(duration)
            if field == "trace":
                entry["traces"] += 1
            elif field == "compile":
                entry["compiles"] += 1

    def _on_scalar(self, event, value, **kwargs):
        if event == _COMPILE:  # a compile starts: later cache events on this thread are its own
            self._local.compiling = _name(str(kwargs.get("fun_name", "?")))

    def _on_event(self, event, **kwargs):
        if event == _CACHE_HIT and self.active:
            with self._lock:
                self._entry(getattr(self._local, "compiling", "?"))["cache_hits"] += 1

    def loaded(self, name: str, seconds: float) -> None:
        """A program's executable read from the store (no compile; counted as a cache hit)."""
        if not self.active:
            return
        with self._lock:
            entry = self._entry(name)
            entry["compile_s"] += float(seconds)
            entry["compiles"] += 1
            entry["cache_hits"] += 1

    def start(self) -> "Timings":
        """Listen to JAX from now on (imports JAX)."""
        import jax.monitoring as monitoring

        if not getattr(self, "_registered", False):
            monitoring.register_event_duration_secs_listener(self._on_duration)
            monitoring.register_scalar_listener(self._on_scalar)
            monitoring.register_event_listener(self._on_event)
            self._registered = True
        self.active = True
        if self._started_once:  # a later command in the same process: its own time and programs
            self.started = time.monotonic()
            with self._lock:
                self.programs = {}
        self._started_once = True
        return self

    def stop(self) -> None:
        self.active = False

    def summary(self) -> dict:
        """`{"programs": [{"name", "traces", "trace_s", "lower_s", "compiles", "compile_s",
        "cache_hits"}, ...] (most expensive first), "programs_traced", "trace_s", "lower_s",
        "compile_s", "cache_hits", "wall_s", "other_s"}`."""
        with self._lock:
            rows = [{"name": k, **v} for k, v in self.programs.items()]
        cost = lambda r: r["trace_s"] + r["lower_s"] + r["compile_s"]
        rows.sort(key=cost, reverse=True)
        total = {k: sum(r[k] for r in rows) for k in ("trace_s", "lower_s", "compile_s")}
        wall = time.monotonic() - self.started
        return {
            "programs": rows,
            "programs_traced": sum(r["traces"] for r in rows),
            **total,
            "cache_hits": sum(r["cache_hits"] for r in rows),
            "wall_s": wall,
            "other_s": wall - sum(total.values()),
        }

    def report(self, top: int = 12) -> list[str]:
        """The summary as lines for stderr: totals, then the `top` most expensive programs."""
        s = self.summary()
        lines = [
            f"timings: {s['wall_s']:.2f} s wall; {s['programs_traced']} programs traced "
            f"{s['trace_s']:.2f} s, lowered {s['lower_s']:.2f} s, compiled or loaded "
            f"{s['compile_s']:.2f} s ({s['cache_hits']} from the cache); other "
            f"{s['other_s']:.2f} s (running, imports, host work)",
            f"  {'program':<40} {'traces':>6} {'trace s':>8} {'lower s':>8} {'compile s':>9} "
            f"{'cached':>6}",
        ]
        for r in s["programs"][:top]:
            lines.append(
                f"  {r['name'][:40]:<40} {r['traces']:>6} {r['trace_s']:>8.3f} "
                f"{r['lower_s']:>8.3f} {r['compile_s']:>9.3f} {r['cache_hits']:>6}"
            )
        if len(s["programs"]) > top:
            lines.append(f"  ... and {len(s['programs']) - top} more (all in the JSON)")
        return lines


TIMINGS = Timings()

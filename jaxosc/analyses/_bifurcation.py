r"""Bifurcation diagrams (paper Figs bif4, bif2): forward and backward sweeps, brute force.

- `bifurcation_diagram`: the paper's construction — from one initial state at
  $\omega_{start}$, a forward sweep up to $\omega_{up}$ and a backward sweep down to
  $\omega_{down}$, each carrying its state (`frequency_sweep`), run together as one batch.
- `brute_force_diagram`: every grid point an independent trajectory from the same initial state
  (or from each of a set of initial states), all in one batch over the local devices.
- `step_motions`, `summarize_sweep`: the reading of a diagram — motion per step (rest, periodic
  k, quasi-periodic, chaotic), where it changes, and the largest amplitudes.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError, Status
from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD, check_state
from ..engine._integrate import Config, Maxima, broadcast_params, run
from ..engine._shard import map_batch
from ..io._checkpoint import run_chunks
from ..model._cases import CASE_STATE
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System
from ._classify import classify_motions
from ._sweep import (
    SweepResult,
    _check_common,
    _check_values,
    _observables,
    _where_omega,
    common_keys,
    frequency_sweep,
)

# The paper's settings (Sec. 4.1, 4.2; the case A state is Fig. 121's, see docs/paper-notes.md).
PAPER_DEFAULTS = {
    "A": {"omega_start": 1.15, "omega_up": 1.70, "omega_down": 0.90, "ic": CASE_STATE["A"]},
    "B": {"omega_start": 1.11, "omega_up": 1.15, "omega_down": 1.00, "ic": CASE_STATE["B"]},
}


class BifurcationDiagram(eqx.Module):
    """A bifurcation diagram: forward and backward sweeps and/or a brute-force grid.

    **Fields:** `forward`, `backward`, `brute`: `SweepResult`s of one sweep each (axes `(S,)`),
    or `None` where not computed.
    """

    forward: SweepResult | None = None
    backward: SweepResult | None = None
    brute: SweepResult | None = None


def bifurcation_diagram(
    params: Params,
    y0,
    *,
    omega_start: float,
    omega_up: float,
    omega_down: float,
    points: int = 100,
    transient: int = 100,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    maxima: int = 8,
    lyapunov: bool = True,
    chunk: int = 10,
    devices: int | None = None,
    progress=None,
    checkpoint=None,
    system: System = OSCILLATOR,
) -> BifurcationDiagram:
    r"""Forward ($\omega_{start} \to \omega_{up}$) and backward ($\omega_{start} \to
    \omega_{down}$) phase-continuous sweeps from the same initial state, run as one batch.

    **Arguments:**

    - `params`: an unbatched `Params` (its `omega` is ignored).
    - `y0`: the initial state at $\omega_{start}$, `(4,)`.
    - `omega_start`, `omega_up`, `omega_down`: the sweep ends.
    - `points`: frequency steps per direction (both include $\omega_{start}$).
    - `maxima`: slots per excitation period for local maxima (panels a–c).
    - `lyapunov`: record $\lambda_1$ at every step (panel d).
    - the rest as in `frequency_sweep` (`system` included: the frequency swept is its
      `frequency` parameter).

    **Returns:** a `BifurcationDiagram` with `forward` and `backward`.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise InputError(f"points must be an integer >= 2, got {points!r}")
    y0 = check_state(y0, system=system)
    if y0.shape != (system.dim,):
        raise InputError(f"initial state must have shape ({system.dim},), got {y0.shape}")
    ends = [float(x) for x in (omega_start, omega_up, omega_down)]
    omegas = np.stack(
        [np.linspace(ends[0], ends[1], points), np.linspace(ends[0], ends[2], points)]
    )
    res = frequency_sweep(
        params,
        np.stack([y0, y0]),
        omegas,
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        method=method,
        maxima=maxima,
        lyapunov=lyapunov,
        devices=devices,
        progress=progress,
        checkpoint=checkpoint,
        chunk=chunk,
        system=system,
    )
    return BifurcationDiagram(forward=res.select(0), backward=res.select(1))


def _brute_chunk(params, y0, values, config, where, system=OSCILLATOR):
    params = broadcast_params(params, y0.shape[0])
    sol = run(eqx.tree_at(where, params, values), y0, config, system=system)
    return _observables(sol, config)


def brute_force_diagram(
    params: Params,
    y0,
    values,
    *,
    where=_where_omega,
    transient: int = 100,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    maxima: int = 8,
    lyapunov: bool = True,
    strobe: bool = True,
    bound: float = 100.0,
    chunk: int | None = None,
    devices: int | None = None,
    progress=None,
    checkpoint=None,
    system: System = OSCILLATOR,
) -> SweepResult:
    r"""Independent trajectories over a parameter grid, all in one batch (no state carried).

    **Arguments:**

    - `params`: an unbatched `Params`.
    - `y0`: the initial state of every trajectory, `(4,)`, or a set of initial states `(M, 4)`
      (each one run at every grid point).
    - `values`: the grid of the parameter picked by `where` (default $\omega$), `(S,)`.
    - `chunk`: trajectories per compiled batch (default: all of them in one batch); finished
      batches are reported to `progress(done, total)` (trajectories) and saved to
      `checkpoint`.
    - the rest as in `sweep_parameter`.

    **Returns:** a `SweepResult` with axes `(S,)` or `(M, S)` (`final` is the end of each
    trajectory; `status` its own health code).
    """
    n_chunk = chunk
    _check_common(transient, periods, steps_per_period, method, maxima, n_chunk or 1)
    params = system.check(params)
    values = _check_values(values, where)
    if values.ndim != 1:
        raise InputError(f"brute-force grid must have shape (S,), got {values.shape}")
    y0 = check_state(y0, system=system)
    d = system.dim
    if y0.ndim > 2:
        raise InputError(f"initial states must have shape ({d},) or (M, {d}), got {y0.shape}")
    frequency = where is _where_omega
    if frequency:
        where = system.frequency_of
    batch = y0.shape[:-1] + values.shape
    n = math.prod(batch)
    config = Config(
        steps_per_period=steps_per_period,
        transient=transient,
        periods=periods,
        method=method,
        maxima=maxima,
        rms=True,
        strobe=strobe,
        tangents=1 if lyapunov else 0,
        bound=float(bound),
    )
    dtype = jax.dtypes.canonicalize_dtype(float)
    ys = np.broadcast_to(y0[..., None, :], batch + (d,)).reshape(n, d)
    vs = np.broadcast_to(values, batch).reshape(n)
    size = n if n_chunk is None else min(n_chunk, n)

    def compute(i, _):
        sl = slice(i * size, (i + 1) * size)
        y_i, v_i = jnp.asarray(ys[sl], dtype), jnp.asarray(vs[sl], dtype)
        p_i = broadcast_params(params, v_i.shape[0])
        obs = map_batch(
            _brute_chunk, (p_i, y_i, v_i), devices=devices, static=(config, where, system)
        )
        return obs, None

    def rows(i):
        return min(n, (i + 1) * size) - i * size

    chunks = run_chunks(
        compute,
        math.ceil(n / size),
        checkpoint=checkpoint,
        progress=progress,
        units=rows,
        rows=rows,
    )
    arrays = {k: np.concatenate([c[k] for c in chunks])[:n] for k in common_keys(chunks)}
    arrays = {k: v.reshape(batch + v.shape[1:]) for k, v in arrays.items()}
    value = np.broadcast_to(values, batch).copy()
    omega = value if frequency else np.broadcast_to(np.asarray(system.frequency_of(params)), batch)
    mx = None
    if maxima:
        mx = Maxima(**{k: arrays[k] for k in ("u1", "u2_at_u1", "n1", "u2", "n2", "overflow")})
    return SweepResult(
        omega=omega,
        value=value,
        amplitude=arrays["amplitude"],
        final=arrays["final"],
        status=arrays["status"],
        strobe=arrays.get("strobe"),
        maxima=mx,
        lle=arrays.get("lle"),
        lle_error=arrays.get("lle_error"),
    )


def brute_force_steps(result: SweepResult, transient: int, periods: int, steps_per_period: int):
    """Number of integration steps a brute-force diagram took (all trajectories together)."""
    return int(np.asarray(result.status).size) * (transient + periods) * steps_per_period


# --------------------------------------------------------------------------------------------
# Reading a diagram.


def step_motions(result: SweepResult, **classify_options) -> list[tuple[str, int | None]]:
    """`classify_motion` at every step of a single sweep (strobe points and $\\lambda_1$).

    **Returns:** a list of `(motion, period)`; `"diverged"` for steps that failed.
    """
    if result.strobe is None:
        raise InputError("classifying the motion needs the stroboscopic record (strobe=True)")
    strobe = np.asarray(result.strobe)
    if strobe.ndim != 3:
        raise InputError("step_motions needs a single sweep; use select(i) on a batch")
    status = np.asarray(result.status)
    failed = np.isin(status, (Status.DIVERGED, Status.NONFINITE))
    if strobe.shape[1] < 2:
        return [("diverged", None) if s else ("unknown", None) for s in status.tolist()]
    out = [("diverged", None) if f else None for f in failed.tolist()]
    rest = np.flatnonzero(~failed)
    if rest.size:
        lle = None if result.lle is None else np.asarray(result.lle)[rest]
        err = None if result.lle_error is None else np.asarray(result.lle_error)[rest]
        found = classify_motions(strobe[rest], lle, lle_error=err, **classify_options)
        for i, m in zip(rest, found, strict=True):
            out[i] = m
    return out


def motion_label(motion: tuple[str, int | None]) -> str:
    """`("periodic", 2)` → `"periodic-2"`; other motions unchanged."""
    name, k = motion
    return f"{name}-{k}" if k else name


def summarize_sweep(result: SweepResult, jump: float = 0.1, **classify_options) -> dict:
    """What a single sweep shows: motion counts, where the motion changes, amplitude jumps.

    **Arguments:** `result` (one sweep); `jump`: a change of $a_1$ between neighbouring steps
    larger than this counts as a jump.

    **Returns:** a dict with `motions` (label → number of steps), `transitions` (a list of
    `{"omega": [before, after], "from", "to", "a1": [before, after]}` wherever the motion label
    changes, or $a_1$ jumps between two steps of the same periodic motion), `max_amplitude`
    `[a1, a2]`, `overflow_steps`, `status` counts and `labels` (one per step).
    """
    labels = [motion_label(m) for m in step_motions(result, **classify_options)]
    omega = np.asarray(result.value)
    a1 = np.asarray(result.amplitude)[:, 0]
    counts: dict[str, int] = {}
    for label in labels:
        counts[label] = counts.get(label, 0) + 1
    transitions = []
    for i in range(1, len(labels)):
        # A jump between two steps of the same periodic motion is a fold onto another branch;
        # inside chaotic or quasi-periodic windows a1 jumps all the time.
        regular = labels[i].startswith("periodic") or labels[i] == "rest"
        big = regular and abs(a1[i] - a1[i - 1]) > jump
        if labels[i] != labels[i - 1] or big:
            transitions.append(
                {
                    "omega": [float(omega[i - 1]), float(omega[i])],
                    "from": labels[i - 1],
                    "to": labels[i],
                    "a1": [float(a1[i - 1]), float(a1[i])],
                }
            )
    amp = np.asarray(result.amplitude)
    with np.errstate(invalid="ignore"):
        max_amp = [
            float(np.nanmax(amp[:, j])) if np.any(np.isfinite(amp[:, j])) else math.nan
            for j in range(amp.shape[1])
        ]
    overflow = 0 if result.maxima is None else int(np.sum(np.asarray(result.maxima.overflow)))
    from .._errors import status_counts

    return {
        "motions": counts,
        "transitions": transitions,
        "max_amplitude": max_amp,
        "overflow_steps": overflow,
        "status": status_counts(result.status),
        "labels": labels,
    }


__all__ = [
    "PAPER_DEFAULTS",
    "BifurcationDiagram",
    "bifurcation_diagram",
    "brute_force_diagram",
    "brute_force_steps",
    "step_motions",
    "summarize_sweep",
    "motion_label",
]

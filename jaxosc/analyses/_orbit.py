"""One trajectory examined in full: amplitudes, maxima, Poincaré sections, strobe, motion."""

import equinox as eqx
import numpy as np

from .._errors import InputError, Status
from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD, integrate
from ..engine._integrate import FIXED_METHODS
from ..engine._poincare import states_at_maxima
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System, velocity_components
from ._classify import classify_motion, lle_batch_error


class Orbit(eqx.Module):
    """A trajectory after its transient, with everything the orbit view shows.

    **Fields:**

    - `omega`: forcing frequency; `period`: $T = 2\\pi/\\omega$.
    - `ts` `(M,)`, `ys` `(M, 4)`, `accel` `(M, 2)`: the record at every step.
    - `amplitude` `(2,)`: √2·RMS of $u_1$, $u_2$ over the record.
    - `maxima_u1`, `maxima_u2`: event-located local maxima of $u_1$ and of $u_2$.
    - `at_u1_max`, `at_u2_max` `(K, 4)`: the full state at those instants (Poincaré sections).
    - `strobe` `(P, 4)`: the state once per excitation period.
    - `lle`: largest Lyapunov exponent per unit τ (NaN if not computed); `lle_running`: its
      running estimate after each period of the classification record; `lle_error`: its
      standard error from batch means of that record (`lle_batch_error`; NaN if not computed).
    - `motion` (`"rest"`, `"periodic"`, `"quasi-periodic"`, `"chaotic"`, `"diverged"`) and
      `motion_period` (k excitation periods, or `None`).
    - `final_state` `(4,)`, `status` (a `Status` code).
    """

    omega: float
    period: float
    ts: np.ndarray
    ys: np.ndarray
    accel: np.ndarray
    amplitude: np.ndarray
    maxima_u1: np.ndarray
    maxima_u2: np.ndarray
    at_u1_max: np.ndarray
    at_u2_max: np.ndarray
    strobe: np.ndarray
    lle: float
    lle_running: np.ndarray
    final_state: np.ndarray
    status: int
    motion: str = eqx.field(static=True)
    motion_period: int | None = eqx.field(static=True)
    lle_error: float = float("nan")


def analyse_orbit(
    params: Params,
    y0,
    *,
    transient: int = 100,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    lyapunov: bool = True,
    classify_options: dict | None = None,
    lle_periods: int = 1000,
    lle_steps_per_period: int = 800,
    system: System = OSCILLATOR,
) -> Orbit:
    """Integrate one trajectory and analyse its record.

    **Arguments:**

    - `params`: an unbatched `Params` (its `omega` is the forcing frequency).
    - `y0`: initial state $(u_1, u_1', u_2, u_2')$.
    - `transient`, `periods`: discarded and recorded excitation periods.
    - `steps_per_period`, `method`: as in `integrate`.
    - `lyapunov`: also compute the largest Lyapunov exponent (fixed-step methods only); it
      separates chaotic from quasi-periodic motion.
    - `classify_options`: thresholds passed to `classify_motion`.
    - `lle_periods`, `lle_steps_per_period`: the motion is classified (and `lle`, `lle_running`
      computed) on a separate record of `max(periods, lle_periods)` periods after the same
      transient at `max(steps_per_period, lle_steps_per_period)` steps per period: a
      quasi-periodic orbit's finite-time exponent decays only like $1/n$, and at 200 steps
      the friction's zero-velocity spikes are under-resolved (docs/lyapunov.md). Set
      `lle_periods=0` to classify the plotted record itself.
    - `system`: the `System` (default the paper's oscillator). The Poincaré sections at the
      maxima need a system written as (position, velocity) pairs; `omega` is its `frequency`.

    **Returns:** an `Orbit`.
    """
    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 2:
        raise InputError(f"periods must be an integer >= 2 to classify the motion, got {periods!r}")
    with_lle = lyapunov and method in FIXED_METHODS
    sol = integrate(
        params,
        y0,
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        method=method,
        rms=True,
        strobe=True,
        save_steps=True,
        lyapunov=1 if with_lle else 0,
        system=system,
    )
    ts, ys, accel = (np.asarray(x) for x in (sol.ts, sol.ys, sol.accel))
    status = int(sol.status)
    healthy = status in (Status.OK, Status.OVERFLOW)
    d = system.dim
    pairs = d % 2 == 0 and velocity_components(system) == tuple(range(1, d, 2))
    recorded = [c for c, _ in system.maxima]
    at_u1 = at_u2 = np.zeros((0, d))
    if healthy and pairs and recorded:
        _, at_u1 = states_at_maxima(ts, ys, accel, which=recorded[0])
        if len(recorded) > 1:
            _, at_u2 = states_at_maxima(ts, ys, accel, which=recorded[1])
    lle = float(np.asarray(sol.lyapunov)[0]) if with_lle else float("nan")
    running = np.asarray(sol.lyapunov_running)[:, 0] if with_lle else np.full(periods, np.nan)
    strobe = np.asarray(sol.strobe)
    classify_strobe = strobe
    if healthy and with_lle and lle_periods:
        long = integrate(
            params,
            y0,
            transient=transient,
            periods=max(periods, lle_periods),
            steps_per_period=max(steps_per_period, lle_steps_per_period),
            method=method,
            strobe=True,
            lyapunov=1,
            system=system,
        )
        if int(long.status) in (Status.OK, Status.OVERFLOW):
            lle = float(np.asarray(long.lyapunov)[0])
            running = np.asarray(long.lyapunov_running)[:, 0]
            classify_strobe = np.asarray(long.strobe)
    lle_error = float(lle_batch_error(running)) if with_lle else float("nan")
    if healthy:
        motion, k = classify_motion(
            classify_strobe,
            None if np.isnan(lle) else lle,
            lle_error=lle_error if with_lle else None,
            velocities=velocity_components(system),
            **(classify_options or {}),
        )
    else:
        motion, k = "diverged", None
    return Orbit(
        omega=float(np.asarray(system.frequency_of(params))),
        period=float(np.asarray(sol.period)),
        ts=ts,
        ys=ys,
        accel=accel,
        amplitude=np.asarray(sol.amplitude),
        maxima_u1=at_u1[:, recorded[0]] if recorded else np.zeros(0),
        maxima_u2=at_u2[:, recorded[1]] if len(recorded) > 1 else np.zeros(0),
        at_u1_max=at_u1,
        at_u2_max=at_u2,
        strobe=strobe,
        lle=lle,
        lle_running=running,
        final_state=np.asarray(sol.final),
        status=status,
        motion=motion,
        motion_period=k,
        lle_error=lle_error,
    )

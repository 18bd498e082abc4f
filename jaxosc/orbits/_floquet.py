r"""Periodic orbits of Eqs. (ndeqs) (or any `System`) by shooting, their Floquet multipliers
and amplitudes.

A `System`'s side of `_shooting`: the field is `system.field`, the period `system.period`
(the oscillator's $T = 2\pi/\omega$), the continuation parameter `system.frequency` (the
oscillator's $\omega$); every function takes `system=` (default the paper's oscillator).
Every function batches over any
leading shape of the parameters (e.g. a vector of $\omega$) and of the guesses (`vmap`), and
splits the batch over the local devices. The multipliers do not depend on the sampling phase.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..engine._integrate import FIXED_METHODS
from ..engine._shard import map_batch as _map_batch
from ..model._oscillator import OSCILLATOR, vector_field
from ..model._params import Params
from ..model._system import ParamLens, System
from ._shooting import (
    PeriodicOrbit as PeriodicOrbit,
    Shooting as Shooting,
    _check_period,
    _check_settings,
    _flow,
    _phase_field,
    multipliers_of,
    shoot_one,
    shoot_periodic_orbit as shoot_periodic_orbit,
)


def oscillator_period(params: Params):
    r"""The excitation period $T = 2\pi/\omega$ used throughout jaxosc.

    The stiffness $\cos 2\omega\tau$ itself repeats after $\pi/\omega$; a response at the
    frequency $\omega$ (principal parametric resonance, the CxA ansatz) repeats after $T$. So
    multipliers over $T$ are the squares of those over $\pi/\omega$, and a period doubling of
    the $\pi/\omega$ map (the trivial state entering the resonance tongue) shows here as a
    multiplier $+1$, a branch point.
    """
    return 2.0 * jnp.pi / params.omega


def omega_lens(params: Params):
    """The continuation parameter of the oscillator: $\\omega$."""
    return params.omega


def orbit_problem_parts(system, param: str | None = None):
    """`(field, period, lens)` of periodic orbits of `system` continued in `param` (default its
    `frequency`): the paper's oscillator in omega keeps its module-level functions (the same
    compiled and stored programs as always)."""
    param = system.frequency if param is None else param
    if system == OSCILLATOR:
        lens = omega_lens if param == "omega" else _lens(param)
        return vector_field, oscillator_period, lens
    return system.field, system.period, _lens(param)


_LENSES: dict = {}


def _lens(name):
    return _LENSES.setdefault(name, ParamLens(name))


def map_batch(fn, batched, *, devices=None, static=()):
    # optimistix runs inside: jit's automatic partitioning, not shard_map (see `map_batch`).
    return _map_batch(fn, batched, devices=devices, static=static, manual=False)


def _batch(params: Params, states, phase, system: System = OSCILLATOR):
    params = system.check(params)
    states = system.check_state(states, "guess")
    d = system.dim
    if not math.isfinite(float(np.max(np.abs(np.asarray(phase, float))))):
        raise InputError(f"phase must be finite, got {phase!r}")
    pshape = jnp.broadcast_shapes(*(jnp.shape(x) for x in jax.tree_util.tree_leaves(params)))
    batch = jnp.broadcast_shapes(pshape, states.shape[:-1], np.shape(phase))
    n = math.prod(batch)
    y = jnp.broadcast_to(jnp.asarray(states, float), batch + (d,)).reshape(n, d)
    p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x), batch).reshape(n), params)
    ph = jnp.broadcast_to(jnp.asarray(phase, float), batch).reshape(n)
    return batch, p, y, ph


def _shoot_batch(params, guesses, phases, k, config, settle, solver, system=OSCILLATOR):
    one = lambda p, y, ph: shoot_one(
        system.field, system.period, system.frequency_of, k, config, y, p, ph, settle, solver
    )
    return jax.vmap(one)(params, guesses, phases)


def find_periodic_orbit(
    params: Params,
    guess,
    *,
    period: int = 1,
    phase: float = 0.0,
    settle: int = 0,
    steps_per_period: int = 400,
    method: str = "rk4",
    config: Shooting | None = None,
    fallback: bool = True,
    devices: int | None = None,
    system: System = OSCILLATOR,
    **settings,
) -> PeriodicOrbit:
    r"""Periodic orbits of Eqs. (ndeqs) by shooting: roots of $\varphi_{kT}(y_0) - y_0$.

    **Arguments:**

    - `params`: a `Params`; any leaf may carry a batch shape (e.g. a vector of `omega`).
    - `guess`: starting state(s) $(u_1, u_1', u_2, u_2')$ at $\tau = $ `phase`$\cdot 2\pi/\omega$,
      `(4,)` or `(*batch, 4)`, broadcast against the parameters (one guess per frequency, or many
      guesses at one frequency).
    - `period`: $k$, orbit period in excitation periods $T = 2\pi/\omega$.
    - `phase`: sampling phase (fraction of $T$); the multipliers do not depend on it.
    - `settle`: periods integrated from the guess before Newton.
    - `steps_per_period`, `method`: integration of the state and the monodromy (see
      `Shooting`; with the paper's friction smoothing $\alpha = 10^3$ see docs/floquet.md for
      the resolution multipliers need). Other `Shooting` fields may be passed as keywords, or
      a whole `config`.
    - `fallback`: guesses on which Newton fails are solved again by Levenberg–Marquardt
      (robust from the rough guesses averaging gives for strongly unstable orbits).
    - `devices`: shard the batch over this many local devices (default all).
    - `system`: the `System` (default the paper's oscillator): `params` its parameters, states
      of `system.dim` components, periods its forcing periods, `parameter` its `frequency`.

    **Returns:** a `PeriodicOrbit` with the batch shape in front.
    """
    k = _check_period(period)
    config = _check_settings(config, steps_per_period, method, settings)
    settle = int(settle)
    if settle < 0:
        raise InputError(f"settle must be >= 0, got {settle}")
    batch, p, y0, ph = _batch(params, guess, phase, system)
    y, M, res, ok, iters = (
        np.array(x)
        for x in map_batch(
            _shoot_batch,
            (p, y0, ph),
            devices=devices,
            static=(k, config, settle, "newton", system),
        )
    )
    failed = np.flatnonzero(~ok)
    if fallback and failed.size:
        sub = lambda x: jnp.asarray(x)[failed]
        again = map_batch(
            _shoot_batch,
            (jax.tree_util.tree_map(sub, p), sub(y0), sub(ph)),
            devices=devices,
            static=(k, config, settle, "lm", system),
        )
        for arr, new in zip((y, M, res, ok, iters), again, strict=True):
            arr[failed] = np.asarray(new)
    reshape = lambda x: np.asarray(x).reshape(batch + np.shape(x)[1:])
    return PeriodicOrbit(
        state=reshape(y),
        parameter=reshape(system.frequency_of(p)),
        base_period=reshape(system.period(p)),
        phase=reshape(ph),
        monodromy=reshape(M),
        multipliers=multipliers_of(reshape(M)),
        residual=reshape(res),
        converged=reshape(ok),
        iterations=reshape(iters),
        period=k,
    )


# Default tolerance on the multipliers' moduli (`resolve_multipliers`), and how many times the
# resolution may be doubled to reach it.
MULTIPLIER_TOL = 1e-4
MAX_REFINEMENTS = 3


@dataclasses.dataclass(frozen=True)
class ResolvedOrbit:
    r"""A periodic orbit at the resolution its multipliers were resolved at.

    **Fields:** `orbit` (the `PeriodicOrbit` at the finest resolution computed); `config`
    (its `Shooting`); `error` (the estimated error of its moduli $|\mu_i|$: their largest
    change from the resolution before; NaN where only one was computed); `resolved`
    (`error <= tol`); `tol`; `history` (tuple of `(steps_per_period or ode_rtol, spectral
    radius)`, one per resolution computed); `chosen` (the coarsest `Shooting` whose moduli
    are within `tol` by the estimate, where resolved: what further work on the orbit, a
    continuation, needs; else `config`) and `chosen_orbit` (the orbit at `chosen`)."""

    orbit: PeriodicOrbit
    config: Shooting
    error: float
    resolved: bool
    tol: float
    history: tuple
    chosen: Shooting
    chosen_orbit: PeriodicOrbit

    def to_json(self) -> dict:
        fixed = self.config.method in FIXED_METHODS
        return {
            "multiplier_error": float(self.error),
            "multipliers_resolved": bool(self.resolved),
            "multiplier_tolerance": float(self.tol),
            "resolutions": [
                {("steps_per_period" if fixed else "ode_rtol"): r, "spectral_radius": float(m)}
                for r, m in self.history
            ],
        }


def _finer(config: Shooting) -> Shooting:
    """Twice the steps (fixed-step methods), or tolerances 100 times tighter (adaptive)."""
    if config.method in FIXED_METHODS:
        return dataclasses.replace(config, steps_per_period=2 * config.steps_per_period)
    return dataclasses.replace(
        config, ode_rtol=config.ode_rtol / 100, ode_atol=config.ode_atol / 100
    )


def resolve_multipliers(
    params: Params,
    orbit: PeriodicOrbit,
    *,
    config: Shooting,
    tol: float = MULTIPLIER_TOL,
    max_refinements: int = MAX_REFINEMENTS,
    system: System = OSCILLATOR,
) -> ResolvedOrbit:
    r"""The Floquet multipliers of one converged orbit to `tol` in modulus, by refinement.

    The orbit is shot again from its state at twice the steps per period (fixed-step
    methods; adaptive ones: `ode_rtol`, `ode_atol` divided by 100), and the moduli of the
    multipliers at the two resolutions compared; this repeats, at most `max_refinements`
    times, until their largest change is at most `tol`. The finest orbit is the result and
    the last change its error estimate: the error of the coarser of the two, which the finer
    one's is below where the scheme converges. (With the paper's friction smoothing
    $\alpha = 10^3$ the fixed-step map converges erratically, not at the scheme's order, so
    Richardson extrapolation would not be safe; the plain difference is.)

    **Arguments:** `params` (unbatched), `orbit` (from `find_periodic_orbit` with `config`,
    unbatched), `tol` (0: no refinement, the error NaN), `max_refinements`, `system`.

    **Returns:** a `ResolvedOrbit`. An orbit that did not converge is returned as it is
    (error NaN, not resolved).
    """
    tol = float(tol)
    if not (math.isfinite(tol) and tol >= 0):
        raise InputError(f"the multiplier tolerance must be finite and >= 0, got {tol!r}")
    key = lambda c: c.steps_per_period if c.method in FIXED_METHODS else c.ode_rtol  # noqa: E731
    history = [(key(config), float(orbit.spectral_radius))]
    if tol == 0 or not bool(orbit.converged):
        return ResolvedOrbit(orbit, config, math.nan, False, tol, tuple(history), config, orbit)
    error, chosen, chosen_orbit = math.nan, config, orbit
    for _ in range(int(max_refinements)):
        fine_config = _finer(config)
        fine = find_periodic_orbit(
            params,
            orbit.state,
            period=orbit.period,
            phase=float(orbit.phase),
            config=fine_config,
            system=system,
        )
        if not bool(fine.converged):
            break
        error = float(np.max(np.abs(np.abs(fine.multipliers) - np.abs(orbit.multipliers))))
        history.append((key(fine_config), float(fine.spectral_radius)))
        chosen, chosen_orbit = config, orbit  # the coarser of the pair: within `error`
        orbit, config = fine, fine_config
        if error <= tol:
            break
    resolved = math.isfinite(error) and error <= tol
    if not resolved:
        chosen, chosen_orbit = config, orbit
    return ResolvedOrbit(orbit, config, error, resolved, tol, tuple(history), chosen, chosen_orbit)


def _monodromy_batch(params, states, phases, k, config, system=OSCILLATOR):
    g = _phase_field(system.field, system.period, system.frequency_of, k)
    one = lambda p, y, ph: _flow(g, k, config, y, system.frequency_of(p), p, ph, "monodromy")
    return jax.vmap(one)(params, states, phases)


def monodromy_matrix(
    params: Params,
    state,
    *,
    period: int = 1,
    phase: float = 0.0,
    steps_per_period: int = 400,
    method: str = "rk4",
    config: Shooting | None = None,
    devices: int | None = None,
    system: System = OSCILLATOR,
):
    r"""$\varphi_{kT}(y_0)$ and $M = \partial\varphi_{kT}/\partial y_0$ of Eqs. (ndeqs) at given
    states (need not be periodic), from the variational equation integrated with the state.

    **Returns:** `(final_state (*batch, n), monodromy (*batch, n, n))`, `n = system.dim` (4).
    """
    k = _check_period(period)
    config = _check_settings(config, steps_per_period, method, {})
    batch, p, y, ph = _batch(params, state, phase, system)
    y1, M = map_batch(_monodromy_batch, (p, y, ph), devices=devices, static=(k, config, system))
    d = system.dim
    return (np.asarray(y1).reshape(batch + (d,)), np.asarray(M).reshape(batch + (d, d)))


def floquet_multipliers(params: Params, state, **kwargs) -> np.ndarray:
    r"""Floquet multipliers (eigenvalues of the monodromy $M$ over $k$ periods) at given states.

    The state should lie on a periodic orbit (e.g. `find_periodic_orbit(...).state`); keyword
    arguments as in `monodromy_matrix`. **Returns:** complex `(*batch, 4)`, by decreasing modulus.
    """
    return multipliers_of(monodromy_matrix(params, state, **kwargs)[1])


def _amplitudes_batch(params, states, phases, k, spp, system=OSCILLATOR):
    from ..engine._integrate import Config, run

    T = system.period(params)
    sol = run(
        params,
        states,
        Config(steps_per_period=spp, periods=k, rms=True, save_steps=True),
        t0=phases * T,
        system=system,
    )
    rec = [c for c, _ in system.maxima]
    u = sol.ys[:, :-1, rec]  # (N, k*spp, m), one sample per step over k periods
    wt = system.frequency_of(params)[:, None] * sol.ts[:, :-1]
    c = jnp.mean(u * jnp.exp(-1j * wt)[:, :, None], axis=1)
    return sol.amplitude, 2.0 * jnp.abs(c), jnp.max(jnp.abs(u), axis=1), c


def orbit_amplitudes(
    params: Params,
    states,
    *,
    period: int = 1,
    phase=0.0,
    steps_per_period: int = 400,
    chunk: int = 64,
    system: System = OSCILLATOR,
) -> dict:
    r"""Amplitudes of periodic orbits of Eqs. (ndeqs), over one orbit period $kT$.

    **Arguments:** `params` (leaves scalar or `(N,)`, e.g. `omega` along a branch), `states`
    `(N, 4)` on the orbits at $\tau = $ `phase`$\cdot T$, the orbit period `period`, the
    resolution, and `chunk` (orbits per compiled batch).

    **Returns:** `{"rms": (N, 2)}` √2·RMS of $(u_1, u_2)$ (as the paper's RK sweeps),
    `"harmonic"` (the amplitude $2|c_1|$ of the $e^{i\omega\tau}$ Fourier component, what CxA's
    $a_j = 2|A_j|$ approximates), `"peak"` ($\max|u_j|$), `"complex"` (the complex
    coefficient $c_j$ itself, $u_j \approx c_je^{i\omega\tau} + c.c.$, comparable with CxA's
    $A_j$). For another `system`: the components of `system.maxima`, the Fourier component at
    its `frequency` parameter.
    """
    k = _check_period(period)
    states = np.asarray(states, float).reshape(-1, system.dim)
    n = states.shape[0]
    good = np.all(np.isfinite(states), axis=1)
    clean = np.where(good[:, None], states, 0.0)
    phases = np.broadcast_to(np.asarray(phase, float), (n,))
    out = {"rms": [], "harmonic": [], "peak": [], "complex": []}
    for lo in range(0, n, chunk):
        sl = slice(lo, min(lo + chunk, n))
        # every chunk padded to `chunk` rows: one compiled function for any number of orbits
        rows = np.minimum(np.arange(sl.start, sl.start + chunk), sl.stop - 1)
        part = jax.tree_util.tree_map(
            lambda x, r=rows: jnp.asarray(x)[r] if jnp.ndim(x) else x, params
        )
        _, p, y, ph = _batch(part, clean[rows], phases[rows], system)
        res = map_batch(_amplitudes_batch, (p, y, ph), static=(k, steps_per_period, system))
        m = sl.stop - sl.start
        for key, val in zip(("rms", "harmonic", "peak", "complex"), res, strict=True):
            out[key].append(np.where(good[sl, None], np.asarray(val)[:m], np.nan))
    m = len(system.maxima)
    return {key: np.concatenate(v, axis=0) if v else np.zeros((0, m)) for key, v in out.items()}


def orbit_trajectory(
    params: Params,
    state,
    *,
    period: int = 1,
    phase: float = 0.0,
    steps_per_period: int = 400,
    system: System = OSCILLATOR,
):
    r"""One orbit period $kT$ of Eqs. (ndeqs) from `state` at $\tau = $ `phase`$\cdot T$ (for
    figures). **Returns:** `(ts (M,), ys (M, 4))`, $M = k\cdot$`steps_per_period`$ + 1$."""
    from ..engine._integrate import Config, run

    k = _check_period(period)
    _, p, y, ph = _batch(params, state, phase, system)
    sol = run(
        p,
        y[:1],
        Config(steps_per_period=steps_per_period, periods=k, save_steps=True),
        t0=ph[:1] * system.period(p)[:1],
        system=system,
    )
    return np.asarray(sol.ts[0]), np.asarray(sol.ys[0])

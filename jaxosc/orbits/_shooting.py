r"""Shooting for periodic orbits of any periodic vector field, with Floquet multipliers.

A $kT$-periodic orbit of a $T$-periodic vector field $y' = f(t, y)$ is a root of the shooting
residual $R(y_0) = \varphi_{kT}(y_0) - y_0$, where $\varphi$ is the flow from the sampling time
$t_0$ (a fraction `phase` of the period $T$). Its Jacobian is $M - I$ with the monodromy matrix
$M = \partial\varphi_{kT}/\partial y_0$, whose eigenvalues are the Floquet multipliers: the
orbit is asymptotically stable when all of them lie inside the unit circle.

How it is computed:

- time is rescaled to $s \in [0, 1]$ over the $k$ periods, $t = (\text{phase} + ks)\,T(\lambda)$,
  so a parameter $\lambda$ that changes $T$ (the forcing frequency $\omega$) enters the vector
  field smoothly and $\partial\varphi/\partial\lambda$ is one more column of the variational
  equation; this is what pseudo-arclength continuation in $\omega$ needs;
- the variational equation $\Phi' = J\Phi$ (plus the $\lambda$ column) is integrated together
  with the state, with the same Runge–Kutta stages (fixed step, `rk4`/`rk8`) or inside one
  error-controlled diffrax solve whose controller also sees the tangent error (`tsit5`,
  `dopri5`, `dopri8`); $J$ is the exact Jacobian of the vector field (`jax.jacfwd` of the field,
  never of a solve). At a fixed step this $M$ is the exact derivative of the discrete map;
- Newton's method is optimistix's, on a residual whose `custom_jvp` supplies $(M - I)\dot y +
  (\partial\varphi/\partial\lambda)\dot\lambda$, so each Newton step costs one integration;
  Levenberg–Marquardt (optimistix) is the fallback for rough guesses.

`_floquet` applies this to Eqs. (ndeqs); `_po_continuation` continues the orbits.
"""

import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax import lax

from .._errors import InputError
from .._stored import stored_jit
from ..engine._adaptive import solve_adaptive
from ..engine._integrate import FIXED_METHODS, METHODS, get_scheme
from ..engine._schemes import explicit_rk_step
from ..engine._shard import bucket as bucket


class Shooting(eqx.Module):
    """Numerical settings of shooting and of the monodromy (all static).

    **Fields:**

    - `steps_per_period`: fixed steps per excitation period (initial step for adaptive solves).
    - `method`: `"rk4"`, `"rk8"` (fixed step) or `"tsit5"`, `"dopri5"`, `"dopri8"` (adaptive).
    - `rtol`, `atol`: Newton termination (optimistix Cauchy test: step below `atol + rtol|y|`,
      residual below `atol`).
    - `max_iterations`: Newton iterations before giving up (Levenberg–Marquardt: four times
      as many).
    - `ode_rtol`, `ode_atol`, `ode_max_steps`: step control of the adaptive methods.
    - `bound`: an iterate with some $|y_i|$ above this counts as diverged.
    """

    steps_per_period: int = eqx.field(static=True, default=400)
    method: str = eqx.field(static=True, default="rk4")
    rtol: float = eqx.field(static=True, default=1e-10)
    atol: float = eqx.field(static=True, default=1e-10)
    max_iterations: int = eqx.field(static=True, default=40)
    ode_rtol: float = eqx.field(static=True, default=1e-10)
    ode_atol: float = eqx.field(static=True, default=1e-12)
    ode_max_steps: int = eqx.field(static=True, default=200_000)
    bound: float = eqx.field(static=True, default=100.0)

    def __check_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        for name in ("steps_per_period", "max_iterations", "ode_max_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"{name} must be a positive integer, got {value!r}")
        if self.steps_per_period < 4:
            raise InputError(f"steps_per_period must be at least 4, got {self.steps_per_period}")
        for name in ("rtol", "atol", "ode_rtol", "ode_atol", "bound"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be positive and finite, got {value!r}")


_JITTED: dict = {}  # compiled functions, keyed by the static problem and settings


# --------------------------------------------------------------------------------------------
# The flow over k periods with its variational equation, in rescaled time s in [0, 1].


def _phase_field(field, period, where, k):
    def g(s, y, lam, args, phase):
        a = args if where is None else eqx.tree_at(where, args, lam)
        T = period(a)
        return k * T * field((phase + k * s) * T, y, a)

    return g


def _rhs(g, lam, args, phase, mode):
    """Right-hand side of the state (`mode="state"`), with $\\Phi$ (`"monodromy"`), or with
    $\\Phi$ and the parameter column (`"param"`)."""
    if mode == "state":
        return lambda s, y, P: (g(s, y, lam, args, phase), P)
    if mode == "monodromy":

        def rhs(s, y, P):
            gy = lambda y_: g(s, y_, lam, args, phase)
            J, f = jax.jacfwd(lambda y_: (gy(y_), gy(y_)), has_aux=True)(y)
            return f, J @ P

        return rhs

    def rhs_param(s, y, P):
        n = y.shape[-1]
        gw = lambda w: g(s, w[:n], w[n], args, phase)
        w = jnp.concatenate([y, jnp.reshape(lam, (1,)).astype(y.dtype)])
        J, f = jax.jacfwd(lambda w_: (gw(w_), gw(w_)), has_aux=True)(w)
        forcing = jnp.concatenate([jnp.zeros((n, n), y.dtype), J[:, n:]], axis=1)
        return f, J[:, :n] @ P + forcing

    return rhs_param


def _rk_flow(scheme, rhs, y0, P0, steps):
    h = 1.0 / steps

    def step(i, carry):
        s = i * h
        stage = lambda j, cj, z: (rhs(s + cj * h, *z), None)
        return explicit_rk_step(scheme, h, carry, stage)[0]

    return lax.fori_loop(0, steps, step, (y0, P0))


def _adaptive_flow(method, rhs, y0, P0, steps, config):
    (y1, P1), ok = solve_adaptive(
        lambda s, z, _: rhs(s, *z),
        (y0, P0),
        0.0,
        1.0,
        1.0 / steps,
        None,
        method=method,
        rtol=config.ode_rtol,
        atol=config.ode_atol,
        max_steps=config.ode_max_steps,
    )
    return jnp.where(ok, y1[0], jnp.nan), jnp.where(ok, P1[0], jnp.nan)


def _flow(g, k, config, y0, lam, args, phase, mode):
    """$(\\varphi_{kT}(y_0), \\Phi)$ with $\\Phi$ `(n, n)` or `(n, n+1)` (mode `"param"`)."""
    y0 = jnp.asarray(y0)
    n = y0.shape[-1]
    cols = n + 1 if mode == "param" else n
    P0 = jnp.eye(n, cols, dtype=y0.dtype) if mode != "state" else jnp.zeros((0,), y0.dtype)
    rhs = _rhs(g, lam, args, phase, mode)
    steps = k * config.steps_per_period
    if config.method in FIXED_METHODS:
        y1, P1 = _rk_flow(get_scheme(config.method), rhs, y0, P0, steps)
    else:
        y1, P1 = _adaptive_flow(config.method, rhs, y0, P0, steps, config)
    healthy = jnp.all(jnp.isfinite(y1)) & (jnp.max(jnp.abs(y1)) <= config.bound)
    return jnp.where(healthy, y1, jnp.nan), jnp.where(healthy, P1, jnp.nan)


def make_residual(g, k, config, with_param):
    r"""The shooting residual $R(y, \lambda) = \varphi_{kT}(y) - y$ with a `custom_jvp` whose
    tangent is $(M - I)\dot y\ (+\ \partial_\lambda\varphi\,\dot\lambda$ if `with_param`).

    The derivative with respect to the other fields of `args` is not provided (treated as 0).
    """

    @jax.custom_jvp
    def residual(y, lam, args, phase):
        y1, _ = _flow(g, k, config, y, lam, args, phase, "state")
        return y1 - y

    @residual.defjvp
    def _jvp(primals, tangents):
        y, lam, args, phase = primals
        dy, dlam = tangents[0], tangents[1]
        mode = "param" if with_param else "monodromy"
        y1, P = _flow(g, k, config, y, lam, args, phase, mode)
        n = y.shape[-1]
        out = P[:, :n] @ dy - dy
        if with_param:
            out = out + P[:, n] * dlam
        return y1 - y, out

    return residual


def newton(fn, x0, args, config: Shooting):
    """optimistix Newton on `fn(x, args)`; returns `(x, successful, iterations)`."""
    sol = optx.root_find(
        fn,
        optx.Newton(rtol=config.rtol, atol=config.atol),
        x0,
        args,
        max_steps=config.max_iterations,
        throw=False,
    )
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    return sol.value, ok, sol.stats["num_steps"]


def levenberg_marquardt(fn, x0, args, config: Shooting):
    r"""optimistix Levenberg–Marquardt on $\|$`fn`$\|^2$ (the fallback for guesses Newton
    cannot use: a trust region instead of full steps); returns `(x, successful, iterations)`."""
    sol = optx.least_squares(
        fn,
        optx.LevenbergMarquardt(rtol=config.rtol, atol=config.atol),
        x0,
        args,
        max_steps=4 * config.max_iterations,
        throw=False,
    )
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    return sol.value, ok, sol.stats["num_steps"]


def shoot_one(field, period, where, k, config, guess, args, phase, settle=0, solver="newton"):
    """One periodic orbit by shooting (traceable; `vmap` it for batches), with Newton or
    (`solver="lm"`) Levenberg–Marquardt. A root counts as converged when the solver succeeded
    and the residual is at most `1e3 * config.atol`.

    **Returns:** `(state, monodromy, residual, converged, iterations)`.
    """
    g = _phase_field(field, period, where, k)
    lam = jnp.asarray(0.0) if where is None else where(args)
    y = jnp.asarray(guess, float)
    if settle:
        y = lax.fori_loop(
            0, settle, lambda i, y_: _flow(g, k, config, y_, lam, args, phase, "state")[0], y
        )
        y = jnp.where(jnp.all(jnp.isfinite(y)), y, jnp.asarray(guess, float))
    residual = make_residual(g, k, config, with_param=False)
    fn = lambda y_, a: residual(y_, lam, lax.stop_gradient(a), phase)
    y, ok, iters = (levenberg_marquardt if solver == "lm" else newton)(fn, y, args, config)
    y1, M = _flow(g, k, config, y, lam, args, phase, "monodromy")
    res = jnp.max(jnp.abs(y1 - y))
    ok = ok & (res <= 1e3 * config.atol)
    return y, M, res, ok, iters


# --------------------------------------------------------------------------------------------
# Results.


def sort_multipliers(mult):
    """Multipliers sorted by decreasing modulus (then by argument), NaN rows kept NaN."""
    mult = np.asarray(mult)
    key = -np.abs(mult) + 1e-12 * np.angle(mult)
    order = np.argsort(np.where(np.isfinite(key), key, np.inf), axis=-1)
    return np.take_along_axis(mult, order, axis=-1)


def multipliers_of(monodromy):
    """Floquet multipliers (eigenvalues of the monodromy, NumPy on the host), `(..., n)` complex,
    sorted by decreasing modulus; NaN where the monodromy is not finite."""
    M = np.asarray(monodromy, dtype=float)
    shape = M.shape[:-2]
    flat = M.reshape((-1,) + M.shape[-2:])
    out = np.full(flat.shape[:-1], np.nan + 0j)
    good = np.all(np.isfinite(flat), axis=(-2, -1))
    if np.any(good):
        out[good] = np.linalg.eigvals(flat[good])
    return sort_multipliers(out.reshape(shape + (M.shape[-1],)))


class PeriodicOrbit(eqx.Module):
    r"""Periodic orbits found by shooting, with their Floquet multipliers (any batch shape).

    **Fields:**

    - `state`: the orbit's state at the sampling time $t_0 = \text{phase}\cdot T$, `(*batch, n)`
      (for the oscillator $(u_1, u_1', u_2, u_2')$ at $\tau = t_0$).
    - `parameter`: the continuation parameter (for the oscillator, $\omega$), `(*batch,)`.
    - `base_period`: the excitation period $T$ (oscillator: $2\pi/\omega$), `(*batch,)`.
    - `phase`: sampling phase as a fraction of $T$, `(*batch,)`.
    - `monodromy`: $M = \partial\varphi_{kT}/\partial y_0$, `(*batch, n, n)`.
    - `multipliers`: eigenvalues of $M$, complex, by decreasing modulus, `(*batch, n)`.
    - `residual`: $\|\varphi_{kT}(y) - y\|_\infty$ at `state`, `(*batch,)`.
    - `converged`: the solver converged to a finite orbit with residual at most `1e3 * atol`,
      `(*batch,)`; `iterations` it used.
    - `period`: $k$, the orbit's period in excitation periods (static).
    """

    state: np.ndarray
    parameter: np.ndarray
    base_period: np.ndarray
    phase: np.ndarray
    monodromy: np.ndarray
    multipliers: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    period: int = eqx.field(static=True, default=1)

    @property
    def spectral_radius(self) -> np.ndarray:
        """Largest multiplier modulus, `(*batch,)` (NaN where not converged)."""
        r = np.abs(self.multipliers[..., 0])
        return np.where(self.converged, r, np.nan)

    @property
    def stable(self) -> np.ndarray:
        """Converged and every multiplier strictly inside the unit circle, `(*batch,)`."""
        return np.asarray(self.converged) & (np.abs(self.multipliers[..., 0]) < 1.0)


def _check_period(period) -> int:
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise InputError(
            f"period (number of excitation periods k) must be an integer >= 1, got {period!r}"
        )
    return int(period)


def _check_settings(config, steps_per_period, method, kwargs):
    if config is None:
        return Shooting(steps_per_period=steps_per_period, method=method, **kwargs)
    if not isinstance(config, Shooting):
        raise InputError(f"config must be a Shooting, got {type(config).__name__}")
    return config


def shoot_periodic_orbit(
    field: Callable,
    period: Callable,
    guess,
    args,
    *,
    k: int = 1,
    phase: float = 0.0,
    where: Callable | None = None,
    settle: int = 0,
    config: Shooting | None = None,
) -> PeriodicOrbit:
    r"""A $kT$-periodic orbit of a generic $T$-periodic field $y' = f(t, y, \text{args})$.

    **Arguments:**

    - `field`: `field(t, y, args) -> dy/dt`, `y` of shape `(n,)`.
    - `period`: `period(args) -> T`, the field's period in $t$.
    - `guess`: starting state `(n,)` at $t_0 = $ `phase`$\cdot T$.
    - `args`: parameters (a pytree); `where(args)` picks the parameter reported as
      `parameter` (default none: 0).
    - `k`: period of the orbit in units of $T$; `settle`: plain periods integrated from the guess
      before Newton (helps reach an attracting orbit).
    - `config`: a `Shooting` (default `Shooting()`).

    **Returns:** an unbatched `PeriodicOrbit`.
    """
    k = _check_period(k)
    config = config or Shooting()
    key = ("shoot", field, period, where, k, config, settle)
    if key not in _JITTED:
        one = lambda y, a, ph: shoot_one(field, period, where, k, config, y, a, ph, settle)  # noqa: E731
        _JITTED[key] = stored_jit(one, identity=key, fallback=eqx.filter_jit(one))
    y, M, res, ok, iters = _JITTED[key](jnp.asarray(guess, float), args, jnp.asarray(phase, float))
    lam = 0.0 if where is None else where(args)
    return PeriodicOrbit(
        state=np.asarray(y),
        parameter=np.asarray(lam, float),
        base_period=np.asarray(period(args), float),
        phase=np.asarray(phase, float),
        monodromy=np.asarray(M),
        multipliers=multipliers_of(M),
        residual=np.asarray(res),
        converged=np.asarray(ok),
        iterations=np.asarray(iters),
        period=k,
    )

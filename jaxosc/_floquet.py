r"""Periodic orbits of the full equations by shooting, and their Floquet multipliers.

A $kT$-periodic orbit of a $T$-periodic vector field $y' = f(t, y)$ is a root of the shooting
residual $R(y_0) = \varphi_{kT}(y_0) - y_0$, where $\varphi$ is the flow from the sampling time
$t_0$ (a fraction `phase` of the excitation period $T$). Its Jacobian is $M - I$ with the
monodromy matrix $M = \partial\varphi_{kT}/\partial y_0$, whose eigenvalues are the Floquet
multipliers: the orbit is asymptotically stable when all of them lie inside the unit circle.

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
  (\partial\varphi/\partial\lambda)\dot\lambda$, so each Newton step costs one integration.

The generic functions take any `field(t, y, args)` with a period `period(args)`; the oscillator
functions (`find_periodic_orbit`, `floquet_multipliers`) use Eqs. (ndeqs) with $T = 2\pi/\omega$,
batch over any leading shape of the parameters and guesses (`vmap`), and shard over devices.
"""

import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax import lax

from ._eom import vector_field
from ._errors import InputError
from ._integrate import FIXED_METHODS, METHODS, get_scheme
from ._params import Params
from ._shard import resolve_devices


class Shooting(eqx.Module):
    """Numerical settings of shooting and of the monodromy (all static).

    **Fields:**

    - `steps_per_period`: fixed steps per excitation period (initial step for adaptive solves).
    - `method`: `"rk4"`, `"rk8"` (fixed step) or `"tsit5"`, `"dopri5"`, `"dopri8"` (adaptive).
    - `rtol`, `atol`: Newton termination (optimistix Cauchy test: step below `atol + rtol|y|`,
      residual below `atol`).
    - `max_iterations`: Newton iterations before giving up.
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

    def combine(base, coeffs, ks, m):
        acc = None
        for cj, kj in zip(coeffs, ks, strict=False):
            if cj != 0.0:
                acc = cj * kj[m] if acc is None else acc + cj * kj[m]
        return base if acc is None else base + h * acc

    def step(i, carry):
        y, P = carry
        s = i * h
        ks = []
        for ci, ai in zip(scheme.c, scheme.a, strict=True):
            ks.append(rhs(s + ci * h, combine(y, ai, ks, 0), combine(P, ai, ks, 1)))
        return combine(y, scheme.b, ks, 0), combine(P, scheme.b, ks, 1)

    return lax.fori_loop(0, steps, step, (y0, P0))


def _adaptive_flow(method, rhs, y0, P0, steps, config):
    import diffrax

    solver = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8}[method]
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda s, z, _: rhs(s, *z)),
        solver(),
        t0=0.0,
        t1=1.0,
        dt0=1.0 / steps,
        y0=(y0, P0),
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=config.ode_rtol, atol=config.ode_atol),
        max_steps=config.ode_max_steps,
        throw=False,
    )
    ok = sol.result == diffrax.RESULTS.successful
    y1, P1 = sol.ys[0][0], sol.ys[1][0]
    return jnp.where(ok, y1, jnp.nan), jnp.where(ok, P1, jnp.nan)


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


def shoot_one(field, period, where, k, config, guess, args, phase, settle=0):
    """One periodic orbit by Newton shooting (traceable; `vmap` it for batches).

    **Returns:** `(state, monodromy, residual, converged, iterations)`.
    """
    g = _phase_field(field, period, where, k)
    lam = jnp.asarray(0.0) if where is None else where(args)
    y = jnp.asarray(guess, float)
    if settle:
        y = lax.fori_loop(0, settle, lambda i, y_: _flow(g, k, config, y_, lam, args, phase,
                                                         "state")[0], y)  # fmt: skip
        y = jnp.where(jnp.all(jnp.isfinite(y)), y, jnp.asarray(guess, float))
    residual = make_residual(g, k, config, with_param=False)
    fn = lambda y_, a: residual(y_, lam, lax.stop_gradient(a), phase)
    y, ok, iters = newton(fn, y, args, config)
    y1, M = _flow(g, k, config, y, lam, args, phase, "monodromy")
    res = jnp.max(jnp.abs(y1 - y))
    ok = ok & jnp.isfinite(res)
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
    - `converged`: Newton converged to a finite orbit, `(*batch,)`; `iterations` used.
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
        raise InputError(f"period (number of excitation periods k) must be an integer >= 1, "
                         f"got {period!r}")  # fmt: skip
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
        _JITTED[key] = eqx.filter_jit(
            lambda y, a, ph: shoot_one(field, period, where, k, config, y, a, ph, settle)
        )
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


# --------------------------------------------------------------------------------------------
# The oscillator (Eqs. ndeqs), batched.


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


def _batch(params: Params, states, phase):
    from ._simulate import check_state

    params = params.check()
    states = check_state(states, "guess")
    if not math.isfinite(float(np.max(np.abs(np.asarray(phase, float))))):
        raise InputError(f"phase must be finite, got {phase!r}")
    pshape = jnp.broadcast_shapes(*(jnp.shape(x) for x in jax.tree_util.tree_leaves(params)))
    batch = jnp.broadcast_shapes(pshape, states.shape[:-1], np.shape(phase))
    n = math.prod(batch)
    y = jnp.broadcast_to(jnp.asarray(states, float), batch + (4,)).reshape(n, 4)
    p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x), batch).reshape(n), params)
    ph = jnp.broadcast_to(jnp.asarray(phase, float), batch).reshape(n)
    return batch, p, y, ph


def map_batch(fn, batched, *, devices=None, static=()):
    """`fn(*batched, *static)` over a batch (leading axis), split over local devices.

    Like `jaxosc.map_batch`, but by jit's automatic partitioning of inputs sharded along the
    batch axis rather than `shard_map`: lineax (inside optimistix Newton) cannot yet compare
    the manual-axis shapes `shard_map` produces. Trajectories stay independent either way.
    """
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    devs = resolve_devices(devices)
    n = jax.tree_util.tree_leaves(batched)[0].shape[0]
    key = (fn, static, tuple(devs))
    if key not in _JITTED:
        _JITTED[key] = jax.jit(lambda *a: fn(*a, *static))
    if len(devs) == 1:
        return _JITTED[key](*batched)
    pad = (-n) % len(devs)
    sharding = NamedSharding(Mesh(np.array(devs), ("batch",)), PartitionSpec("batch"))

    def place(x):
        x = jnp.asarray(x)
        if pad:
            x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)], axis=0)
        return jax.device_put(x, sharding)

    out = _JITTED[key](*jax.tree_util.tree_map(place, batched))
    return jax.tree_util.tree_map(lambda x: x[:n], out)


def _shoot_batch(params, guesses, phases, k, config, settle):
    one = lambda p, y, ph: shoot_one(vector_field, oscillator_period, omega_lens, k, config, y, p,
                                     ph, settle)  # fmt: skip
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
    devices: int | None = None,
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
    - `devices`: shard the batch over this many local devices (default all).

    **Returns:** a `PeriodicOrbit` with the batch shape in front.
    """
    k = _check_period(period)
    config = _check_settings(config, steps_per_period, method, settings)
    settle = int(settle)
    if settle < 0:
        raise InputError(f"settle must be >= 0, got {settle}")
    batch, p, y, ph = _batch(params, guess, phase)
    y, M, res, ok, iters = map_batch(_shoot_batch, (p, y, ph), devices=devices,
                                     static=(k, config, settle))  # fmt: skip
    reshape = lambda x: np.asarray(x).reshape(batch + np.shape(x)[1:])
    return PeriodicOrbit(
        state=reshape(y),
        parameter=reshape(p.omega),
        base_period=reshape(oscillator_period(p)),
        phase=reshape(ph),
        monodromy=reshape(M),
        multipliers=multipliers_of(reshape(M)),
        residual=reshape(res),
        converged=reshape(ok),
        iterations=reshape(iters),
        period=k,
    )


def _monodromy_batch(params, states, phases, k, config):
    g = _phase_field(vector_field, oscillator_period, omega_lens, k)
    one = lambda p, y, ph: _flow(g, k, config, y, p.omega, p, ph, "monodromy")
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
):
    r"""$\varphi_{kT}(y_0)$ and $M = \partial\varphi_{kT}/\partial y_0$ of Eqs. (ndeqs) at given
    states (need not be periodic), from the variational equation integrated with the state.

    **Returns:** `(final_state (*batch, 4), monodromy (*batch, 4, 4))`.
    """
    k = _check_period(period)
    config = _check_settings(config, steps_per_period, method, {})
    batch, p, y, ph = _batch(params, state, phase)
    y1, M = map_batch(_monodromy_batch, (p, y, ph), devices=devices, static=(k, config))
    return (np.asarray(y1).reshape(batch + (4,)), np.asarray(M).reshape(batch + (4, 4)))


def floquet_multipliers(params: Params, state, **kwargs) -> np.ndarray:
    r"""Floquet multipliers (eigenvalues of the monodromy $M$ over $k$ periods) at given states.

    The state should lie on a periodic orbit (e.g. `find_periodic_orbit(...).state`); keyword
    arguments as in `monodromy_matrix`. **Returns:** complex `(*batch, 4)`, by decreasing modulus.
    """
    return multipliers_of(monodromy_matrix(params, state, **kwargs)[1])


def _amplitudes_batch(params, states, phases, k, spp):
    from ._integrate import Config, run

    T = oscillator_period(params)
    sol = run(params, states, Config(steps_per_period=spp, periods=k, rms=True, save_steps=True),
              t0=phases * T)  # fmt: skip
    u = sol.ys[:, :-1, 0::2]  # (N, k*spp, 2), one sample per step over k periods
    wt = params.omega[:, None] * sol.ts[:, :-1]
    c = jnp.mean(u * jnp.exp(-1j * wt)[:, :, None], axis=1)
    return sol.amplitude, 2.0 * jnp.abs(c), jnp.max(jnp.abs(u), axis=1)


def orbit_amplitudes(params: Params, states, *, period: int = 1, phase=0.0,
                     steps_per_period: int = 400, chunk: int = 64) -> dict:  # fmt: skip
    r"""Amplitudes of periodic orbits of Eqs. (ndeqs), over one orbit period $kT$.

    **Arguments:** `params` (leaves scalar or `(N,)`, e.g. `omega` along a branch), `states`
    `(N, 4)` on the orbits at $\tau = $ `phase`$\cdot T$, the orbit period `period`, the
    resolution, and `chunk` (orbits per compiled batch).

    **Returns:** `{"rms": (N, 2)}` √2·RMS of $(u_1, u_2)$ (as the paper's RK sweeps),
    `"harmonic"` (the amplitude $2|c_1|$ of the $e^{i\omega\tau}$ Fourier component, what CxA's
    $a_j = 2|A_j|$ approximates), `"peak"` ($\max|u_j|$).
    """
    k = _check_period(period)
    states = np.asarray(states, float).reshape(-1, 4)
    n = states.shape[0]
    good = np.all(np.isfinite(states), axis=1)
    clean = np.where(good[:, None], states, 0.0)
    phases = np.broadcast_to(np.asarray(phase, float), (n,))
    out = {"rms": [], "harmonic": [], "peak": []}
    for lo in range(0, n, chunk):
        sl = slice(lo, min(lo + chunk, n))
        part = jax.tree_util.tree_map(lambda x, sl=sl: jnp.asarray(x)[sl] if jnp.ndim(x) else x,
                                      params)  # fmt: skip
        _, p, y, ph = _batch(part, clean[sl], phases[sl])
        res = map_batch(_amplitudes_batch, (p, y, ph), static=(k, steps_per_period))
        for key, val in zip(("rms", "harmonic", "peak"), res, strict=True):
            out[key].append(np.where(good[sl, None], np.asarray(val), np.nan))
    return {key: np.concatenate(v, axis=0) if v else np.zeros((0, 2)) for key, v in out.items()}


def orbit_trajectory(params: Params, state, *, period: int = 1, phase: float = 0.0,
                     steps_per_period: int = 400):  # fmt: skip
    r"""One orbit period $kT$ of Eqs. (ndeqs) from `state` at $\tau = $ `phase`$\cdot T$ (for
    figures). **Returns:** `(ts (M,), ys (M, 4))`, $M = k\cdot$`steps_per_period`$ + 1$."""
    from ._integrate import Config, run

    k = _check_period(period)
    _, p, y, ph = _batch(params, state, phase)
    sol = run(p, y[:1], Config(steps_per_period=steps_per_period, periods=k, save_steps=True),
              t0=ph[:1] * oscillator_period(p)[:1])  # fmt: skip
    return np.asarray(sol.ts[0]), np.asarray(sol.ys[0])

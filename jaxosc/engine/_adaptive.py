"""`integrate`: the one entry point for time-domain runs (fixed-step or adaptive, any batch),
and `solve_adaptive`, the one call of diffrax (used here, by shooting and for synthetic data)."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError, Status
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System, derivative_sources
from ._integrate import ADAPTIVE_METHODS, FIXED_METHODS, METHODS, Config, Maxima, Solution, run
from ._poincare import quintic_hermite, step_maximum
from ._shard import map_batch

DEFAULT_STEPS_PER_PERIOD = 200


def check_state(y0, name: str = "initial state", system: System = OSCILLATOR) -> np.ndarray:
    """Validate states of `system` (default the oscillator): shape `(n,)` or `(..., n)` with
    `n = system.dim` components, finite. Returns a NumPy array."""
    return system.check_state(y0, name)


def solve_adaptive(
    field,
    y0,
    t0,
    t1,
    dt0,
    args,
    *,
    method: str,
    rtol: float,
    atol: float,
    max_steps: int,
    ts=None,
    adjoint=None,
):
    r"""$y' = f(t, y, \text{args})$ by an error-controlled diffrax solver (I-controller).

    **Arguments:** `field(t, y, args)` on any PyTree `y0`; the interval; the initial step;
    `method` (`"tsit5"`, `"dopri5"`, `"dopri8"`); tolerances and the step budget; `ts` the
    save times (default: only `t1`); `adjoint` (e.g. `diffrax.ForwardMode()` for
    forward-mode derivatives).

    **Returns:** `(ys, ok)`: the solution at the save times (a leading axis on every leaf) and
    whether the solve succeeded (`throw=False`: failures are reported, not raised).
    """
    import diffrax

    solvers = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8}
    if method not in solvers:
        raise InputError(f"unknown adaptive method {method!r}; choose one of " + ", ".join(solvers))
    extra = {} if adjoint is None else {"adjoint": adjoint}
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        solvers[method](),
        t0=t0,
        t1=t1,
        dt0=dt0,
        y0=y0,
        args=args,
        saveat=diffrax.SaveAt(t1=True) if ts is None else diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.0, icoeff=1.0),
        max_steps=max_steps,
        throw=False,
        **extra,
    )
    return sol.ys, sol.result == diffrax.RESULTS.successful


def integrate(
    params: Params,
    y0,
    *,
    transient: int = 0,
    periods: int = 1,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    maxima: int = 0,
    rms: bool = False,
    strobe: bool = True,
    save_steps: bool = False,
    lyapunov: int = 0,
    bound: float | None = None,
    t0: float = 0.0,
    devices: int | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 1_000_000,
    dtype=None,
    system: System = OSCILLATOR,
) -> Solution:
    r"""Integrate Eqs. (ndeqs) (or any `System`) for one trajectory or a batch and record
    observables.

    Times are counted in excitation periods $T = 2\pi/\omega$: `transient` periods are integrated
    and discarded, then `periods` are recorded.

    **Arguments:**

    - `params`: a `Params`; any leaf may carry the batch shape (e.g. a vector of `omega`).
    - `y0`: initial state(s) $(u_1, u_1', u_2, u_2')$, shape `(4,)` or `(*batch, 4)`; broadcast
      against the parameters' batch shape.
    - `transient`, `periods`: numbers of excitation periods.
    - `steps_per_period`: fixed-step resolution per period (for adaptive methods: the spacing
      of the saved grid on which observables are computed).
    - `method`: `"rk4"`, `"rk8"` (8th-order Dormand–Prince tableau at a fixed step), or an
      adaptive diffrax solver: `"tsit5"`, `"dopri5"`, `"dopri8"` (PID step control with
      `rtol`, `atol`, at most `max_steps` steps).
    - `maxima`: slots per period for event-located local maxima of $u_1$, $u_2$ (0: off).
    - `rms`: compute √2·RMS amplitudes; `strobe`: keep one state per period;
      `save_steps`: keep every step (for plots of single trajectories).
    - `lyapunov`: number of Lyapunov exponents (tangent vectors, 0–4, in general up to
      `system.dim`; fixed-step only).
    - `bound`: $|u_i|$ beyond which a trajectory is flagged as diverged (default
      `system.bound`, 100).
    - `t0`: initial time (the excitation phase is $2\omega t_0$).
    - `devices`: shard the batch over this many local devices (default: all).
    - `dtype`: `"float64"` or `"float32"` (fixed-step methods; default: JAX's default float).
      float32 is faster, with errors of a few 1e-7 on periodic motion (docs/performance.md).
    - `system`: the `System` integrated (default the paper's oscillator). For another system
      `params` are its parameters, states have `system.dim` components (`4` above), periods
      are its forcing periods, maxima and RMS amplitudes are those of `system.maxima`.

    **Returns:** a `Solution` whose arrays have the batch shape in front (none for one
    trajectory).
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if bound is None:
        bound = system.bound
    if not (isinstance(bound, (int, float)) and math.isfinite(bound) and bound > 0):
        raise InputError(f"bound must be positive and finite, got {bound!r}")
    if not math.isfinite(float(t0)):
        raise InputError(f"t0 must be finite, got {t0!r}")
    if not isinstance(system, System):
        raise InputError(f"system must be a System, got {type(system).__name__}")
    params = system.check(params)
    y0 = check_state(y0, system=system)
    d = system.dim
    config = Config(
        steps_per_period=steps_per_period,
        transient=transient,
        periods=periods,
        method=method if method in FIXED_METHODS else "rk4",
        maxima=maxima,
        rms=rms,
        strobe=strobe,
        save_steps=save_steps,
        tangents=lyapunov,
        bound=float(bound),
    )
    shapes = [jnp.shape(x) for x in jax.tree_util.tree_leaves(params)]
    try:
        pshape = jnp.broadcast_shapes(*shapes)
        batch = jnp.broadcast_shapes(pshape, y0.shape[:-1])
    except ValueError:
        raise InputError(
            f"batch shapes do not broadcast: parameters {sorted(set(shapes))}, "
            f"initial states {y0.shape[:-1]}"
        ) from None
    n = math.prod(batch)
    if dtype is None:
        dtype = jax.dtypes.canonicalize_dtype(float)
    elif str(dtype) not in ("float32", "float64"):
        raise InputError(f"dtype must be float32 or float64, got {dtype!r}")
    elif jnp.asarray(0.0, dtype).dtype != jnp.dtype(dtype):
        raise InputError(f"dtype {dtype} needs jax_enable_x64 (it is off)")
    dtype = jnp.dtype(dtype)
    if dtype != jnp.float64 and method not in FIXED_METHODS:
        raise InputError("float32 runs need a fixed-step method (rk4 or rk8)")
    y_flat = jnp.broadcast_to(jnp.asarray(y0, dtype), batch + (d,)).reshape(n, d)
    p_flat = jax.tree_util.tree_map(
        lambda x: jnp.broadcast_to(jnp.asarray(x), batch).reshape(n), params
    )
    t_flat = jnp.full((n,), float(t0), dtype)
    if method in FIXED_METHODS:
        # Parameters shared by the whole batch stay scalars: the fixed-step engine is much
        # faster when it reads only the state from memory.
        p_fixed = jax.tree_util.tree_map(
            lambda x, f: jnp.asarray(x, dtype) if jnp.ndim(x) == 0 else f, params, p_flat
        )
        t_one = jnp.asarray(float(t0), dtype)
        sol = map_batch(
            _run_fixed, (p_fixed, y_flat, t_one), devices=devices, static=(config, system)
        )
    else:
        if lyapunov:
            raise InputError("Lyapunov exponents need a fixed-step method (rk4 or rk8)")
        sol = map_batch(
            _run_adaptive,
            (p_flat, y_flat, t_flat),
            devices=devices,
            static=(config, method, float(rtol), float(atol), int(max_steps), system),
        )
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), sol)


def _run_fixed(params, y0, t0, config, system=OSCILLATOR):
    return run(params, y0, config, t0=t0, system=system)


# --------------------------------------------------------------------------------------------
# The adaptive (diffrax) path: accuracy references and error-controlled runs.


def _run_adaptive(params, y0, t0, config, method, rtol, atol, max_steps, system=OSCILLATOR):
    return jax.vmap(
        lambda p, y, t: _adaptive_one(p, y, t, config, method, rtol, atol, max_steps, system)
    )(params, y0, t0)


def _adaptive_one(params, y0, t0, config, method, rtol, atol, max_steps, system):
    spp, P = config.steps_per_period, config.periods
    period = system.period(params)
    h = period / spp
    start = t0 + config.transient * period
    m = P * spp + 1
    ts = start + jnp.arange(m, dtype=y0.dtype) * h
    ys, ok = solve_adaptive(
        system.field,
        y0,
        t0,
        ts[-1],
        h,
        params,
        method=method,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        ts=ts,
    )
    f = jax.vmap(lambda t, y: system.field(t, y, params))(ts, ys)
    theta = system.forcing_rate(params) * ts
    src = derivative_sources(
        system, params, tuple(ys[:, i] for i in range(system.dim)), (jnp.cos(theta), jnp.sin(theta))
    )
    acc = f[:, [i for i, (kind, _) in enumerate(src) if kind == "a"]]
    finite = jnp.all(jnp.isfinite(ys)) & ok
    inside = jnp.all(jnp.abs(ys[:, list(system.bounded_components)]) <= config.bound)
    status = jnp.where(finite, jnp.where(inside, Status.OK, Status.DIVERGED), Status.NONFINITE)
    status = status.astype(jnp.int32)
    nan = jnp.nan
    bad = status != Status.OK
    ys = jnp.where(bad, nan, ys)
    acc = jnp.where(bad, nan, acc)
    out = dict(final=ys[-1], status=status, period=period)
    if config.strobe:
        out["strobe"] = ys[spp::spp]
    if config.save_steps:
        out.update(ts=ts, ys=ys, accel=acc)
    rec = [c for c, _ in system.maxima]
    if config.rms:
        out["amplitude"] = jnp.sqrt(2.0 * jnp.mean(ys[1:, rec] ** 2, axis=0))
    if config.maxima:
        out["maxima"] = _maxima_from_grid(system, src, ys, f, h, P, spp, config.maxima)
        overflow = out["maxima"].overflow
        out["status"] = jnp.where((status == Status.OK) & overflow, Status.OVERFLOW, status)
    return Solution(**out)


def _maxima_from_grid(system, src, ys, f, h, periods, spp, slots) -> Maxima:
    """Per-period maxima buffers (as the fixed-step observers build them) from a sampled grid
    (`ys` the states, `f` the derivatives there)."""

    def per_period(x):
        return x.reshape(periods, spp)

    def columns(c):  # value, velocity, acceleration of component c
        if src[c][0] != "y":
            raise InputError(
                f"maxima of {system.names[c]!r} need its derivative to be a state "
                "component (a position with its velocity)"
            )
        j = src[c][1]
        return ys[:, c], ys[:, j], f[:, j]

    def maximum(c):
        u, v, a = columns(c)
        return step_maximum(h, u[:-1], v[:-1], a[:-1], u[1:], v[1:], a[1:])

    nan = jnp.full(ys.shape[:1], jnp.nan)
    (c1, comp), *rest = system.maxima
    e1, th1, m1 = maximum(c1)
    if comp is None:
        at1 = nan[1:]
    else:
        u, v, a = columns(comp)
        at1 = quintic_hermite(th1, h, u[:-1], v[:-1], a[:-1], u[1:], v[1:], a[1:])
    if rest:
        e2, _, m2 = maximum(rest[0][0])
    else:
        e2, m2 = jnp.zeros(ys.shape[:1], bool)[1:], nan[1:]

    def pack(event, values):
        event = per_period(event)
        rank = jnp.cumsum(event, axis=1) - 1
        slot_ids = jnp.arange(slots)
        put = event[:, :, None] & (rank[:, :, None] == slot_ids[None, None, :])
        bufs = [
            jnp.where(
                jnp.any(put, axis=1),
                jnp.sum(jnp.where(put, per_period(v)[:, :, None], 0.0), axis=1),
                jnp.nan,
            )
            for v in values
        ]
        count = jnp.sum(event, axis=1)
        return bufs, jnp.minimum(count, slots), jnp.any(count > slots)

    (b_u1, b_at), n1, o1 = pack(e1, (m1, at1))
    (b_u2,), n2, o2 = pack(e2, (m2,))
    return Maxima(u1=b_u1, u2_at_u1=b_at, n1=n1, u2=b_u2, n2=n2, overflow=o1 | o2)


__all__ = [
    "integrate",
    "check_state",
    "solve_adaptive",
    "ADAPTIVE_METHODS",
    "FIXED_METHODS",
    "METHODS",
]

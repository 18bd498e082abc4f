r"""Phase-continuous parameter sweeps (paper Sec. 4, Figs bif4, bif2 and the "RK sweep").

A sweep steps a parameter (usually $\omega$) through `values` and carries the state from one
step to the next. At each step it integrates `transient` excitation periods (discarded) and
`periods` recorded ones, always whole periods $T = 2\pi/\omega$ with the excitation clock
restarted at $\tau = 0$, so $\cos 2\omega\tau$ is continuous across steps (docs/paper-notes.md,
"What a sweep must mean"). The tangent vector of the largest Lyapunov exponent is carried over
as well, so each step's $\lambda_1$ starts from an already aligned direction.

One sweep is a `lax.scan` over its steps around the batched engine `run`; a batch of sweeps
(forward and backward, several initial states or parameter sets) is the engine's batch axis,
sharded over the local devices. The scan is cut into compiled chunks of `chunk` steps, between
which Python reports progress and writes checkpoints.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._errors import InputError, Status
from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD, check_state
from ..engine._integrate import FIXED_METHODS, Config, Maxima, broadcast_params, run
from ..engine._shard import map_batch
from ..io._checkpoint import run_chunks
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System
from ._classify import lle_batch_error

MAXIMA_KINDS = ("u1", "u2_at_u1", "u2")
SWEEPS_PER_DEVICE = 8


class SweepResult(eqx.Module):
    """Observables of a sweep (or of a brute-force diagram), one entry per parameter step.

    Leading axes `(*batch, S)`: the batch of sweeps (none for a single one) and the `S` steps.

    **Fields:**

    - `omega`: forcing frequency at each step, `(*batch, S)`.
    - `value`: the swept parameter at each step (equal to `omega` for a frequency sweep).
    - `amplitude`: √2·RMS of $(u_1, u_2)$ over the record, `(*batch, S, 2)`.
    - `final`: state at the end of each step (the next step's initial state), `(*batch, S, 4)`.
    - `status`: `Status` code of each step, `(*batch, S)`; after a step that diverged the sweep
      stops and later steps repeat that code with NaN observables.
    - `strobe`: state once per recorded period, `(*batch, S, P, 4)`, or `None`.
    - `maxima`: a `Maxima` with fields `(*batch, S, P, K)` (values), `(*batch, S, P)` (counts)
      and `overflow` `(*batch, S)`, or `None`.
    - `lle`: largest Lyapunov exponent per unit τ over each record, `(*batch, S)`, or `None`.
    - `lle_error`: its standard error from batch means of the record (`lle_batch_error`),
      `(*batch, S)`, or `None`; the classification uses `lle` only where it is converged.
    """

    omega: np.ndarray
    value: np.ndarray
    amplitude: np.ndarray
    final: np.ndarray
    status: np.ndarray
    strobe: np.ndarray | None = None
    maxima: Maxima | None = None
    lle: np.ndarray | None = None
    lle_error: np.ndarray | None = None

    def select(self, index) -> "SweepResult":
        """The sub-result `index` of a batch of sweeps (indexes the leading batch axes)."""
        return jax.tree_util.tree_map(lambda x: x[index], self)

    def maxima_lists(self, kind: str = "u1") -> list[list[float]]:
        """Per step, the list of recorded maxima of one kind (single sweep only).

        `kind`: `"u1"` (maxima of $u_1$), `"u2_at_u1"` ($u_2$ at those instants) or `"u2"`
        (maxima of $u_2$).
        """
        values = _maxima_values(self, kind)
        if values.ndim != 3:
            raise InputError("maxima_lists needs a single sweep; use select(i) on a batch")
        flat = values.reshape(values.shape[0], -1)
        return [row[np.isfinite(row)].tolist() for row in flat]

    def points(self, kind: str = "u1") -> tuple[np.ndarray, np.ndarray]:
        """All recorded maxima of one kind as `(value, maximum)` pairs, for a bifurcation plot."""
        values = _maxima_values(self, kind)
        x = np.broadcast_to(np.asarray(self.value)[..., None, None], values.shape)
        keep = np.isfinite(values)
        return x[keep], values[keep]


def _maxima_values(result: SweepResult, kind: str) -> np.ndarray:
    if result.maxima is None:
        raise InputError("this sweep recorded no maxima (run it with maxima > 0)")
    if kind not in MAXIMA_KINDS:
        raise InputError(f"unknown maxima kind {kind!r}; choose one of {MAXIMA_KINDS}")
    return np.asarray(getattr(result.maxima, kind))


def _where_omega(p: Params):
    return p.omega


def _observables(sol, config: Config) -> dict:
    out = {"final": sol.final, "status": sol.status, "amplitude": sol.amplitude}
    if config.strobe:
        out["strobe"] = sol.strobe
    if config.maxima:
        mx = sol.maxima
        out.update(
            u1=mx.u1, u2_at_u1=mx.u2_at_u1, n1=mx.n1, u2=mx.u2, n2=mx.n2, overflow=mx.overflow
        )
    if config.tangents:
        out["lle"] = sol.lyapunov[:, 0]
        out["lle_error"] = lle_batch_error(sol.lyapunov_running[:, :, 0])
    return out


def _fresh_tangent(n, dtype, d=4):
    return jnp.broadcast_to(jnp.eye(d, dtype=dtype)[:1], (n, 1, d))


def _sweep_chunk(params, y, tangent, dead, values, config, where, system=OSCILLATOR):
    """`C` consecutive steps of `B` sweeps: the carried state, tangent and stop code in and out."""
    n = y.shape[0]
    params = broadcast_params(params, n)

    def step(carry, value):
        y, tangent, dead = carry
        sol = run(
            eqx.tree_at(where, params, value),
            y,
            config,
            tangents0=tangent if config.tangents else None,
            system=system,
        )
        obs = _observables(sol, config)
        stopped = dead != Status.OK
        broke = (sol.status == Status.DIVERGED) | (sol.status == Status.NONFINITE)
        dead = jnp.where(stopped, dead, jnp.where(broke, sol.status, Status.OK)).astype(jnp.int32)
        obs["status"] = jnp.where(stopped, dead, sol.status).astype(jnp.int32)
        for key in ("amplitude", "strobe", "u1", "u2_at_u1", "u2", "lle", "lle_error"):
            if key in obs:
                shape = (n,) + (1,) * (obs[key].ndim - 1)
                obs[key] = jnp.where(stopped.reshape(shape), jnp.nan, obs[key])
        if config.tangents:
            new = sol.tangents
            ok = jnp.all(jnp.isfinite(new), axis=(1, 2), keepdims=True)
            tangent = jnp.where(ok, new, _fresh_tangent(n, y.dtype, system.dim))
        y = jnp.where(stopped[:, None], y, sol.final)
        return (y, tangent, dead), obs

    (y, tangent, dead), obs = lax.scan(step, (y, tangent, dead), jnp.moveaxis(values, 1, 0))
    obs = jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, 0, 1), obs)
    return obs, y, tangent, dead


def scan_sweep(
    params: Params,
    y0,
    values,
    config: Config,
    where=None,
    tangent=None,
    system: System = OSCILLATOR,
):
    r"""One compiled sweep of a batch: the pure, traceable core of `sweep_parameter`.

    Use it inside `jit` or `vmap`; it does no input checking, chunking or sharding.

    **Arguments:**

    - `params`: a `Params` with scalar or `(B,)` leaves.
    - `y0`: initial states `(B, 4)`; `values`: swept values `(B, S)`.
    - `config`: the engine `Config` of each step (`rms` must be on).
    - `where`: selector of the swept leaf (default $\omega$).
    - `tangent`: initial tangent vectors `(B, 1, 4)` when `config.tangents` (default $e_1$).
    - `system`: the `System` (default the oscillator; `4` is its dimension).

    **Returns:** `(observables, (y, tangent, stop))`: a dict of per-step arrays `(B, S, ...)`
    (`final`, `status`, `amplitude`, and `strobe`, maxima fields, `lle` when configured) and
    the carry after the last step.
    """
    y0 = jnp.asarray(y0)
    if tangent is None:
        tangent = _fresh_tangent(y0.shape[0], y0.dtype, system.dim)
    dead = jnp.zeros(y0.shape[:1], jnp.int32)
    where = system.frequency_of if where is None else where
    obs, y, tangent, dead = _sweep_chunk(
        params, y0, tangent, dead, jnp.asarray(values), config, where, system
    )
    return obs, (y, tangent, dead)


def _check_common(transient, periods, steps_per_period, method, maxima, chunk):
    if method not in FIXED_METHODS:
        raise InputError(
            f"sweeps need a fixed-step method ({', '.join(FIXED_METHODS)}), got {method!r}"
        )
    for name, value, low in (
        ("transient", transient, 0),
        ("periods", periods, 1),
        ("steps_per_period", steps_per_period, 4),
        ("maxima", maxima, 0),
        ("chunk", chunk, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InputError(f"{name} must be an integer >= {low}, got {value!r}")


def _check_values(values, where) -> np.ndarray:
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"sweep values must be numbers, got {values!r}") from None
    if values.ndim == 0 or values.shape[-1] < 1:
        raise InputError(f"sweep values must have shape (S,) or (B, S), got {values.shape}")
    if not np.all(np.isfinite(values)):
        raise InputError("sweep values must be finite")
    if where is _where_omega and np.any(values <= 0):
        raise InputError("sweep frequencies omega must be positive")
    return values


def common_keys(chunks: list[dict]) -> list:
    """The keys every chunk has (a chunk resumed from an older checkpoint may lack one)."""
    return [k for k in chunks[0] if all(k in c for c in chunks)]


def _assemble(chunks: list[dict], steps: int, batch: tuple, omega, value) -> SweepResult:
    keys = common_keys(chunks)
    arrays = {k: np.concatenate([c[k] for c in chunks], axis=1)[:, :steps] for k in keys}
    arrays = {k: v.reshape(batch + v.shape[1:]) for k, v in arrays.items()}
    maxima = None
    if "u1" in arrays:
        maxima = Maxima(
            **{k: arrays.pop(k) for k in ("u1", "u2_at_u1", "n1", "u2", "n2", "overflow")}
        )
    return SweepResult(
        omega=omega,
        value=value,
        amplitude=arrays["amplitude"],
        final=arrays["final"],
        status=arrays["status"],
        strobe=arrays.get("strobe"),
        maxima=maxima,
        lle=arrays.get("lle"),
        lle_error=arrays.get("lle_error"),
    )


def sweep_parameter(
    params: Params,
    y0,
    values,
    *,
    where=_where_omega,
    transient: int = 100,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    maxima: int = 0,
    lyapunov: bool = False,
    strobe: bool = True,
    bound: float = 100.0,
    chunk: int = 10,
    devices: int | None = None,
    progress=None,
    checkpoint=None,
    system: System = OSCILLATOR,
) -> SweepResult:
    r"""Sweep the parameter picked by `where` with the state carried from step to step.

    **Arguments:**

    - `params`: a `Params`; leaves may carry the batch shape of a batch of sweeps.
    - `y0`: initial state(s) $(u_1, u_1', u_2, u_2')$ of the first step, `(4,)` or `(*batch, 4)`.
    - `values`: the swept parameter at each step, `(S,)` or `(*batch, S)`.
    - `where`: selector of the swept leaf, as in `eqx.tree_at` (default `lambda p: p.omega`).
    - `transient`, `periods`: discarded and recorded excitation periods per step.
    - `steps_per_period`, `method` (`"rk4"` or `"rk8"`), `bound`: as in `integrate`.
    - `maxima`: slots per period for local maxima of $u_1$, $u_2$ (0: not recorded).
    - `lyapunov`: also record the largest Lyapunov exponent of each step.
    - `strobe`: record the state once per period.
    - `chunk`: steps per compiled chunk (progress and checkpoint granularity).
    - `devices`: shard the batch of sweeps over this many local devices (default: one per
      `SWEEPS_PER_DEVICE` = 8 sweeps, at most all of them).
    - `progress`: `progress(done, total)` after each chunk, counting frequency steps.
    - `checkpoint`: a `Checkpoint`; finished chunks are saved and, on a rerun, reused.
    - `system`: the `System` (default the paper's oscillator): `params` its parameters, states
      of `system.dim` components, periods its forcing periods, the default `where` its
      `frequency` parameter, maxima and amplitudes those of `system.maxima`.

    **Returns:** a `SweepResult` with leading axes `(*batch, S)`.
    """
    _check_common(transient, periods, steps_per_period, method, maxima, chunk)
    params = system.check(params)
    values = _check_values(values, where)
    y0 = check_state(y0, system=system)
    d = system.dim
    frequency = where is _where_omega
    if frequency:
        where = system.frequency_of
    pshape = jnp.broadcast_shapes(*(jnp.shape(x) for x in jax.tree_util.tree_leaves(params)))
    try:
        batch = tuple(jnp.broadcast_shapes(values.shape[:-1], y0.shape[:-1], pshape))
    except ValueError:
        raise InputError(
            f"the batch shapes of the initial states {y0.shape[:-1]}, the swept values "
            f"{values.shape[:-1]} and the parameters {tuple(pshape)} do not broadcast"
        ) from None
    steps = values.shape[-1]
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
    # host arrays until the first call: an eager jnp operation would be one more program
    dtype = np.dtype(jax.dtypes.canonicalize_dtype(float))
    vals = np.broadcast_to(values, batch + (steps,)).reshape(n, steps)
    value_out = vals.reshape(batch + (steps,)).copy()
    p_flat = jax.tree_util.tree_map(
        lambda x: np.broadcast_to(np.asarray(x), batch).reshape(n), params
    )
    # ω at every step: the swept values themselves, or the (fixed) ω of each sweep.
    if frequency:
        omega_out = value_out
    else:
        omega_out = np.broadcast_to(np.asarray(system.frequency_of(p_flat))[:, None], (n, steps))
        omega_out = omega_out.reshape(batch + (steps,)).copy()

    if devices is None:
        # A few sweeps cost no more on one core than on several (each step is a tiny batch and
        # the loop overhead dominates), and sharding them only adds contention: use one device
        # per SWEEPS_PER_DEVICE sweeps.
        devices = max(1, min(jax.local_device_count(), n // SWEEPS_PER_DEVICE))
    nchunks = math.ceil(steps / chunk)
    size = math.ceil(steps / nchunks)
    padded = np.concatenate([vals, np.repeat(vals[:, -1:], nchunks * size - steps, axis=1)], 1)
    y = np.asarray(np.broadcast_to(y0, batch + (d,)).reshape(n, d), dtype)
    tangent = np.broadcast_to(np.eye(d, dtype=dtype)[:1], (n, 1, d))
    dead = np.zeros((n,), np.int32)

    def compute(i, carry):
        block = jax.device_put(np.asarray(padded[:, i * size : (i + 1) * size], dtype))
        state = tuple(jax.device_put(carry[k]) for k in ("y", "tangent", "dead"))
        obs, y, tangent, dead = map_batch(
            _sweep_chunk, (p_flat, *state, block), devices=devices, static=(config, where, system)
        )
        return obs, {"y": y, "tangent": tangent, "dead": dead}

    chunks = run_chunks(
        compute,
        nchunks,
        checkpoint=checkpoint,
        progress=progress,
        units=lambda i: min(size, steps - i * size),
        rows=lambda i: n,
        carry={"y": y, "tangent": tangent, "dead": dead},
    )
    return _assemble(chunks, steps, batch, omega_out, value_out)


def frequency_sweep(
    params: Params,
    y0,
    omegas,
    *,
    transient: int = 100,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    maxima: int = 0,
    lyapunov: bool = False,
    devices: int | None = None,
    progress=None,
    checkpoint=None,
    **options,
) -> SweepResult:
    r"""Phase-continuous frequency sweep: step $\omega$ through `omegas`, carrying the state.

    **Arguments:**

    - `params`: a `Params` (its own `omega` is ignored); leaves may be batched.
    - `y0`: initial state(s), `(4,)` or `(B, 4)`.
    - `omegas`: frequencies of the steps, `(S,)` for one sweep or `(B, S)` for a batch of `B`
      sweeps run together (e.g. forward and backward).
    - the rest as in `sweep_parameter` (`strobe`, `bound`, `chunk` pass through `options`).

    **Returns:** a `SweepResult` with leading axes `(S,)` or `(B, S)`.
    """
    return sweep_parameter(
        params,
        y0,
        omegas,
        where=_where_omega,
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        method=method,
        maxima=maxima,
        lyapunov=lyapunov,
        devices=devices,
        progress=progress,
        checkpoint=checkpoint,
        **options,
    )

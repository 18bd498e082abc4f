r"""Fast batched fixed-step integration of a `System` (by default the paper's Eqs. (ndeqs)),
with fused on-line observables.

Layout and tricks (each measured to matter on CPU, see docs/performance.md):

- structure of arrays: the state is one array of shape `(N,)` per component (four for the
  oscillator), so one step is a handful of fused elementwise loops with no gathers or stacking;
  the system's derivatives that are state components (velocities) are neither stored nor
  carried twice (`model._system.derivative_sources`);
- parameters shared by the whole batch stay scalars (only the swept ones are `(N,)` arrays), so
  the step loops read the state and nothing else from memory;
- cache blocking: a batch larger than `Config.block` is integrated block after block
  (`lax.map`), keeping the working set of a step in the core's L1 cache;
- XLA:CPU has no multi-output fusion and copies cheap producers into every consumer, so stage
  derivatives that later stages reuse would be recomputed over and over (the tangent stages
  most of all). Dividing them by a 1.0 that XLA cannot see through (computed from the value's
  own bits, `_fastmath.keep`) makes XLA store them once, and LLVM then folds the division
  away. The numbers do not change;
- the excitation $\cos 2\omega\tau$ (in general the system's forcing angle) is never evaluated
  on the hot path: $(\cos, \sin)$ of $2\omega\tau$ advance by an exact rotation once per step
  and every stage reuses it; since $2\omega T = 4\pi$ (a system's rate times its period is a
  multiple of $2\pi$) the rotation is re-seeded exactly at each excitation period, so round-off
  cannot accumulate beyond one period; time itself is an integer step counter (no drifting
  `t += h`);
- the derivative at the end of a step is the first stage of the next (carried), and is what the
  event-accurate maxima and the Hermite interpolation use;
- tangent vectors (Lyapunov exponents) are integrated with the same stages, by the system's
  `tangent` (for the oscillator reusing the friction and spring slopes of the state
  evaluation, `accelerations_and_jacobian`);
- local maxima cost the step loop one table row per step: they are found and located after
  every segment of steps, for the whole block at once, with no conditional or root find
  inside the step loop (`_observers`);
- trajectories that leave the divergence bound or go non-finite are frozen at their last healthy
  period and flagged; the rest of the batch never sees them.

Everything runs in the dtype of the initial states: float64, or float32 for speed where its
error is acceptable (measured in docs/performance.md).
"""

import functools
import math
import operator

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from .._errors import InputError, Status
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System, derivative_sources
from ._observers import (
    end_segment,
    flush_maxima,
    flush_sums,
    gram_schmidt,
    init_observers,
    keeps_rows,
    maxima_columns,
    observe,
    segment_length,
)
from ._schemes import (
    ADAPTIVE_METHODS as ADAPTIVE_METHODS,
    FIXED_METHODS as FIXED_METHODS,
    METHODS as METHODS,
    RK4 as RK4,
    Scheme as Scheme,
    get_scheme as get_scheme,
    materializer,
    rk_step,
    stage_eval,
)
from ._shard import LANES_PER_DEVICE as LANES, small_loops_active

# Trajectories per cache block on CPU, and on accelerators (which want large batches; the cap
# bounds the memory of the maxima tables). With every loop compiled into one function
# (`_shard.SMALL_LOOP_BYTES`, which `use_cpu_devices` and the commands ask for) a block costs
# no dispatch, so it is sized for the L1 cache: the step's fusions read some 20 arrays each
# (the tangent stages more), and at 128-256 trajectories those stay in L1 (measured against
# blocks of 1024-2048 in docs/performance.md); with maxima tables 128, with tangents 64 (their
# stages read more arrays; blocks of 32 were much slower). Without it every fusion of a step is
# dispatched on its own, and blocks of 1024-4096 amortise that.
DEFAULT_BLOCK = 256
TANGENT_BLOCK = 64
DISPATCHED_BLOCK = 2048
ACCELERATOR_BLOCK = 1 << 16


class Config(eqx.Module):
    """What a run integrates and records (all static: changing it recompiles).

    **Fields:**

    - `steps_per_period`: fixed steps per excitation period $T = 2\\pi/\\omega$.
    - `transient`: periods integrated first and discarded.
    - `periods`: periods recorded after the transient.
    - `method`: `"rk4"` or `"rk8"` (fixed step; adaptive solvers live in `integrate`).
    - `maxima`: slots per period for local maxima of $u_1$, $u_2$ (0: not recorded).
    - `rms`: accumulate √2·RMS amplitudes over the record.
    - `strobe`: keep the state at the end of every recorded period.
    - `save_steps`: keep the state at every step of the record (single trajectories, plots).
    - `tangents`: number of tangent vectors for Lyapunov exponents (0 to the state dimension,
      4 for the oscillator), renormalised
      (Gram–Schmidt) once per period.
    - `bound`: divergence bound on $|u_1|$, $|u_2|$.
    - `block`: trajectories integrated together in one cache block (a larger batch runs block
      after block); `None` picks a size for the backend (`block_size`), 0 turns blocking off.
    """

    steps_per_period: int = eqx.field(static=True, default=200)
    transient: int = eqx.field(static=True, default=0)
    periods: int = eqx.field(static=True, default=1)
    method: str = eqx.field(static=True, default="rk4")
    maxima: int = eqx.field(static=True, default=0)
    rms: bool = eqx.field(static=True, default=False)
    strobe: bool = eqx.field(static=True, default=False)
    save_steps: bool = eqx.field(static=True, default=False)
    tangents: int = eqx.field(static=True, default=0)
    bound: float = eqx.field(static=True, default=100.0)
    block: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        for name in ("steps_per_period", "transient", "periods", "maxima", "tangents"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise InputError(f"{name} must be an integer, got {value!r}")
        if self.steps_per_period < 4:
            raise InputError(f"steps_per_period must be at least 4, got {self.steps_per_period}")
        if self.transient < 0:
            raise InputError(f"transient must be non-negative, got {self.transient}")
        if self.periods < 1:
            raise InputError(f"periods must be at least 1, got {self.periods}")
        if self.maxima < 0:
            raise InputError(f"maxima must be non-negative, got {self.maxima}")
        if self.tangents < 0:  # at most the state dimension: checked by `run`
            raise InputError(f"tangents must be non-negative, got {self.tangents}")
        if not (math.isfinite(self.bound) and self.bound > 0):
            raise InputError(f"bound must be positive and finite, got {self.bound!r}")
        if self.block is not None and (
            isinstance(self.block, bool)
            or not isinstance(self.block, (int, np.integer))
            or self.block < 0
        ):
            raise InputError(f"block must be None or a non-negative integer, got {self.block!r}")
        get_scheme(self.method) if self.method in FIXED_METHODS else None


class Maxima(eqx.Module):
    """Local maxima found during the record, per excitation period, NaN-padded.

    **Fields** (leading batch axis `N`, `P` recorded periods, `K` slots per period):

    - `u1`: maxima of $u_1$ (`(N, P, K)`), `u2_at_u1`: $u_2$ at those instants,
      `n1`: how many per period (`(N, P)`);
    - `u2`: maxima of $u_2$, `n2`: how many;
    - `overflow`: `(N,)`, whether some period had more than `K` (the extra ones are dropped).
    """

    u1: Float[Array, "N P K"]
    u2_at_u1: Float[Array, "N P K"]
    n1: Int[Array, "N P"]
    u2: Float[Array, "N P K"]
    n2: Int[Array, "N P"]
    overflow: Array


class Solution(eqx.Module):
    """Result of a batched run (leading batch axis `N` on every array).

    **Fields:**

    - `final`: state at the end of the record, `(N, 4)` (`4`: the system's dimension here and
      below; `accel` holds its evaluated derivatives, `amplitude` one column per `maxima` pair).
    - `status`: `(N,)` `Status` codes (0 ok, 1 diverged, 2 non-finite, 3 buffer overflow).
    - `strobe`: state at the end of each recorded period, `(N, P, 4)`, or `None`.
    - `ts`, `ys`: times `(N, M)` and states `(N, M, 4)` at every step of the record
      (`M = P·steps_per_period + 1`), or `None`.
    - `accel`: $(u_1'', u_2'')$ at those steps, `(N, M, 2)`, or `None`.
    - `maxima`: a `Maxima`, or `None`.
    - `amplitude`: √2·RMS of $(u_1, u_2)$ over the record, `(N, 2)`, or `None`.
    - `lyapunov`: Lyapunov exponents per unit $\\tau$ over the record, `(N, k)`, or `None`.
    - `lyapunov_running`: the running estimates after each period, `(N, P, k)`, or `None`.
    - `divergence`: time average of the trace of the Jacobian over the record, `(N,)`, or `None`.
    - `tangents`: the orthonormalised tangent vectors at the end of the record, `(N, k, 4)`, or
      `None` (pass them as `tangents0` to continue the exponents in a later run, e.g. a sweep).
    - `period`: the excitation period $T = 2\\pi/\\omega$, `(N,)`.
    """

    final: Float[Array, "N 4"]
    status: Int[Array, " N"]
    period: Float[Array, " N"]
    strobe: Array | None = None
    ts: Array | None = None
    ys: Array | None = None
    accel: Array | None = None
    maxima: Maxima | None = None
    amplitude: Array | None = None
    lyapunov: Array | None = None
    lyapunov_running: Array | None = None
    divergence: Array | None = None
    tangents: Array | None = None


def broadcast_params(params: Params, n: int) -> Params:
    """Make every numeric leaf of `params` fit a batch of `n` trajectories.

    Scalar leaves stay scalars: they broadcast for free inside `run`, and `map_batch` hands them
    unchanged to every device. Any other leaf is broadcast to shape `(n,)`.
    """
    return jax.tree_util.tree_map(
        lambda x: x if jnp.ndim(x) == 0 else jnp.broadcast_to(x, (n,)), params
    )


# --------------------------------------------------------------------------------------------
# The run: transient periods, then recorded periods with observers.


def _health(y, bound, bounded):
    finite = functools.reduce(operator.and_, [jnp.isfinite(c) for c in y])
    inside = functools.reduce(operator.and_, [jnp.abs(y[i]) <= bound for i in bounded])
    code = jnp.where(finite, jnp.where(inside, Status.OK, Status.DIVERGED), Status.NONFINITE)
    return code.astype(jnp.int32)


def _select(mask, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)


def block_size(config: Config, n: int) -> int:
    """Trajectories per cache block for a batch of `n` (`n` itself when not blocking): at most
    `config.block` (or the backend's default), balanced over the blocks needed."""
    block = config.block
    if block is None:
        if jax.default_backend() != "cpu":
            block = ACCELERATOR_BLOCK
        else:  # tangents and maxima tables enlarge the working set of a step
            if not small_loops_active():
                block = DISPATCHED_BLOCK // (2 if config.tangents or config.maxima else 1)
            elif config.tangents:
                block = TANGENT_BLOCK
            else:
                block = DEFAULT_BLOCK // (2 if config.maxima else 1)
    if block == 0 or n <= block:
        return n
    # As many blocks as needed, of balanced sizes (a multiple of 8 lanes where that fits), so
    # padding the last block costs fewer than a block's worth of idle trajectories.
    nb = -(-n // int(block))
    even = -(-n // nb)
    return int(min(block, -(-even // 8) * 8))


def run(
    params: Params, y0, config: Config, t0=0.0, tangents0=None, system: System = OSCILLATOR
) -> Solution:
    r"""Integrate a batch of trajectories at a fixed step and record the requested observables.

    A pure, traceable function (use it inside `jit`, `vmap`, `lax.scan`); the public entry point
    with input checking, adaptive solvers and device sharding is `integrate`.

    **Arguments:**

    - `params`: a `Params` whose leaves are scalars or of shape `(N,)` (keep the leaves that
      are the same for every trajectory scalar: the step is then much faster).
    - `y0`: initial states, `(N, 4)`; their dtype (float64 or float32) is the dtype of the run.
    - `config`: a `Config`.
    - `t0`: initial time (scalar or `(N,)`); the excitation phase is $2\omega t_0$.
    - `tangents0`: optional initial tangent vectors `(N, k, 4)` (default: the first `k`
      unit vectors).
    - `system`: the `System` integrated (default the paper's oscillator; `4` above is its
      dimension, `system.dim` in general, and $2\omega$ its forcing rate).

    **Returns:** a `Solution`.
    """
    y0 = jnp.asarray(y0)
    if not jnp.issubdtype(y0.dtype, jnp.floating):
        y0 = y0.astype(jax.dtypes.canonicalize_dtype(float))
    n, dtype = y0.shape[0], y0.dtype
    params = jax.tree_util.tree_map(
        lambda x: (
            jnp.asarray(x, dtype)
            if jnp.ndim(x) == 0
            else jnp.broadcast_to(jnp.asarray(x, dtype), (n,))
        ),
        params,
    )
    t0 = jnp.asarray(t0, dtype)
    if t0.ndim:
        t0 = jnp.broadcast_to(t0, (n,))
    k, d = config.tangents, system.dim
    if y0.ndim != 2 or y0.shape[1] != d:
        raise InputError(f"initial states must have shape (N, {d}), got {y0.shape}")
    if k > d:
        raise InputError(f"tangents must be at most the state dimension {d}, got {k}")
    if k:
        if tangents0 is None:
            tangents0 = jnp.broadcast_to(jnp.eye(d, dtype=dtype)[:k], (n, k, d))
        tangents0 = jnp.asarray(tangents0, dtype)
    mat = materializer(y0)
    block = block_size(config, n)
    if block >= n:
        # On CPU, from a vector's worth of trajectories on, a whole number of vectors: every
        # trajectory then runs through the vectorised loop body, never through the scalar
        # remainder loop (which may round differently), so a result does not depend on how a
        # batch is split over devices (`_shard.map_batch` keeps at least `LANES` per device).
        if mat is not None and n > LANES and n % LANES:
            block = -(-n // LANES) * LANES
        else:
            return _run_block(system, params, y0, t0, tangents0, config, mat)

    # Cache blocking: pad the batch to whole blocks (repeating the last trajectory, so no NaNs
    # appear), integrate block after block, and cut the padding off again.
    nb = -(-n // block)
    pad = nb * block - n

    def blocks(x):
        if pad:
            x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)], axis=0)
        return x.reshape((nb, block) + x.shape[1:])

    leaves, treedef = jax.tree_util.tree_flatten(params)
    batched = [i for i, x in enumerate(leaves) if x.ndim]
    xs = (
        [blocks(leaves[i]) for i in batched],
        blocks(y0),
        None if t0.ndim == 0 else blocks(t0),
        None if tangents0 is None else blocks(tangents0),
    )

    def one_block(args):
        p_b, y_b, t_b, tan_b = args
        full = list(leaves)
        for i, x in zip(batched, p_b, strict=True):
            full[i] = x
        p = jax.tree_util.tree_unflatten(treedef, full)
        return _run_block(system, p, y_b, t0 if t_b is None else t_b, tan_b, config, mat)

    if nb == 1:
        sol = one_block(jax.tree_util.tree_map(lambda x: x[0], xs))
        return jax.tree_util.tree_map(lambda x: x[:n], sol)
    sol = lax.map(one_block, xs)
    return jax.tree_util.tree_map(lambda x: x.reshape((nb * block,) + x.shape[2:])[:n], sol)


def _run_block(system, params, y0, t0, tangents0, config: Config, mat) -> Solution:
    """`run` on one block of trajectories (parameter leaves scalars or `(n,)`)."""
    n = y0.shape[0]
    dtype = y0.dtype
    scheme = get_scheme(config.method)
    spp = config.steps_per_period
    period, rate = system.period(params), system.forcing_rate(params)
    if jnp.ndim(period) == 0 and jax.default_backend() == "cpu" and small_loops_active():
        # A step size, rotation and excitation phase per lane: in loops compiled as one
        # function a scalar omega made the step much slower (docs/performance.md); the arrays
        # cost nothing measurable.
        period, rate = jnp.broadcast_to(period, (n,)), jnp.broadcast_to(rate, (n,))
    h = period / spp
    # The forcing angle rate*t advances by an exact rotation per step; rate*T is a multiple of
    # 2 pi, so the pair is re-seeded exactly at every period.
    phase0 = rate * t0
    seed = (jnp.cos(phase0), jnp.sin(phase0))
    rot = {}
    for ci in set(scheme.c) | {1.0}:
        if ci != 0.0:
            rot[ci] = (jnp.cos(rate * ci * h), jnp.sin(rate * ci * h))
    k = config.tangents
    d = y0.shape[1]
    traced = []  # whether the system gives the trace of its Jacobian (found while tracing)
    y = tuple(y0[:, m] for m in range(y0.shape[1]))
    src = derivative_sources(system, params, y, seed)
    cols = maxima_columns(system, src) if config.maxima or config.rms else None
    seg = segment_length(spp)

    def advance(carry, record: bool):
        """One excitation period; returns (carry, per-period outputs).

        In the transient (`record=False`) no tangents, Jacobians or observers are carried.
        """
        y, acc, tangents, status, logs, obs = carry
        y_start, acc_start, tangents_start = y, acc, tangents
        if record and k:
            # The tangent part of the first stage, for the (renormalised) tangent vectors.
            _, dks, tr = stage_eval(system, params, y, seed, tangents, src)
            first = (acc, dks, tr)
        else:
            first = (acc, [], None)

        rows = keeps_rows(config, record)
        save = record and config.save_steps

        def body(inner, j):
            y, first, cs, tangents, obs = inner
            y_new, t_new, div = rk_step(
                system, scheme, params, h, rot, y, first, cs, tangents, src, mat
            )
            cr, sr = rot[1.0]
            cs_new = (cs[0] * cr - cs[1] * sr, cs[1] * cr + cs[0] * sr)
            first_new = stage_eval(system, params, y_new, cs_new, t_new, src)
            if record:
                traced.append(div is not None)
                obs = observe(config, obs, y_new, div, rows, cols)
            # A table row: the state and accelerations at the start of the step (loop inputs,
            # so keeping them costs one pass each and recomputes nothing), as six `(n,)`
            # columns: interleaving them into `(n, 6)` rows cost more than the step itself.
            out = None
            if rows or save:
                out = tuple(jnp.broadcast_arrays(*(y + first[0])))
            return (y_new, first_new, cs_new, t_new, obs), out

        def segment(inner, j0, length):
            """`length` steps from step `j0`, then the observers of their table."""
            if not (rows or save):
                return lax.fori_loop(j0, j0 + length, lambda j, c: body(c, j)[0], inner), None
            inner, table = lax.scan(body, inner, j0 + jnp.arange(length))
            if rows:
                y, first, cs, tangents, obs = inner
                end = tuple(jnp.broadcast_arrays(*(y + first[0])))
                obs = end_segment(config, obs, h, table, end, cols, mat)
                inner = (y, first, cs, tangents, obs)
            return inner, (table if save else None)

        def segment_in_place(carry, j0):
            """`segment` for the maxima alone: the rows go into table buffers carried from
            segment to segment and written in place, one row per step, and hold the state
            after each step (values the step has just computed). Both save the scan's
            per-segment allocation of its outputs and the copies of the loop inputs a row of
            them needs: 1.45x -> 1.37x the plain step."""
            inner, table = carry
            start = tuple(jnp.broadcast_arrays(*(inner[0] + inner[1][0])))

            def step(j, c):
                inner, table = c
                inner, _ = body(inner, j0 + j)
                y, first = inner[0], inner[1]
                row = jnp.broadcast_arrays(*(y + first[0]))
                table = tuple(
                    lax.dynamic_update_index_in_dim(t, r, j, 0)
                    for t, r in zip(table, row, strict=True)
                )
                return inner, table

            inner, table = lax.fori_loop(0, seg, step, (inner, table))
            y, first, cs, tangents, obs = inner
            obs = end_segment(config, obs, h, table, start, cols, mat, edge_first=True)
            return ((y, first, cs, tangents, obs), table), None

        inner = (y, first, seed, tangents, obs)
        per_step = None
        if rows and not save:
            nfull, rest = divmod(spp, seg)
            table = tuple(jnp.zeros((seg, n), dtype) for _ in range(len(y) + len(first[0])))
            (inner, _), _ = lax.scan(
                lambda c, i: segment_in_place(c, i * seg), (inner, table), jnp.arange(nfull)
            )
            if rest:
                inner, _ = segment(inner, nfull * seg, rest)
        elif rows or save:
            nfull, rest = divmod(spp, seg)
            inner, tables = lax.scan(
                lambda c, i: segment(c, i * seg, seg), inner, jnp.arange(nfull)
            )
            if rest:
                inner, last = segment(inner, nfull * seg, rest)
            if save:
                per_step = tuple(t.reshape((nfull * seg,) + t.shape[2:]) for t in tables)
                if rest:
                    per_step = tuple(
                        jnp.concatenate([a, b]) for a, b in zip(per_step, last, strict=True)
                    )
        else:
            inner = lax.fori_loop(0, spp, lambda j, c: body(c, j)[0], inner)
        y, first, _, tangents, obs = inner
        acc = first[0]

        # Health: a trajectory that went bad is frozen at the start of this period.
        code = _health(y, config.bound, system.bounded_components)
        frozen = (status == Status.DIVERGED) | (status == Status.NONFINITE)
        newly = (~frozen) & (code != Status.OK)
        status = jnp.where(newly, code, status)
        bad = frozen | newly
        y = _select(bad, y_start, y)
        acc = _select(bad, acc_start, acc)
        tangents = [_select(bad, a, b) for a, b in zip(tangents_start, tangents, strict=True)]

        outputs = {}
        if record:
            if tangents:
                tangents, step_logs = gram_schmidt(tangents)
                logs = [lg + jnp.where(bad, 0.0, s) for lg, s in zip(logs, step_logs, strict=True)]
                outputs["logs"] = jnp.stack(logs, axis=-1)
            if config.strobe:
                outputs["strobe"] = jnp.stack(y, axis=-1)
            obs = flush_sums(obs)
            if config.maxima:
                obs, outputs["maxima"] = flush_maxima(obs)
            if per_step is not None:
                outputs["steps"] = per_step
        return (y, acc, tangents, status, logs, obs), outputs

    status = jnp.zeros((n,), jnp.int32)
    obs = init_observers(config, n, dtype, cols)
    acc = stage_eval(system, params, y, seed, [], src)[0]
    if config.transient:
        carry = (y, acc, [], status, [], obs)
        carry, _ = lax.scan(lambda c, _: advance(c, False), carry, None, length=config.transient)
        y, acc, status = carry[0], carry[1], carry[3]

    tangents = []
    if k:
        tangents = [tuple(tangents0[:, i, m] for m in range(d)) for i in range(k)]
    logs = [jnp.zeros((n,), dtype) for _ in range(k)]
    carry = (y, acc, tangents, status, logs, obs)

    carry, outputs = lax.scan(lambda c, _: advance(c, True), carry, None, length=config.periods)
    y, acc, tangents, status, logs, obs = carry
    frozen = (status == Status.DIVERGED) | (status == Status.NONFINITE)
    nan = jnp.asarray(jnp.nan, dtype)
    period = jnp.broadcast_to(period, (n,))

    def mask_bad(x):
        shape = (n,) + (1,) * (x.ndim - 1)
        return jnp.where(frozen.reshape(shape), nan, x)

    result = dict(final=jnp.stack(y, axis=-1), status=status, period=period)
    if config.strobe:
        result["strobe"] = mask_bad(jnp.moveaxis(outputs["strobe"], 0, 1))
    if config.save_steps:
        # Rows of every recorded period (the start of each step), then the final state.
        table = outputs["steps"]  # six (P, spp, n) arrays
        flat = [jnp.reshape(jnp.moveaxis(c, 2, 0), (n, -1)) for c in table]
        last = jnp.stack(y + acc, -1)[:, None, :]
        both = jnp.concatenate([jnp.stack(flat, -1), last], axis=1)
        ys, acc_steps = both[..., :d], both[..., d:]
        m = ys.shape[1]
        start = jnp.broadcast_to(t0 + config.transient * period, (n,))
        hh = jnp.broadcast_to(h, (n,))
        result["ts"] = start[:, None] + jnp.arange(m, dtype=dtype)[None, :] * hh[:, None]
        result["ys"] = mask_bad(ys)
        result["accel"] = mask_bad(acc_steps)
    if config.rms:
        count = config.periods * spp
        sums = [obs[f"sum{i + 1}"] for i in range(len(cols["rms"]))]
        amp = jnp.sqrt(2.0 * jnp.stack(sums, axis=-1) / count)
        result["amplitude"] = mask_bad(amp)
    if config.maxima:
        mx = outputs["maxima"]
        u1, u2a, n1, u2, n2 = (
            jnp.moveaxis(mx[name], 0, 1) for name in ("u1", "u2_at_u1", "n1", "u2", "n2")
        )
        overflow = obs["overflow"]
        result["maxima"] = Maxima(
            u1=mask_bad(u1),
            u2_at_u1=mask_bad(u2a),
            n1=n1,
            u2=mask_bad(u2),
            n2=n2,
            overflow=overflow,
        )
        status = jnp.where((status == Status.OK) & overflow, Status.OVERFLOW, status)
        result["status"] = status.astype(jnp.int32)
    if k:
        elapsed = config.periods * period
        running_logs = jnp.moveaxis(outputs["logs"], 0, 1)  # (N, P, k)
        counts = jnp.arange(1, config.periods + 1, dtype=dtype)
        result["lyapunov_running"] = mask_bad(
            running_logs / (counts[None, :, None] * period[:, None, None])
        )
        result["lyapunov"] = mask_bad(jnp.stack(logs, -1) / elapsed[:, None])
        div = obs["div"] / (config.periods * spp)
        result["divergence"] = mask_bad(div if any(traced) else jnp.full_like(div, jnp.nan))
        result["tangents"] = mask_bad(jnp.stack([jnp.stack(t, -1) for t in tangents], axis=1))
    return Solution(**result)

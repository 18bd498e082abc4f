r"""Fast batched fixed-step integration of Eqs. (ndeqs), with fused on-line observables.

Layout and tricks (each measured to matter on CPU):

- structure of arrays: the state is four arrays of shape `(N,)`, every parameter broadcast to
  `(N,)`, so one step is a handful of fused elementwise loops with no gathers or stacking;
- the excitation $\cos 2\omega\tau$ is never evaluated on the hot path: $(\cos, \sin)$ of
  $2\omega\tau$ advance by an exact rotation once per step and every stage reuses it; since
  $2\omega T = 4\pi$ the rotation is re-seeded exactly at each excitation period, so round-off
  cannot accumulate beyond one period;
- the derivative at the end of a step is the first stage of the next (carried), and is what the
  event-accurate maxima and the Hermite interpolation use;
- tangent vectors (Lyapunov exponents) are integrated with the same stages, reusing the
  friction and spring slopes of the state evaluation;
- time is an integer step counter (no drifting `t += h`);
- trajectories that leave the divergence bound or go non-finite are frozen at their last healthy
  period and flagged; the rest of the batch never sees them.
"""

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from ._eom import accelerations, accelerations_and_jacobian
from ._errors import InputError, Status
from ._params import Params
from ._poincare import quintic_hermite, step_maximum


@dataclasses.dataclass(frozen=True)
class Scheme:
    """An explicit Runge–Kutta tableau used at a fixed step (Python floats, static)."""

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]


RK4 = Scheme(
    "rk4",
    4,
    a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
    c=(0.0, 0.5, 0.5, 1.0),
)


@functools.cache
def _dopri8() -> Scheme:
    # The 8th-order Dormand–Prince 8(5,3) tableau, taken from diffrax, used at a fixed step.
    import diffrax

    t = diffrax.Dopri8.tableau
    a = ((),) + tuple(tuple(float(x) for x in row) for row in t.a_lower)
    b = tuple(float(x) for x in t.b_sol)
    c = (0.0,) + tuple(float(x) for x in t.c)
    while b[-1] == 0.0:  # trailing stages used only by the error estimate
        a, b, c = a[:-1], b[:-1], c[:-1]
    return Scheme("rk8", 8, a=a, b=b, c=c)


FIXED_METHODS = ("rk4", "rk8")
ADAPTIVE_METHODS = ("tsit5", "dopri5", "dopri8")
METHODS = FIXED_METHODS + ADAPTIVE_METHODS


def get_scheme(method: str) -> Scheme:
    """The fixed-step scheme called `method` (`"rk4"` or `"rk8"`)."""
    if method == "rk4":
        return RK4
    if method == "rk8":
        return _dopri8()
    raise InputError(f"unknown fixed-step method {method!r}; choose one of {FIXED_METHODS}")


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
    - `tangents`: number of tangent vectors for Lyapunov exponents (0–4), renormalised
      (Gram–Schmidt) once per period.
    - `bound`: divergence bound on $|u_1|$, $|u_2|$.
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
        if not 0 <= self.tangents <= 4:
            raise InputError(f"tangents must be between 0 and 4, got {self.tangents}")
        if not (math.isfinite(self.bound) and self.bound > 0):
            raise InputError(f"bound must be positive and finite, got {self.bound!r}")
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

    - `final`: state at the end of the record, `(N, 4)`.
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
    """Broadcast every numeric leaf of `params` to shape `(n,)`."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,)), params)


# --------------------------------------------------------------------------------------------
# One step of an explicit RK scheme on the SoA state, with optional tangents.


def _stage_eval(params, y, cos2, want_jac):
    u1, v1, u2, v2 = y
    if want_jac:
        (a1, a2), jac = accelerations_and_jacobian(params, u1, v1, u2, v2, cos2)
        return (a1, a2), jac
    return accelerations(params, u1, v1, u2, v2, cos2), None


def _tangent_derivative(jac, d):
    j11, j12, j13, j31, j33, j34 = jac
    du1, dv1, du2, dv2 = d
    return (dv1, j11 * du1 + j12 * dv1 + j13 * du2, dv2, j31 * du1 + j33 * du2 + j34 * dv2)


def _combine(base, h, coeffs, ks):
    # base + h * sum_j coeffs[j] * ks[j], skipping zero coefficients at trace time.
    out = []
    for m in range(4):
        acc = None
        for cj, kj in zip(coeffs, ks, strict=False):
            if cj != 0.0:
                term = cj * kj[m]
                acc = term if acc is None else acc + term
        out.append(base[m] if acc is None else base[m] + h * acc)
    return tuple(out)


def _rk_step(scheme, params, h, rot, y, first, cs, tangents):
    """Advance one step. `first` = ((a1, a2), jac) at `y`; `rot[c]` = (cos, sin) of 2ωch."""
    want_jac = bool(tangents)
    c, s = cs
    ks = []
    dks = [[] for _ in tangents]
    div_terms = []
    for i, ci in enumerate(scheme.c):
        if i == 0:
            yi = y
            (a1, a2), jac = first
            tis = tangents
        else:
            yi = _combine(y, h, scheme.a[i], ks)
            cr, sr = rot[ci]
            (a1, a2), jac = _stage_eval(params, yi, c * cr - s * sr, want_jac)
            tis = [_combine(t, h, scheme.a[i], dk) for t, dk in zip(tangents, dks, strict=True)]
        ks.append((yi[1], a1, yi[3], a2))
        if want_jac:
            for dk, ti in zip(dks, tis, strict=True):
                dk.append(_tangent_derivative(jac, ti))
            div_terms.append(jac[1] + jac[5])
    y_new = _combine(y, h, scheme.b, ks)
    t_new = [_combine(t, h, scheme.b, dk) for t, dk in zip(tangents, dks, strict=True)]
    div = None
    if want_jac:
        div = sum(bi * d for bi, d in zip(scheme.b, div_terms, strict=True) if bi != 0.0)
    return y_new, t_new, div


# --------------------------------------------------------------------------------------------
# The run: transient periods, then recorded periods with observers.


def _health(y, bound):
    u1, v1, u2, v2 = y
    finite = jnp.isfinite(u1) & jnp.isfinite(v1) & jnp.isfinite(u2) & jnp.isfinite(v2)
    inside = (jnp.abs(u1) <= bound) & (jnp.abs(u2) <= bound)
    code = jnp.where(finite, jnp.where(inside, Status.OK, Status.DIVERGED), Status.NONFINITE)
    return code.astype(jnp.int32)


def _select(mask, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)


def _gram_schmidt(tangents):
    """Modified Gram–Schmidt on SoA tangent vectors; returns (orthonormal vectors, log norms)."""
    out, logs = [], []
    for t in tangents:
        for q in out:
            dot = sum(a * b for a, b in zip(t, q, strict=True))
            t = tuple(a - dot * b for a, b in zip(t, q, strict=True))
        norm = jnp.sqrt(sum(a * a for a in t))
        safe = jnp.where(norm > 0, norm, 1.0)
        out.append(tuple(a / safe for a in t))
        logs.append(jnp.log(safe))
    return out, logs


def run(params: Params, y0, config: Config, t0=0.0, tangents0=None) -> Solution:
    r"""Integrate a batch of trajectories at a fixed step and record the requested observables.

    A pure, traceable function (use it inside `jit`, `vmap`, `lax.scan`); the public entry point
    with input checking, adaptive solvers and device sharding is `integrate`.

    **Arguments:**

    - `params`: a `Params` whose leaves are scalars or of shape `(N,)`.
    - `y0`: initial states, `(N, 4)`.
    - `config`: a `Config`.
    - `t0`: initial time (scalar or `(N,)`); the excitation phase is $2\omega t_0$.
    - `tangents0`: optional initial tangent vectors `(N, k, 4)` (default: the first `k`
      unit vectors).

    **Returns:** a `Solution`.
    """
    y0 = jnp.asarray(y0)
    n = y0.shape[0]
    dtype = y0.dtype
    params = broadcast_params(params, n)
    scheme = get_scheme(config.method)
    spp = config.steps_per_period
    omega = params.omega
    period = 2.0 * jnp.pi / omega
    h = period / spp
    t0 = jnp.broadcast_to(jnp.asarray(t0, dtype), (n,))
    phase0 = 2.0 * omega * t0
    seed = (jnp.cos(phase0), jnp.sin(phase0))
    rot = {}
    for ci in set(scheme.c) | {1.0}:
        if ci != 0.0:
            rot[ci] = (jnp.cos(2.0 * omega * ci * h), jnp.sin(2.0 * omega * ci * h))
    k = config.tangents
    want_jac = k > 0

    def advance(carry, record: bool):
        """One excitation period; returns (carry, per-period outputs).

        In the transient (`record=False`) no tangents, Jacobians or observers are carried.
        """
        y, first, tangents, status, logs, obs = carry
        use_jac = record and want_jac
        y_start, first_start, tangents_start = y, first, tangents

        def body(inner, j):
            y, first, cs, tangents, obs = inner
            y_new, t_new, div = _rk_step(scheme, params, h, rot, y, first, cs, tangents)
            cr, sr = rot[1.0]
            cs_new = (cs[0] * cr - cs[1] * sr, cs[1] * cr + cs[0] * sr)
            first_new = _stage_eval(params, y_new, cs_new[0], use_jac)
            if record:
                obs = _observe(config, obs, h, y, first[0], y_new, first_new[0], div)
            out = (y_new, first_new[0]) if record and config.save_steps else None
            return (y_new, first_new, cs_new, t_new, obs), out

        inner = (y, first, seed, tangents, obs)
        if record and config.save_steps:
            inner, per_step = lax.scan(body, inner, jnp.arange(spp))
        else:
            inner = lax.fori_loop(0, spp, lambda j, c: body(c, j)[0], inner)
            per_step = None
        y, first, _, tangents, obs = inner

        # Health: a trajectory that went bad is frozen at the start of this period.
        code = _health(y, config.bound)
        frozen = (status == Status.DIVERGED) | (status == Status.NONFINITE)
        newly = (~frozen) & (code != Status.OK)
        status = jnp.where(newly, code, status)
        bad = frozen | newly
        y = _select(bad, y_start, y)
        first = _select(bad, first_start, first)
        tangents = [_select(bad, a, b) for a, b in zip(tangents_start, tangents, strict=True)]

        outputs = {}
        if record:
            if tangents:
                tangents, step_logs = _gram_schmidt(tangents)
                logs = [lg + jnp.where(bad, 0.0, s) for lg, s in zip(logs, step_logs, strict=True)]
                outputs["logs"] = jnp.stack(logs, axis=-1)
            if config.strobe:
                outputs["strobe"] = jnp.stack(y, axis=-1)
            if config.maxima:
                obs, outputs["maxima"] = _flush_maxima(obs)
            if per_step is not None:
                outputs["steps"] = per_step
        return (y, first, tangents, status, logs, obs), outputs

    y = tuple(y0[:, m] for m in range(4))
    status = jnp.zeros((n,), jnp.int32)
    obs = _init_observers(config, n, dtype)
    if config.transient:
        carry = (y, _stage_eval(params, y, seed[0], False), [], status, [], obs)
        carry, _ = lax.scan(lambda c, _: advance(c, False), carry, None, length=config.transient)
        y, status = carry[0], carry[3]

    tangents = []
    if k:
        if tangents0 is None:
            tangents0 = jnp.broadcast_to(jnp.eye(4, dtype=dtype)[:k], (n, k, 4))
        tangents0 = jnp.asarray(tangents0, dtype)
        tangents = [tuple(tangents0[:, i, m] for m in range(4)) for i in range(k)]
    logs = [jnp.zeros((n,), dtype) for _ in range(k)]
    carry = (y, _stage_eval(params, y, seed[0], want_jac), tangents, status, logs, obs)

    y_rec0, first_rec0 = carry[0], carry[1][0]
    carry, outputs = lax.scan(lambda c, _: advance(c, True), carry, None, length=config.periods)
    y, first, tangents, status, logs, obs = carry
    frozen = (status == Status.DIVERGED) | (status == Status.NONFINITE)
    nan = jnp.asarray(jnp.nan, dtype)

    def mask_bad(x):
        shape = (n,) + (1,) * (x.ndim - 1)
        return jnp.where(frozen.reshape(shape), nan, x)

    result = dict(final=jnp.stack(y, axis=-1), status=status, period=period)
    if config.strobe:
        result["strobe"] = mask_bad(jnp.moveaxis(outputs["strobe"], 0, 1))
    if config.save_steps:
        ys_steps, acc_steps = outputs["steps"]  # each (P, spp, N) tuples
        ys = jnp.stack([jnp.reshape(jnp.moveaxis(c, 2, 0), (n, -1)) for c in ys_steps], -1)
        acc = jnp.stack([jnp.reshape(jnp.moveaxis(c, 2, 0), (n, -1)) for c in acc_steps], -1)
        ys = jnp.concatenate([jnp.stack(y_rec0, -1)[:, None, :], ys], axis=1)
        acc = jnp.concatenate([jnp.stack(first_rec0, -1)[:, None, :], acc], axis=1)
        m = ys.shape[1]
        start = t0 + config.transient * period
        result["ts"] = start[:, None] + jnp.arange(m, dtype=dtype)[None, :] * h[:, None]
        result["ys"] = mask_bad(ys)
        result["accel"] = mask_bad(acc)
    if config.rms:
        count = config.periods * spp
        amp = jnp.sqrt(2.0 * jnp.stack([obs["sq1"], obs["sq2"]], axis=-1) / count)
        result["amplitude"] = mask_bad(amp)
    if config.maxima:
        mx = outputs["maxima"]
        u1, u2a, n1, u2, n2 = (jnp.moveaxis(mx[name], 0, 1) for name in
                               ("u1", "u2_at_u1", "n1", "u2", "n2"))  # fmt: skip
        overflow = obs["overflow"]
        result["maxima"] = Maxima(
            u1=mask_bad(u1), u2_at_u1=mask_bad(u2a), n1=n1, u2=mask_bad(u2), n2=n2,
            overflow=overflow,
        )  # fmt: skip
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
        result["divergence"] = mask_bad(obs["div"] / (config.periods * spp))
        result["tangents"] = mask_bad(jnp.stack([jnp.stack(t, -1) for t in tangents], axis=1))
    return Solution(**result)


# --------------------------------------------------------------------------------------------
# On-line observers.


def _init_observers(config: Config, n, dtype):
    obs = {}
    if config.rms:
        obs["sq1"] = jnp.zeros((n,), dtype)
        obs["sq2"] = jnp.zeros((n,), dtype)
    if config.maxima:
        kk = config.maxima
        nan = jnp.full((n, kk), jnp.nan, dtype)
        obs.update(u1=nan, u2_at_u1=nan, u2=nan, n1=jnp.zeros((n,), jnp.int32),
                   n2=jnp.zeros((n,), jnp.int32), overflow=jnp.zeros((n,), bool))  # fmt: skip
    if config.tangents:
        obs["div"] = jnp.zeros((n,), dtype)
    return obs


def _observe(config, obs, h, y0, acc0, y1, acc1, div):
    obs = dict(obs)
    if config.rms:
        obs["sq1"] = obs["sq1"] + y1[0] * y1[0]
        obs["sq2"] = obs["sq2"] + y1[2] * y1[2]
    if div is not None:
        obs["div"] = obs["div"] + div
    if config.maxima:
        u1a, v1a, u2a, v2a = y0
        u1b, v1b, u2b, v2b = y1
        a1a, a2a = acc0
        a1b, a2b = acc1
        slots = jnp.arange(config.maxima)

        def record(obs_):
            obs_ = dict(obs_)
            e1, th1, m1 = step_maximum(h, u1a, v1a, a1a, u1b, v1b, a1b)

            at1 = quintic_hermite(th1, h, u2a, v2a, a2a, u2b, v2b, a2b)
            e2, _, m2 = step_maximum(h, u2a, v2a, a2a, u2b, v2b, a2b)
            for e, vals, count_key, keys in (
                (e1, (m1, at1), "n1", ("u1", "u2_at_u1")),
                (e2, (m2,), "n2", ("u2",)),
            ):
                count = obs_[count_key]
                put = e[:, None] & (slots[None, :] == count[:, None])
                for key, val in zip(keys, vals, strict=True):
                    obs_[key] = jnp.where(put, val[:, None], obs_[key])
                obs_["overflow"] = obs_["overflow"] | (e & (count >= config.maxima))
                obs_[count_key] = count + e.astype(jnp.int32)
            return obs_

        any_event = jnp.any((v1a > 0) & (v1b <= 0)) | jnp.any((v2a > 0) & (v2b <= 0))
        obs = lax.cond(any_event, record, lambda o: dict(o), obs)
    return obs


def _flush_maxima(obs):
    obs = dict(obs)
    out = {}
    kk = obs["u1"].shape[1]
    for key in ("u1", "u2_at_u1", "u2"):
        out[key] = obs[key]
        obs[key] = jnp.full_like(obs[key], jnp.nan)
    for key in ("n1", "n2"):
        out[key] = jnp.minimum(obs[key], kk)
        obs[key] = jnp.zeros_like(obs[key])
    return obs, out

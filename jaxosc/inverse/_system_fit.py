r"""Identification of any `System`'s parameters from time series of its state components.

A record is a CSV with a time column `t` and one column per measured state component, named
as in `System.names` (a subset may be measured: a position without its velocity, one
oscillator of two). The model is the System's own equations in its own units; there is no
physical layer (that is the paper's apparatus, `_identify`).

The fit is multiple shooting: the record's samples are split into `segments` consecutive
pieces; the unknowns are the named parameters and every segment's initial state (all
components, measured or not). The residuals are the measured components predicted from each
segment's start minus the data, and the continuity of the state between segments, each row
divided by its component's scale (the RMS of the data column; 1 for unmeasured components),
so that components in different units count alike. The predictions come from a fixed-step
Runge–Kutta scheme on the samples' grid (`substeps` steps between samples), differentiated by
forward-mode AD; Levenberg–Marquardt (optimistix) minimises the sum of squares, and the
Gauss–Newton covariance at the optimum gives the standard errors.
"""

import dataclasses
import math
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._errors import InputError
from ..engine._integrate import FIXED_METHODS, get_scheme
from ..engine._schemes import explicit_rk_step
from ._lsq import gauss_newton_covariance
from ._measurements import MIN_SAMPLES

# ---------------------------------------------------------------------------------------------
# Records.


@dataclasses.dataclass(frozen=True)
class StateSeries:
    """Measured state components of a `System` at increasing, evenly spaced times.

    **Fields:** `t` `(M,)`, `values` `(M, m)`, `names` (the `m` measured components, names of
    `System.names`), `meta` (from `#` lines).
    """

    t: np.ndarray
    values: np.ndarray
    names: tuple
    meta: dict = dataclasses.field(default_factory=dict)


def read_state_series(path, system) -> StateSeries:
    """A record of `system`'s state components: header `t,NAME,...` (names from
    `system.names`, any subset, any order); `#` lines are comments or `# key = value`
    metadata. `InputError` (one line) on anything unusable."""
    from ._measurements import _cells, _number, _read_rows

    path, header, lines, meta = _read_rows(path)  # size limit, encoding, comments, metadata
    rows = [
        [_number(path, n, c, v) for c, v in zip(header, vals, strict=True)]
        for n, vals in _cells(path, lines, range(len(header)), header)
    ]
    if "t" not in header:
        raise InputError(f"{path}: no time column 't' in the header {','.join(header)}")
    names = [h for h in header if h != "t"]
    unknown = [h for h in names if h not in system.names]
    if unknown:
        raise InputError(
            f"{path}: column {unknown[0]!r} is not a state component of "
            f"{type(system).__name__} ({', '.join(system.names)})"
        )
    if not names or len(set(names)) != len(names) or header.count("t") != 1:
        raise InputError(f"{path}: give each measured component once, besides 't'")
    data = np.asarray(rows, float).reshape(-1, len(header))
    if len(data) < MIN_SAMPLES:
        raise InputError(f"{path}: {len(data)} samples, at least {MIN_SAMPLES} needed")
    if not np.all(np.isfinite(data)):
        raise InputError(f"{path}: non-finite values")
    t = data[:, header.index("t")]
    dt = np.diff(t)
    if not np.all(dt > 0) or np.max(np.abs(dt - dt.mean())) > 1e-6 * dt.mean():
        raise InputError(f"{path}: the times must increase in equal steps")
    order = [header.index(h) for h in names]
    return StateSeries(t=t, values=data[:, order], names=tuple(names), meta=meta)


def write_state_series(path, data: StateSeries, *, outputs=None) -> Path:
    """Write `data` as a CSV `t,NAME,...` (metadata in `#` lines), atomically."""
    from ._measurements import _write

    rows = [
        (f"{t:.12g}", *(f"{v:.12e}" for v in row))
        for t, row in zip(data.t, data.values, strict=True)
    ]
    return _write(path, ("t", *data.names), rows, data.meta, outputs)


# ---------------------------------------------------------------------------------------------
# The model on the samples' grid.


def _trajectory(system, scheme, params, y0, t0, dt, samples, substeps):
    """States at `t0 + i dt`, `i = 0..samples-1`, from `y0` (fixed-step RK, `substeps` steps
    per sample interval), `(samples, dim)`."""
    h = dt / substeps

    def one(y, t):
        def step(j, y_):
            s = t + j * h
            stage = lambda i, c, z: ((system.field(s + c * h, z[0], params),), None)  # noqa: E731
            return explicit_rk_step(scheme, h, (y_,), stage)[0][0]

        y1 = jax.lax.fori_loop(0, substeps, step, y)
        return y1, y1

    times = t0 + dt * jnp.arange(samples - 1)
    _, ys = jax.lax.scan(one, y0, times)
    return jnp.concatenate([y0[None], ys], axis=0)


def substeps_for(system, params, dt: float, steps_per_period: int) -> int:
    """Steps between samples so that a forcing period has at least `steps_per_period`."""
    T = float(system.period(params))
    return max(1, math.ceil(steps_per_period * dt / T - 1e-9))


def simulate_state_series(
    system,
    params,
    y0,
    *,
    duration: float,
    rate: float,
    measure=None,
    noise: float = 0.0,
    seed: int = 0,
    t0: float = 0.0,
    steps_per_period: int = 400,
    method: str = "rk8",
    meta: dict | None = None,
) -> StateSeries:
    r"""A synthetic record of `system`: the trajectory from `y0` at `t0`, sampled at `rate`
    per unit time for `duration`, the `measure` components (names; default the components
    with maxima, else all) with Gaussian noise of `noise` times each column's RMS (`seed`).
    Integrated by `method` with at least `steps_per_period` steps per forcing period."""
    params = system.check(params)
    y0 = system.check_state(y0)
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(rate) and rate > 0):
        raise InputError("duration and rate must be positive and finite")
    if not (math.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be non-negative, got {noise!r}")
    names = default_measured(system) if measure is None else tuple(measure)
    for name in names:
        if name not in system.names:
            raise InputError(f"unknown state component {name!r}; known: {', '.join(system.names)}")
    samples = int(math.floor(duration * rate + 1e-9)) + 1
    if samples < MIN_SAMPLES:
        raise InputError(
            f"{samples} samples: raise duration or rate (at least {MIN_SAMPLES} samples)"
        )
    dt = 1.0 / rate
    sub = substeps_for(system, params, dt, steps_per_period)
    ys = np.asarray(
        _simulate(system, get_scheme(method), params, jnp.asarray(y0), t0, dt, samples, sub)
    )
    if not np.all(np.isfinite(ys)) or np.max(np.abs(ys)) > system.bound:
        raise InputError("the trajectory diverges: nothing to record")
    idx = [system.names.index(n) for n in names]
    clean = ys[:, idx]
    rng = np.random.default_rng(seed)
    std = noise * np.sqrt(np.mean(clean**2, axis=0))
    values = clean + rng.normal(size=clean.shape) * std
    info = dict(meta or {})
    info.setdefault("noise_std", dict(zip(names, std.tolist(), strict=True)))
    return StateSeries(t=t0 + dt * np.arange(samples), values=values, names=names, meta=info)


@eqx.filter_jit
def _simulate(system, scheme, params, y0, t0, dt, samples, substeps):
    return _trajectory(system, scheme, params, y0, t0, dt, samples, substeps)


def default_measured(system) -> tuple:
    """The components a record measures by default: those with maxima (positions), else all."""
    comps = [c for c, _ in system.maxima]
    return tuple(system.names[c] for c in comps) if comps else tuple(system.names)


# ---------------------------------------------------------------------------------------------
# The fit.


@dataclasses.dataclass(frozen=True)
class StateFit:
    """A fit of named parameters of a `System` to a `StateSeries`.

    **Fields:** `names`, `estimates` / `std_errors` (dicts by name), `initial_state` `(dim,)`
    (at the first sample), `segment_states` `(segments, dim)`, `cost` (½ the sum of squared
    scaled residuals), `iterations`, `converged`, `rms` (residual RMS per measured component,
    in its units), `t`, `data` `(M, m)`, `prediction` `(M, m)` (the model from the fitted
    segment states), `measured` (component names), `correlation` `(k, k)`.
    """

    names: tuple
    estimates: dict
    std_errors: dict
    initial_state: np.ndarray
    segment_states: np.ndarray
    cost: float
    iterations: int
    converged: bool
    rms: dict
    t: np.ndarray
    data: np.ndarray
    prediction: np.ndarray
    measured: tuple
    correlation: np.ndarray

    def to_json(self, system) -> dict:
        return {
            "estimates": self.estimates,
            "std_errors": self.std_errors,
            "cost": self.cost,
            "iterations": self.iterations,
            "converged": self.converged,
            "initial_state": dict(zip(system.names, self.initial_state.tolist(), strict=True)),
            "segments": int(self.segment_states.shape[0]),
            "rms": self.rms,
            "measured": list(self.measured),
        }


class _Residual(eqx.Module):
    system: object = eqx.field(static=True)
    scheme: object = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    bounds: tuple = eqx.field(static=True)  # sample index ranges of the segments
    measured: tuple = eqx.field(static=True)  # component indices
    substeps: int = eqx.field(static=True)
    fix_ic: bool = eqx.field(static=True)
    base: object  # the parameters not fitted
    theta0: jax.Array
    theta_scale: jax.Array
    y_fixed: jax.Array
    t: jax.Array
    data: jax.Array
    scale: jax.Array  # (dim,) component scales
    weight: float = eqx.field(static=True, default=1.0)

    def params(self, z):
        theta = self.theta0 + self.theta_scale * z[: len(self.names)]
        changes = {n: theta[i] for i, n in enumerate(self.names)}
        return self.system.apply_overrides(self.base, changes)

    def states(self, z):
        n, d = len(self.names), self.system.dim
        if self.fix_ic:
            return self.y_fixed[None]
        return z[n:].reshape(len(self.bounds), d) * self.scale

    def predict(self, z):
        """Per segment: the predicted states at its samples, and at the next segment's first
        sample (continuity)."""
        p = self.params(z)
        Y = self.states(z)
        dt = self.t[1] - self.t[0]
        out = []
        for k, (lo, hi) in enumerate(self.bounds):
            end = min(hi + 1, self.t.shape[0])
            ys = _trajectory(
                self.system, self.scheme, p, Y[k], self.t[lo], dt, end - lo, self.substeps
            )
            out.append(ys)
        return out, Y

    def __call__(self, z, args=None):
        preds, Y = self.predict(z)
        idx = jnp.asarray(self.measured)
        rows = []
        for k, (lo, hi) in enumerate(self.bounds):
            ys = preds[k]
            rows.append(((ys[: hi - lo, idx] - self.data[lo:hi]) / self.scale[idx]).ravel())
            if k + 1 < len(self.bounds):
                rows.append(self.weight * (ys[hi - lo] - Y[k + 1]) / self.scale)
        return jnp.concatenate(rows)


def _initial_states(system, data: StateSeries, bounds, y0, measured):
    """Starting segment states: measured components from the data, a velocity of a measured
    position from the data's central differences, the rest from `y0`."""
    from ..model._system import derivative_sources

    d = system.dim
    y0 = np.zeros(d) if y0 is None else np.asarray(y0, float)
    comps = [system.names.index(n) for n in data.names]
    # which component is the derivative of which (velocities of positions)
    ys = tuple(jnp.zeros((1,)) for _ in range(d))
    src = derivative_sources(system, system.default_params(), ys, (jnp.ones((1,)), jnp.zeros((1,))))
    deriv_of = {j: i for i, (kind, j) in enumerate(src) if kind == "y"}  # d(comp i)/dt = comp j
    slope = np.gradient(data.values, data.t, axis=0)
    out = np.tile(y0, (len(bounds), 1))
    for k, (lo, _) in enumerate(bounds):
        for col, c in enumerate(comps):
            out[k, c] = data.values[lo, col]
        for j, i in deriv_of.items():
            if i in comps and j not in comps:
                out[k, j] = slope[lo, comps.index(i)]
    return out


def fit_state_series(
    system,
    params,
    data: StateSeries,
    names,
    *,
    start: dict | None = None,
    y0=None,
    fix_ic: bool = False,
    segments: int = 1,
    steps_per_period: int = 100,
    method: str = "rk4",
    max_steps: int = 200,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    continuity_weight: float = 1.0,
) -> StateFit:
    r"""Fit the `names` of `system`'s parameters to `data` (a `StateSeries`).

    **Arguments:** `params` (the known values, and the starting values of the fitted ones
    unless `start` gives them), `names` (in `system.param_names`), `y0` (the full starting
    state at the first sample for the components the data do not give; default zeros,
    velocities of measured positions from the data), `fix_ic` (hold the initial state at `y0`:
    one segment, no state unknowns), `segments` (multiple shooting), `steps_per_period` and
    `method` (`rk4`, `rk8`) of the model, `max_steps` of Levenberg–Marquardt.

    **Returns:** a `StateFit`.
    """
    names = tuple(names)
    if not names:
        raise InputError("name at least one parameter to fit")
    for n in names:
        if n not in system.param_names:
            raise InputError(
                f"unknown parameter {n!r} to fit; known: {', '.join(system.param_names)}"
            )
    if len(set(names)) != len(names):
        raise InputError("a fitted parameter is named twice")
    if method not in FIXED_METHODS:
        raise InputError(f"the fit needs a fixed-step method ({', '.join(FIXED_METHODS)})")
    M = len(data.t)
    segments = int(segments)
    if fix_ic:
        if y0 is None:
            raise InputError("holding the initial state (fix_ic) needs it: give y0")
        segments = 1
    if not 1 <= segments <= M // 4:
        raise InputError(f"segments must be between 1 and {M // 4} for {M} samples")
    params = system.check(system.apply_overrides(params, dict(start or {})))
    theta0 = np.array([float(getattr(params, n)) for n in names])
    theta_scale = np.where(np.abs(theta0) > 1e-12, np.abs(theta0), 1.0)
    edges = np.linspace(0, M, segments + 1).round().astype(int)
    bounds = tuple((int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True))
    measured = tuple(system.names.index(n) for n in data.names)
    scale = np.ones(system.dim)
    rms = np.sqrt(np.mean(data.values**2, axis=0))
    scale[list(measured)] = np.where(rms > 0, rms, 1.0)
    Y0 = _initial_states(system, data, bounds, y0, measured)
    dt = float(data.t[1] - data.t[0])
    residual = _Residual(
        system=system,
        scheme=get_scheme(method),
        names=names,
        bounds=bounds,
        measured=measured,
        substeps=substeps_for(system, params, dt, steps_per_period),
        fix_ic=bool(fix_ic),
        base=params,
        theta0=jnp.asarray(theta0),
        theta_scale=jnp.asarray(theta_scale),
        y_fixed=jnp.asarray(np.zeros(system.dim) if y0 is None else np.asarray(y0, float)),
        t=jnp.asarray(data.t),
        data=jnp.asarray(data.values),
        scale=jnp.asarray(scale),
        weight=float(continuity_weight),
    )
    z0 = np.concatenate([np.zeros(len(names)), [] if fix_ic else (Y0 / scale).ravel()])
    z, steps, ok = _solve(residual, jnp.asarray(z0), rtol, atol, int(max_steps))
    r, J = _jacobian(residual, z)
    r, J = np.asarray(r), np.asarray(J)
    dof = max(1, r.size - z.size)
    cost = 0.5 * float(r @ r)
    finite = bool(np.all(np.isfinite(r)) and np.all(np.isfinite(J)))
    if finite:
        cov, _ = gauss_newton_covariance(J, 2.0 * cost / dof)
    else:  # the model diverged from these parameters: flagged, not an exception
        cov = np.full((z.size, z.size), np.nan)
    k = len(names)
    theta = theta0 + theta_scale * np.asarray(z[:k])
    var = np.diag(cov)[:k] * theta_scale**2
    sd = np.sqrt(var)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[:k, :k] / np.sqrt(np.outer(np.diag(cov)[:k], np.diag(cov)[:k]))
    preds, Y = _predict(residual, z)
    prediction = np.concatenate(
        [np.asarray(preds[i])[: hi - lo][:, list(measured)] for i, (lo, hi) in enumerate(bounds)]
    )
    Y = np.asarray(Y)
    resid = prediction - data.values
    return StateFit(
        names=names,
        estimates={n: float(v) for n, v in zip(names, theta, strict=True)},
        std_errors={n: float(v) for n, v in zip(names, sd, strict=True)},
        initial_state=Y[0],
        segment_states=Y,
        cost=cost,
        iterations=int(steps),
        converged=bool(ok) and finite and bool(np.all(np.isfinite(theta))),
        rms={n: float(np.sqrt(np.mean(resid[:, i] ** 2))) for i, n in enumerate(data.names)},
        t=np.asarray(data.t),
        data=np.asarray(data.values),
        prediction=prediction,
        measured=tuple(data.names),
        correlation=corr,
    )


@eqx.filter_jit
def _solve(residual, z0, rtol, atol, max_steps):
    sol = optx.least_squares(
        residual,
        optx.LevenbergMarquardt(rtol=rtol, atol=atol),
        z0,
        max_steps=max_steps,
        throw=False,
    )
    ok = sol.result == optx.RESULTS.successful
    return sol.value, sol.stats["num_steps"], ok


@eqx.filter_jit
def _jacobian(residual, z):
    return residual(z), jax.jacfwd(residual)(z)


@eqx.filter_jit
def _predict(residual, z):
    return residual.predict(z)

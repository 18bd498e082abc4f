r"""Identification of $k_{13}$, $k_{15}$, $T$ (and $c$, $k_{11}$) from measured displacements.

The unknowns are the chosen Table 1 quantities, fitted as $z = \log(\theta/\theta_{start})$ so
they stay positive, and the initial state of every shooting segment. The residual of a record
is the simulated minus the measured displacement of each cart, divided by that cart's RMS
displacement (a relative noise model, which is what `simulate_measurements` adds); with more
than one segment (multiple shooting) the mismatch between the end of one segment and the start
of the next is a further residual, weighted lightly in a first stage (quick progress into the
basin of the optimum) and heavily in a second, so that at the optimum the segments join into
one trajectory of Eq. (equ1). Levenberg–Marquardt with forward-mode Jacobians through the
fixed-step integrator solves the least-squares problem; the Gauss–Newton covariance at the
optimum gives standard errors.

Multiple shooting is what makes long records usable: a single trajectory integrated from a
wrong start drifts out of phase with the data within a few periods, and the cost becomes a
landscape of local minima; short segments started from the measured states stay close to the
data, so the fit converges from far away.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..model._params import PhysicalParams
from ._lsq import Outcome, gauss_newton_covariance, jacobian_matrix, solve_rounds
from ._measurements import TimeSeries
from ._segments import Layout, make_layout, predict, states_from_data

FIT_NAMES = ("k13", "k15", "T", "c", "k11")
UNITS = {"k13": "N/m^3", "k15": "N/m^5", "T": "N", "c": "N s/m", "k11": "N/m"}
_FIELD = {"k13": "k13", "k15": "k15", "T": "T1", "c": "c1", "k11": "k11"}
# Weights of the continuity residuals relative to the (RMS-scaled) data residuals: a loose
# first stage reaches the basin quickly (segments may still disagree a little), the tight
# second one joins them into one trajectory (violations ~1e-3 of the noise level).
CONTINUITY_WEIGHTS = (30.0, 1e3)
# A parameter is reported as not identified when its relative standard error exceeds this.
POORLY_IDENTIFIED = 0.5


def check_fit_names(names) -> tuple[str, ...]:
    """Validate the names of the unknowns (`k13`, `k15`, `T`, `c`, `k11`), in order."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = tuple(names)
    if not names:
        raise InputError("nothing to fit: name at least one of " + ", ".join(FIT_NAMES))
    for name in names:
        if name not in FIT_NAMES:
            raise InputError(f"cannot fit {name!r}; choose among {', '.join(FIT_NAMES)}")
    if len(set(names)) != len(names):
        raise InputError(f"a parameter is named twice in {','.join(names)}")
    return names


def tied_value(phys: PhysicalParams, name: str) -> float:
    """The Table 1 value of `name` (`T` is $T_1 = T_2$, `c` is $c_1 = c_2$, ...)."""
    return float(np.asarray(getattr(phys, _FIELD[name])))


class Fit(eqx.Module):
    """An identification result.

    **Fields:**

    - `names`: the fitted Table 1 symbols; `values`, `std_errors` `(n,)` in SI units;
      `covariance`, `correlation` `(n, n)`; `start` `(n,)`: the starting values.
    - `initial_state` `(4,)`: $(x_1, \\dot x_1, x_2, \\dot x_2)$ at the first sample (m, m/s)
      (NaN for a sweep-only fit).
    - `cost`: $\\tfrac12\\lVert r\\rVert^2$ at the optimum; `iterations`; `converged`;
      `message`; `warnings` (identifiability).
    - `noise_std` `(2,)`: RMS of the time-series residuals of each cart (m).
    - `segments`: shooting segments used, starting at `segment_starts` (s); `t` `(M,)`,
      `x_data`, `x_fit` `(M, 2)` (m) for plots.
    - `sweep`: a dict of fitted sweep curves for plots (empty without sweep data).
    - `phys`: the `PhysicalParams` at the optimum.
    - `jumps`: a dict of measured and fitted jump frequencies (empty without jump data; see
      `jaxosc.inverse._jumps.JumpBlock.summary`).
    """

    names: tuple[str, ...] = eqx.field(static=True)
    values: np.ndarray
    std_errors: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    start: np.ndarray
    initial_state: np.ndarray
    cost: float
    iterations: int
    converged: bool
    noise_std: np.ndarray
    segments: int
    segment_starts: np.ndarray
    t: np.ndarray
    x_data: np.ndarray
    x_fit: np.ndarray
    sweep: dict
    phys: PhysicalParams
    message: str = eqx.field(static=True, default="")
    warnings: tuple[str, ...] = eqx.field(static=True, default=())
    jumps: dict = eqx.field(default_factory=dict)

    @property
    def estimates(self) -> dict:
        """`{name: value}` in SI units."""
        return {n: float(v) for n, v in zip(self.names, self.values, strict=True)}

    @property
    def errors(self) -> dict:
        """`{name: standard error}` in SI units."""
        return {n: float(v) for n, v in zip(self.names, self.std_errors, strict=True)}

    def correlation_of(self, a: str, b: str) -> float:
        """Correlation coefficient of two fitted parameters (NaN if one is not fitted)."""
        if a not in self.names or b not in self.names:
            return float("nan")
        return float(self.correlation[self.names.index(a), self.names.index(b)])


def apply_unknowns(base: PhysicalParams, names, start, z) -> PhysicalParams:
    """`base` with `name = start·exp(z)` for each fitted name (both carts where tied)."""
    return base.set_tied(**{n: start[i] * jnp.exp(z[i]) for i, n in enumerate(names)})


class SeriesBlock(eqx.Module):
    """The residuals of one time-series record (data misfit and shooting continuity)."""

    layout: Layout
    u_data: jax.Array
    scale: jax.Array
    omega_ref: jax.Array
    weight: jax.Array
    continuity: jax.Array
    fixed_state: jax.Array | None
    friction: str = eqx.field(static=True)
    method: str = eqx.field(static=True)

    def states(self, y):
        if self.fixed_state is None:
            return y
        return jnp.concatenate([self.fixed_state[None], y], axis=0)

    def __call__(self, phys, y):
        states = self.states(y)
        u, ends, ok = predict(
            phys,
            states,
            self.layout,
            omega_ref=self.omega_ref,
            friction=self.friction,
            method=self.method,
        )
        data = jnp.sqrt(self.weight) * (u - self.u_data) / self.scale
        cont = self.continuity * (ends[:-1] - states[1:])
        # A segment that left the divergence bound gives a large finite residual, so the
        # trial step is rejected instead of poisoning the solve with NaN.
        data = jnp.where(ok & jnp.isfinite(data), data, 1e3)
        cont = jnp.where(ok & jnp.isfinite(cont), cont, 1e3)
        return data, cont


class Problem(eqx.Module):
    """The full residual: unknown parameters plus the unknown states of every record."""

    base: PhysicalParams
    start: jax.Array
    names: tuple[str, ...] = eqx.field(static=True)
    series: tuple = ()
    sweeps: tuple = ()
    jumps: tuple = ()

    def __call__(self, y, args=None):
        phys = apply_unknowns(self.base, self.names, self.start, y["z"])
        out = {}
        for i, block in enumerate(self.series):
            out[f"series{i}"], out[f"continuity{i}"] = block(phys, y["states"][i])
        for i, block in enumerate(self.sweeps):
            out[f"sweep{i}"] = block(phys)
        for i, block in enumerate(self.jumps):
            out[f"jumps{i}"] = block(phys)
        return out


def _with_continuity(problem: Problem, weight: float) -> Problem:
    """`problem` with every record's continuity weight set to `weight` (no recompilation)."""
    blocks = tuple(
        eqx.tree_at(lambda b: b.continuity, b, jnp.asarray(float(weight))) for b in problem.series
    )
    return eqx.tree_at(lambda p: p.series, problem, blocks)


def _series_block(
    data: TimeSeries,
    beam_speed,
    phys0,
    *,
    segments,
    steps_per_period,
    method,
    friction,
    weight,
    initial_state,
    fit_initial_state,
):
    layout = make_layout(data.t, beam_speed, segments=segments, steps_per_period=steps_per_period)
    delta1 = float(phys0.delta1)
    omega_ref = float(phys0.omega_n)
    u_data = np.asarray(data.x) / delta1
    scale = np.sqrt(np.mean(u_data * u_data, axis=0))
    if np.any(scale <= 0):
        raise InputError("a cart's displacement record is identically zero; nothing to fit")
    guess = states_from_data(
        data.t,
        data.x,
        np.asarray(layout.segment_starts),
        omega_ref,
        delta1,
        period=2 * np.pi / beam_speed,
    )
    if initial_state is not None:
        guess[0] = np.asarray(initial_state, float) * np.array([1, 1 / omega_ref] * 2) / delta1
    fixed = None
    if not fit_initial_state:
        if initial_state is None:
            raise InputError("a fixed initial state needs initial_state (m, m/s)")
        fixed, guess = jnp.asarray(guess[0]), guess[1:]
    block = SeriesBlock(
        layout,
        jnp.asarray(u_data),
        jnp.asarray(scale),
        jnp.asarray(omega_ref),
        jnp.asarray(float(weight)),
        jnp.asarray(CONTINUITY_WEIGHTS[-1]),
        fixed,
        friction,
        method,
    )
    return block, jnp.asarray(guess)


def default_segments(data: TimeSeries, beam_speed: float, periods_per_segment: int = 2) -> int:
    """Segments of about `periods_per_segment` excitation periods over the whole record."""
    total = (data.t[-1] - data.t[0]) * beam_speed / (2 * np.pi)
    return max(1, int(np.ceil(total / periods_per_segment - 1e-9)))


def _residual_blocks(problem: Problem, y) -> dict:
    """`{key: slice}` of each residual block in the flat residual vector (`ravel_pytree` order)."""
    shapes = jax.eval_shape(problem, y)
    out, offset = {}, 0
    for key in sorted(shapes):
        size = int(np.prod(shapes[key].shape))
        out[key] = slice(offset, offset + size)
        offset += size
    return out


# Jump fits: a reduced chi^2 above this says the averaged model cannot reproduce the jumps
# within their uncertainty; estimates correlated beyond this are barely separated by the data.
JUMP_CHI2_WARN = 4.0
JUMP_CORRELATION_WARN = 0.95


def jump_warnings(names, correlation, condition, chi2, corrections) -> tuple[str, ...]:
    r"""What a fit to jump frequencies says about itself, beyond the identifiability warnings.

    - The averaged (CxA) model's main fold lies about 0.07 in ω below the full equations' jump
      down (docs/identify.md: 1.5373 against 1.606 for case A with friction, 1.639 against
      1.70–1.72 without). Where a block was fitted without the sweep correction and the reduced
      $\chi^2$ exceeds `JUMP_CHI2_WARN` (4), the model cannot reproduce the data within their
      uncertainty and the estimates carry that bias: say so, and point to the correction.
    - Two estimates correlated beyond `JUMP_CORRELATION_WARN` (0.95) in magnitude: the data
      barely separate them (with the condition number of the column-scaled Jacobian in the
      log-parameters).

    **Returns:** the warnings, a tuple of strings.
    """
    out = []
    plain = any(c is None for c in corrections)
    if plain and chi2 is not None and np.isfinite(chi2) and chi2 > JUMP_CHI2_WARN:
        out.append(
            f"the averaged model does not reproduce these jumps within their uncertainty "
            f"(reduced chi^2 = {chi2:.3g}): its fold lies about 0.07 in omega below the full "
            "equations' jump down, which biases the estimates; fit with the sweep correction "
            "(--jump-correction sweep, docs/identify.md)"
        )
    n = len(names)
    for i in range(n):
        for j in range(i + 1, n):
            rho = correlation[i, j]
            if np.isfinite(rho) and abs(rho) > JUMP_CORRELATION_WARN:
                out.append(
                    f"the data barely separate {names[i]} and {names[j]} (correlation "
                    f"{rho:.3f}, condition number of the Jacobian {condition:.3g}): their "
                    "estimates move together; add rows in other configurations or amplitudes, "
                    "or hold one of them known"
                )
    return tuple(out)


def _summarise(problem: Problem, y, outcome, n_state_dof: int, known_sd: bool = False) -> dict:
    """Standard errors, correlations and identifiability warnings at the optimum `y`.

    With `known_sd` (every residual already divided by its given standard deviation, as jump
    data are) the covariance is $(J^T J)^{-1}$; otherwise $s^2 (J^T J)^{-1}$ with $s^2$ the
    residual variance."""
    from jax.flatten_util import ravel_pytree

    r, jac = jacobian_matrix(problem, y, None)
    r, jac = np.asarray(r), np.asarray(jac)
    blocks = _residual_blocks(problem, y)
    data = np.concatenate([r[s] for k, s in blocks.items() if not k.startswith("continuity")])
    cost = 0.5 * float(r @ r)
    n = len(problem.names)
    dof = data.size - n - n_state_dof
    if dof < 0 or (dof == 0 and not known_sd):
        raise InputError(f"{data.size} data values cannot determine {n + n_state_dof} unknowns")
    sigma2 = 1.0 if known_sd else float(data @ data) / dof
    marker = jax.tree_util.tree_map(jnp.zeros_like, y)
    marker["z"] = jnp.ones_like(y["z"])
    zmask = np.asarray(ravel_pytree(marker)[0]) > 0.5
    cov_all, _ = gauss_newton_covariance(jac, sigma2)
    cov_z = cov_all[np.ix_(zmask, zmask)]
    values = np.asarray(problem.start) * np.exp(np.asarray(y["z"]))
    with np.errstate(invalid="ignore"):
        se_z = np.sqrt(np.diag(cov_z))
        corr = cov_z / np.outer(se_z, se_z)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    warnings = []
    for i, name in enumerate(problem.names):
        if not np.isfinite(se_z[i]) or se_z[i] > POORLY_IDENTIFIED:
            rel = "infinite" if not np.isfinite(se_z[i]) else f"{100 * se_z[i]:.0f} %"
            warnings.append(
                f"{name} is not identified by these data (relative standard error "
                f"{rel}): J^T J is near-singular in that direction"
            )
    finite = np.isfinite(se_z)
    if finite.sum() >= 2:
        eig, vec = np.linalg.eigh(corr[np.ix_(finite, finite)])
        if eig[0] < 1e-6:
            names = np.array(problem.names)[finite]
            involved = names[np.abs(vec[:, 0]) > 0.3]
            warnings.append(
                "J^T J is near-singular: the data hardly separate " + ", ".join(involved)
            )
    if not outcome.converged:
        warnings.append(f"the solver did not converge ({outcome.message})")
    cov = cov_z * np.outer(values, values)
    jz = jac[:, zmask]
    summary = dict(
        values=values,
        std_errors=values * se_z,
        covariance=cov,
        correlation=corr,
        cost=cost,
        warnings=tuple(warnings),
        # of the Jacobian in the log-parameters, columns scaled to unit norm
        condition=float(np.linalg.cond(jz / np.maximum(np.linalg.norm(jz, axis=0), 1e-300))),
    )
    if known_sd:
        summary["chi2_reduced"] = float(data @ data) / dof if dof > 0 else float("nan")
    return summary, {k: r[s] for k, s in blocks.items()}


def identify_parameters(
    phys: PhysicalParams,
    *,
    series=(),
    sweeps=(),
    jumps=(),
    fit=("k13", "k15", "T"),
    start: dict | None = None,
    segments: int | None = None,
    steps_per_period: int = 100,
    method: str = "rk4",
    friction: str = "smooth",
    initial_state=None,
    fit_initial_state: bool = True,
    max_steps: int = 200,
    round_steps: int = 20,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    progress=None,
    checkpoint=None,
) -> Fit:
    r"""Fit Table 1 quantities to time-series records and/or sweep curves, jointly.

    **Arguments:**

    - `phys`: the known dimensional parameters (masses, beam, ...); the fitted ones start from
      its values unless `start` says otherwise.
    - `series`: `[(TimeSeries, beam_speed, weight), ...]` records (beam speed $\Omega$ in rad/s).
    - `sweeps`: `[(SweepCurves, weight, options), ...]` (see `fit_sweep`).
    - `jumps`: `[(JumpMeasurements, weight, options), ...]` (see `fit_jumps`).
    - `fit`: names among `k13`, `k15`, `T`, `c`, `k11`; `start`: `{name: value}` (SI).
    - `segments`: multiple-shooting segments per record (default: about 4 excitation periods
      each; 1 is single shooting).
    - `steps_per_period`, `method` (`"rk4"`/`"rk8"`), `friction`: the model integrator and
      friction law.
    - `initial_state`: $(x_1, \dot x_1, x_2, \dot x_2)$ at the first sample (m, m/s) as a
      starting guess (default: estimated from the data); `fit_initial_state=False` holds it.
    - `max_steps`, `round_steps`, `rtol`, `atol`: Levenberg–Marquardt budget and tolerances.
    - `progress`, `checkpoint`: `progress(done, max_steps)` in solver steps, and a
      `Checkpoint` (see `solve_rounds`).

    **Returns:** a `Fit`.
    """
    names = check_fit_names(fit)
    phys = phys.check()
    start_values = {n: tied_value(phys, n) for n in names}
    for name, value in (start or {}).items():
        if name not in names:
            raise InputError(f"a start value for {name!r}, which is not fitted")
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"start value of {name} must be positive, got {value!r}")
        start_values[name] = float(value)
    for name, value in start_values.items():
        if value <= 0:
            raise InputError(f"{name} must start positive to be fitted in log space, got {value}")
    if not series and not sweeps and not jumps:
        raise InputError("no data to fit")
    blocks, states = [], []
    for data, beam_speed, weight in series:
        k = default_segments(data, beam_speed) if segments is None else segments
        block, guess = _series_block(
            data,
            beam_speed,
            phys,
            segments=k,
            steps_per_period=steps_per_period,
            method=method,
            friction=friction,
            weight=weight,
            initial_state=initial_state,
            fit_initial_state=fit_initial_state,
        )
        blocks.append(block)
        states.append(guess)
    sweep_blocks = tuple(
        make_sweep_block(c, phys, weight=w, friction=friction, **opts) for c, w, opts in sweeps
    )
    start_arr = jnp.asarray([start_values[n] for n in names])
    phys_start = phys.set_tied(**start_values)
    corrections = [opts.get("correction") for _, _, opts in jumps]

    def jump_blocks_at(ph):
        out = []
        for (d, w, opts), corr in zip(jumps, corrections, strict=True):
            opts = {k: v for k, v in opts.items() if k != "correction"}
            block = make_jump_block(d, ph, weight=w, fit=names, friction=friction, **opts)
            if corr is not None:
                offset = block.sweep_offsets(ph, **corr)
                block = eqx.tree_at(lambda b: b.offset, block, jnp.asarray(offset))
            out.append(block)
        return tuple(out)

    jump_blocks = jump_blocks_at(phys_start)
    problem = Problem(phys, start_arr, names, tuple(blocks), sweep_blocks, jump_blocks)
    y = {"z": jnp.zeros(len(names)), "states": tuple(states)}
    shooting = any(b.layout.segments > 1 for b in blocks)
    used, outcome = 0, None
    for stage, weight in enumerate(CONTINUITY_WEIGHTS if shooting else CONTINUITY_WEIGHTS[-1:]):
        problem = _with_continuity(problem, weight)
        if outcome is not None and used >= max_steps:
            break  # the budget is spent: `max_steps` bounds all stages together
        report = (
            None
            if progress is None
            else (lambda n, total, u=used: progress(min(u + n, max_steps), max_steps))
        )
        outcome = solve_rounds(
            problem,
            y,
            None,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps - used,
            round_steps=round_steps,
            progress=report,
            checkpoint=checkpoint,
            index_offset=1000 * stage,
        )
        used += outcome.iterations
        y = outcome.y
    if any(c is not None for c in corrections):
        # the averaging offsets again, at the estimate (anchors re-located there too)
        jump_blocks = jump_blocks_at(apply_unknowns(phys, names, start_arr, y["z"]))
        problem = eqx.tree_at(lambda p: p.jumps, problem, jump_blocks)
        outcome = solve_rounds(
            problem,
            y,
            None,
            rtol=rtol,
            atol=atol,
            max_steps=max(max_steps - used, round_steps),
            round_steps=round_steps,
            checkpoint=checkpoint,
            index_offset=5000,
        )
        used += outcome.iterations
        y = outcome.y
    message = outcome.message
    if not outcome.converged and message.startswith("no convergence"):
        message = f"no convergence in {used} steps"
    outcome = Outcome(y=y, iterations=used, converged=outcome.converged, message=message)
    summary, residuals = _summarise(
        problem,
        y,
        outcome,
        4 * len(blocks) if fit_initial_state else 0,
        known_sd=bool(jump_blocks)
        and all(b.known_sd for b in jump_blocks)
        and not blocks
        and not sweep_blocks,
    )
    chi2 = summary.pop("chi2_reduced", None)
    best = apply_unknowns(phys, names, start_arr, y["z"])
    if jump_blocks:
        summary["warnings"] = summary["warnings"] + jump_warnings(
            names, summary["correlation"], summary.pop("condition"), chi2, corrections
        )
    else:
        summary.pop("condition")
    t = x_data = x_fit = np.zeros((0, 2))
    x0 = np.full(4, np.nan)
    noise = np.full(2, np.nan)
    if blocks:
        block, st = blocks[0], np.asarray(blocks[0].states(y["states"][0]))
        delta1 = float(phys.delta1)
        t, x_data = series[0][0].t, series[0][0].x
        r = residuals["series0"].reshape(-1, 2)
        x_fit = x_data + r * np.asarray(block.scale) * delta1 / np.sqrt(float(block.weight))
        noise = np.sqrt(np.mean((x_fit - x_data) ** 2, axis=0))
        x0 = st[0] * delta1 * np.array([1, float(block.omega_ref)] * 2)
    sweep_fit = {}
    for i, block in enumerate(sweep_blocks):
        sweep_fit[f"sweep{i}"] = block.curves(best, residuals[f"sweep{i}"])
    jump_fit = {}
    for i, block in enumerate(jump_blocks):
        jump_fit[f"jumps{i}"] = block.summary(best)
        if chi2 is not None:
            jump_fit[f"jumps{i}"]["chi2_reduced"] = chi2
    return Fit(
        names=names,
        start=np.asarray(start_arr),
        initial_state=x0,
        iterations=outcome.iterations,
        converged=outcome.converged,
        noise_std=noise,
        segments=blocks[0].layout.segments if blocks else 0,
        segment_starts=np.asarray(blocks[0].layout.segment_starts) if blocks else np.zeros(0),
        t=t,
        x_data=x_data,
        x_fit=x_fit,
        sweep=sweep_fit,
        jumps=jump_fit,
        phys=best,
        message=outcome.message,
        **summary,
    )


def fit_time_series(
    data: TimeSeries,
    phys: PhysicalParams,
    beam_speed: float,
    *,
    fit=("k13", "k15", "T"),
    **options,
) -> Fit:
    r"""Fit `fit` (names among k13, k15, T, c, k11) to one displacement record.

    **Arguments:** `data` (SI), `phys` (the known parameters and default starting values),
    `beam_speed` $\Omega$ (rad/s; the beam angle is taken as zero at $t = 0$), `fit`, and any
    option of `identify_parameters` (`start`, `segments`, `initial_state`, ...).

    **Returns:** a `Fit` with estimates, standard errors and the fitted record.
    """
    return identify_parameters(phys, series=[(data, float(beam_speed), 1.0)], fit=fit, **options)


def make_sweep_block(curves, phys, **options):
    """The residual block of measured sweep curves (see `jaxosc.inverse._sweep_fit`)."""
    from ._sweep_fit import SweepBlock

    return SweepBlock.build(curves, phys, **options)


def fit_sweep(
    curves, phys: PhysicalParams, *, fit=("k13", "k15", "T"), sweep_options=None, **options
) -> Fit:
    r"""Fit `fit` to measured up/down amplitude curves (`SweepCurves`, SI).

    **Arguments:** `curves`; `phys`; `fit`; `sweep_options`: model sweep settings
    (`transient`, `periods` per beam speed, `steps_per_period`, `y0` the non-dimensional state
    at the first speed); any option of `identify_parameters`.

    **Returns:** a `Fit` (its `sweep` holds the fitted curves).
    """
    return identify_parameters(
        phys, sweeps=[(curves, 1.0, dict(sweep_options or {}))], fit=fit, **options
    )


def make_jump_block(data, phys, **options):
    """The residual block of measured jump frequencies (see `jaxosc.inverse._jumps`)."""
    from ._jumps import JumpBlock

    return JumpBlock.build(data, phys, **options)


def fit_jumps(
    data, phys: PhysicalParams, *, fit=("k13", "k15", "T"), jump_options=None, **options
) -> Fit:
    r"""Fit `fit` to measured jump frequencies (`JumpMeasurements`, SI) by weighted least
    squares through the differentiable CxA jump points (`jaxosc.inverse._jumps`).

    **Arguments:** `data`; `phys` (the known parameters; each row's configuration columns
    replace its fields); `fit`; `jump_options`: `omega_range` (the non-dimensional range in
    which the points are located), `offset` `(R, 4)` added to the model (SI; e.g. from
    `sweep_offsets`); any option of `identify_parameters`.

    **Returns:** a `Fit` (`jumps["jumps0"]` holds the measured and fitted values and the
    reduced χ²). Standard errors are $(J^T J)^{-1}$ of the residuals divided by their
    standard deviations (known uncertainties, not rescaled by the residual variance).
    """
    return identify_parameters(
        phys, jumps=[(data, 1.0, dict(jump_options or {}))], fit=fit, **options
    )


def fit_joint(
    series,
    curves,
    phys: PhysicalParams,
    beam_speed: float,
    *,
    fit=("k13", "k15", "T"),
    weights=(1.0, 1.0),
    sweep_options=None,
    **options,
) -> Fit:
    r"""Fit one time-series record and sweep curves together.

    The cost is $w_s\lVert r_{series}\rVert^2 + w_c\lVert r_{sweep}\rVert^2$ with both residuals
    relative to the RMS of their data; `weights = (w_s, w_c)`. Since a record has many more
    samples than a sweep has points, a larger `w_c` gives the curves a say.

    **Returns:** a `Fit`.
    """
    ws, wc = (float(w) for w in weights)
    if not (ws > 0 and wc > 0):
        raise InputError(f"weights must be positive, got {weights!r}")
    return identify_parameters(
        phys,
        series=[(series, float(beam_speed), ws)],
        sweeps=[(curves, wc, dict(sweep_options or {}))],
        fit=fit,
        **options,
    )

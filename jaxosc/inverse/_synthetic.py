"""Synthetic measurements: what a displacement sensor on each cart would record, with noise.

The reference trajectory is integrated by an error-controlled diffrax solver (8th-order
Dormand–Prince, `rtol` 1e-10 by default) and saved exactly at the sample instants, so data made
here never share a discretisation with the fixed-step model that `fit_time_series` fits.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..engine._adaptive import ADAPTIVE_METHODS, check_state, solve_adaptive
from ..engine._integrate import FIXED_METHODS
from ..model._cases import CASE_STATE
from ..model._oscillator import vector_field
from ..model._params import Params, PhysicalParams
from ._measurements import SweepCurves, TimeSeries
from ._segments import make_layout, sample

MAX_SAMPLES = 10**8  # samples per record: beyond this the arrays alone exceed memory


def _check(duration, rate, noise):
    for name, value in (("duration", duration), ("rate", rate)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be positive and finite, got {value!r}")
    if not (math.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be non-negative and finite, got {noise!r}")
    if not duration * rate <= MAX_SAMPLES:
        raise InputError(
            f"duration x rate gives {duration * rate:.3g} samples; at most {MAX_SAMPLES:.0e}"
        )
    count = int(math.floor(duration * rate + 1e-9))
    if count < 2:
        raise InputError(f"duration x rate gives {count} samples; need at least 2")
    return count


def add_noise(x, noise: float, seed: int):
    """Gaussian noise of standard deviation `noise` × (RMS of each column) added to `x` `(M, 2)`.

    **Returns:** `(noisy, std)`: the noisy signals and the per-column standard deviations (m).
    """
    x = np.asarray(x, float)
    std = noise * np.sqrt(np.mean(x * x, axis=0))
    rng = np.random.default_rng(seed)
    return x + std * rng.standard_normal(x.shape), std


def trajectory_at(
    params: Params,
    omega_n: float,
    y0,
    t,
    *,
    method: str = "dopri8",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 2_000_000,
    steps_per_period: int = 200,
):
    r"""Non-dimensional displacements $u_1, u_2$ at physical times `t` (s), from $\tau = 0$.

    **Arguments:** `params` (with $\omega = \Omega/\omega_n$), `omega_n` (rad/s), the
    non-dimensional initial state `y0` `(4,)` at $t = 0$, sample times `t` `(M,)` (s,
    increasing, $\ge 0$), `method` (`"dopri8"`, `"dopri5"`, `"tsit5"` adaptive; `"rk4"`, `"rk8"`
    fixed step with `steps_per_period`), tolerances.

    **Returns:** `(M, 2)` NumPy array.
    """
    t = np.asarray(t, float)
    y0 = jnp.asarray(y0, float)
    if method in FIXED_METHODS:
        beam_speed = float(params.omega) * omega_n
        # Prepend t = 0 so the single segment starts from y0 at the excitation phase zero.
        tt = np.concatenate([[0.0], t]) if t[0] > 0 else t
        layout = make_layout(tt, beam_speed, segments=1, steps_per_period=steps_per_period)
        u, _, ok = jax.jit(lambda p, y: sample(p, omega_n, y[None], layout, method=method))(
            params, y0
        )
        if not bool(ok):
            raise InputError("the simulated trajectory diverged; check the parameters")
        return np.asarray(u)[len(tt) - len(t) :]
    if method not in ADAPTIVE_METHODS:
        raise InputError(
            f"unknown method {method!r}; choose one of rk4, rk8, " + ", ".join(ADAPTIVE_METHODS)
        )
    taus = jnp.asarray(omega_n * t)

    @jax.jit
    def solve(p, y):
        return solve_adaptive(
            lambda s, z, q: vector_field(s, z, q),
            y,
            0.0,
            taus[-1],
            0.01,
            p,
            method=method,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps,
            ts=taus,
        )

    ys, ok = solve(params, y0)
    ys = np.asarray(ys)
    if not bool(ok) or not np.all(np.isfinite(ys)):
        raise InputError("the reference integration failed (diverged or too many steps)")
    return ys[:, 0::2]


def simulate_measurements(
    params: Params,
    phys: PhysicalParams,
    y0,
    *,
    duration: float,
    rate: float,
    noise: float = 0.01,
    seed: int = 0,
    method: str = "dopri8",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    meta: dict | None = None,
) -> tuple[TimeSeries, np.ndarray]:
    r"""Noisy displacement records of both carts, sampled at `rate` for `duration` seconds.

    **Arguments:**

    - `params`: non-dimensional parameters, $\omega = \Omega/\omega_n$ included (normally
      `to_nondimensional(phys, Omega / phys.omega_n)`).
    - `phys`: the dimensional parameters that set the units: $t = \tau/\omega_n$,
      $x = \delta_1 u$.
    - `y0`: non-dimensional initial state $(u_1, u_1', u_2, u_2')$ at $t = 0$, where the beam
      angle is zero.
    - `duration` (s), `rate` (Hz): samples at $t = 0, 1/\mathrm{rate}, \ldots$.
    - `noise`: relative noise level (standard deviation / RMS of each cart's displacement).
    - `seed`: NumPy random seed; `method`, `rtol`, `atol`: see `trajectory_at`.
    - `meta`: extra metadata for the CSV comment lines.

    **Returns:** `(data, clean)`: the `TimeSeries` (`meta` gains `noise_std` in m) and the
    noise-free displacements `(M, 2)` in m.
    """
    count = _check(float(duration), float(rate), float(noise))
    t = np.arange(count) / float(rate)
    omega_n = float(phys.omega_n)
    delta1 = float(phys.delta1)
    clean = delta1 * trajectory_at(params, omega_n, y0, t, method=method, rtol=rtol, atol=atol)
    noisy, std = add_noise(clean, float(noise), int(seed))
    info = dict(meta or {})
    info.update(noise=float(noise), noise_std=std, seed=int(seed), rate=float(rate), method=method)
    return TimeSeries(t=t, x=noisy, meta=info), clean


def simulate_sweep_measurements(
    params: Params,
    phys: PhysicalParams,
    beam_speeds,
    *,
    directions: str = "both",
    y0=CASE_STATE["B"],
    transient: int = 60,
    periods: int = 20,
    steps_per_period: int = 400,
    noise: float = 0.01,
    seed: int = 0,
    progress=None,
    meta: dict | None = None,
) -> tuple[SweepCurves, np.ndarray]:
    r"""Noisy up/down amplitude curves (√2·RMS, m) of a phase-continuous sweep of beam speeds.

    **Arguments:**

    - `params`, `phys`: as in `simulate_measurements` ($\omega$ is set per step).
    - `beam_speeds`: increasing beam speeds $\Omega$ (rad/s), `(S,)`.
    - `directions`: `"up"`, `"down"` or `"both"`.
    - `y0`: non-dimensional state at the first step of each direction (with dry friction a
      sweep started at rest stays at rest); `transient`, `periods`: excitation
      periods per step; `steps_per_period`: resolution (default 400, finer than the fit's
      model so the data do not share its discretisation).
    - `noise`: relative noise (× RMS of each cart's curve); `seed`; `progress(done, total)`
      (beam speeds).

    **Returns:** `(curves, clean)`: the `SweepCurves` and the noise-free amplitudes `(S', 2)`.
    """
    from ..analyses._sweep import frequency_sweep

    w = np.asarray(beam_speeds, float)
    if w.ndim != 1 or w.size < 2 or np.any(np.diff(w) <= 0) or np.any(w <= 0):
        raise InputError("beam speeds of a sweep must be positive and increasing (2 or more)")
    if directions not in ("up", "down", "both"):
        raise InputError(f"directions must be up, down or both, got {directions!r}")
    omega_n = float(phys.omega_n)
    parts, amp, state = [], [], check_state(y0)
    for d in ("up", "down"):
        if directions not in (d, "both"):
            continue
        speeds = w if d == "up" else w[::-1]
        total = len(w) * (2 if directions == "both" else 1)
        report = (
            None
            if progress is None
            else (lambda done, _, base=len(parts), n=total: progress(base + done, n))
        )
        res = frequency_sweep(
            params,
            state,
            speeds / omega_n,
            transient=transient,
            periods=periods,
            steps_per_period=steps_per_period,
            progress=report,
        )
        if np.any(np.asarray(res.status) != 0):
            raise InputError(f"the simulated {d} sweep diverged; check the parameters")
        parts += [(s, d) for s in speeds]
        amp.append(np.asarray(res.amplitude))
    clean = float(phys.delta1) * np.concatenate(amp)
    noisy, std = add_noise(clean, float(noise), int(seed))
    noisy = np.maximum(noisy, 0.0)  # a measured amplitude is never negative
    info = dict(meta or {})
    info.update(
        noise=float(noise),
        noise_std=std,
        seed=int(seed),
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        y0=np.asarray(y0),
    )
    curves = SweepCurves(
        np.array([p[0] for p in parts]), noisy, np.array([p[1] for p in parts]), info
    )
    return curves, clean


def _largest_step(amplitude, sign: int, first: int = 0):
    """Index `k >= first` of the largest change `sign·(a[k+1] − a[k])` of a sweep's cart-1
    amplitude, and that change."""
    change = sign * np.diff(amplitude)
    k = first + int(np.argmax(change[first:]))
    return k, float(change[k])


def _on_branch(amplitude, launch, direction, min_jump):
    # the first speed's record may still carry the launch transient; by the second the state
    # must be on the upper branch
    if amplitude.size < 3 or amplitude[1] < min_jump * amplitude.max():
        raise InputError(
            f"the {direction} sweep launched at {launch:g} rad/s fell off at once: the state "
            "does not reach the upper branch there (choose another launch speed or initial state)"
        )


def launch_state(params: Params, omega: float):
    r"""The state $(u_1, u_1', u_2, u_2')$ at τ = 0 of the averaged motion of largest $a_1$ at
    ω (a multistart search of the CxA steady states): a start on the upper branch."""
    from ..averaging._cxa import state_from_cxa
    from ..averaging._steady import steady_states

    found = steady_states(params.replace(omega=float(omega)), n=64)
    z = np.asarray(found.z)
    if z.shape[0] == 0:
        raise InputError(f"no averaged steady state at omega = {omega:g} to launch from")
    return np.asarray(state_from_cxa(z[int(np.argmax(np.asarray(found.amplitude)[:, 0]))], omega))


def sweep_jumps(
    params: Params,
    omega_n: float,
    beam_speeds,
    launch: float,
    *,
    y0=CASE_STATE["B"],
    transient: int = 60,
    periods: int = 20,
    steps_per_period: int = 400,
    min_jump: float = 0.3,
):
    r"""Jump frequencies of phase-continuous sweeps of the full equations (Eqs. ndeqs).

    The up sweep starts from `y0` (None: the averaged state of largest $a_1$ there,
    `launch_state`) at the grid speed nearest `launch` (rad/s) and steps up
    through `beam_speeds` (rad/s, increasing); its jump down is its largest drop of the
    cart-1 amplitude after the first speed (whose record may still carry the launch
    transient). With friction (rest sticks) the down sweep starts from `y0` at the same
    speed and steps down; its jump up is its largest drop (the end of the upper branch).
    Without friction the down sweep continues from the end of the up sweep (at rest) and its
    jump is the largest rise (rest losing stability). A jump is reported at the midpoint of
    the two speeds around it; the amplitude before it is the last one on the upper branch.

    **Returns:** `{"omega_jump_down", "omega_jump_up", "amp_before_down", "amp_before_up"}`
    (rad/s; non-dimensional amplitudes, NaN for the amplitude before a jump from rest).
    **Raises** `InputError` when a sweep has no jump of at least `min_jump` × its largest
    amplitude.
    """
    from ..analyses._sweep import frequency_sweep

    w = np.asarray(beam_speeds, float)
    if w.ndim != 1 or w.size < 3 or np.any(np.diff(w) <= 0) or np.any(w <= 0):
        raise InputError("beam speeds of a sweep must be positive and increasing (3 or more)")
    i0 = int(np.argmin(np.abs(w - float(launch))))
    if not 0 < i0 < w.size - 1:
        raise InputError(f"the launch speed {launch:g} rad/s must lie inside the sweep range")
    sticking = not (float(params.sigma1) == 0.0 and float(params.sigma2) == 0.0)
    opts = dict(transient=transient, periods=periods, steps_per_period=steps_per_period)

    def run(state, speeds):
        res = frequency_sweep(params, state, speeds / omega_n, **opts)
        if np.any(np.asarray(res.status) != 0):
            raise InputError("a simulated sweep diverged; check the parameters")
        return np.asarray(res.amplitude)[:, 0], np.asarray(res.final)

    if y0 is None:  # on the averaged upper branch at the launch speed
        state = check_state(launch_state(params, w[i0] / omega_n))
    else:
        state = check_state(y0)
    up_speeds = w[i0:]
    a_up, final = run(state, up_speeds)
    _on_branch(a_up, w[i0], "up", min_jump)
    k, drop = _largest_step(a_up, -1, first=1)
    if drop < min_jump * a_up.max():
        raise InputError(f"the up sweep from {w[i0]:g} rad/s has no jump down up to {w[-1]:g}")
    out = {
        "omega_jump_down": 0.5 * (up_speeds[k] + up_speeds[k + 1]),
        "amp_before_down": a_up[k],
    }
    if sticking:
        down_speeds = w[: i0 + 1][::-1]
        a_dn, _ = run(state, down_speeds)
        _on_branch(a_dn, w[i0], "down", min_jump)
        j, change = _largest_step(a_dn, -1, first=1)
        before = a_dn[j]
    else:
        down_speeds = w[::-1]
        a_dn, _ = run(final[-1], down_speeds)
        j, change = _largest_step(a_dn, 1)
        before = np.nan
    if change < min_jump * a_dn.max():
        raise InputError(f"the down sweep has no jump up down to {w[0]:g} rad/s")
    out["omega_jump_up"] = 0.5 * (down_speeds[j] + down_speeds[j + 1])
    out["amp_before_up"] = before
    return out


def simulate_jump_measurements(
    phys: PhysicalParams,
    beam_speeds,
    launch,
    *,
    configs: dict | None = None,
    friction: bool = True,
    friction_law: str = "smooth",
    spring: str = "poly",
    overrides: dict | None = None,
    y0=CASE_STATE["B"],
    transient: int = 60,
    periods: int = 20,
    steps_per_period: int = 400,
    jump_noise: float = 0.0,
    amplitudes: bool = False,
    noise: float = 0.01,
    seed: int = 0,
    progress=None,
    meta: dict | None = None,
):
    r"""Measured jump frequencies of up/down sweeps of the full equations, one row per
    configuration (see `sweep_jumps`).

    **Arguments:**

    - `phys`: the dimensional parameters; `configs`: `{name: (R,) values}` of Table 1
      quantities (SI) that differ between the rows (default: one row, `phys` itself).
    - `beam_speeds`: the sweep grid (rad/s, increasing, equally spaced); `launch`: the speed
      (rad/s) where both sweeps start from `y0`.
    - `friction`, `friction_law`, `spring`, `overrides` (non-dimensional `--set` values): the
      model of the data; `transient`, `periods`, `steps_per_period`: per speed.
    - `jump_noise`: Gaussian noise (rad/s) added to each jump frequency; `amplitudes`: also
      write the cart-1 amplitudes before the jumps, with relative noise `noise`; `seed`.

    **Returns:** `(JumpMeasurements, clean)`: the data (`sd_` columns: the step quantisation
    ΔΩ/√12 and the added noise in quadrature; `# sweep_step`) and the noise-free values.
    """
    from ..model._params import apply_overrides, to_nondimensional
    from ._measurements import JumpMeasurements

    w = np.asarray(beam_speeds, float)
    step = float(np.mean(np.diff(w))) if w.size > 1 else np.nan
    configs = {k: np.atleast_1d(np.asarray(v, float)) for k, v in (configs or {}).items()}
    rows = max([len(v) for v in configs.values()], default=1)
    if any(len(v) != rows for v in configs.values()):
        raise InputError("every varied quantity needs the same number of values")
    if not (math.isfinite(jump_noise) and jump_noise >= 0):
        raise InputError(f"jump noise must be non-negative and finite, got {jump_noise!r}")
    found = []
    for i in range(rows):
        ph = phys.set_tied(**{k: float(v[i]) for k, v in configs.items()}).check()
        params = to_nondimensional(ph, 1.0, friction=friction_law, spring=spring)
        if not friction:
            params = params.without_friction()
        if overrides:
            params = apply_overrides(params, overrides)
        row = sweep_jumps(
            params,
            float(ph.omega_n),
            w,
            float(launch),
            y0=y0,
            transient=transient,
            periods=periods,
            steps_per_period=steps_per_period,
        )
        row["amp_before_down"] *= float(ph.delta1)
        row["amp_before_up"] *= float(ph.delta1)
        found.append(row)
        if progress is not None:
            progress(i + 1, rows)
    clean = {k: np.array([r[k] for r in found]) for k in found[0]}
    rng = np.random.default_rng(seed)
    values, sd = {}, {}
    for k in ("omega_jump_down", "omega_jump_up"):
        values[k] = clean[k] + jump_noise * rng.standard_normal(rows)
        sd[k] = np.full(rows, math.sqrt(step**2 / 12.0 + jump_noise**2))
    if amplitudes:
        for k in ("amp_before_down", "amp_before_up"):
            if np.any(np.isnan(clean[k])):
                continue  # a jump from rest has no amplitude before it
            values[k] = np.maximum(clean[k] * (1.0 + noise * rng.standard_normal(rows)), 0.0)
            if noise > 0:
                sd[k] = noise * clean[k]
    info = dict(meta or {})
    info.update(
        sweep_step=step,
        jump_noise=float(jump_noise),
        seed=int(seed),
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        y0=np.asarray(y0),
    )
    data = JumpMeasurements(np.full(rows, float(launch)), values, sd, configs, info)
    return data, clean

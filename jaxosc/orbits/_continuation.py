r"""Periodic orbits as a problem of the continuation core, bifurcations and branch switching.

Unknowns $x = (y_0, \lambda)$; a branch is a curve of roots of the shooting residual
$R(y_0, \lambda) = \varphi_{kT}(y_0; \lambda) - y_0$ (see `_shooting`). `OrbitProblem` hands
the core (`continuation/`) that residual with its corrector (optimistix Newton on
$[R(x);\ t\cdot(x - x_p)] = 0$, Jacobian $[M - I,\ \partial_\lambda\varphi;\ t^\top]$ from the
variational equation), the monodromy with its parameter column as linearisation, Floquet
multipliers as stability and the test functions of `_bifurcation`. The core's host loop runs
the steps (the multipliers are eigenvalues computed on the host; step control, location of
special points by the core's one root search, and progress happen between steps).

Branch switching: at a period doubling of a $k$-periodic branch the $2k$ problem has a pitchfork
whose new branch leaves along $(v, 0)$, $v$ the eigenvector of $\mu = -1$; at a branch point
the new direction is the kernel vector of $[M - I,\ \partial_\lambda\varphi]$ orthogonal to the
tangent. A predictor step along it and the same corrector land on the new branch, which is then
continued in turn (up to `max_depth` levels).
"""

import dataclasses
import math
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._stored import stored_jit
from ..continuation._branch import Branch, SpecialPoint
from ..continuation._core import Settings, host_branch, tangent_host, trace_host
from ..continuation._problem import AbstractProblem
from ._bifurcation import (
    KINDS,
    TEST_KINDS,
    _classify,
    _extended,
    _mults,
    _switch,
    _tests,
    _through_zero,
    _zero_crossing,
)
from ._floquet import orbit_problem_parts
from ._shooting import (
    PeriodicOrbit,
    Shooting,
    _check_settings,
    _flow,
    _phase_field,
    make_residual,
    newton,
    shoot_periodic_orbit,
)


class OrbitContinuation(eqx.Module):
    """Settings of the pseudo-arclength continuation (all static).

    **Fields:** `step` (initial arclength step in $(y_0, \\lambda)$), `min_step`, `max_step`;
    `max_points` per branch; `easy` (Newton iterations at or below which the step grows by
    `grow`); `locate` (locate special points, else only detect them); `locate_tol` (arclength
    tolerance of the location); `max_depth` (levels of branch switching: 0 none, 1 the
    branches born at the main branch's period doublings and branch points, ...);
    `switch_step` (the predictor step onto a new branch); `switch_kinds` (which special
    points to switch at); `noise` (a sign change of a test function counts only when one of
    its two values exceeds this in magnitude: round-off flips, e.g. of the Neimark–Sacker
    test of a conservative system, are not bifurcations).
    """

    step: float = eqx.field(static=True, default=0.01)
    min_step: float = eqx.field(static=True, default=1e-5)
    max_step: float = eqx.field(static=True, default=0.05)
    max_points: int = eqx.field(static=True, default=400)
    easy: int = eqx.field(static=True, default=4)
    grow: float = eqx.field(static=True, default=1.3)
    locate: bool = eqx.field(static=True, default=True)
    locate_tol: float = eqx.field(static=True, default=1e-7)
    max_depth: int = eqx.field(static=True, default=1)
    switch_step: float = eqx.field(static=True, default=0.02)
    switch_kinds: tuple = eqx.field(static=True, default=("period_doubling", "branch_point"))
    noise: float = eqx.field(static=True, default=1e-9)

    def __check_init__(self):
        for name in ("step", "min_step", "max_step", "grow", "locate_tol", "switch_step"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be positive and finite, got {value!r}")
        if not self.min_step <= self.step <= self.max_step:
            raise InputError("continuation steps must satisfy min_step <= step <= max_step")
        if int(self.max_points) < 2 or int(self.max_depth) < 0:
            raise InputError("max_points must be >= 2 and max_depth >= 0")
        unknown = set(self.switch_kinds) - set(KINDS)
        if unknown:
            raise InputError(f"unknown special point kind {sorted(unknown)[0]!r}")


# One special-point type and one branch type for every continuation problem.
OrbitSpecialPoint = SpecialPoint
OrbitBranch = Branch


# --------------------------------------------------------------------------------------------
# Compiled pieces (one per problem and settings).


_COMPILED: dict = {}


def _compiled(field, period, where, k, config):
    key = (field, period, where, k, config)
    if key in _COMPILED:
        return _COMPILED[key]
    g = _phase_field(field, period, where, k)
    residual = make_residual(g, k, config, with_param=True)

    def corrector(x_pred, tangent, args, phase):
        n = x_pred.shape[0] - 1

        def fn(x, a):
            r = residual(x[:n], x[n], jax.lax.stop_gradient(a), phase)
            return jnp.concatenate([r, jnp.dot(tangent, x - x_pred)[None]])

        x, ok, iters = newton(fn, x_pred, args, config)
        y1, P = _flow(g, k, config, x[:n], x[n], args, phase, "param")
        ok = ok & jnp.all(jnp.isfinite(P))
        return x, ok, iters, P, jnp.max(jnp.abs(y1 - x[:n]))

    def jacobian(x, args, phase):
        n = x.shape[0] - 1
        y1, P = _flow(g, k, config, x[:n], x[n], args, phase, "param")
        return P, jnp.max(jnp.abs(y1 - x[:n]))

    out = tuple(
        stored_jit(f, identity=(f.__name__, *key), fallback=eqx.filter_jit(f))
        for f in (corrector, jacobian)
    )
    _COMPILED[key] = out
    return out


class OrbitProblem(AbstractProblem):
    r"""$kT$-periodic orbits of `field` as a continuation problem (host loop).

    **Fields:** `field`, `period`, `where` (the swept parameter's lens), `config` (a
    `Shooting`), `k`, `phase`; `bounds` $(\lambda_{\min}, \lambda_{\max})$;
    `stop_at_zero`, `symmetry` (ends: see `continue_orbits`).
    """

    field: Callable = eqx.field(static=True)
    period: Callable = eqx.field(static=True)
    where: Callable = eqx.field(static=True)
    config: Shooting = eqx.field(static=True)
    k: int = eqx.field(static=True)
    phase: float = eqx.field(static=True)
    bounds: tuple = eqx.field(static=True)
    stop_at_zero: bool = eqx.field(static=True, default=False)
    symmetry: Callable | None = eqx.field(static=True, default=None)

    compiled: ClassVar[bool] = False
    test_kinds: ClassVar[tuple] = TEST_KINDS

    def _funcs(self):
        return _compiled(self.field, self.period, self.where, self.k, self.config)

    def residual(self, x, value, params):
        y1, _ = _flow(
            _phase_field(self.field, self.period, self.where, self.k),
            self.k,
            self.config,
            x,
            value,
            params,
            jnp.asarray(self.phase),
            "param",
        )
        return y1 - x

    def correct(self, Xp, normal, params, settings):
        corrector, _ = self._funcs()
        x, ok, iters, P, res = corrector(
            jnp.asarray(Xp), jnp.asarray(normal), params, jnp.asarray(self.phase)
        )
        return np.asarray(x), bool(ok), int(iters), np.asarray(P)

    def monodromy(self, X, params):
        r"""$[M, \partial_\lambda\varphi]$ at `X` and the residual's max-norm."""
        _, jac = self._funcs()
        P, res = jac(jnp.asarray(X), params, jnp.asarray(self.phase))
        return np.asarray(P), float(res)

    def linearise(self, X, params):
        return self.monodromy(X, params)[0]

    def extended(self, J):
        return _extended(np.asarray(J))

    def stable(self, J):
        return bool(np.abs(_mults(J)[0]) < 1.0)

    def spectrum(self, J):
        return _mults(J)

    def test_functions(self, J, t):
        return _tests(_mults(J))

    def special_point(self, j, X, t, J, ta, tb, index, period=1):
        mult = _mults(J)
        kind = _classify(j, ta, tb, mult)
        if kind is None:
            return None
        return SpecialPoint(
            kind=kind,
            value=float(X[-1]),
            state=np.asarray(X[:-1]),
            eigenvalues=mult,
            tangent=t,
            index=index,
            jacobian=J,
            period=self.k,
        )

    def end(self, previous, new, start, h, count):
        lo, hi = self.bounds
        if not lo <= new[-1] <= hi:
            return "bounds"
        if self.stop_at_zero and _through_zero(previous, new):
            return "trivial"
        if count > 10 and _returned_any(self.symmetry, start, new, h):
            return "closed"
        return None


def _core_settings(cont: "OrbitContinuation") -> Settings:
    """The core's step control for `cont` (the orbit corrector's tolerances are `Shooting`'s)."""
    return Settings(
        step=cont.step,
        min_step=cont.min_step,
        max_step=cont.max_step,
        grow=cont.grow,
        easy=cont.easy,
        min_cos=0.8,
        max_advance=2.0,
        max_correction=math.inf,
        locate_tol=cont.locate_tol,
        locate_rtol=0.0,
        locate_steps=40,
        noise=cont.noise,
        keep_unlocated=True,
    )


# --------------------------------------------------------------------------------------------
# One branch.


def _trace_branch(problem, args, cont, x0, P0, t0, origin, progress=None) -> Branch:
    settings = _core_settings(cont)
    Xs, Js, ts, its, steps, why = trace_host(
        problem, x0, P0, t0, args, settings, max_points=cont.max_points, progress=progress
    )
    br = host_branch(
        problem,
        Xs,
        Js,
        ts,
        its,
        steps,
        args,
        settings,
        ("start", why),
        period=problem.k,
        phase=float(problem.phase),
        origin=origin,
        locate=cont.locate,
    )
    if why == "trivial":
        lam0, P = _zero_crossing(problem, args, Xs[-2], Xs[-1], cont.locate_tol)
        meet = SpecialPoint(
            kind="branch_point",
            value=lam0,
            state=np.zeros(len(Xs[-1]) - 1),
            eigenvalues=_mults(P),
            index=len(Xs) - 2,
            jacobian=P,
            period=problem.k,
        )
        br = dataclasses.replace(br, special_points=br.special_points + (meet,))
    return br


def _returned(symmetry, x0, x, h):
    if np.linalg.norm(x - x0) < 0.5 * h:
        return True
    if symmetry is None:
        return False
    image = np.concatenate([np.asarray(symmetry(x0[:-1])), x0[-1:]])
    return np.linalg.norm(x - image) < 0.5 * h


def continue_orbits(
    field: Callable,
    period: Callable,
    where: Callable,
    args,
    start,
    *,
    bounds: tuple[float, float],
    k: int = 1,
    phase: float = 0.0,
    direction: int = 1,
    config: Shooting | None = None,
    settings: OrbitContinuation | None = None,
    progress: Callable | None = None,
    stop_at_zero: bool = False,
    symmetry: Callable | None = None,
) -> list[Branch]:
    r"""Continue $kT$-periodic orbits of a generic field in the parameter `where(args)`.

    **Arguments:**

    - `field`, `period`, `args`: as in `shoot_periodic_orbit`; `where(args)` selects the
      continuation parameter $\lambda$ (a scalar leaf), whose starting value is taken from `args`.
    - `start`: a converged unbatched `PeriodicOrbit` at that $\lambda$, or a guess state.
    - `bounds`: $(\lambda_{\min}, \lambda_{\max})$; a branch stops when it leaves them.
    - `k`, `phase`: orbit period (in $T$) and sampling phase.
    - `direction`: $+1$ (increasing $\lambda$ first), $-1$, or 0 (both ways from the start).
    - `config`, `settings`: a `Shooting` and a `OrbitContinuation`.
    - `progress`: `progress(done, total)` after every accepted point (`total`: the most the
      settings allow, `max_points` per branch over `1 + max_depth` generations).
    - `stop_at_zero`: stop where a branch passes through $y = 0$ (when $y = 0$ is itself an
      orbit, the branch meets the trivial branch there; recorded as a `"branch_point"` with
      zero state, e.g. a boundary of a parametric-resonance tongue).
    - `symmetry`: a map $y \mapsto S(y)$ of orbits onto orbits; a branch that reaches the image
      of its start is closed (for the oscillator $S(y) = -y$: the same motion half a period
      $\pi/\omega$ later).

    **Returns:** a list of `Branch` (periodic orbits): the branch through `start`, then the
    branches born at its period doublings / branch points (and theirs, up to `settings.max_depth`).
    """
    config = config or Shooting()
    cont = settings or OrbitContinuation()
    lo, hi = (float(b) for b in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"bounds must be finite with min < max, got {bounds!r}")
    if direction not in (-1, 0, 1):
        raise InputError(f"direction must be -1, 0 or 1, got {direction!r}")
    if not lo <= float(where(args)) <= hi:
        raise InputError(f"the start, {float(where(args)):g}, is outside the bounds {lo:g}..{hi:g}")
    if not isinstance(start, PeriodicOrbit):
        start = shoot_periodic_orbit(
            field, period, start, args, k=k, phase=phase, where=where, config=config
        )
    if not bool(np.all(start.converged)):
        raise InputError("the starting orbit did not converge; give a better guess")
    problem = OrbitProblem(
        field=field,
        period=period,
        where=where,
        config=config,
        k=int(start.period),
        phase=float(phase),
        bounds=(lo, hi),
        stop_at_zero=stop_at_zero,
        symmetry=symmetry,
    )
    x0 = np.concatenate([np.asarray(start.state, float), [float(where(args))]])
    P0, _ = problem.monodromy(x0, args)
    tick = None
    if progress is not None:  # `_trace_branch` ticks once per point; report (done, total)
        count, total = [0], cont.max_points * (1 + cont.max_depth)

        def tick(n):
            count[0] += n
            progress(min(count[0], total), total)

    main = None
    for sign in (-1, 1) if direction == 0 else (direction,):
        t0 = tangent_host(_extended(P0), sign=sign)
        br = _trace_branch(problem, args, cont, x0, P0, t0, "start", tick)
        main = br if main is None else _join(main, br)
        if br.termination == "closed":  # a closed loop: the other direction adds nothing
            break
    branches = [main]
    queue = [(main, 1)]
    while queue:
        br, depth = queue.pop(0)
        if depth > cont.max_depth:
            continue
        for sp in br.special_points:
            if sp.kind not in cont.switch_kinds or np.linalg.norm(sp.state) < 1e-8:
                continue  # (the meeting point with the trivial orbit is not switched at)
            signs = (1,) if sp.kind == "period_doubling" else (1, -1)
            on = dataclasses.replace(problem, k=br.period)
            for sign in signs:
                born = _switch(on, args, sp, sign, cont.switch_step)
                if born is None:
                    continue
                new_problem, x, P, t = born
                new = _trace_branch(
                    new_problem, args, cont, x, P, t, f"{sp.kind}@{sp.value:.6g}", tick
                )
                branches.append(new)
                queue.append((new, depth + 1))
    return branches


def _join(backward: Branch, forward: Branch) -> Branch:
    """One branch from two traced from the same start in opposite directions."""
    m = len(backward.value)
    specials = tuple(
        dataclasses.replace(s, index=m - 2 - s.index) for s in backward.special_points
    ) + tuple(dataclasses.replace(s, index=s.index + m - 1) for s in forward.special_points)

    def cat(a, b, sign=1.0):
        return np.concatenate([sign * a[::-1], b[1:]], axis=0)

    return dataclasses.replace(
        forward,
        value=cat(backward.value, forward.value),
        state=cat(backward.state, forward.state),
        eigenvalues=cat(backward.eigenvalues, forward.eigenvalues),
        stable=cat(backward.stable, forward.stable),
        iterations=cat(backward.iterations, forward.iterations),
        tangent=cat(backward.tangent, forward.tangent, -1.0),
        tests=cat(backward.tests, forward.tests),
        special_points=tuple(sorted(specials, key=lambda s: s.index)),
        status=(backward.status[-1], forward.status[-1]),
    )


# --------------------------------------------------------------------------------------------
# Any System (the paper's oscillator by default).


_HALF: dict = {}


def _half_flow(field, period, config, phase, shift):
    """The compiled flow over `shift` of a period from `phase` (the time shift of a
    `Symmetry`), `(y0, params) -> y`."""
    key = (field, period, config, float(phase), float(shift))
    if key not in _HALF:

        def half(y0, args):
            g = _phase_field(field, period, None, 1)
            rate = lambda s, y, lam, a, ph: shift * g(shift * s, y, lam, a, ph)  # noqa: E731
            steps = max(4, round(shift * config.steps_per_period))
            one = dataclasses.replace(config, steps_per_period=steps)
            return _flow(rate, 1, one, y0, 0.0, args, jnp.asarray(phase, float), "state")[0]

        _HALF[key] = eqx.filter_jit(half)
    return _HALF[key]


class SymmetryImages:
    r"""$y_0 \mapsto R\,\varphi_{sT}(y_0)$ for each `Symmetry` $(R, s)$ that holds at `args`:
    the starting states, at the sampling phase, of the images of an orbit (`symmetry` of
    `continue_orbits`; the first image is returned, all are in `images`)."""

    def __init__(self, field, period, config, phase, symmetries, args):
        self.field, self.period, self.config = field, period, config
        self.phase, self.symmetries, self.args = float(phase), tuple(symmetries), args

    def images(self, y):
        y = jnp.asarray(y, float)
        out = []
        for sym in self.symmetries:
            R = jnp.asarray(sym.matrix(y.shape[-1]))
            if sym.shift:
                z = _half_flow(self.field, self.period, self.config, self.phase, sym.shift)(
                    y, self.args
                )
            else:
                z = y
            out.append(np.asarray(R @ z))
        return out

    def __call__(self, y):
        return self.images(y)[0]


def _returned_any(symmetry, x0, x, h):
    if isinstance(symmetry, SymmetryImages):
        if np.linalg.norm(x - x0) < 0.5 * h:
            return True
        return any(
            np.linalg.norm(x - np.concatenate([im, x0[-1:]])) < 0.5 * h
            for im in symmetry.images(x0[:-1])
        )
    return _returned(symmetry, x0, x, h)


def zero_is_orbit(system, params, samples: int = 6) -> bool:
    """Whether $y = 0$ is a solution of `system` at `params` (its vector field vanishes there
    at every sampled time): then a branch meeting it is stopped there (`stop_at_zero`)."""
    from ..model._oscillator import OSCILLATOR

    if system == OSCILLATOR:
        return True
    T = float(system.period(params))
    t = jnp.linspace(0.0, T, samples, endpoint=False)
    f = np.asarray(system.field(t, jnp.zeros((samples, system.dim)), params))
    return bool(np.all(f == 0.0))


def check_param(system, params, param: str) -> str:
    """`param` checked: a parameter of `system` with a scalar value in `params`."""
    if param not in system.param_names:
        raise InputError(
            f"unknown parameter {param!r} to continue in; known: " + ", ".join(system.param_names)
        )
    value = np.asarray(getattr(params, param, np.nan), float)
    if value.ndim or not math.isfinite(float(value)):
        raise InputError(f"parameter {param} must be one finite number, got {value!r}")
    return param


def continue_periodic_orbits(
    params,
    start,
    *,
    omega_min: float | None = None,
    omega_max: float | None = None,
    bounds: tuple[float, float] | None = None,
    param: str | None = None,
    period: int = 1,
    phase: float = 0.0,
    direction: int = 1,
    steps_per_period: int = 400,
    method: str = "rk4",
    config: Shooting | None = None,
    settings: OrbitContinuation | None = None,
    progress: Callable | None = None,
    system=None,
) -> list[Branch]:
    r"""Continue periodic orbits of a `System` (default Eqs. (ndeqs)) in one parameter, with
    branch switching.

    **Arguments:**

    - `params`: unbatched parameters of `system`; their value of `param` is the start.
    - `start`: a converged `PeriodicOrbit` at `params` (from `find_periodic_orbit`), or a
      guess state (`system.dim` components) to shoot from.
    - `omega_min`, `omega_max` or `bounds` $(\lambda_{\min}, \lambda_{\max})$: the window of
      `param`.
    - `param`: the parameter to continue in (default `system.frequency`: the oscillator's
      $\omega$); any name of `system.param_names`.
    - `period`, `phase`: orbit period $k$ (forcing periods) and sampling phase.
    - `direction`: $+1$ increasing, $-1$ decreasing, 0 both.
    - `steps_per_period`, `method` (or a whole `config`): see `Shooting`.
    - `settings`: a `OrbitContinuation` (steps, points, branch switching depth).
    - `progress`: `progress(done, total)` after every accepted point (`total`: the most the
      settings allow, `max_points` per branch over `1 + max_depth` generations).
    - `system`: the `System` (default the paper's oscillator).

    **Returns:** a list of `Branch` (`value` is the parameter): the branch through `start`
    first, then the period-doubled and symmetry-broken branches born on it. Where $y = 0$ is a
    solution (the oscillator's rest state) a branch stops where it meets it (a tongue
    boundary, recorded as a zero-state `"branch_point"`); a branch stops where it reaches the
    image of its start under one of the system's symmetries (`System.symmetry`, checked at
    `params`; for the oscillator $-y$, the same motion half a period later).
    """
    from ..model._oscillator import OSCILLATOR
    from ..model._system import symmetries_at

    system = OSCILLATOR if system is None else system
    params = system.check(params)
    if any(np.ndim(x) for x in jax.tree_util.tree_leaves(params)):
        raise InputError("continue_periodic_orbits takes unbatched parameters")
    param = check_param(system, params, system.frequency if param is None else param)
    if bounds is None:
        if omega_min is None or omega_max is None:
            raise InputError("give the window: bounds=(lo, hi) (or omega_min and omega_max)")
        bounds = (omega_min, omega_max)
    config = _check_settings(config, steps_per_period, method, {})
    field, period_fn, lens = orbit_problem_parts(system, param)
    if isinstance(start, PeriodicOrbit):
        if np.ndim(start.parameter) or not bool(start.converged):
            raise InputError("start must be one converged PeriodicOrbit")
        freq = float(system.frequency_of(params))
        if not math.isclose(float(start.parameter), freq, rel_tol=1e-12):
            raise InputError(f"start orbit's {system.frequency} differs from the parameters'")
    else:
        start = shoot_periodic_orbit(
            field,
            period_fn,
            system.check_state(start, "start"),
            params,
            k=int(period),
            phase=phase,
            where=lens,
            config=config,
        )
    if system == OSCILLATOR:
        symmetry = _negate
    else:
        held = symmetries_at(system, params)
        symmetry = None
        if held:
            symmetry = SymmetryImages(field, period_fn, config, float(phase), held, params)
    branches = continue_orbits(
        field,
        period_fn,
        lens,
        params,
        start,
        bounds=bounds,
        k=start.period,
        phase=phase,
        direction=direction,
        config=config,
        settings=settings,
        progress=progress,
        stop_at_zero=zero_is_orbit(system, params),
        symmetry=symmetry,
    )
    if symmetry is not None and symmetry is not _negate:
        from ._defining import refine_symmetric_branch_points

        branches = refine_symmetric_branch_points(
            branches, params, config=config, system=system, param=param
        )
    return branches


def _negate(y):
    return -np.asarray(y)

r"""Pseudo-arclength continuation of a problem's curve of roots $R(x, v) = 0$.

The unknowns are $X = (x, v)$, $v$ the swept value picked by the problem's lens
`where=lambda p: p.omega` (BifurcationKit style). From a point $X_k$ with unit tangent $t_k$
(the null vector of $DR(X_k)$, oriented along the previous one) the predictor $X_k + h\,t_k$
is corrected by the problem's Newton corrector on
$\{R(X) = 0,\ t_k\cdot(X - X_k - h t_k) = 0\}$. The step $h$ grows after easy corrections and
halves after failed ones or sharp turns. At every point the problem's stability and test
functions are recorded; sign changes of a test function between two points are located
afterwards by one root search (`_special.locate_special_points`).

Two drivers share `Settings`, the problem protocol (`_problem.py`) and one step rule
(`_step.accept_step`: accept or refuse a corrected point, grow or halve the step):

- a compiled `lax.scan` of attempts (`compiled` problems, e.g. CxA equilibria): Python only
  collects accepted points between chunks and decides where a branch ends (range, closed loop,
  trivial state, state bound);
- a host loop around the problem's compiled corrector (problems whose stability needs host
  eigenvalues, e.g. periodic orbits and their Floquet multipliers), ends decided by the
  problem's `end` (range, trivial state, closed orbit).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._branch import Branch
from ._problem import AbstractProblem, as_problem, problem_jit, where_omega as where_omega
from ._special import locate_special_points
from ._step import (
    ContinuationSettings as ContinuationSettings,
    Settings as Settings,
    _linearise as _linearise,
    _project,
    _tangent,
    accept_step as accept_step,
    probe as probe,
    segment_distance as segment_distance,
    tangent_host as tangent_host,
)

# --------------------------------------------------------------------------------------------
# The compiled path.


@problem_jit("settings")
def _chunk(X, t, h, params, *, problem, settings: Settings):
    def attempt(carry, _):
        X, t, h, dead = carry
        Xp = X + h * t
        Y, ok, nit, J = problem.correct(Xp, t, params, settings)
        t_new = _tangent(problem.extended(J), t)
        ok, h_new, ends = accept_step(
            ok & ~dead,
            nit,
            jnp.linalg.norm(Y - Xp),
            jnp.linalg.norm(Y - X),
            jnp.dot(t_new, t),
            h,
            settings,
        )
        stable, tests = problem.stable(J), problem.test_functions(J, t_new)
        X = jnp.where(ok, Y, X)
        t = jnp.where(ok, t_new, t)
        dead = dead | ends
        record = (Y, t_new, ok, stable, tests, h)
        return (X, t, jnp.maximum(h_new, settings.min_step), dead), record

    (X, t, h, dead), rec = jax.lax.scan(
        attempt, (X, t, h, jnp.asarray(False)), None, length=settings.chunk
    )
    return X, t, h, dead, rec


@problem_jit()
def _jacobians_padded(X, params, *, problem):
    def one(x):
        J = problem.linearise(x, params)
        return J, problem.stable(J)

    return jax.vmap(one)(X)


JACOBIAN_BATCH = AbstractProblem.jacobian_batch


def jacobians(problem, X, params, *, where=None):
    r"""The linearisation ($DF$ for equilibria) at many points `X` `(N, n+1)` → `(N, n, n+1)`,
    and the stability `(N,)` (batch padded to a multiple of `JACOBIAN_BATCH`, so any number of
    points shares one compiled function; `problem.jacobian_batch` points per batch, default
    `JACOBIAN_BATCH`). `problem` may be a flow $F(z, \text{params})$."""
    problem = as_problem(problem, where)
    X = np.asarray(X, dtype=float)
    batch = problem.jacobian_batch
    size = batch * max(1, -(-len(X) // batch))
    padded = np.concatenate([X, np.repeat(X[-1:], size - len(X), axis=0)])
    parts = [
        _jacobians_padded(padded[i : i + batch], params, problem=problem)
        for i in range(0, size, batch)
    ]
    J = np.concatenate([np.asarray(p[0]) for p in parts])
    stable = np.concatenate([np.asarray(p[1]) for p in parts])
    return J[: len(X)], stable[: len(X)]


def initial_tangent(problem, X, params, *, where=None, direction=None):
    """Unit tangent of the solution curve at `X`, oriented along `direction` (default
    increasing value). **Returns:** `(n+1,)`."""
    problem = as_problem(problem, where)
    X = np.asarray(X, dtype=float)
    DH = np.asarray(problem.extended(np.asarray(_linearise(X, params, problem=problem))))
    _, _, vt = np.linalg.svd(DH)
    t = vt[-1]
    ref = np.zeros_like(t)
    ref[-1] = 1.0
    ref = ref if direction is None else np.asarray(direction, dtype=float)
    return t if np.dot(t, ref) >= 0 else -t


def _trace_scan(problem, X0, t0, params, value_range, settings, max_points, stop_at_zero, z_bound):
    """Accepted points from `X0` along `t0` until an end condition; returns lists + status."""
    lo, hi = value_range
    Xs, ts, stab, tests = [np.asarray(X0)], [np.asarray(t0)], [None], [None]
    X, t, h = np.asarray(X0), np.asarray(t0), np.float64(settings.step)
    length, status = 0.0, None
    e_val = np.zeros(len(X0))
    e_val[-1] = 1.0
    while status is None:
        X, t, h, dead, rec = _chunk(X, t, h, params, problem=problem, settings=settings)
        Y, T, ok, st, te, _ = (np.asarray(r) for r in rec)
        for k in np.flatnonzero(ok):
            prev = Xs[-1]
            v = Y[k, -1]
            if v < lo or v > hi:
                bound = lo if v < lo else hi
                f = (bound - prev[-1]) / (v - prev[-1])
                Ye, Te, oke, se, tse, _ = _project(
                    prev + f * (Y[k] - prev),
                    e_val,
                    ts[-1],
                    params,
                    problem=problem,
                    settings=settings,
                )
                if bool(oke):
                    Xs.append(np.asarray(Ye)), ts.append(np.asarray(Te))
                    stab.append(bool(se)), tests.append(np.asarray(tse))
                status = "range"
                break
            length += float(np.linalg.norm(Y[k] - prev))
            if length > 4 * settings.max_step and np.dot(T[k], ts[0]) > 0:
                if segment_distance(Xs[0], prev, Y[k]) < 0.3 * np.linalg.norm(Y[k] - prev):
                    Xs.append(Xs[0].copy()), ts.append(ts[0].copy())
                    stab.append(None), tests.append(None)
                    status = "closed"
                    break
            if stop_at_zero and np.dot(Y[k, :-1], prev[:-1]) < 0:
                status = "trivial"
                break
            Xs.append(Y[k]), ts.append(T[k]), stab.append(bool(st[k])), tests.append(te[k])
            if np.linalg.norm(Y[k, :-1]) > z_bound:
                status = "bound"
                break
            if len(Xs) >= max_points:
                status = "points"
                break
        if status is None and bool(dead):
            status = "step"
    for i, s in enumerate(stab):  # start / closing points were recorded without them
        if s is None:
            _, _, _, st, te, _ = probe(problem, Xs[i], ts[i], 0.0, params, Settings())
            stab[i], tests[i] = bool(st), np.asarray(te)
    return Xs, ts, stab, tests, status


# --------------------------------------------------------------------------------------------
# The host path.


def trace_host(problem, X0, J0, t0, params, settings: Settings, *, max_points: int, progress=None):
    """Accepted points from `X0` (linearisation `J0`) along `t0` by the host loop, until
    `problem.end(previous, new, start, step, count)` names a status (or `"max_points"`,
    `"min_step"`). **Returns:** `(Xs, Js, ts, iterations, steps, status)` lists (`steps`: the
    predictor step that led to each point after the first)."""
    Xs, Js, ts, its, steps = [np.asarray(X0)], [J0], [np.asarray(t0)], [0], []
    X, t, h = Xs[0], ts[0], settings.step
    status = "max_points"
    while len(Xs) < max_points:
        Xp = X + h * t
        Xn, converged, it, J = problem.correct(Xp, t, params, settings)
        converged = bool(converged)
        tn = tangent_host(problem.extended(J), t) if converged else None
        ok, h_new, dead = accept_step(
            converged,
            it,
            np.linalg.norm(Xn - Xp),
            np.linalg.norm(Xn - X),
            np.dot(tn, t) if converged else -np.inf,
            h,
            settings,
            xp=np,
        )
        if not ok:
            h = float(h_new)
            if dead:
                status = "min_step"
                break
            continue
        Xs.append(Xn), Js.append(J), ts.append(tn), its.append(it), steps.append(h)
        if progress is not None:
            progress(1)
        X, t, h = Xn, tn, float(h_new)
        why = problem.end(Xs[-2], Xn, Xs[0], h, len(Xs))
        if why is not None:
            status = why
            break
    return Xs, Js, ts, its, steps, status


def host_branch(
    problem,
    Xs,
    Js,
    ts,
    its,
    steps,
    params,
    settings,
    status,
    *,
    period=1,
    phase=0.0,
    origin="start",
    locate=True,
) -> Branch:
    """A `Branch` from the host loop's lists, its special points located."""
    X, T = np.asarray(Xs), np.asarray(ts)
    pairs = zip(Js, T, strict=True)
    tests = np.stack([np.asarray(problem.test_functions(J, t)) for J, t in pairs])
    branch = Branch(
        value=X[:, -1],
        state=X[:, :-1],
        stable=np.array([bool(problem.stable(J)) for J in Js]),
        eigenvalues=np.stack([problem.spectrum(J) for J in Js]),
        tangent=T,
        tests=tests,
        status=status,
        iterations=np.asarray(its),
        period=period,
        phase=phase,
        origin=origin,
        amplitude_of=problem.amplitude_map,
    )
    sps = locate_special_points(
        problem, branch, params, settings=settings, period=period, locate=locate, steps=steps
    )
    return dataclasses.replace(branch, special_points=sps)


# --------------------------------------------------------------------------------------------
# The driver of compiled problems.


def continue_branch(
    problem,
    x0,
    value0,
    params,
    *,
    where=None,
    value_range=(0.0, np.inf),
    direction=0,
    tangent=None,
    settings: Settings = Settings(),
    start_normal=None,
    max_points: int = 4000,
    stop_at_zero: bool = False,
    z_bound: float = np.inf,
    locate: bool = True,
    lam_range=None,
) -> Branch:
    r"""Continue the roots of a compiled problem through $(x_0, v_0)$.

    **Arguments:**

    - `problem`: an `AbstractProblem` with `compiled = True`, or a flow
      $F(z, \text{params}) \to$ `(n,)` (its equilibria, an `EquilibriumProblem` with lens
      `where`, default ω; a hashable callable: it is a static argument of the compiled steps).
    - `x0` `(n,)`, `value0`: a point on (or near) the branch; it is first corrected at fixed
      value.
    - `params`: the system's parameters (a PyTree); the problem's lens selects the swept leaf.
    - `value_range`: `(lo, hi)`; a side stops where it leaves the range (end point exact).
    - `direction`: `+1` / `-1` (increasing / decreasing value first) for one side only, `0`
      for both sides; or give `tangent` `(n+1,)` to start one side along that direction. The
      start is corrected in the hyperplane normal to `start_normal` (default: to `tangent`,
      or at fixed value when no tangent is given).
    - `settings`: `Settings` (step control); `max_points` per side.
    - `stop_at_zero`: stop a side where it passes through $x = 0$ (a trivial solution).
    - `z_bound`: stop a side where $\|x\|_2$ exceeds it (the model's range of validity).
    - `locate`: locate the special points (sign changes of the test functions).
    - `lam_range`: the former name of `value_range` (accepted; `value_range` wins if both).

    **Returns:** a `Branch`.
    """
    if lam_range is not None and value_range == (0.0, np.inf):
        value_range = lam_range
    problem = as_problem(problem, where)
    if not problem.compiled:
        raise TypeError("continue_branch drives compiled problems; host problems use trace_host")
    # host arrays: the compiled steps take them as they are (no eager device operations)
    X0 = np.concatenate([np.asarray(x0, dtype=float), np.asarray([value0], dtype=float)])
    e_val = np.zeros_like(X0)
    e_val[-1] = 1.0
    if tangent is None:
        t0 = initial_tangent(problem, X0, params, direction=None if direction >= 0 else -e_val)
        normal = e_val
    else:
        t0 = np.asarray(tangent, dtype=float)
        normal = t0 if start_normal is None else np.asarray(start_normal, dtype=float)
    X0, t0, ok, *_ = _project(X0, normal, t0, params, problem=problem, settings=settings)
    X0, t0 = np.asarray(X0), np.asarray(t0)
    if not bool(ok):
        raise ValueError("the starting point does not converge onto a branch")
    sides = [1] if (direction != 0 or tangent is not None) else [1, -1]
    parts, status = [], []
    for sign in sides:
        *part, why = _trace_scan(
            problem, X0, sign * t0, params, value_range, settings, max_points, stop_at_zero, z_bound
        )
        parts.append(part)
        status.append(why)
        if why == "closed":
            break
    Xs, ts, stab, tests = parts[0]
    if len(parts) == 2:
        bX, bt, bs, btest = parts[1]
        odd = problem.odd_tests
        flip = 1.0 if odd is None else np.where(np.asarray(odd), -1.0, 1.0)
        Xs = bX[:0:-1] + Xs
        ts = [-t for t in bt[:0:-1]] + ts
        stab = bs[:0:-1] + stab
        tests = [te * flip for te in btest[:0:-1]] + tests
        status = [status[1], status[0]]
    else:
        status = ["start", status[0]] if status[0] != "closed" else ["closed", "closed"]
    X = np.asarray(Xs)
    J, _ = jacobians(problem, X, params)
    branch = Branch(
        value=X[:, -1],
        state=X[:, :-1],
        stable=np.asarray(stab),
        eigenvalues=problem.spectrum(J),
        tangent=np.asarray(ts),
        tests=np.asarray(tests),
        status=tuple(status),
        amplitude_of=problem.amplitude_map,
    )
    if locate:
        sps = locate_special_points(problem, branch, params, settings=settings)
        branch = dataclasses.replace(branch, special_points=sps)
    return branch

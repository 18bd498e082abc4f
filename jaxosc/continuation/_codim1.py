r"""Curves of codimension-one points in a parameter plane: a defining system continued by the
core's host loop.

A curve of special points (a tongue edge of the rest state, a fold, Hopf or branch point of
equilibria) in the plane of two parameters $(a, b)$ is the solution curve of a *defining
system* $G(y, b; \text{args}) = 0$, $G: \mathbb{R}^{n+1} \to \mathbb{R}^{n}$, whose unknowns
$y$ end with the first plane parameter $a$ and whose value is the second, $b$:

- a tongue edge of a rest state: $y = (a)$, $G = \det(M(a, b) \mp I)$ (one unknown);
- a fold or Hopf point of equilibria $F(x; a, b) = 0$: $y = (x, a)$, $G = (F, g)$ with $g$ the
  bordered test function of $D_xF$ (fold) or of its bialternate product (Hopf), as in
  `_sensitivity.py`; the borders are part of `args` and are refreshed along the curve.

`DefiningProblem` is that system as an `AbstractProblem` of the core (host loop: its `end`
stops a side where the curve leaves the window, closes, or where the borders are due to be
refreshed); `trace_curve` drives `trace_host` over both sides of a seed, refreshing `args`
every `refresh` points and projecting the end points exactly onto the window's edge.
"""

from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._core import Settings, segment_distance, tangent_host, trace_host
from ._problem import AbstractProblem


@eqx.filter_jit
def _correct(problem, Xp, normal, args, settings):
    # Newton on the bordered system with a plain LU solve per iteration (a small system:
    # this compiles several times faster than a general root finder)
    def R(X):
        r = jnp.concatenate([problem.H(X, args), jnp.dot(normal, X - Xp)[None]])
        return r, r

    def body(carry):
        X, _, k, _ = carry
        D, r = jax.jacfwd(R, has_aux=True)(X)
        dX = jnp.linalg.solve(D, r)
        return X - dX, jnp.linalg.norm(dX), k + 1, True

    def cond(carry):
        X, size, k, started = carry
        small = started & (size <= settings.rtol * jnp.linalg.norm(X) + settings.atol)
        return (k < settings.max_newton) & ~small & jnp.isfinite(size)

    start = (Xp, jnp.zeros((), Xp.dtype), 0, False)
    X, size, k, _ = jax.lax.while_loop(cond, body, start)
    J, r = jax.jacfwd(lambda X: (problem.H(X, args),) * 2, has_aux=True)(X)
    ok = (size <= settings.rtol * jnp.linalg.norm(X) + settings.atol) | (
        jnp.linalg.norm(r) <= settings.atol
    )
    ok = ok & jnp.all(jnp.isfinite(X)) & jnp.all(jnp.isfinite(J))
    return X, ok, k, J


class DefiningProblem(AbstractProblem):
    r"""A defining system $G(y, b; \text{args}) = 0$ of a curve in the plane $(y_{-1}, b)$.

    **Fields:** `G` (`G(y, value, args)` → `(n,)`, traceable; a hashable callable);
    `box` `(a0, a1, b0, b1)` (the window: a side stops where it leaves it); `refresh`
    (points after which `trace_curve` refreshes `args`, e.g. the borders; 0: never).
    `where` is unused (the value enters `G` directly) and kept for the protocol.
    """

    G: Callable = eqx.field(static=True)
    box: tuple = eqx.field(static=True)
    refresh: int = eqx.field(static=True, default=0)
    zero: int = eqx.field(static=True, default=0)
    where: Callable | None = eqx.field(static=True, default=None)

    compiled: ClassVar[bool] = False
    test_kinds: ClassVar[tuple] = ()

    def residual(self, x, value, params):
        return self.G(x, value, params)

    def correct(self, Xp, normal, params, settings):
        X, ok, it, J = _correct(self, jnp.asarray(Xp), jnp.asarray(normal), params, settings)
        return np.array(X), bool(ok), int(it), np.array(J)

    def stable(self, J):
        return True

    def spectrum(self, J):
        return np.zeros(0)

    def test_functions(self, J, t):
        return np.zeros(0)

    def special_point(self, j, X, t, J, ta, tb, index, period=1):
        return None

    def inside(self, X) -> bool:
        a0, a1, b0, b1 = self.box
        return bool(a0 <= X[-2] <= a1 and b0 <= X[-1] <= b1)

    def end(self, previous, new, start, h, count):
        if not np.all(np.isfinite(new)):
            return "nonfinite"
        if not self.inside(new):
            return "range"
        if self.zero and np.dot(previous[: self.zero], new[: self.zero]) < 0:
            return "trivial"
        if count > 4 and segment_distance(start, previous, new) < 0.3 * np.linalg.norm(
            new - previous
        ):
            return "closed"
        if self.refresh and count >= self.refresh:
            return "refresh"
        return None


def _clip(problem, prev, new, t, args, settings):
    """The point where the segment `prev` → `new` leaves the window, corrected onto the curve
    at that edge's coordinate (None where the correction fails)."""
    a0, a1, b0, b1 = problem.box
    fracs = []
    for k, lo, hi in ((-2, a0, a1), (-1, b0, b1)):
        for bound in (lo, hi):
            d = new[k] - prev[k]
            if d != 0 and (new[k] - bound) * (prev[k] - bound) < 0:
                fracs.append(((bound - prev[k]) / d, k, bound))
    if not fracs:
        return None
    f, k, bound = min(fracs)
    Xp = prev + f * (new - prev)
    Xp[k] = bound
    normal = np.zeros_like(Xp)
    normal[k] = 1.0
    X, ok, _, J = problem.correct(Xp, normal, args, settings)
    if not ok or np.linalg.norm(X - Xp) > 10 * np.linalg.norm(new - prev) + 1e-9:
        return None
    X = np.array(X)  # a writable copy (a problem may hand back a read-only view)
    X[k] = bound
    return X, J


def trace_curve(
    problem: DefiningProblem,
    y0,
    value0,
    args,
    *,
    settings: Settings = Settings(),
    update=None,
    max_points: int = 600,
    tangent=None,
    progress=None,
    full: bool = False,
):
    r"""Continue the curve of `problem` through the seed $(y_0, b_0)$ over both sides.

    **Arguments:**

    - `problem`: a host problem with a window: `correct`, `extended`, `end` (returning
      `"range"` where a side leaves the window) and `box` `(a0, a1, b0, b1)` — a
      `DefiningProblem`, or any problem of that shape (the orbit curves' `OrbitCurveProblem`);
      `y0` `(n,)`, `value0`: a seed (first corrected at fixed value $b_0$); `args`: the
      PyTree the residual takes (parameters, borders).
    - `settings`: the core's step control; `max_points`: per side.
    - `update(X, args)` → args: called every `problem.refresh` points (new borders at `X`).
    - `tangent`: the initial direction `(n+1,)` (default: the null vector of $DG$, oriented
      with increasing value); `progress(n)`: told of every accepted point.
    - `full`: also return each point's linearisation (what `problem.correct` returns) and
      tangent.

    **Returns:** `(X, status)`, or with `full` `(X, Js, ts, status)`: the points `(N, n+1)`
    ordered along the curve (their last two columns are the plane's coordinates), their
    linearisations (a list) and unit tangents `(N, n+1)` along that order, and why each end
    stopped (`"range"`: the window's edge, the end point on it; `"closed"`; `"min_step"`,
    `"max_points"`, `"nonfinite"`, or the problem's own).
    """
    X0 = np.append(np.asarray(y0, dtype=float), float(value0))
    e_val = np.zeros_like(X0)
    e_val[-1] = 1.0
    X0, ok, _, J0 = problem.correct(X0, e_val, args, settings)
    if not ok:
        raise ValueError("the seed does not converge onto the curve")
    if tangent is None:
        t0 = tangent_host(problem.extended(J0), None, sign=1.0)
    else:
        t0 = tangent_host(problem.extended(J0), np.asarray(tangent, dtype=float))
    sides, status = [], []
    for sign in (1.0, -1.0):
        X, J, t, a = X0, J0, sign * t0, args
        pts, lins, tans = [X0], [J0], [t]
        why = "max_points"
        while len(pts) < max_points:
            budget = max_points - len(pts) + 1
            Xs, Js, ts, _, _, why = trace_host(
                problem, X, J, t, a, settings, max_points=budget, progress=progress
            )
            if why == "range":
                end = _clip(problem, Xs[-2], Xs[-1], ts[-2], a, settings)
                pts.extend(Xs[1:-1]), lins.extend(Js[1:-1]), tans.extend(ts[1:-1])
                if end is not None:
                    pts.append(end[0]), lins.append(end[1]), tans.append(ts[-1])
                break
            if why == "nonfinite":
                pts.extend(Xs[1:-1]), lins.extend(Js[1:-1]), tans.extend(ts[1:-1])
                break
            closes = None
            if len(pts) > 1 and why != "closed":  # a later segment back at the seed
                closes = next(
                    (
                        k
                        for k in range(len(Xs) - 1)
                        if segment_distance(X0, Xs[k], Xs[k + 1])
                        < 0.3 * np.linalg.norm(Xs[k + 1] - Xs[k])
                    ),
                    None,
                )
            if closes is not None:
                keep = slice(1, closes + 1)
                pts.extend(Xs[keep]), lins.extend(Js[keep]), tans.extend(ts[keep])
                why = "closed"
            else:
                pts.extend(Xs[1:]), lins.extend(Js[1:]), tans.extend(ts[1:])
            if why == "closed":
                if len(sides) == 0:
                    pts.append(X0.copy()), lins.append(J0), tans.append(t0)
                break
            if why != "refresh":
                break
            X, J, t = Xs[-1], Js[-1], ts[-1]
            if update is not None:
                a = update(X, a)
                X, ok, _, J = problem.correct(X, t, a, settings)
                if not ok:
                    why = "refresh_failed"
                    break
                t = tangent_host(problem.extended(J), t)
        sides.append((pts, lins, tans))
        status.append(why)
        if why == "closed":
            break
    n = X0.size
    if len(sides) == 1:
        pts, lins, tans = sides[0]
        X, Js, ts, status = np.asarray(pts), lins, np.asarray(tans), ("closed", "closed")
    else:
        (pa, la, ta), (pb, lb, tb) = sides
        X = np.concatenate([np.asarray(pb[:0:-1]).reshape(-1, n), np.asarray(pa)])
        Js = lb[:0:-1] + la
        ts = np.concatenate([-np.asarray(tb[:0:-1]).reshape(-1, n), np.asarray(ta)])
        status = (status[1], status[0])
    return (X, Js, ts, status) if full else (X, status)


def on_curve(point, X, tol: float) -> bool:
    """Whether the plane point `point` `(2,)` lies within `tol` of the polyline of the plane
    coordinates of `X` `(N, n+1)` (a seed already traced)."""
    P = np.asarray(X)[:, -2:]
    p = np.asarray(point, dtype=float)
    if len(P) == 1:
        return bool(np.linalg.norm(P[0] - p) < tol)
    return any(segment_distance(p, P[k], P[k + 1]) < tol for k in range(len(P) - 1))

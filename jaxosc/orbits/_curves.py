r"""Curves of special points of periodic orbits of a `System` in two parameters (stability
charts).

In the plane $(a, v)$ of two parameters each curve is a curve of roots of a bordered defining
system (`_defining`) with the second parameter $v$ (e.g. the oscillator's $q$) as the core's
value: unknowns $(y_0, a, v)$, residual

$$\begin{pmatrix} \Pi(\sigma R\varphi_{s kT}(y_0) - y_0) \\ g \end{pmatrix},\qquad
g:\ \begin{pmatrix} A & b \\ c^T & 0\end{pmatrix}\begin{pmatrix} w \\ g\end{pmatrix} =
e_{m+1},$$

continued over both sides of a seed by the one curve driver of the continuation core
(`continuation._codim1.trace_curve` over `trace_host`: predictor, corrector, step control, the
end point corrected onto the box edge) until it leaves the box. $A$ is $D - I$ (fold), $D + I$
(period doubling), $D\odot D - I$ (torus: Neimark–Sacker),
$D = \sigma R\,\partial\varphi/\partial y_0$; the borders are recomputed at every predictor
(the root set of $g$ does not depend on them). The seeds are the special points that
`continue_periodic_orbits` finds along $a$ at fixed $v$.
Branch points of symmetry breaking are regular points of the *symmetric* problem, given a
symmetry $(R, s)$ of the system (`System.symmetry`; for the oscillator also the exchange of
the carts where the carts agree):

- a time shift $s = \tfrac12$ (the oscillator's and Duffing's $y \mapsto -y$ half a period
  later, orbits with $R\varphi_{T/2}(y) = y$): the half-period map $P = R\varphi_{T/2}$
  ($\sigma R$ with $\sigma = -1$, $R = I$ for $-y$) has a period doubling where the
  symmetric orbit loses the symmetry, so the curve is the period-doubling curve of $P$;
- a linear involution $R$ without shift (case B's exchange of the carts, $(u_1, v_1, u_2,
  v_2) \mapsto -(u_2, v_2, u_1, v_1)$; two identical coupled oscillators exchanged): with
  $Q = [Q_+, Q_-]$ the eigenvectors of $R$, the residual keeps $Q_+^T(\varphi(y) - y)$ and
  $Q_-^T y$ ($y$ stays symmetric) and $A$ is the antisymmetric block $Q_-^T(D - I)Q_-$
  (padded with the identity).

All variants share one compiled corrector (the options are traced arrays). Codimension-two
points are read off the curves: a fold curve whose direction in the plane reverses (a cusp),
a torus curve whose Neimark–Sacker pair leaves the unit circle as a real pair near $+1$ or $-1$
(1:1 and 1:2 resonances: the torus curve ends there, the rest is a neutral saddle), crossings
of two curves in the plane where they are the same orbit (states compared at the crossing;
two orbits whose projections cross are a note, not a point), and the ends where a curve
leaves the box.
"""

import dataclasses
import math
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from .._errors import InputError
from ..continuation._codim1 import trace_curve
from ..continuation._core import Settings
from ..continuation._curves import Codim2Point, Curve
from ..continuation._problem import AbstractProblem, with_value
from ..continuation._sensitivity import _borders, bialternate, bordered_test
from ..model._cases import CASE_STATE, PERIODIC_B_STATE
from ..model._oscillator import OSCILLATOR
from ..model._system import ParamLens, Symmetry, symmetries_at, symmetry_error
from ._continuation import OrbitContinuation, check_param, continue_periodic_orbits
from ._defining import OrbitPointSystem, point_parts
from ._floquet import find_periodic_orbit
from ._shooting import Shooting

CURVE_KINDS = ("fold", "branch_point", "torus", "period_doubling")
_SELECT = {"fold": 0, "branch_point": 0, "period_doubling": 1, "torus": 2}
_SP_KIND = {"fold": "fold", "branch_point": "branch_point", "period_doubling": "period_doubling",
            "neimark_sacker": "torus"}  # fmt: skip
# Steps per period that trace case A's fold curve with friction cleanly (`orbit_curves`'
# `curve_steps_per_period`; on the default 400 the fixed-step map's fold curves are saw teeth).
FRICTION_CURVE_STEPS = 1600
# How far (a fraction of the box's sides) a fold curve must run on either side of a
# reversal in the plane for the reversal to count as a cusp (`_cusps`).
CUSP_REACH = 0.005
# Starting guesses for the oscillator (the paper's orbit figures: cases B and A).
GUESSES = (PERIODIC_B_STATE, CASE_STATE["A"])


class CurveOptions(eqx.Module):
    """Traced options of one curve's defining system (see the module docstring)."""

    R: jax.Array  # (n, n) signed permutation applied to the end of the flow (identity: none)
    Q: jax.Array  # (n, n) orthogonal: eigenvectors of the involution (identity: none)
    keep: jax.Array  # (n,) 1: residual row Q_i^T(Φ - y); 0: Q_i^T y (symmetric subspace)
    block: jax.Array  # (n,) 1 where A acts (the antisymmetric block for branch points)
    span: jax.Array  # 1 or 1/2 of kT
    sign: jax.Array  # σ
    select: jax.Array  # 0: D - I, 1: D + I, 2: D ⊙ D - I


def _options(n, *, R=None, Q=None, keep=None, block=None, span=1.0, sign=1.0, select=0):
    one = jnp.ones(n)
    return CurveOptions(
        R=jnp.eye(n) if R is None else jnp.asarray(R, float),
        Q=jnp.eye(n) if Q is None else jnp.asarray(Q, float),
        keep=one if keep is None else jnp.asarray(keep, float),
        block=one if block is None else jnp.asarray(block, float),
        span=jnp.asarray(span, float),
        sign=jnp.asarray(sign, float),
        select=jnp.asarray(select),
    )


def _test_matrix(opts, D):
    n = D.shape[0]
    m = n * (n - 1) // 2
    size = max(n, m)  # the three matrices padded with the identity to one size
    eye = jnp.eye(n, dtype=D.dtype)
    W = jnp.diag(opts.block)
    fold = W @ (opts.Q.T @ (D - eye) @ opts.Q) @ W + (eye - W)
    pd = D + eye
    pad = lambda A: jnp.eye(size, dtype=D.dtype).at[: A.shape[0], : A.shape[1]].set(A)
    ns = bialternate(D, D) - jnp.eye(m, dtype=D.dtype)
    return jnp.where(opts.select == 0, pad(fold), jnp.where(opts.select == 1, pad(pd), pad(ns)))


def _image(opts, a):
    r"""$\sigma R a$: the end of the flow (or its monodromy) mapped by the symmetry."""
    return opts.sign * (opts.R @ a)


def _residual(base, opts, b, c, X, params):
    y = X[:-1]
    y1, P, _ = base.flow(X, params, opts.span)
    D = _image(opts, P)
    e = opts.Q.T @ (_image(opts, y1) - y)
    r = opts.keep * e + (1.0 - opts.keep) * (opts.Q.T @ y)
    return jnp.concatenate([r, bordered_test(_test_matrix(opts, D), b, c)[None]]), D


@eqx.filter_jit
def _correct(base, opts, where, Xp, normal, params, rtol, atol, max_steps):
    pv = with_value(params, where, Xp[-1])
    _, P, _ = base.flow(Xp[:-1], pv, opts.span)
    b, c = _borders(_test_matrix(opts, _image(opts, P)))

    def G(X, args):
        return _residual(base, opts, b, c, X[:-1], with_value(args, where, X[-1]))[0]

    def F(X, args):
        return jnp.concatenate([G(X, args), jnp.dot(normal, X - Xp)[None]])

    solver = optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU())
    sol = optx.root_find(F, solver, Xp, params, max_steps=max_steps, throw=False)
    X = sol.value
    DG = jax.jacfwd(lambda X_: G(X_, params))(X)
    D = _residual(base, opts, b, c, X[:-1], with_value(params, where, X[-1]))[1]
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(X))
    ok = ok & jnp.all(jnp.isfinite(DG))
    return X, ok, sol.stats["num_steps"], DG, D


class OrbitCurveProblem(AbstractProblem):
    r"""One curve of orbit special points in the plane (host loop): unknowns $(y_0, \omega,
    v)$; `end` stops outside the box `(w0, w1, v0, v1)` or back at the start."""

    base: OrbitPointSystem
    opts: CurveOptions
    where: Callable = eqx.field(static=True)
    box: tuple = eqx.field(static=True)

    compiled: ClassVar[bool] = False

    def correct(self, Xp, normal, params, settings):
        X, ok, it, DG, D = _correct(
            self.base, self.opts, self.where, jnp.asarray(Xp), jnp.asarray(normal), params,
            settings.rtol, settings.atol, settings.max_newton,
        )  # fmt: skip
        return np.asarray(X), bool(ok), int(it), (np.asarray(DG), np.asarray(D))

    def extended(self, J):
        return J[0]

    def end(self, previous, new, start, h, count):
        w0, w1, v0, v1 = self.box
        if not (w0 <= new[-2] <= w1 and v0 <= new[-1] <= v1):
            return "range"
        # back at the start in the plane: closed, or its mirror image traced again
        if count > 10 and np.linalg.norm(new[-2:] - start[-2:]) < 0.5 * h:
            return "closed"
        return None


def _ns_pair(mu):
    """The multiplier pair whose product is closest to 1: (complex?, mean real part)."""
    n = len(mu)
    pairs = [(abs(mu[i] * mu[j] - 1), i, j) for i in range(n) for j in range(i + 1, n)]
    _, i, j = min(pairs)
    return bool(abs(mu[i].imag) > 1e-9 and abs(mu[i] - np.conj(mu[j])) < 1e-6), mu[i].real


def _torus_pieces(X, D):
    """Split a torus curve where the Neimark–Sacker pair leaves the unit circle; the points
    where it does (1:1 near +1, 1:2 near -1)."""
    flags = []
    for M in D:
        flags.append(_ns_pair(np.linalg.eigvals(M)))
    pieces, codim2, cur = [], [], []
    for i, (cplx, re) in enumerate(flags):
        if cplx:
            cur.append(i)
        if i > 0 and cplx != flags[i - 1][0]:
            kind = "resonance_1:1" if re + flags[i - 1][1] > 0 else "resonance_1:2"
            codim2.append((kind, 0.5 * (X[i, -2:] + X[i - 1, -2:])))
        if not cplx and cur:
            pieces.append(cur)
            cur = []
    if cur:
        pieces.append(cur)
    return pieces, codim2


def _cusps(X, t, span: int = 5, reach: float = 0.0, scale=(1.0, 1.0)):
    """Where a fold curve's direction in the plane reverses (its projection has a cusp).

    A reversal counts only where the chords before and after it point against each other
    too, each over at least `span` points and at least `reach` in the plane (coordinates
    divided by `scale`; a side that ends sooner gives no cusp): where the corrector crawls
    along a nearly stationary projection, the plane part of consecutive tangents can flip
    back and forth by round-off, and a curve with small saw teeth (a map that moves in jumps
    too small to resolve) turns back and forth on a scale below `reach`; neither is a cusp."""
    out = []
    P = X[:, -2:] / np.asarray(scale, float)
    proj = t[:, -2:]
    n = len(X)

    def far(js, p):  # the first index of `js` at least `reach` from `p`
        return next((j for j in js if np.linalg.norm(P[j] - p) >= reach), None)

    for i in range(1, n):
        a, b = proj[i - 1], proj[i]
        if np.dot(a, b) >= -0.5 * np.linalg.norm(a) * np.linalg.norm(b):
            continue
        back = far(range(i - 1 - span, -1, -1), P[i - 1])
        ahead = far(range(i + span, n), P[i])
        if reach > 0 and (back is None or ahead is None):
            continue
        before = P[i - 1] - P[max(0, i - 1 - span) if back is None else back]
        after = P[min(n - 1, i + span) if ahead is None else ahead] - P[i]
        if np.dot(before, after) < -0.5 * np.linalg.norm(before) * np.linalg.norm(after):
            out.append(0.5 * (X[i, -2:] + X[i - 1, -2:]))
    return out


# Two curves crossing in the plane meet only where they are the same orbit: the states
# interpolated to the crossing (or one and a symmetry's image of the other) within
# `SAME_ORBIT_TOL` of 1 + |y0| or a quarter of the two chords, whichever is larger. Loose
# enough for an asymmetric orbit's curve ending on the branch-point curve of the symmetric
# orbit it merges with (its state approaches as the square root of the distance: case B's
# torus curve there, polyline crossing 0.035 from the symmetric state); two different orbits
# are far further apart.
SAME_ORBIT_TOL = 5e-2


def _crossings(curves, images=None, tol=SAME_ORBIT_TOL):
    r"""`(codim2, notes)` of the crossings of the curves' polylines in the plane.

    Every pair of curves (of any kinds) is intersected segment by segment, and at each
    crossing the states of both curves are interpolated to it. Where they are the same
    periodic orbit (the states within `tol` of $1 + |y_0|$, or a quarter of the two chords in
    state space; the curves' orbits all have the forcing's period) the crossing is a
    codimension-two point (`"curves_meet"`); else the crossing is of the projections of two
    different orbits, and only a note. `images(y, point)`: the states of the orbits that a
    symmetry maps the orbit `y` at `point` to (a crossing with the image of the other orbit
    is a meeting too: the image has the same bifurcation there). Curves without states give
    notes only."""
    codim2, notes = [], []
    for i, ca in enumerate(curves):
        for cb in curves[i + 1 :]:
            A, B = np.asarray(ca.points), np.asarray(cb.points)
            for k in range(len(A) - 1):
                p, r = A[k], A[k + 1] - A[k]
                q, s = B[:-1], B[1:] - B[:-1]
                den = r[0] * s[:, 1] - r[1] * s[:, 0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    u = ((q[:, 0] - p[0]) * s[:, 1] - (q[:, 1] - p[1]) * s[:, 0]) / den
                    w = ((q[:, 0] - p[0]) * r[1] - (q[:, 1] - p[1]) * r[0]) / den
                hit = np.flatnonzero((den != 0) & (u >= 0) & (u < 1) & (w >= 0) & (w < 1))
                for j in hit:
                    point = p + u[j] * r
                    gap = _state_gap(ca, cb, k, j, u[j], w[j], point, images, tol)
                    where = f"({point[0]:.6g}, {point[1]:.6g})"
                    if gap is not None and gap[0] <= gap[1]:
                        detail = f"{ca.kind} x {cb.kind} (the same orbit)"
                        codim2.append(Codim2Point("curves_meet", point, detail=detail))
                    else:
                        apart = "" if gap is None else f" (states {gap[0]:.3g} apart)"
                        notes.append(
                            f"{ca.kind} and {cb.kind} curves cross at {where} on different "
                            f"orbits{apart}: no codimension-two point"
                        )
    return codim2, notes


def _state_gap(ca, cb, k, j, u, w, point, images, tol):
    """`(distance, allowed)` between the two curves' orbits at a crossing (segment `k` of
    `ca` at `u`, segment `j` of `cb` at `w`), or None without states."""
    if ca.states is None or cb.states is None:
        return None
    SA, SB = np.asarray(ca.states), np.asarray(cb.states)
    ya = SA[k] + u * (SA[k + 1] - SA[k])
    yb = SB[j] + w * (SB[j + 1] - SB[j])
    others = [yb] + ([] if images is None else list(images(yb, point)))
    gap = min(float(np.linalg.norm(ya - y)) for y in others)
    chords = np.linalg.norm(SA[k + 1] - SA[k]) + np.linalg.norm(SB[j + 1] - SB[j])
    scale = 1.0 + max(np.linalg.norm(ya), np.linalg.norm(yb))
    return gap, max(tol * scale, 0.25 * float(chords))


@eqx.filter_jit
def _half_period_state(base, where, X, params):
    r"""$\varphi_{T/2}(y_0)$ at `X` = $(y_0, a, b)$."""
    return base.flow(X[:-1], with_value(params, where, X[-1]), 0.5)[0]


def _symmetry_images(base, where, params, symmetries):
    r"""`images(y, point)` for `_crossings`: $R y$ for a symmetry without time shift,
    $R\varphi_{T/2}(y)$ with a shift of half a period."""

    def images(y, point):
        out = []
        for sym in symmetries:
            R = sym.matrix(len(y))
            if sym.shift == 0.0:
                out.append(R @ y)
            else:
                X = jnp.asarray(np.append(y, point))
                out.append(R @ np.asarray(_half_period_state(base, where, X, params)))
        return out

    return images


# The exchange of the oscillator's carts, with and without the sign: a symmetry only where
# the two carts' parameters agree (case B), so tried at the chart's parameters rather than
# declared by the `Oscillator` (`_candidates`).
_EXCHANGES = (
    Symmetry(permutation=(2, 3, 0, 1), signs=-1.0),
    Symmetry(permutation=(2, 3, 0, 1), signs=1.0),
)


def _candidates(system, params):
    """The symmetries that may explain a branch point at `params`: those of
    `System.symmetry` that hold there (checked numerically), and for the paper's oscillator
    the exchange of the carts where it holds."""
    held = list(symmetries_at(system, params))
    if system == OSCILLATOR:
        held += [s for s in _EXCHANGES if symmetry_error(system, params, s) <= 1e-9]
    return held


def _symmetric_options(base, params, y, w, n, tol=1e-6, *, system=OSCILLATOR, symmetries=None):
    r"""`CurveOptions` of the symmetric problem of a branch point at `(y, w)` (the first of
    the `symmetries` (default `_candidates`) that its orbit has and its null vector $v$
    breaks), or None: for a time shift $s = \tfrac12$ the orbit is a fixed point of
    $P = R\varphi_{T/2}$ and $R\,\partial\varphi_{T/2}/\partial y_0\,v = -v$; for $s = 0$,
    $Ry = y$ and $Rv = -v$."""
    if symmetries is None:
        symmetries = _candidates(system, params)
    X = jnp.asarray(np.append(y, w))
    _, M = (np.asarray(a) for a in _flow_parts(base, X, params, 1.0))
    mu, V = np.linalg.eig(M)
    v = np.real(V[:, np.argmin(np.abs(mu - 1.0))])
    v /= np.linalg.norm(v)
    scale = 1.0 + np.linalg.norm(y)
    half = None
    for sym in symmetries:
        R = sym.matrix(n)
        if sym.shift:
            if half is None:
                half = [np.asarray(a) for a in _flow_parts(base, X, params, float(sym.shift))]
            y_half, H = half
            if (
                np.linalg.norm(R @ y_half - y) < tol * scale
                and np.linalg.norm(R @ H @ v + v) < 1e-3
            ):
                # P doubles; a sign-only R stays the scalar σ (the oscillator's -φ_{T/2})
                uniform = np.array_equal(R, R[0, 0] * np.eye(n))
                if uniform:
                    return _options(n, span=sym.shift, sign=R[0, 0], select=1)
                return _options(n, R=R, span=sym.shift, select=1)
            continue
        ev, Q = np.linalg.eigh(R)
        keep = (ev > 0).astype(float)
        if not keep.any() or keep.all():
            continue  # no symmetric orbit but y = 0, or nothing to break
        if np.linalg.norm(R @ y - y) > tol * scale or np.linalg.norm(R @ v + v) > 1e-3:
            continue
        return _options(n, Q=Q, keep=keep, block=1.0 - keep, select=0)
    return None


@eqx.filter_jit
def _flow_parts(base, X, params, span):
    return base.flow(X, params, span)[:2]


def _key_value(params, where):
    return float(where(params))


def default_guesses(system, state=None) -> tuple:
    r"""Starting states of the continuations that seed `orbit_curves`: for the paper's
    oscillator `GUESSES` (the orbit figures' states of cases B and A); for any other `System`
    `state` (default its `initial_state`) $s$ and $-s$, $2s$ (orbits of another amplitude or,
    for a symmetric system, of the other well). `InputError` where there is none."""
    if state is None:
        if system == OSCILLATOR:
            return GUESSES
        state = system.initial_state
    if state is None:
        raise InputError(
            f"{system.title} has no initial_state: give the orbit curves a starting state"
        )
    s = system.check_state(state, "starting state")
    if not np.any(s):
        raise InputError("the orbit curves' starting state must not be the rest state 0")
    return tuple(tuple(float(x) for x in g) for g in (s, -s, 2.0 * s))


def _override(system, params, values):
    """`params` with the named parameters set (the oscillator's `replace`, any System's
    `apply_overrides`)."""
    if system == OSCILLATOR:
        return params.replace(**values)
    return system.apply_overrides(params, values)


def orbit_curves(
    params,
    plane=("omega", "q"),
    box=(0.9, 1.3, 0.0, 0.5),
    *,
    system=OSCILLATOR,
    kinds=CURVE_KINDS,
    progress=None,
    slices=None,
    guesses=None,
    omegas=None,
    steps_per_period: int = 400,
    config: Shooting | None = None,
    curve_steps_per_period: int | None = None,
    step: float = 0.02,
    max_step: float = 0.05,
    max_points: int = 150,
    settle: int = 100,
    notes: list | None = None,
):
    r"""Curves of fold, branch-point (symmetry breaking), torus (Neimark–Sacker) and
    period-doubling points of periodic orbits of a `System` in the plane `(a, b)` of two of
    its parameters.

    **Arguments:**

    - `params`: unbatched parameters of `system` (the other parameters of the chart).
    - `plane`: `(a, b)`, two names of `system.param_names` (the oscillator's: `("omega",
      "q")`, `("q", "mu")`, ...). `a`, the first axis, is the parameter the seeding
      continuations follow; `b`, the second, is the curves' extra unknown.
    - `box`: `(a0, a1, b0, b1)`; curves stop where they leave it (a frequency axis must be
      positive).
    - `system`: the `System` (default the paper's oscillator).
    - `kinds`: which curves (subset of `CURVE_KINDS`).
    - `progress`: `progress(done, total)` after every accepted point of every curve.
    - `slices`: values of `b` at which the codimension-one points are found by
      `continue_periodic_orbits` in `a` over `[a0, a1]` (default one: `params`' value if
      inside the box, else the box's middle); `guesses`: states settled for `settle` periods
      and shot at each of `omegas` (values of `a`; default 1/2, 5/8 and 3/8 of the way through
      `[a0, a1]`) to start those continuations (an orbit already on a continued branch is not
      continued again). Default `default_guesses(system)`: the oscillator's `GUESSES`, for
      another System its `initial_state` $s$, $-s$ and $2s$.
    - `steps_per_period`, `config`: shooting resolution (`Shooting`) of the continuations
      that seed the curves; `curve_steps_per_period`: fixed steps per period of the curves'
      defining systems (default the seeds'; with friction `FRICTION_CURVE_STEPS` = 1600 follows
      the fold curves without the saw teeth of the 400-step map, at several times the cost;
      see docs/stability-chart.md); `step`, `max_step`, `max_points`: step control of
      the curves (arclength in $(y_0, a, b)$; points per direction).
    - `notes`: a list that receives the call's notes (str): branch points whose symmetry is
      not recognised, seeds whose defining system did not converge, and crossings of two
      curves in the plane that are different orbits there (no codimension-two point).

    **Returns:** `(curves, codim2)`: a tuple of `Curve` (`source="floquet"`, kinds `"fold"`,
    `"branch_point"`, `"torus"`, `"period_doubling"`, `points` `(N, 2)` as $(a, b)$, `states`
    `(N, dim)`, `status` why each end stopped: `"range"` (the box edge, the end point
    corrected onto it), `"closed"`, `"max_points"`, `"min_step"`, `"resonance"`), and a tuple
    of `Codim2Point` (`"cusp"`, `"resonance_1:1"`, `"resonance_1:2"`, `"curves_meet"`,
    `"end"`). Two curves crossing in the plane meet (`"curves_meet"`) only where they are the
    same orbit (`_crossings`: the states interpolated to the crossing agree, or one is a
    symmetry's image of the other); elsewhere the crossing is a note.

    A branch point is traced where a symmetry of the system (`System.symmetry`,
    checked at the chart's parameters; for the oscillator also the exchange of the carts
    where the carts agree) explains it: a time shift of half a period (the curve is the
    period-doubling curve of the half-period map $R\varphi_{T/2}$) or an involution $R$ (the
    orbit kept in its fixed space). Others are left out (no regular defining system).

    With friction the smoothed law $f(\alpha v)$ ($\alpha = 10^3$) turns within
    $|v| \lesssim 1/\alpha$, which a cart's velocity crosses in a fraction of one step of
    400 per period. The fixed-step map then moves in small jumps as a crossing passes a grid
    point: its fold curves become saw teeth about $10^{-3}$ long in ω, each tooth two false
    cusps, and the tracer spends its points crawling through them. A finer grid for the
    curves (`curve_steps_per_period`; the seeds' special points are corrected onto it) follows
    them smoothly; by default the cusp test ignores reversals shorter than `CUSP_REACH`.
    """
    if len(plane) != 2:
        raise InputError(f"plane must be two parameter names (a, b), got {plane!r}")
    first, name = (str(p) for p in plane)
    for p in (first, name):
        if p not in system.param_names:
            raise InputError(
                f"unknown parameter {p!r} for the plane; known: " + ", ".join(system.param_names)
            )
    if first == name:
        raise InputError(f"the plane names {first!r} twice")
    unknown = set(kinds) - set(CURVE_KINDS)
    if unknown:
        raise InputError(f"unknown curve kind {sorted(unknown)[0]!r}; one of {CURVE_KINDS}")
    w0, w1, v0, v1 = (float(b) for b in box)
    positive = first == system.frequency
    if not (math.isfinite(w0 + w1 + v0 + v1) and w0 < w1 and v0 < v1 and (w0 > 0 or not positive)):
        low = "0 < w0 < w1" if positive else "w0 < w1"
        raise InputError(f"box must be finite with {low} and v0 < v1, got {box!r}")
    params = system.check(params)
    check_param(system, params, first)
    check_param(system, params, name)
    if guesses is None:
        guesses = default_guesses(system)
    n = system.dim
    config = config or Shooting(steps_per_period=steps_per_period)
    if curve_steps_per_period is None:
        curve_steps_per_period = config.steps_per_period
    curve_config = dataclasses.replace(config, steps_per_period=int(curve_steps_per_period))
    where = _LENSES.setdefault(name, ParamLens(name))
    v_here = float(getattr(params, name))
    if slices is None:
        slices = (v_here if v0 <= v_here <= v1 else 0.5 * (v0 + v1),)
    if omegas is None:
        omegas = tuple(w0 + (w1 - w0) * f for f in (0.5, 0.625, 0.375))
    corners = [(v, w) for v in (v0, v1) for w in (w0, w1)]
    for v, wm in corners + [(v, w) for v in slices for w in omegas]:
        system.check(_override(system, params, {name: float(v), first: float(wm)}))
    settings = Settings(
        step=step, min_step=1e-6, max_step=max_step, grow=1.3, easy=4, max_newton=10,
        min_cos=0.9, max_advance=2.0, rtol=1e-10, atol=1e-10,
    )  # fmt: skip
    # (branch switching at branch points only: the curves are seeded by period-1 orbits)
    cont = OrbitContinuation(
        max_step=0.03, max_points=300, max_depth=1, switch_kinds=("branch_point",)
    )
    seeds = []
    seeds, traced = [], []
    for v, wm, guess in [(v, w, g) for v in slices for w in omegas for g in guesses]:
        pv = _override(system, params, {name: v, first: wm})
        orb = find_periodic_orbit(pv, guess, settle=settle, config=config, system=system)
        if not bool(orb.converged) or np.linalg.norm(orb.state) < 1e-6:
            continue
        if any(_on(orb.state, wm, v, br) for br in traced):
            continue  # on a branch already continued
        branches = continue_periodic_orbits(
            pv, orb, bounds=(w0, w1), param=first, direction=0, config=config, settings=cont,
            system=system,
        )  # fmt: skip
        for br in branches:
            traced.append((v, br))
            for sp in br.special_points:
                kind = _SP_KIND.get(sp.kind)
                if kind in kinds and br.period == 1 and np.linalg.norm(sp.state) > 1e-8:
                    seeds.append((kind, sp, v))
    zero = jnp.zeros(n * (n - 1) // 2)
    parts = {} if system == OSCILLATOR and first == "omega" else point_parts(system, first)
    base = OrbitPointSystem(b=zero, c=zero, config=config, k=1, n=n, **parts)
    fine = OrbitPointSystem(b=zero, c=zero, config=curve_config, k=1, n=n, **parts)
    total = [0]
    tick = None
    if progress is not None:
        budget = 2 * max_points * max(1, len(seeds))

        def tick(k):
            total[0] += k
            progress(min(total[0], budget), budget)

    collect, notes = notes, []  # (the caller's list gets this call's notes at the end)
    curves, codim2 = [], []
    for kind, sp, v in seeds:
        pv = _override(system, params, {name: v})
        if kind == "branch_point":
            opts = _symmetric_options(base, pv, np.asarray(sp.state), sp.value, n, system=system)
            if opts is None:
                notes.append(f"branch point at {first} = {sp.value:.6g}: symmetry not recognised")
                continue
        else:
            opts = _options(n, select=_SELECT[kind])
        if any(c.kind == kind and _near(c.points, (sp.value, v)) for c in curves):
            continue  # the same curve (or its mirror image) already traced
        problem = OrbitCurveProblem(base=fine, opts=opts, where=where, box=(w0, w1, v0, v1))
        X0 = np.append(np.asarray(sp.state, float), [sp.value, v])
        normal = np.zeros(n + 2)
        normal[-1] = 1.0
        Xc, ok, _, J0 = problem.correct(X0, normal, params, settings)
        if not ok:
            notes.append(
                f"{kind} at {first} = {sp.value:.6g}: the defining system did not converge"
            )
            continue
        if any(c.kind == kind and _passes(problem, c, Xc, params, settings) for c in curves):
            continue  # a curve already traced crosses this seed's level there
        X, J, t, status = trace_curve(
            problem, Xc[:-1], Xc[-1], params, settings=settings, max_points=max_points,
            progress=tick, full=True,
        )  # fmt: skip
        D = [j[1] for j in J]
        pieces = [list(range(len(X)))]
        if kind == "torus":
            pieces, res = _torus_pieces(X, [np.asarray(d) for d in D])
            codim2 += [Codim2Point(k, p, detail="on a torus curve") for k, p in res]
        for idx in pieces:
            if len(idx) < 2:
                continue
            ends = (
                status[0] if idx[0] == 0 else "resonance",
                status[1] if idx[-1] == len(X) - 1 else "resonance",
            )
            curve = Curve(kind, "floquet", X[idx, -2:], states=X[idx, :-2], status=ends)
            found = []
            if kind == "fold":
                cusps = _cusps(X[idx], t[idx], reach=CUSP_REACH, scale=(w1 - w0, v1 - v0))
                found += [Codim2Point("cusp", p, detail="fold curve") for p in cusps]
            for end, pt in zip(ends, (X[idx[0], -2:], X[idx[-1], -2:]), strict=True):
                if end == "range":
                    found.append(Codim2Point("end", pt, detail=f"{kind} curve leaves the box"))
            curves.append(dataclasses.replace(curve, codim2=tuple(found)))
            codim2 += found
    images = _symmetry_images(base, where, params, _candidates(system, params))
    meets, crossed = _crossings(curves, images)
    codim2 += meets
    notes += crossed
    if collect is not None:
        collect.extend(notes)
    unique = []  # one point per kind within 1e-3 in the plane (a curve passing twice)
    for c in codim2:
        if not any(u.kind == c.kind and np.linalg.norm(u.point - c.point) < 1e-3 for u in unique):
            unique.append(c)
    return tuple(curves), tuple(unique)


_LENSES: dict = {}  # one lens per parameter name (hashable across calls: one compile)


def _on(state, w, v, traced):
    """Whether the orbit `(state, w)` at the slice `v` lies on the `traced` branch: near one
    of its points, or near the chord between two points that bracket `w` (within a quarter
    of the chord: a branch's points lie up to `OrbitContinuation.max_step` apart)."""
    v_br, br = traced
    if v_br != v or br.period != 1:
        return False
    d = np.min(np.abs(br.value - w) + np.linalg.norm(br.state - state, axis=1))
    if d < 1e-3:
        return True
    lam, Y = np.asarray(br.value), np.asarray(br.state)
    for k in np.flatnonzero((lam[:-1] - w) * (lam[1:] - w) <= 0):
        dl = lam[k + 1] - lam[k]
        f = 0.0 if dl == 0 else (w - lam[k]) / dl
        chord = np.linalg.norm(Y[k + 1] - Y[k])
        if np.linalg.norm(Y[k] + f * (Y[k + 1] - Y[k]) - state) < max(1e-3, 0.25 * chord):
            return True
    return False


def _passes(problem, curve, Xc, params, settings, tol=1e-6):
    """Whether `curve` crosses the level $v$ of the corrected seed `Xc` at its ω: each crossing
    of the polyline is corrected onto the curve at that $v$ (the seeds come from a coarser
    grid than the curves, and a polyline's chords cut corners: neither is compared directly).
    Only the plane is compared, so that a curve's mirror image counts as the curve."""
    Y = np.hstack([np.asarray(curve.states), np.asarray(curve.points)])
    v = Xc[-1]
    normal = np.zeros_like(Xc)
    normal[-1] = 1.0
    for k in np.flatnonzero((Y[:-1, -1] - v) * (Y[1:, -1] - v) <= 0):
        dv = Y[k + 1, -1] - Y[k, -1]
        Xp = Y[k] + (0.0 if dv == 0 else (v - Y[k, -1]) / dv) * (Y[k + 1] - Y[k])
        Xp[-1] = v
        X, ok, _, _ = problem.correct(Xp, normal, params, settings)
        if ok and abs(X[-2] - Xc[-2]) < tol:
            return True
    return False


def _near(points, p, tol=1e-3):
    pts = np.asarray(points)
    return bool(np.min(np.linalg.norm(pts - np.asarray(p), axis=1)) < tol)

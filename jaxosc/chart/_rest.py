r"""Tongue edges of a rest state $y = 0$ in two parameters (Floquet theory of the linearisation).

Linearised about $y = 0$, a `System` is $\delta' = A(t)\,\delta$ with $A(t) = \partial f/\partial
y\,(t, 0)$ periodic with the period of its coefficients, $T_c = 2\pi/\nu$ ($\nu$ the forcing
rate; the oscillator's stiffness $p + q\cos 2\omega\tau$ has $T_c = \pi/\omega$, half the
system period $T = 2\pi/\omega$). The monodromy $M$ of $T_c$ is integrated as a matrix ODE by
a fixed-step Runge–Kutta method (the engine's tableaus); the rest state loses stability where a
Floquet multiplier of $M$ leaves the unit circle. Where a real one passes through $-1$ (a
response of period $2T_c$: the principal tongues, $\omega$ near a natural frequency of the
oscillator) or $+1$ (period $T_c$: the second tongues, $\omega$ near half of one), the
*edges* are the curves

$$g_\mp(a, b) = \det(M(a, b) \mp I) = 0,$$

continued in the plane $(a, b)$ of two parameters as one-unknown defining systems
(`continuation/_codim1.py`). Seeds: sign changes of $g_\mp$ along a few rows $b =$ const and
along the window's left and right edges, refined by `illinois`.

The damped Mathieu equation $x'' + 2\zeta x' + (\delta + 2\varepsilon\cos 2t)x = 0$ is the
test case (`examples/mathieu.py`).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._lapack import after
from .._stored import stored
from ..continuation._codim1 import DefiningProblem, on_curve, trace_curve
from ..continuation._core import Settings
from ..continuation._curves import Curve
from ..continuation._special import illinois
from ..engine._schemes import get_scheme

REST_STEPS = 400  # RK4 steps per coefficient period (docs/stability-chart.md: accuracy)


def coefficient_period(system, params):
    r"""$T_c = 2\pi/\nu$, the period of the system's coefficients."""
    return 2.0 * jnp.pi / system.forcing_rate(params)


def rest_monodromy(system, params, *, steps: int = REST_STEPS, method: str = "rk4"):
    r"""The monodromy $M$ `(n, n)` of the linearisation about $y = 0$ over one coefficient
    period $T_c$ (traceable; differentiable in `params`).

    **Arguments:** `system` (a `System` whose rest state is $y = 0$), `params` (its parameter
    PyTree), `steps` (fixed steps per $T_c$), `method` (`"rk4"` or `"rk8"`).
    """
    scheme = get_scheme(method)
    n = system.dim
    T = coefficient_period(system, params)
    h = T / steps
    zero = jnp.zeros(n, dtype=jnp.result_type(float))

    def A(t):
        return jax.jacfwd(lambda y: system.field(t, y, params))(zero)

    def step(i, Phi):
        t = i * h
        ks = []
        for a, c in zip(scheme.a, scheme.c, strict=True):
            Y = Phi
            for aj, kj in zip(a, ks, strict=False):
                if aj != 0.0:
                    Y = Y + h * aj * kj
            ks.append(A(t + c * h) @ Y)
        out = Phi
        for bj, kj in zip(scheme.b, ks, strict=True):
            if bj != 0.0:
                out = out + h * bj * kj
        return out

    return jax.lax.fori_loop(0, steps, step, jnp.eye(n, dtype=zero.dtype))


def _set(params, name, value):
    return eqx.tree_at(lambda p: getattr(p, name), params, jnp.asarray(value, dtype=float))


def compound(M):
    r"""The second compound matrix of `M` `(n, n)` → `(m, m)`, $m = n(n-1)/2$: its 2 × 2
    minors, eigenvalues $\lambda_i\lambda_j$ ($i < j$); $\det(C_2 - I) = 0$ where two
    multipliers multiply to 1, e.g. a complex pair on the unit circle."""
    n = M.shape[0]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    rows = [jnp.stack([M[i, k] * M[j, m] - M[i, m] * M[j, k] for k, m in pairs]) for i, j in pairs]
    return jnp.stack(rows)


class EdgeFunction(eqx.Module):
    r"""$g_\mp(a, b) = \det(M \mp I)$ as a defining system `G(y, b, args)`, $y = (a)$,
    `args = (params, sign)` (sign +1: multiplier +1; −1: multiplier −1; 0: $\det(C_2(M) - I)$,
    a complex pair on the unit circle, the edges of combination tongues).

    **Fields:** `system`; `names` (the plane's two parameter names); `steps`.
    """

    system: object = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    steps: int = eqx.field(static=True, default=REST_STEPS)

    def value(self, a, b, args):
        params, sign = args
        M = self.monodromy(a, b, params)
        real = jnp.linalg.det(M - sign * jnp.eye(M.shape[0], dtype=M.dtype))
        if M.shape[0] < 3:  # one pair: its product is det M, never 1 with damping
            return real
        C = after(compound(M), real)  # one batched LAPACK call at a time (`jaxosc._lapack`)
        pair = jnp.linalg.det(C - jnp.eye(C.shape[0], dtype=C.dtype))
        return jnp.where(sign == 0, pair, real)

    def monodromy(self, a, b, params):
        p = _set(_set(params, self.names[0], a), self.names[1], b)
        return rest_monodromy(self.system, p, steps=self.steps)

    def __call__(self, y, b, args):
        return self.value(y[0], b, args)[None]


@stored(static_argnames=("fn",))
def _values(fn, a, b, args):
    return jax.vmap(lambda x, y: fn.value(x, y, args))(a, b)


@stored(static_argnames=("fn",))
def _monodromies(fn, a, b, args):
    return jax.vmap(lambda x, y: fn.monodromy(x, y, args[0]))(a, b)


def _complex_parts(fn, X, args, status):
    r"""The parts of a curve of $\det(C_2 - I) = 0$ where the multipliers multiplying to 1 are
    a complex pair (not two real ones $\lambda$, $1/\lambda$)."""
    M = np.asarray(_monodromies(fn, jnp.asarray(X[:, 0]), jnp.asarray(X[:, 1]), args))
    keep = np.zeros(len(X), bool)
    for i, ev in enumerate(np.linalg.eigvals(M)):
        n = len(ev)
        _, a, b = min((abs(ev[a] * ev[b] - 1), a, b) for a in range(n) for b in range(a + 1, n))
        keep[i] = abs(ev[a].imag) > 1e-7 and abs(ev[a] - np.conj(ev[b])) < 1e-6
    parts, start = [], None
    for i in range(len(X) + 1):
        if i < len(X) and keep[i]:
            start = i if start is None else start
        elif start is not None:
            if i - start >= 2:
                ends = (
                    status[0] if start == 0 else "real_pair",
                    status[1] if i == len(X) else "real_pair",
                )
                parts.append((X[start:i], ends))
            start = None
    return parts


@stored(static_argnames=("fn",))
def _value(fn, a, b, args):
    return fn.value(a, b, args)


def _scan_seeds(fn, params, box, rows: int, points: int):
    """Zeros of $g$ bracketed along `rows` rows $b$ = const (and the left/right edges, in
    $b$), refined by `illinois`: `[(a, b)]`."""
    a0, a1, b0, b1 = box
    bs = b0 + (b1 - b0) * np.arange(1, rows + 1) / rows
    av = np.linspace(a0, a1, points)
    A, B = np.meshgrid(av, bs)
    bv = np.linspace(b0, b1, points)[1:]
    edges = [(np.full_like(bv, a0), bv), (np.full_like(bv, a1), bv)]
    grid_a = np.concatenate([A.ravel()] + [e[0] for e in edges])
    grid_b = np.concatenate([B.ravel()] + [e[1] for e in edges])
    g = np.asarray(_values(fn, jnp.asarray(grid_a), jnp.asarray(grid_b), params))
    seeds = []

    def refine(lines, along_a):
        for xs, fixed, gs in lines:
            for k in np.flatnonzero(np.sign(gs[:-1]) * np.sign(gs[1:]) < 0):
                if not (np.isfinite(gs[k]) and np.isfinite(gs[k + 1])):
                    continue

                def f(s, fixed=fixed):
                    a, b = (s, fixed) if along_a else (fixed, s)
                    v = float(_value(fn, a, b, params))
                    return (v, None) if np.isfinite(v) else None

                lo, hi = xs[k], xs[k + 1]
                found = illinois(
                    f, lo, hi, gs[k], gs[k + 1], tol=1e-12, max_steps=60, best=(0.5 * (lo + hi), 0)
                )
                s = found[0]
                seeds.append((s, fixed) if along_a else (fixed, s))

    n_rows = rows * points
    refine([(av, bs[i], g[i * points : (i + 1) * points]) for i in range(rows)], True)
    m = len(bv)
    refine(
        [
            (bv, a0, g[n_rows : n_rows + m]),
            (bv, a1, g[n_rows + m : n_rows + 2 * m]),
        ],
        False,
    )
    return seeds


def curve_settings(box) -> Settings:
    """Step control for curves in the window `box` (steps scaled to its size)."""
    scale = max(box[1] - box[0], box[3] - box[2])
    return Settings(
        step=0.01 * scale,
        min_step=1e-6 * scale,
        max_step=0.03 * scale,
        min_cos=0.97,
        rtol=1e-12,
        atol=1e-13,
    )


def rest_state_edges(
    system,
    params,
    names,
    box,
    *,
    rows: int = 4,
    points: int = 81,
    steps: int = REST_STEPS,
    max_points: int = 400,
    progress=None,
) -> tuple:
    r"""Every tongue edge of the rest state $y = 0$ of `system` in the window `box`.

    **Arguments:** `system` (a `System` with the rest state $y = 0$), `params` (its
    parameters), `names` (two of its parameter names: the plane), `box` `(a0, a1, b0, b1)`;
    `rows`, `points` (the seed scan: rows $b$ = const, points per row); `steps` (RK steps per
    coefficient period); `max_points` per side of a curve; `progress(n)` per point.

    **Returns:** a tuple of `Curve` (`kind="tongue_edge"`, `source="floquet"`, `detail`
    `"multiplier -1"`, `"multiplier +1"` or, for systems of dimension > 2, `"complex pair"`:
    a pair of multipliers on the unit circle, the edges of combination tongues; the parts of
    that curve where the two multipliers are real, $\lambda$ and $1/\lambda$, are dropped).
    """
    settings = curve_settings(box)
    scale = max(box[1] - box[0], box[3] - box[2])
    curves = []
    fn = EdgeFunction(system=system, names=tuple(names), steps=steps)
    problem = DefiningProblem(G=fn, box=tuple(float(v) for v in box))
    signs = (-1, 1, 0) if system.dim > 2 else (-1, 1)
    for sign in signs:
        args = (params, jnp.asarray(float(sign)))
        traced = []
        detail = {-1: "multiplier -1", 1: "multiplier +1", 0: "complex pair"}[sign]
        for a, b in _scan_seeds(fn, args, box, rows, points):
            if any(on_curve((a, b), X, 2e-3 * scale) for X in traced):
                continue
            try:
                X, status = trace_curve(
                    problem,
                    [a],
                    b,
                    args,
                    settings=settings,
                    max_points=max_points,
                    progress=progress,
                )
            except (ValueError, np.linalg.LinAlgError):
                continue
            traced.append(X)
            parts = [(X, status)] if sign != 0 else _complex_parts(fn, X, args, status)
            for Xp, st in parts:
                curves.append(
                    Curve(
                        kind="tongue_edge",
                        source="floquet",
                        points=Xp,
                        states=None,
                        status=st,
                        detail=detail,
                    )
                )
    return tuple(curves)

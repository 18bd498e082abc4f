r"""Defining systems of special points of periodic orbits, and their gradients.

A fold, period doubling or Neimark–Sacker point of a $kT$-periodic orbit is a regular root
$X^* = (y_0^*, \omega^*)$ of the minimally extended (bordered) system

$$G(X; p) = \begin{pmatrix} \varphi_{kT}(y_0; \omega, p) - y_0 \\ g(y_0, \omega; p)
\end{pmatrix} = 0,\qquad \begin{pmatrix} A & b \\ c^T & 0 \end{pmatrix}
\begin{pmatrix} w \\ g \end{pmatrix} = \begin{pmatrix} 0 \\ 1 \end{pmatrix},$$

with $A = M - I$ (fold), $M + I$ (period doubling) or $M \odot M - I$ (Neimark–Sacker: the
bialternate product, singular iff two multipliers multiply to 1), $M = \partial\varphi_{kT}/
\partial y_0$ the monodromy and $b$, $c$ the singular vectors of $A$'s smallest singular value
at the located point (held fixed), as for equilibria (`continuation/_sensitivity.py`, whose
`bordered_test` and `bialternate` this uses). The point where a branch meets the trivial
orbit $y = 0$ (a tongue edge) is the root of the scalar $g(0, \omega; p)$ of $A = M - I$.
Then $dX^*/dp = -(\partial G/\partial X)^{-1}\partial G/\partial p$: one LU solve of size
$n + 1$ for all parameters.

$G$ needs second derivatives of the flow ($\partial M/\partial(y_0, \omega, p)$). The shooting
residual's `custom_jvp` (`_shooting.make_residual`) supplies only the $y_0$ and $\omega$
columns (other parameters are treated as constants), so $G$ is built on the plain flow of
the state with its variational equation (the same fixed-step Runge–Kutta stages as
`_shooting._flow`), which forward- and reverse-mode AD differentiate directly. With it the
orbit's harmonic amplitudes $a_j = 2|c_j|$, $c_j = \frac{1}{kT}\int_0^{kT} u_j
e^{-i\omega\tau}d\tau$ (those of `orbit_amplitudes`: the mean over the steps), are summed.

Branch points off the trivial orbit (a branch of broken symmetry leaving a symmetric one)
are not regular points of a one-parameter problem, but they are regular points of the
*symmetric* problem when the system has the symmetry $(R, s)$ they break (`System.symmetry`,
checked at the point): for $s = \tfrac12$ the orbit is a fixed point of the half-period map
$P = R\varphi_{kT/2}$ ($P^2 = \varphi_{kT}$) and the branch point is a period doubling of
$P$ ($A = R\,\partial\varphi_{kT/2}/\partial y_0 + I$); for $s = 0$ the orbit stays in the
fixed space of $R$ (with $Q = [Q_+, Q_-]$ its eigenvectors the residual keeps
$Q_+^T(\varphi(y_0) - y_0)$ and $Q_-^T y_0$) and $A$ is the antisymmetric block
$Q_-^T(M - I)Q_-$ (padded with the identity). Other branch points get no gradient, only a
`reason`.
"""

import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jax import lax

from .._errors import InputError
from ..continuation._branch import SpecialPoint
from ..continuation._sensitivity import (
    FieldMap,
    PointGradients,
    _borders,
    bialternate,
    bordered_test,
)
from ..engine._integrate import FIXED_METHODS, get_scheme
from ..engine._schemes import explicit_rk_step
from ..model._oscillator import vector_field
from ._floquet import omega_lens, orbit_problem_parts, oscillator_period
from ._shooting import Shooting

REGULAR_KINDS = ("fold", "period_doubling", "neimark_sacker")
AMPLITUDE_COMPONENTS = (0, 2)  # u1, u2 of the oscillator's state (u1, v1, u2, v2)


def test_matrix(kind: str, M):
    r"""The matrix whose singularity defines a point of `kind`: $M - I$ (`"fold"`, also the
    trivial orbit's edge), $M + I$ (`"period_doubling"`), $M \odot M - I$
    (`"neimark_sacker"`)."""
    n = M.shape[0]
    if kind == "period_doubling":
        return M + jnp.eye(n, dtype=M.dtype)
    if kind == "neimark_sacker":
        B = bialternate(M, M)
        return B - jnp.eye(B.shape[0], dtype=M.dtype)
    return M - jnp.eye(n, dtype=M.dtype)


class OrbitPointSystem(eqx.Module):
    r"""The bordered defining system $G(X; p)$ of one special point of a $kT$-periodic orbit.

    **Fields:** `field`, `period`, `where` (the field $f(t, y, p)$, its period $T(p)$ and the
    lens of the swept parameter, as `OrbitProblem`); `config` (a fixed-step `Shooting`); `k`,
    `phase`; `kind` (`"fold"`, `"period_doubling"`, `"neimark_sacker"`, or `"edge"`: the
    trivial orbit's $\det(M - I) = 0$, unknown $X = (\omega,)$); `b`, `c` (the borders);
    `n` (the state dimension); `amplitudes` (state components whose harmonic amplitude
    `amplitude` reports); `frequency` (the lens of the harmonic's angular frequency; None:
    the swept parameter itself, the oscillator's $\omega$). The symmetric problem of a
    symmetry-breaking branch point (module docstring): `R` (applied to the end of the flow
    over `span` of $kT$), `Q` and `keep` (the fixed space of an involution, $s = 0$).
    """

    b: jax.Array
    c: jax.Array
    field: Callable = eqx.field(static=True, default=vector_field)
    period: Callable = eqx.field(static=True, default=oscillator_period)
    where: Callable = eqx.field(static=True, default=omega_lens)
    config: Shooting = eqx.field(static=True, default=Shooting())
    k: int = eqx.field(static=True, default=1)
    phase: float = eqx.field(static=True, default=0.0)
    kind: str = eqx.field(static=True, default="fold")
    n: int = eqx.field(static=True, default=4)
    amplitudes: tuple = eqx.field(static=True, default=AMPLITUDE_COMPONENTS)
    frequency: Callable | None = eqx.field(static=True, default=None)
    R: jax.Array | None = None
    Q: jax.Array | None = None
    keep: jax.Array | None = None
    span: float = eqx.field(static=True, default=1.0)

    def split(self, X):
        """`(y0, omega)` of the unknowns `X`."""
        if self.kind == "edge":
            return jnp.zeros(self.n, X.dtype), X[0]
        return X[:-1], X[-1]

    def flow(self, X, params, span=1.0, steps=None):
        r"""$(\varphi(y_0), M, (c_j))$ at `X`: the state after `span` times $kT$, its
        monodromy `(n, n)` and the complex Fourier coefficients at $\omega$ of the
        `amplitudes` components as `(2, m)` (real, imaginary), by the fixed-step scheme of
        `config` with $k\cdot$`steps_per_period` steps (the coefficients as `orbit_amplitudes`
        sums them: the mean over the step starts). `span` may be traced (½: the half-period
        map of symmetric orbits); `steps` (default $k\cdot$`steps_per_period`) the number of
        steps."""
        y0, lam = self.split(X)
        phase = jnp.asarray(self.phase, y0.dtype)
        a = eqx.tree_at(self.where, params, lam)
        T = self.period(a)
        comps = jnp.asarray(self.amplitudes, dtype=int)  # (may be empty: no coefficients)
        rate = span * self.k  # periods per unit of rescaled time s in [0, 1]

        def rhs(s, y, P):
            gy = lambda y_: rate * T * self.field((phase + rate * s) * T, y_, a)
            J, f = jax.jacfwd(lambda y_: (gy(y_), gy(y_)), has_aux=True)(y)
            return f, J @ P

        steps = self.k * self.config.steps_per_period if steps is None else int(steps)
        h = 1.0 / steps
        scheme = get_scheme(self.config.method)
        w = lam if self.frequency is None else self.frequency(a)

        def step(i, z):
            s = i * h
            y, P, C = z
            # the Fourier sum of `orbit_amplitudes`: one sample per step, at its start
            wt = w * (phase + rate * s) * T
            u = y[comps]
            C = C + jnp.stack([u * jnp.cos(wt), -u * jnp.sin(wt)]) / steps
            stage = lambda j, cj, zz: (rhs(s + cj * h, *zz), None)
            return (*explicit_rk_step(scheme, h, (y, P), stage)[0], C)

        z0 = (y0, jnp.eye(self.n, dtype=y0.dtype), jnp.zeros((2, len(self.amplitudes)), y0.dtype))
        return lax.fori_loop(0, steps, step, z0)

    def matrix(self, M):
        """The matrix whose singularity the point is, from the flow's `M` (module docstring)."""
        if self.R is not None:
            M = self.R @ M
        if self.Q is None:
            return test_matrix(self.kind, M)
        n = M.shape[0]
        eye = jnp.eye(n, dtype=M.dtype)
        W = jnp.diag(1.0 - self.keep)
        return W @ (self.Q.T @ (M - eye) @ self.Q) @ W + (eye - W)

    def test(self, M):
        """The bordered test function $g$ of `M`."""
        return bordered_test(self.matrix(M), self.b, self.c)

    def _rows(self, X, y1):
        if self.R is not None:
            y1 = self.R @ y1
        if self.Q is None:
            return y1 - X[:-1]
        e = self.Q.T @ (y1 - X[:-1])
        return self.keep * e + (1.0 - self.keep) * (self.Q.T @ X[:-1])

    def _own_flow(self, X, params):
        """The flow of the point's own problem: over `span` of $kT$ on the continuation's
        step (the half-period map with half the steps, so that it composes to the same map)."""
        if self.span == 1.0:
            return self.flow(X, params)
        steps = max(1, round(self.span * self.k * self.config.steps_per_period))
        return self.flow(X, params, self.span, steps)

    def __call__(self, X, params):
        y1, M, _ = self._own_flow(X, params)
        g = self.test(M)[None]
        if self.kind == "edge":
            return g
        return jnp.concatenate([self._rows(X, y1), g])

    def with_amplitude(self, X, params):
        """`(G, a)`: the defining system and the harmonic amplitudes $a_j = 2|c_j|$ `(m,)`
        from one integration (two for the half-period map: the amplitudes over $kT$)."""
        y1, M, C = self._own_flow(X, params)
        if self.span != 1.0:
            C = self.flow(X, params)[2]
        g = self.test(M)[None]
        G = g if self.kind == "edge" else jnp.concatenate([self._rows(X, y1), g])
        return G, 2.0 * jnp.sqrt(C[0] ** 2 + C[1] ** 2)


def _is_edge(sp: SpecialPoint) -> bool:
    return sp.kind == "branch_point" and bool(np.all(np.asarray(sp.state) == 0.0))


def no_gradient_reason(sp: SpecialPoint, config: Shooting, symmetric: bool = False) -> str | None:
    """Why `sp` has no gradient (None if it has one); with `symmetric` a branch point off the
    trivial orbit may still have one (the symmetric problem, decided at the point)."""
    if config.method not in FIXED_METHODS:
        return f"gradients need a fixed-step method ({', '.join(FIXED_METHODS)})"
    if sp.kind not in REGULAR_KINDS and not _is_edge(sp) and not symmetric:
        return f"{sp.kind} of a symmetric branch: not a regular point"
    return None


@eqx.filter_jit
def _monodromy(system, X, params):
    return system._own_flow(X, params)[1]


@eqx.filter_jit
def _own_parts(system, X, params):
    return system._own_flow(X, params)[:2]


def point_parts(system=None, param: str | None = None) -> dict:
    """The `OrbitPointSystem` fields of a `System`'s orbits continued in `param` (default
    its `frequency`): field, period, lens, the amplitudes' components and frequency."""
    from ..model._oscillator import OSCILLATOR

    system = OSCILLATOR if system is None else system
    param = system.frequency if param is None else param
    field, period, where = orbit_problem_parts(system, param)
    if system == OSCILLATOR:
        frequency = None if param == "omega" else omega_lens
        return dict(field=field, period=period, where=where, frequency=frequency)
    return dict(
        field=field,
        period=period,
        where=where,
        amplitudes=tuple(c for c, _ in system.maxima),
        frequency=None if param == system.frequency else system.frequency_of,
    )


def _symmetric(base, sp, params, symmetries, tol=1e-6):
    """The `OrbitPointSystem` of the symmetric problem of the branch point `sp` (the first of
    `symmetries` that its orbit has and its null vector breaks), or None."""
    n = base.n
    X = jnp.asarray(np.append(np.asarray(sp.state, float), float(sp.value)))
    y = np.asarray(sp.state, float)
    _, M = (np.asarray(a) for a in _own_parts(base, X, params))
    mu, V = np.linalg.eig(M)
    v = np.real(V[:, np.argmin(np.abs(mu - 1.0))])
    v /= np.linalg.norm(v)
    scale = 1.0 + np.linalg.norm(y)
    for sym in symmetries:
        R = sym.matrix(n)
        if sym.shift:
            if base.k % 2 == 0:
                continue  # k T / 2 is a whole number of periods: no time shift
            half = eqx.tree_at(lambda s: s.R, base, jnp.asarray(R), is_leaf=lambda x: x is None)
            half = dataclasses.replace(half, span=0.5, kind="period_doubling")
            y_h, H = (np.asarray(a) for a in _own_parts(half, X, params))
            if np.linalg.norm(R @ y_h - y) < tol * scale and np.linalg.norm(R @ H @ v + v) < 1e-3:
                return half
        elif np.linalg.norm(R @ y - y) < tol * scale and np.linalg.norm(R @ v + v) < 1e-3:
            ev, Q = np.linalg.eigh(R)
            keep = (ev > 0).astype(float)
            return dataclasses.replace(base, Q=jnp.asarray(Q), keep=jnp.asarray(keep))
    return None


def orbit_defining_system(
    sp: SpecialPoint,
    params,
    *,
    config: Shooting | None = None,
    phase: float = 0.0,
    field: Callable = vector_field,
    period: Callable = oscillator_period,
    where: Callable = omega_lens,
    system=None,
    param: str | None = None,
):
    r"""The bordered defining system of an orbit special point: `(G, X0)`, `G(X, params)` an
    `OrbitPointSystem` and `X0` the located point ($(y_0, \lambda)$, or $(\lambda,)$ where a
    branch meets the trivial orbit). Borders from `params` at `sp`.

    **Arguments:** `sp` (a `SpecialPoint` of `continue_periodic_orbits`, kind fold, period
    doubling, Neimark–Sacker, the zero-state branch point, or a branch point of symmetry
    breaking where `system` has the symmetry), `params`, the `config` and `phase` of the
    continuation (default `Shooting()`, 0), and either a `system` with the continued `param`
    (default its frequency) or the field, period and lens (default the oscillator's).
    """
    G, X0 = _point_system(
        sp, config, phase, field=field, period=period, where=where, system=system,
        param=param, params=params,
    )  # fmt: skip
    M = _monodromy(G, X0, params)
    return eqx.tree_at(lambda s: (s.b, s.c), G, _borders(G.matrix(M))), X0


def _point_system(
    sp, config, phase, field=vector_field, period=oscillator_period, where=omega_lens,
    *, system=None, param=None, params=None,
):  # fmt: skip
    """The `OrbitPointSystem` of `sp` without borders (zeros), and the located `X0` (with a
    `system` and `params`, a branch point gets its symmetric problem where it has one)."""
    from ..model._system import symmetries_at

    config = config or Shooting()
    held = ()
    if system is not None and params is not None and sp.kind == "branch_point":
        held = symmetries_at(system, params)
    reason = no_gradient_reason(sp, config, symmetric=bool(held))
    if reason is not None:
        raise InputError(f"no defining system: {reason}")
    edge = _is_edge(sp)
    state = np.asarray(sp.state, float)
    X0 = jnp.asarray([float(sp.value)] if edge else np.append(state, float(sp.value)))
    kind = "edge" if edge else sp.kind
    n = state.shape[0]
    m = n * (n - 1) // 2 if kind == "neimark_sacker" else n
    parts = (
        dict(field=field, period=period, where=where)
        if system is None
        else point_parts(system, param)
    )
    G = OrbitPointSystem(
        b=jnp.zeros(m), c=jnp.zeros(m), config=config, k=int(sp.period), phase=float(phase),
        kind=kind, n=n, **parts,
    )  # fmt: skip
    if kind == "branch_point":
        G = _symmetric(G, sp, params, held) if held else None
        if G is None:
            raise InputError(
                "no defining system: branch point not explained by a symmetry of the system"
            )
    return G, X0


@eqx.filter_jit
def _linearise(system, X, build, theta):
    r"""$G$, $\partial G/\partial X$, $\partial G/\partial\theta$, $a$ and its derivatives at
    `X`, from one integration with $n + 1 + \dim\theta$ tangents (borders from `X`)."""
    flat, unravel = jax.flatten_util.ravel_pytree(theta)
    params = build(theta)
    M = lax.stop_gradient(system._own_flow(X, params)[1])
    system = eqx.tree_at(lambda s: (s.b, s.c), system, _borders(system.matrix(M)))
    nx = X.shape[0]

    def H(Z):
        return system.with_amplitude(Z[:nx], build(unravel(Z[nx:])))

    Z = jnp.concatenate([X, flat])
    (G, a), (dG, da) = jax.vmap(lambda e: jax.jvp(H, (Z,), (e,)))(jnp.eye(Z.shape[0]))
    return G[0], a[0], dG.T, da.T, unravel


def _solve(system, X, build, theta, refine, tol=1e-12, max_steps=4):
    """Newton on $G$ from `X` (`refine` steps at most), then the linearisation there."""
    G, a, dG, da, unravel = _linearise(system, X, build, theta)
    nx = X.shape[0]
    for _ in range(max_steps if refine else 0):
        dX = jnp.linalg.solve(dG[:, :nx], G)
        X = X - dX
        G, a, dG, da, unravel = _linearise(system, X, build, theta)
        if float(jnp.max(jnp.abs(dX))) <= tol * (1.0 + float(jnp.max(jnp.abs(X)))):
            break
    return X, G, a, dG, da, unravel


def polish(system: OrbitPointSystem, X0, params, *, max_steps=4, build=None):
    """Newton on the bordered system from `X0` (borders recomputed at every iterate: the
    root set of $g$ does not depend on them); returns `(X, max|G(X)|)`."""
    theta = {}
    build = FieldMap(params) if build is None else build
    X, G, *_ = _solve(system, X0, build, theta, True, max_steps=max_steps)
    return X, float(jnp.max(jnp.abs(G)))


@eqx.filter_jit
def _full_monodromy(system, X, params):
    return system.flow(X, params)[1]


def refine_symmetric_branch_points(branches, params, *, config, system, param=None, tol=1e-8):
    r"""The branch points of symmetry breaking of `branches` located again as regular roots
    of their symmetric problem (`System.symmetry`, module docstring): Newton on its bordered
    system from the point the continuation's test-function search found (at a pitchfork that
    search converges slowly, the extended Jacobian being singular there). A point no symmetry
    explains, or whose Newton does not converge to `tol` near it, is kept as it was."""
    import dataclasses

    from ..model._system import symmetries_at
    from ._shooting import multipliers_of

    if config.method not in FIXED_METHODS or not symmetries_at(system, params):
        return branches
    build = parameter_map(params, system)
    out = []
    for br in branches:
        points = []
        for sp in br.special_points:
            if sp.kind == "branch_point" and not _is_edge(sp):
                try:
                    G, X0 = _point_system(
                        sp, config, br.phase, system=system, param=param, params=params
                    )
                except InputError:
                    G = None
                if G is not None:
                    X, res = polish(G, X0, params, max_steps=8, build=build)
                    X = np.asarray(X)
                    near = np.linalg.norm(X - np.asarray(X0)) < 1e-2 * (1 + np.linalg.norm(X0))
                    if res < tol and near:
                        M = _full_monodromy(G, jnp.asarray(X), params)
                        sp = dataclasses.replace(
                            sp, value=float(X[-1]), state=X[:-1], eigenvalues=multipliers_of(M)
                        )
            points.append(sp)
        out.append(dataclasses.replace(br, special_points=tuple(points)))
    return out


def orbit_point_sensitivity(
    sp: SpecialPoint, build, theta, *, config=None, phase=0.0, refine=True, **parts
) -> PointGradients:
    r"""Gradients of an orbit special point with respect to a PyTree `theta`, params $=$
    `build(theta)` (e.g. `FieldMap(params)` with named fields, or a map from physical
    parameters through `to_nondimensional`; best an `eqx.Module`, so that the compiled
    linearisation is reused).

    One forward-mode pass (one integration with $n + 1 + \dim\theta$ tangents) gives
    $\partial G/\partial X$, $\partial G/\partial\theta$ and the amplitudes' derivatives;
    one LU solve gives $dX^*/d\theta$ for all leaves. With `refine` the located point is
    first polished by Newton on $G$ (each step one such pass). Keywords: `config`, `phase`
    and the `system` and `param` (or field/period/lens) of `orbit_defining_system`; with a
    `system` whose symmetry a branch point breaks, that point's symmetric problem.

    **Returns:** a `PointGradients`: `value` $d\omega^*/d\theta$, `state` $dy_0^*/d\theta$
    `(n,)`, `amplitude` $d(a_1, a_2)/d\theta$ `(2,)`, `condition` of $\partial G/\partial X$;
    for a point without gradient `value` is None and `reason` says why.
    """
    system = parts.get("system")
    symmetric = system is not None and bool(system.symmetries)
    reason = no_gradient_reason(sp, config or Shooting(), symmetric=symmetric)
    if reason is not None:
        return PointGradients(None, None, None, reason=reason)
    try:
        extra = {"params": build(theta)} if system is not None else {}
        system_, X0 = _point_system(sp, config, phase, **parts, **extra)
    except InputError as err:
        reason = str(err).removeprefix("no defining system: ")
        return PointGradients(None, None, None, reason=reason)
    X, G, a, dG, da, unravel = _solve(system_, X0, build, theta, refine)
    nx = X.shape[0]
    GX, Gt = np.asarray(dG[:, :nx]), np.asarray(dG[:, nx:])
    dX = -np.linalg.solve(GX, Gt)  # (nx, dim theta)
    edge = system_.kind == "edge"
    dA = np.zeros((a.shape[0], dX.shape[1])) if edge else np.asarray(da[:, :nx]) @ dX
    dA = dA + (0.0 if edge else np.asarray(da[:, nx:]))
    n = np.asarray(sp.state).shape[0]

    def per_leaf(rows):  # (k, dim theta) -> theta-shaped PyTree of (k,) arrays
        return jax.tree.map(np.asarray, jax.vmap(unravel)(jnp.asarray(rows)))

    dv = jax.tree.map(lambda d: float(d[0]), per_leaf(dX[-1:]))
    dy = per_leaf(np.zeros((n, dX.shape[1])) if edge else dX[:-1])
    sv = np.linalg.svd(GX, compute_uv=False)
    return PointGradients(value=dv, state=dy, amplitude=per_leaf(dA), condition=sv[0] / sv[-1])


def orbit_point_gradients(sp: SpecialPoint, params, names, **kwargs) -> PointGradients:
    """`orbit_point_sensitivity` with respect to the named fields of `params` (e.g.
    `("q", "zeta1")`): `value`, `state`, `amplitude` are dicts keyed by name."""
    theta = {name: jnp.asarray(getattr(params, name), dtype=float) for name in names}
    return orbit_point_sensitivity(sp, parameter_map(params, kwargs.get("system")), theta, **kwargs)


class OverrideMap(eqx.Module):
    r"""$\theta \mapsto$ `system.apply_overrides(params, theta)`: named parameters of any
    `System` (for parameter PyTrees without `replace`)."""

    system: object
    params: object

    def __call__(self, theta):
        return self.system.apply_overrides(self.params, theta)


def parameter_map(params, system=None):
    """The map from named parameters to `params` with them changed: `FieldMap` where the
    parameters have `replace`, else `OverrideMap` through `system`."""
    if system is None or hasattr(params, "replace"):
        return FieldMap(params)
    return OverrideMap(system, params)


def refine_orbit_point(
    sp: SpecialPoint, params, *, config=None, phase=0.0, rtol=1e-12, atol=1e-12, max_steps=20,
    **parts,
):  # fmt: skip
    r"""The located point $X^*(p)$ ($(y_0, \omega)$; $(\omega,)$ at the trivial orbit) as a
    differentiable function of `params` (a PyTree, may be traced): Newton on the bordered
    system from `sp` (borders fixed at `sp`, computed from `params`' values) through
    optimistix, whose implicit adjoint makes `jax.grad` / `jax.jacfwd` of it work with
    respect to every leaf."""
    G, X0 = orbit_defining_system(
        sp, jax.lax.stop_gradient(params), config=config, phase=phase, **parts
    )  # fmt: skip
    solver = optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU())
    sol = optx.root_find(G, solver, X0, params, max_steps=max_steps, throw=False)
    return sol.value

r"""Gradients of located special points of equilibria by implicit differentiation.

A regular fold or Hopf point $X^* = (x^*, v^*)$ of $F(x, v; p) = 0$ is a regular root of the
*minimally extended* (bordered) system

$$G(X; p) = \begin{pmatrix} F(x, v; p) \\ g(x, v; p) \end{pmatrix} = 0,\qquad
\begin{pmatrix} M & b \\ c^T & 0 \end{pmatrix}\begin{pmatrix} w \\ g \end{pmatrix}
= \begin{pmatrix} 0 \\ 1 \end{pmatrix},$$

with $M = D_xF$ for a fold and $M = 2D_xF \odot I$ (the bialternate product, singular iff
two eigenvalues of $D_xF$ sum to zero) for a Hopf point, and $b$, $c$ the left and right
singular vectors of $M$'s smallest singular value at the located point (held fixed). Then
$dX^*/dp = -(\partial G/\partial X)^{-1}\,\partial G/\partial p$: one LU solve of size $n+1$
with one right-hand side per parameter, no re-location.

Why this form: the bordered matrix is well conditioned exactly where $M$ is singular (its
smallest singular value is that of $M$'s *second* smallest), and $\nabla g = -u^T (dM)\,v$ up
to an O(1) factor, with $u, v$ the unit null vectors, so $\partial G/\partial X$ is scaled
like $F$ itself. $\det M$ (or a Hurwitz minor, the test functions the locator brackets)
vanishes at the same points but its gradient is multiplied by the product of the other
singular values (Hurwitz minors: by products of characteristic-polynomial coefficients),
which mis-scales the last row of $\partial G/\partial X$. The standard extended systems
($\{F, D_xF\,\phi, \ell\cdot\phi - 1\}$, $2n+1$ unknowns; Hopf $3n+2$) are as well
conditioned but need larger solves and their Jacobians need the same second derivatives.

Points of the trivial state (tongue edges: $x = 0$ is a root for every $p$) use the scalar
equation $g(0, v; p) = 0$ alone. Branch points where a branch of broken symmetry leaves a
symmetric one are not regular points of a one-parameter problem (they persist only while the
symmetry does): they get no gradient (`reason` says so).

`point_gradients` returns the gradients for named fields of the parameter Module;
`point_sensitivity` for any PyTree $\theta$ with a map $\theta \mapsto$ params (e.g.
physical parameters through `to_nondimensional`); `refine_point` is the located point as a
differentiable function of the parameters (Newton on $G$ through optimistix, differentiated by
the implicit function theorem as a custom JVP, so `jax.grad`/`jax.jacfwd` of it work with
respect to any leaf; `refine_anchor` is the same from arrays, with a convergence flag, and a
failed solve returns the anchor instead of NaN).
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ._branch import SpecialPoint
from ._problem import AbstractProblem, EquilibriumProblem

REGULAR_KINDS = ("fold", "hopf")


def bialternate(A, B=None):
    r"""$2A \odot I$ of a square `A` `(n, n)` → `(m, m)`, $m = n(n-1)/2$ (traceable); with `B`,
    the bialternate product $A \odot B$ itself.

    The eigenvalues of $2A \odot I$ are $\lambda_i + \lambda_j$, $i < j$: singular at a Hopf
    point. $A \odot A$ is the second compound matrix (the $2\times 2$ minors of $A$), with
    eigenvalues $\mu_i\mu_j$: $M \odot M - I$ is singular at a Neimark–Sacker point of a map."""
    n = A.shape[0]
    pairs = [(p, q) for p in range(1, n) for q in range(p)]
    if B is not None:
        # (A ⊙ B)_{(p,q),(r,s)} = (a_pr b_qs − a_ps b_qr + b_pr a_qs − b_ps a_qr) / 2
        return jnp.stack(
            [
                jnp.stack(
                    [
                        0.5
                        * (
                            A[p, r] * B[q, s]
                            - A[p, s] * B[q, r]
                            + B[p, r] * A[q, s]
                            - B[p, s] * A[q, r]
                        )
                        for r, s in pairs
                    ]
                )
                for p, q in pairs
            ]
        )
    rows = []
    for p, q in pairs:
        row = []
        for r, s in pairs:
            if r == p and s == q:
                row.append(A[p, p] + A[q, q])
            elif r == p:
                row.append(A[q, s])
            elif s == q:
                row.append(A[p, r])
            elif r == q:
                row.append(-A[p, s])
            elif s == p:
                row.append(-A[q, r])
            else:
                row.append(jnp.zeros((), A.dtype))
        rows.append(jnp.stack(row))
    return jnp.stack(rows)


def bordered_test(M, b, c):
    """$g$ of the bordered system $[[M, b], [c^T, 0]]\\,(w, g) = e_{m+1}$ (zero iff `M` is
    singular, for borders not orthogonal to its null vectors)."""
    m = M.shape[0]
    K = jnp.block([[M, b[:, None]], [c[None, :], jnp.zeros((1, 1), M.dtype)]])
    return jnp.linalg.solve(K, jnp.zeros(m + 1, M.dtype).at[-1].set(1.0))[-1]


@dataclasses.dataclass(frozen=True)
class PointGradients:
    """Derivatives of one special point with respect to parameters.

    **Fields:** `value` (d value / dθ, a PyTree like θ of scalars, None when there is no
    gradient); `state` (d x / dθ, leaves `(n,)`); `amplitude` (d amplitude / dθ through the
    problem's amplitude map, leaves `(k,)`, None without a map); `reason` (why there is no
    gradient, else None); `condition` (the 2-norm condition number of ∂G/∂X).
    """

    value: object
    state: object
    amplitude: object = None
    reason: str | None = None
    condition: float = np.nan


def _is_trivial(sp: SpecialPoint) -> bool:
    return sp.kind == "branch_point" and bool(np.all(np.asarray(sp.state) == 0.0))


def _matrix(problem, kind, x, v, params):
    Jx = jax.jacfwd(problem.residual)(x, v, params)
    return bialternate(Jx) if kind == "hopf" else Jx


def _borders(M):
    U, _, Vt = jnp.linalg.svd(jax.lax.stop_gradient(M))
    return U[:, -1], Vt[-1]


def _system(problem, kind: str, trivial: bool, X0, params):
    x0 = X0[:-1]
    b, c = _borders(_matrix(problem, kind, x0, X0[-1], params))

    def g(x, v, p):
        return bordered_test(_matrix(problem, kind, x, v, p), b, c)

    if trivial:

        def G(X, p):
            return g(jnp.zeros_like(x0), X[0], p)[None]

        return G, X0[-1:]

    def G(X, p):
        x, v = X[:-1], X[-1]
        return jnp.concatenate([problem.residual(x, v, p), g(x, v, p)[None]])

    return G, X0


def _kind(problem, sp: SpecialPoint):
    if not isinstance(problem, EquilibriumProblem):
        raise NotImplementedError("point gradients are implemented for equilibria")
    trivial = _is_trivial(sp)
    if sp.kind not in REGULAR_KINDS and not trivial:
        raise ValueError(f"a {sp.kind} is not a regular point of a one-parameter problem")
    X0 = jnp.asarray(np.append(np.asarray(sp.state, float), float(sp.value)))
    return ("hopf" if sp.kind == "hopf" else "fold"), trivial, X0


def defining_system(problem: AbstractProblem, sp: SpecialPoint, params):
    """The bordered system of `sp`: `(G, X0)` with `G(X, params)` and `X0` the located point
    (`(x, v)`, or `(v,)` for a point of the trivial state). Borders come from `params`."""
    kind, trivial, X0 = _kind(problem, sp)
    return _system(problem, kind, trivial, X0, params)


@eqx.filter_jit
def _implicit(problem, kind, trivial, X0, build, theta):
    G, Y0 = _system(problem, kind, trivial, X0, build(theta))
    GX = jax.jacfwd(G)(Y0, build(theta))
    Gt = jax.jacfwd(lambda th: G(Y0, build(th)))(theta)
    lu = jax.scipy.linalg.lu_factor(GX)
    dY = jax.tree.map(lambda col: -jax.scipy.linalg.lu_solve(lu, col), Gt)
    sv = jnp.linalg.svd(GX, compute_uv=False)
    fn = getattr(problem, "amplitude_map", None)
    Da = None if fn is None else jax.jacfwd(fn)(X0[:-1])
    return dY, sv[0] / sv[-1], Da


class FieldMap(eqx.Module):
    r"""$\theta \mapsto$ `params.replace(**theta)`: named fields of a parameter Module."""

    params: eqx.Module

    def __call__(self, theta):
        return self.params.replace(**theta)


def point_sensitivity(problem, sp: SpecialPoint, build, theta) -> PointGradients:
    r"""Gradients of `sp` with respect to a PyTree `theta`, params $=$ `build(theta)`.

    One Jacobian $\partial G/\partial X$ and one LU solve for all leaves of `theta` together
    ($\partial G/\partial\theta$ by forward-mode AD through `build`). `build` is best an
    `eqx.Module` (e.g. `FieldMap`) so that the compiled solve is reused across calls.
    """
    if sp.kind not in REGULAR_KINDS and not _is_trivial(sp):
        reason = f"{sp.kind} of a symmetric branch: not a regular point"
        return PointGradients(None, None, None, reason=reason)
    kind, trivial, X0 = _kind(problem, sp)
    dY, cond, Da = _implicit(problem, kind, trivial, X0, build, theta)
    dY = jax.tree.map(np.asarray, dY)
    n = X0.shape[0] - 1
    if trivial:  # the trivial state: x stays 0
        dv = jax.tree.map(lambda d: float(d[0]), dY)
        dx = jax.tree.map(lambda d: np.zeros(n), dY)
    else:
        dv = jax.tree.map(lambda d: float(d[-1]), dY)
        dx = jax.tree.map(lambda d: d[:-1], dY)
    amp = None
    if Da is not None:
        Da = np.asarray(Da)
        # the trivial state's amplitudes are 0 for every parameter (and not differentiable)
        amp = jax.tree.map(lambda d: np.zeros(Da.shape[0]) if trivial else Da @ d, dx)
    return PointGradients(value=dv, state=dx, amplitude=amp, condition=float(cond))


def point_gradients(problem, sp: SpecialPoint, params, names) -> PointGradients:
    """Gradients of `sp` with respect to the named fields of `params` (e.g. `("q", "zeta1")`):
    `value`, `state`, `amplitude` are dicts keyed by name. See `point_sensitivity`."""
    theta = {name: jnp.asarray(getattr(params, name), dtype=float) for name in names}
    return point_sensitivity(problem, sp, FieldMap(params), theta)


def refine_anchor(
    problem, kind: str, trivial: bool, X0, params, *, rtol=1e-13, atol=1e-13, max_steps=20
):
    """`refine_point` from arrays: the point of kind `kind` (`"fold"`/`"hopf"`; `trivial` for
    a tongue edge, `X0` then the full `(x, v)` with `x = 0`) near `X0` `(n+1,)`, as
    `(X, ok)`. `X0` may be a traced array (borders are taken at it, without gradient), so a
    caller can move the anchor between solves; `ok` says whether Newton converged to a finite
    point. Where it did not, `X` is `X0` and its derivative is finite (garbage, flagged by
    `ok`), so that a solver trying a bad step gets a finite answer to reject instead of NaN."""
    out = _refine(
        problem, kind, bool(trivial), (float(rtol), float(atol), int(max_steps)), X0, params
    )
    return out[:-1], out[-1] > 0.5


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2, 3))
def _refine(problem, kind, trivial, opts, X0, params):
    rtol, atol, max_steps = opts
    G, Y0 = _system(problem, kind, trivial, X0, params)
    solver = optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU())
    sol = optx.root_find(
        G,
        solver,
        jax.lax.stop_gradient(Y0),
        jax.lax.stop_gradient(params),
        max_steps=max_steps,
        throw=False,
        adjoint=optx.RecursiveCheckpointAdjoint(),
    )
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    Y = jnp.where(ok, sol.value, Y0)
    return jnp.concatenate([Y, ok.astype(Y.dtype)[None]])


@_refine.defjvp
def _refine_jvp(problem, kind, trivial, opts, primals, tangents):
    # the implicit function theorem on the bordered system: dY = -G_Y^{-1} G_p dp
    X0, params = primals
    _, dparams = tangents
    out = _refine(problem, kind, trivial, opts, X0, params)
    Y = out[:-1]
    G, _ = _system(problem, kind, trivial, X0, params)
    GY = jax.jacfwd(G)(Y, params)
    _, Gp = jax.jvp(lambda p: G(Y, p), (params,), (dparams,))
    dY = -jnp.linalg.solve(GY, Gp)
    return out, jnp.concatenate([dY, jnp.zeros((1,), dY.dtype)])


def refine_point(problem, sp: SpecialPoint, params, *, rtol=1e-13, atol=1e-13, max_steps=20):
    r"""The located point $X^*(p)$ (`(x, v)`; `(v,)` for the trivial state) as a function of
    `params` (a PyTree, e.g. traced): Newton on the bordered system from `sp`, borders fixed
    at `sp` (optimistix). Differentiable by the implicit function theorem, a custom JVP
    $dX = -G_X^{-1} G_p\,dp$ (forward and reverse mode):
    `jax.jacfwd(lambda p: refine_point(problem, sp, p))(params)` works for every leaf."""
    kind, trivial, X0 = _kind(problem, sp)
    X, _ = refine_anchor(
        problem, kind, trivial, X0, params, rtol=rtol, atol=atol, max_steps=max_steps
    )
    return X

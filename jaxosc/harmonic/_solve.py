"""Newton's method on the harmonic-balance residual at fixed parameters (and on a hyperplane).

The iteration is optimistix's Newton (`optx.Newton` with `cauchy_termination`: stop once the
last step is below `atol + rtol|x|` and the residual before it below `atol`, max norm) written
out as one `lax.while_loop` on the analytic AFT Jacobian (`HarmonicBalance.blocks`): the same
iterates up to round-off, and a compiled program a fraction of the size of a generic root
finder differentiating through the residual.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._stored import stored
from ._problem import HarmonicBalance


class HarmonicSolution(eqx.Module):
    r"""A solution of the harmonic-balance equations.

    **Fields:** `z` `(..., 2(2H+1))` Fourier coefficients of $(u_1, u_2)$; `residual`
    ($\|R\|_\infty$); `converged`; `iterations`.
    """

    z: jax.Array
    residual: jax.Array
    converged: jax.Array
    iterations: jax.Array


def newton(fun_and_jacobian, x0, *, rtol, atol, max_steps):
    r"""Newton's method $x \leftarrow x - J(x)^{-1}f(x)$ until $\max|\Delta x|/(atol + rtol|x|)
    < 1$ with $\max|f| < atol$ before the step (optimistix's Cauchy termination).

    **Arguments:** `fun_and_jacobian(x) -> (f, J)`, `x0`, tolerances, `max_steps`.
    **Returns:** `(x, ok, steps)`; `ok` is False after `max_steps` or on a non-finite iterate.
    """

    def cond(state):
        _, step, done, bad = state
        return ~done & ~bad & (step < max_steps)

    def body(state):
        x, step, _, _ = state
        f, J = fun_and_jacobian(x)
        dx = jnp.linalg.solve(J, f)
        x_new = x - dx
        size = jnp.max(jnp.abs(dx) / (atol + rtol * jnp.abs(x_new)))
        done = (size < 1.0) & (jnp.max(jnp.abs(f)) < atol)
        bad = ~jnp.all(jnp.isfinite(x_new))
        return x_new, step + 1, done, bad

    x0 = jnp.asarray(x0)
    init = (x0, jnp.asarray(0), jnp.asarray(False), jnp.asarray(False))
    x, steps, done, bad = jax.lax.while_loop(cond, body, init)
    return x, done & ~bad, steps


def linearise(problem: HarmonicBalance, X, params, where):
    r"""$(R, [\partial R/\partial z,\ \partial R/\partial\lambda])$ at $X = (z, \lambda)$: the
    analytic AFT Jacobian and one forward pass in λ, the leaf `where` selects."""
    z, lam = X[:-1], X[-1]
    R, Jz, _ = problem.blocks(z, eqx.tree_at(where, params, lam))
    dR = jax.jvp(
        lambda v: problem.residual(z, eqx.tree_at(where, params, v)), (lam,), (1.0 + 0 * lam,)
    )[1]
    return R, jnp.concatenate([Jz, dR[:, None]], axis=1)


def newton_on_plane(problem: HarmonicBalance, Xp, normal, params, where, *, rtol, atol, max_steps):
    r"""Newton on $\{R(z; \lambda) = 0,\ n\cdot(X - X_p) = 0\}$: `(X, ok, steps)`."""

    def fj(X):
        R, DR = linearise(problem, X, params, where)
        G = jnp.concatenate([R, jnp.dot(normal, X - Xp)[None]])
        return G, jnp.concatenate([DR, normal[None, :]], axis=0)

    return newton(fj, Xp, rtol=rtol, atol=atol, max_steps=max_steps)


@stored(static_argnames=("problem", "max_steps"))
def _newton(problem: HarmonicBalance, z0, params, rtol, atol, max_steps):
    z, ok, steps = newton(
        lambda z: problem.blocks(z, params)[:2], z0, rtol=rtol, atol=atol, max_steps=max_steps
    )
    res = jnp.max(jnp.abs(problem.residual(z, params)))
    return z, res, ok & jnp.isfinite(res), steps


def solve_harmonic_balance(
    problem: HarmonicBalance,
    z0,
    params,
    *,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    max_steps: int = 40,
) -> HarmonicSolution:
    r"""Solve $R(z; \text{params}) = 0$ by Newton (optimistix, Jacobian by `jacfwd` through AFT).

    **Arguments:** `problem` (a `HarmonicBalance`), `z0` `(2(2H+1),)` starting coefficients
    (e.g. `from_cxa` of an averaged state, or `coefficients_from_samples` of a simulated
    orbit), `params`, tolerances. Batched starting points or parameters: use `jax.vmap` of
    `_newton` via `solve_batch`.

    **Returns:** a `HarmonicSolution`.
    """
    z, res, ok, it = _newton(problem, jnp.asarray(z0, dtype=float), params, rtol, atol, max_steps)
    return HarmonicSolution(z=z, residual=res, converged=ok, iterations=it)


@stored(static_argnames=("problem", "where"))
def correct_on_plane(problem: HarmonicBalance, Xp, normal, params, where):
    r"""Newton on $\{R(z; \lambda) = 0,\ n\cdot(X - X_p) = 0\}$, $X = (z, \lambda)$, λ the leaf
    `where` selects. **Returns:** `(X, ok)`."""

    X, ok, _ = newton_on_plane(
        problem, Xp, normal, params, where, rtol=1e-11, atol=1e-12, max_steps=30
    )
    return X, ok


def with_parameter(params, where, value):
    """`params` with the leaf chosen by `where` set to `value` (float64 when enabled)."""
    return eqx.tree_at(where, params, jnp.asarray(value, dtype=jnp.result_type(float)))


def as_numpy(sol: HarmonicSolution) -> HarmonicSolution:
    return HarmonicSolution(
        *(np.asarray(x) for x in (sol.z, sol.residual, sol.converged, sol.iterations))
    )

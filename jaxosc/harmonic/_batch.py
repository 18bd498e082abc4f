r"""Harmonic balance over a batch of parameter sets (e.g. many $q$ or $\sigma$ at once), by `vmap`.

A batch is a `Params` whose leaves carry a leading axis `(B,)` (others scalar), such as
`params.replace(q=jnp.linspace(0.1, 0.3, 16))`; coefficients are `(B, n)` or one `(n,)` shared
by all. Everything is one compiled call (Hill's eigenvalues need the CPU backend); the Newton solves
and the eigenproblems run one member at a time (`jaxosc._lapack`), the residuals vectorised.
"""

import jax
import jax.numpy as jnp

from .._lapack import map_lapack
from .._stored import stored
from ._hill import hill_stability
from ._problem import HarmonicBalance
from ._solve import HarmonicSolution, _newton


def _axes(params):
    return jax.tree_util.tree_map(lambda x: 0 if jnp.ndim(x) > 0 else None, params)


def _batched(fn, problem, Z, params, *, lapack: bool = True):
    """`fn(problem, z, p)` over the batch; with `lapack` (`fn` factors or diagonalises the
    HB matrices) one member at a time (`_lapack.map_lapack`), else by `vmap`."""
    Z = jnp.asarray(Z, dtype=float)
    z_axis = 0 if Z.ndim == 2 else None
    if not lapack:
        return jax.vmap(lambda z, p: fn(problem, z, p), in_axes=(z_axis, _axes(params)))(Z, params)
    sizes = [x.shape[0] for x in jax.tree_util.tree_leaves(params) if jnp.ndim(x) > 0]
    size = Z.shape[0] if z_axis == 0 else sizes[0]
    wide = lambda x: jnp.broadcast_to(x, (size,) + jnp.shape(x)) if jnp.ndim(x) == 0 else x
    Z = Z if z_axis == 0 else jnp.broadcast_to(Z, (size,) + Z.shape)
    return map_lapack(lambda z, p: fn(problem, z, p), Z, jax.tree_util.tree_map(wide, params))


@stored(static_argnames=("problem",))
def residual_batch(problem: HarmonicBalance, Z, params):
    r"""Residuals `(B, n)` and Jacobians `(B, n, n)` for a parameter batch."""
    return _batched(
        lambda pr, z, p: (pr.residual(z, p), pr.jacobian(z, p)), problem, Z, params, lapack=False
    )


@stored(static_argnames=("problem",))
def hill_stability_batch(problem: HarmonicBalance, Z, params):
    r"""Hill stability for a parameter batch: `(stable (B,), max_real (B,), exponents (B, 4))`."""
    return _batched(hill_stability, problem, Z, params)


def solve_batch(problem: HarmonicBalance, Z0, params, *, rtol=1e-11, atol=1e-12, max_steps=40):
    """Newton solves for a parameter batch from `Z0` `(B, n)` or `(n,)`; a `HarmonicSolution`
    with a leading batch axis (a diverging member does not affect the others)."""
    out = _batched(lambda pr, z, p: _newton(pr, z, p, rtol, atol, max_steps), problem, Z0, params)
    return HarmonicSolution(*out)

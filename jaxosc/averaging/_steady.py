r"""Steady states of the CxA slow flow: Newton solutions, multistart, and their stability.

Stability of an equilibrium of the slow flow $z' = F(z)$ (docs/paper-notes.md: the Jacobian of
Eqs. ca55, not of the algebraic Eqs. ca7) is decided by the Routh–Hurwitz criterion on the
characteristic polynomial of the 4×4 Jacobian. That works on every JAX platform and under
`vmap`; `jnp.linalg.eigvals` is CPU-only, so eigenvalues are only computed where they are
reported (`eigenvalues`, NumPy on the host).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float

from .._errors import InputError, as_float_array
from ..continuation._problem import jit_with_options
from ..continuation._stability import (
    characteristic_polynomial as characteristic_polynomial,
    eigenvalues as eigenvalues,
    hopf_test as hopf_test,
    hurwitz_minors as hurwitz_minors,
    hurwitz_stable as hurwitz_stable,
)
from ..model._params import Params
from ._cxa import amplitudes, cxa_residual, slow_flow


class SteadyState(eqx.Module):
    """A Newton solution of the steady CxA equations (Eqs. ca7 in Cartesian form).

    **Fields** (leading batch axes, if any): `z` `(..., 4)`; `amplitude` $(a_1, a_2)$;
    `residual` (max-norm of the residual); `converged` (bool); `stable` (Routh–Hurwitz on the
    slow-flow Jacobian); `jacobian` `(..., 4, 4)` of the slow flow (per unit τ).
    """

    z: Float[Array, "*batch 4"]
    amplitude: Float[Array, "*batch 2"]
    residual: Float[Array, " *batch"]
    converged: Bool[Array, " *batch"]
    stable: Bool[Array, " *batch"]
    jacobian: Float[Array, "*batch 4 4"]


def _newton(fn, y0, args, rtol, atol, max_steps):
    solver = optx.Newton(rtol=rtol, atol=atol, linear_solver=lx.LU())
    return optx.root_find(fn, solver, y0, args, max_steps=max_steps, throw=False)


def _solve_one(params, z0, friction, rtol, atol, max_steps):
    sol = _newton(lambda z, p: cxa_residual(z, p, friction), z0, params, rtol, atol, max_steps)
    z = sol.value
    res = jnp.max(jnp.abs(cxa_residual(z, params, friction)))
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(z)) & (res < 1e-9)
    J = jax.jacfwd(slow_flow)(z, params, friction)
    return SteadyState(
        z=z,
        amplitude=amplitudes(z),
        residual=res,
        converged=ok,
        stable=hurwitz_stable(J),
        jacobian=J,
    )


NEWTON_BATCH = 128


# The batched Newton solve (compiled per set of XLA options by `jit_with_options`).
_solve_batch = jax.vmap(_solve_one, in_axes=(None, 0, None, None, None, None))


def steady_state(
    params: Params,
    z0,
    *,
    friction: str = "sign",
    rtol: float = 1e-12,
    atol: float = 1e-13,
    max_steps: int = 60,
    compiler_options: tuple = (),
) -> SteadyState:
    r"""Solve the steady CxA equations by Newton's method (optimistix) from a guess.

    **Arguments:**

    - `params`: a `Params` (scalar leaves; ω is `params.omega`).
    - `z0`: guess(es) $(\operatorname{Re}A_1, \operatorname{Im}A_1, \operatorname{Re}A_2,
      \operatorname{Im}A_2)$, shape `(4,)` or `(N, 4)` (solved in one vmapped batch).
    - `friction`: `"sign"` or `"law"` (see `cxa_residual`).
    - `rtol`, `atol`, `max_steps`: Newton tolerances on $z$.
    - `compiler_options`: XLA options `(name, value)` of the compiled solve on CPU, e.g.
      `SMALL_STATE_OPTIONS` (compiled in a fraction of the time, the roots agree to
      round-off); default XLA's.

    **Returns:** a `SteadyState` of NumPy arrays (batch axis `N` when `z0` is 2-D).
    """
    z0 = as_float_array(z0, "guess")
    if z0.shape[-1:] != (4,) or z0.ndim > 2:
        raise InputError(f"guess must have shape (4,) or (N, 4), got {z0.shape}")
    single = z0.ndim == 1
    z0 = np.atleast_2d(z0)
    # pad to a multiple of NEWTON_BATCH: one compiled solver serves any number of guesses
    size = NEWTON_BATCH * max(1, -(-len(z0) // NEWTON_BATCH))
    padded = np.concatenate([z0, np.repeat(z0[-1:], size - len(z0), axis=0)])
    solve = jit_with_options(_solve_batch, tuple(compiler_options), static_argnums=(2, 3, 4, 5))
    out = solve(params, padded, friction, float(rtol), float(atol), int(max_steps))
    out = jax.tree_util.tree_map(lambda x: np.asarray(x)[: len(z0)], out)
    return jax.tree_util.tree_map(lambda x: x[0], out) if single else out


def distinct_solutions(z, *, tol: float = 1e-7, symmetric: bool = True) -> np.ndarray:
    """Indices of distinct rows of `z` `(N, 4)`; with `symmetric`, $z$ and $-z$ count as one.

    $A \\to -A$ is the time shift by one excitation period $\\pi/\\omega$ of the response
    (the parametric forcing has period $\\pi/\\omega$), the same physical motion.
    """
    z = np.asarray(z)
    keep: list[int] = []
    for i, row in enumerate(z):
        scale = tol * (1.0 + np.max(np.abs(row)))
        dup = any(
            np.max(np.abs(row - z[j])) < scale or (symmetric and np.max(np.abs(row + z[j])) < scale)
            for j in keep
        )
        if not dup:
            keep.append(i)
    return np.asarray(keep, dtype=int)


def multistart_guesses(n: int = 128, radius: float = 0.8, seed: int = 0) -> np.ndarray:
    """`n` deterministic guesses, $|A_j| \\le$ `radius`, spread log-uniformly in $|A_j|$ and
    uniformly in phase (small and large amplitudes both represented)."""
    rng = np.random.default_rng(seed)
    mag = radius * np.exp(rng.uniform(np.log(1e-2), 0.0, size=(n, 2)))
    ang = rng.uniform(0.0, 2 * np.pi, size=(n, 2))
    return np.stack(
        [
            mag[:, 0] * np.cos(ang[:, 0]),
            mag[:, 0] * np.sin(ang[:, 0]),
            mag[:, 1] * np.cos(ang[:, 1]),
            mag[:, 1] * np.sin(ang[:, 1]),
        ],
        -1,
    )


def steady_states(
    params: Params,
    guesses=None,
    *,
    friction: str = "sign",
    n: int = 128,
    radius: float = 0.8,
    seed: int = 0,
    include_trivial: bool = False,
    min_amplitude: float = 1e-6,
    compiler_options: tuple = (),
) -> SteadyState:
    r"""All steady states found at one ω by a batched (vmapped) multistart Newton search.

    **Arguments:**

    - `params`: a `Params` with scalar leaves.
    - `guesses`: `(N, 4)` starting points; default `multistart_guesses(n, radius, seed)`.
    - `friction`: `"sign"` or `"law"`.
    - `include_trivial`: keep $z = 0$ (a root only without friction).
    - `min_amplitude`: with the sign law, roots with $a_j$ below this are rejected (the friction
      term is singular at $A_j = 0$, where Newton can stall).
    - `compiler_options`: of the compiled solve (`steady_state`).

    **Returns:** a `SteadyState` with one row per distinct solution (modulo $A \to -A$),
    sorted by decreasing $a_1$.
    """
    guesses = multistart_guesses(n, radius, seed) if guesses is None else np.asarray(guesses)
    sol = steady_state(params, guesses, friction=friction, compiler_options=compiler_options)
    ok = sol.converged.copy()
    small = np.max(sol.amplitude, axis=-1) < min_amplitude
    if not include_trivial:
        ok &= ~small
    if friction == "sign":
        sigma = np.array([float(params.sigma1), float(params.sigma2)])
        touching = np.any((sol.amplitude < min_amplitude) & (sigma > 0), axis=-1)
        ok &= ~touching | small
    idx = np.flatnonzero(ok)
    idx = idx[distinct_solutions(sol.z[idx])]
    idx = idx[np.argsort(-sol.amplitude[idx, 0], kind="stable")]
    return jax.tree_util.tree_map(lambda x: x[idx], sol)

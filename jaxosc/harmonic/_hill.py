r"""Stability of harmonic-balance solutions by Hill's method.

A perturbation $e^{\lambda\tau}\,Ep$ of a solution satisfies the quadratic eigenvalue problem
$(\lambda^2 I + \lambda\Delta_1 + J_0)\,p = 0$ (`HarmonicBalance.hill_blocks`), solved through
its companion form $\lambda\,(p, \lambda p) = \begin{pmatrix}0 & I\\ -J_0 & -\Delta_1
\end{pmatrix}(p, \lambda p)$: $2n(2H+1)$ eigenvalues, $n = 2$ degrees of freedom.
Untruncated, they are the Floquet exponents $\lambda_i + im\Omega$ ($m \in \mathbb Z$) of the
orbit, each repeated along the imaginary axis with its eigenvector shifted by $m$ harmonics;
only $2n = 4$ of them are needed, and the truncation makes the far copies inaccurate.

**Which four.** Two criteria are standard: the $2n$ eigenvalues with the smallest
$|\mathrm{Im}\,\lambda|$ (Moore 2005; the usual choice, e.g. HarmLAB), and the $2n$ whose
eigenvectors are most *symmetric*, i.e. concentrated on the central harmonics (Lazarus &
Thomas 2010, C. R. Mécanique 338; the "weighted eigenvector" sorting of Guillot et al. 2020).
In the exponential basis $p = \sum_{m=-H}^{H}\hat p_me^{im\theta}$ the weight centroid
$\kappa = \sum m|\hat p_m|^2/\sum|\hat p_m|^2$ of a copy $\lambda + im\Omega$ is shifted by
$-m$. Alone, the centroid ties between a real exponent whose eigenvector sits on harmonics ±1
and a copy sitting on the constant term (both κ = 0; forced Duffing with H = 1 then picks a
spurious complex pair past the fold), and the imaginary-part rule is ambiguous near
$\pm\Omega/2$. The default, `"eigenvector"`, scores $|\kappa| + |\mathrm{Im}\,\lambda|/\Omega$
(both in harmonic units), minimal for the central copy; `"centroid"` and `"imag"` are the plain
rules (docs/harmonic.md compares them along a branch). Whatever the rule, the four are taken
best-scored first with no two copies of one exponent: a negative real multiplier has the
equally scored copies $\sigma \pm i\Omega/2$, and taking both would count it twice and lose
its partner (as it did before a period doubling, on a double-well Duffing oscillator).

**First order.** For a `System`'s first-order problem (`SystemBalance`) a perturbation
$e^{\lambda t}Ep$ gives $\lambda p = -(\partial R/\partial z)\,p$ directly: `hill_matrix` is
that `(n(2H+1))²` matrix, the centroid is taken over the whole eigenvector, and the $n$ (state
dimension, `exponent_count`) best-scored distinct exponents are selected by the same rules.

`jnp.linalg.eig` runs on the CPU only (JAX); everything here works under `vmap` there. The
exponents, multipliers and stability are compiled once per problem (`jax.jit`, the problem
and the criterion static).
"""

import jax.numpy as jnp

from .._stored import stored
from ._problem import HarmonicBalance

CRITERIA = ("eigenvector", "imag", "centroid")


def hill_matrix(problem: HarmonicBalance, z, params):
    r"""The companion matrix `(2n, 2n)`, $n = 2(2H+1)$, whose eigenvalues are Hill's exponents
    (a first-order problem, `SystemBalance`, gives its own `(n, n)` matrix)."""
    if not isinstance(problem, HarmonicBalance):
        return problem.hill_matrix(z, params)
    J0, D1 = problem.hill_blocks(z, params)
    n = J0.shape[0]
    eye = jnp.eye(n, dtype=J0.dtype)
    top = jnp.concatenate([jnp.zeros_like(J0), eye], axis=1)
    return jnp.concatenate([top, jnp.concatenate([-J0, -D1], axis=1)], axis=0)


def centroids(problem: HarmonicBalance, vectors):
    r"""Harmonic centroid κ of each eigenvector (columns of `vectors`, displacement part first)."""
    H, dof = problem.harmonics, problem.dof
    m = 2 * H + 1
    p = vectors[: dof * m].reshape(dof, m, -1)
    a, b = p[:, 1::2], p[:, 2::2]
    w0 = jnp.sum(jnp.abs(p[:, 0]) ** 2, axis=0)
    wp = jnp.sum(jnp.abs(a - 1j * b) ** 2, axis=0) / 4.0  # e^{+ijθ}
    wm = jnp.sum(jnp.abs(a + 1j * b) ** 2, axis=0) / 4.0  # e^{-ijθ}
    j = jnp.arange(1, H + 1, dtype=w0.dtype)[:, None]
    total = w0 + jnp.sum(wp + wm, axis=0)
    return jnp.sum(j * (wp - wm), axis=0) / total


@stored(static_argnames=("problem", "criterion"))
def floquet_exponents(problem: HarmonicBalance, z, params, *, criterion: str = "eigenvector"):
    r"""The $2n_{dof}$ (four) Floquet exponents of the HB solution `z` (per unit τ), by Hill
    (the state dimension $n$ of them, per unit time, for a `SystemBalance`).

    **Arguments:** `problem`, `z` `(2(2H+1),)`, `params`, `criterion` (`"eigenvector"`,
    the default: smallest $|\kappa| + |\mathrm{Im}\,\lambda|/\Omega$; `"centroid"`: smallest
    harmonic centroid $|\kappa|$; `"imag"`: smallest $|\mathrm{Im}\,\lambda|$).

    **Returns:** `(4,)` complex, sorted by decreasing real part. Works under `vmap` (CPU).
    """
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; choose one of {CRITERIA}")
    A = hill_matrix(problem, z, params)
    if criterion == "imag":
        lam = jnp.linalg.eigvals(A)
        score = jnp.abs(lam.imag)
    else:
        lam, vec = jnp.linalg.eig(A)
        score = jnp.abs(centroids(problem, vec))
        if criterion == "eigenvector":
            score = score + jnp.abs(lam.imag) / problem.response_frequency(params)
    lam = _distinct(lam, score, exponent_count(problem), problem.response_frequency(params))
    return lam[jnp.argsort(-lam.real)]


def exponent_count(problem) -> int:
    """Floquet exponents of an orbit: $2n_{dof}$ for the second-order problem, the state
    dimension for a first-order one (its `exponent_count`)."""
    return getattr(problem, "exponent_count", 2 * problem.dof)


def _distinct(lam, score, count, W, tol=1e-2):
    r"""The `count` best-scored eigenvalues, no two copies $\lambda$, $\lambda + im\Omega$
    ($m \ne 0$) of one exponent: where a multiplier is a negative real, its copies
    $\sigma \pm i\Omega/2$ score alike, and picking both would count one multiplier twice.
    Copies agree within `tol`·Ω in the real part and in the imaginary part modulo Ω (their
    truncation error)."""
    picked = []
    for _ in range(count):
        i = jnp.argmin(score)
        picked.append(lam[i])
        d = lam - lam[i]
        m = jnp.round(d.imag / W)
        copy = (jnp.abs(d.real) < tol * W) & (jnp.abs(d.imag - m * W) < tol * W) & (m != 0)
        score = jnp.where(copy | (jnp.arange(lam.shape[0]) == i), jnp.inf, score)
    return jnp.stack(picked)


@stored(static_argnames=("problem", "criterion"))
def floquet_multipliers(problem: HarmonicBalance, z, params, *, criterion: str = "eigenvector"):
    r"""Multipliers $\mu = e^{\lambda kT}$ over the response period, `(4,)`, by decreasing
    modulus."""
    lam = floquet_exponents(problem, z, params, criterion=criterion)
    mu = jnp.exp(lam * problem.response_period(params))
    return mu[jnp.argsort(-jnp.abs(mu))]


@stored(static_argnames=("problem", "criterion"))
def hill_stability(problem: HarmonicBalance, z, params, *, criterion: str = "eigenvector"):
    r"""`(stable, max_real, exponents)`: stable when every selected exponent has
    $\mathrm{Re}\,\lambda < 0$."""
    lam = floquet_exponents(problem, z, params, criterion=criterion)
    top = jnp.max(lam.real)
    return top < 0, top, lam


def multiplier_tests(mu):
    r"""Test functions of the multipliers `(..., 4)`: period doubling $\prod(1 + \mu_i)$ and
    Neimark–Sacker $\prod_{i<j}(\mu_i\mu_j - 1)$ (both real for a real system), `(..., 2)`."""
    pd = jnp.prod(1.0 + mu, axis=-1).real
    ns = jnp.ones(mu.shape[:-1], dtype=mu.dtype)
    for i in range(mu.shape[-1]):
        for j in range(i + 1, mu.shape[-1]):
            ns = ns * (mu[..., i] * mu[..., j] - 1.0)
    return jnp.stack([pd, ns.real], axis=-1)

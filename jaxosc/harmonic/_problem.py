r"""The harmonic-balance residual of Eqs. (ndeqs) by alternating frequency–time (AFT).

With $\theta = \Omega\tau$, $\Omega = \omega/k$, $d/d\tau = \Omega\,d/d\theta$, the residual of
Eqs. (2a, 2b) at the samples $\theta_n$ is

$$r_j(\theta_n) = \Omega^2\partial_\theta^2 u_j - \ddot u_j(u, \Omega\partial_\theta u,
\cos 2k\theta_n),$$

$\ddot u_j$ the accelerations of `model.accelerations` (quintic or rational springs, smoothed
friction $f(\alpha v)$, stiffness $p + q\cos 2\omega\tau$), and the Galerkin residual is its
projection $R_j = P\,r_j$ on harmonics $0..H$ of Ω. Linear and nonlinear terms alike go through
the samples: with $N > 2H + 2k$ the linear terms are projected exactly; the nonlinear ones
converge in $N$ (docs/harmonic.md measures how fast for the friction layer).
"""

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..model._oscillator import accelerations, accelerations_and_jacobian
from ..model._params import Params
from . import _basis

# Default AFT samples per response period: without friction 16(2H+1) rounded up to a power of
# two (the quintic springs are projected without aliasing from N > 6H on); with the paper's
# friction layer (α = 1e3) 4096, from the measured convergence in N (docs/harmonic.md).
SAMPLES_FRICTION = 4096


def oscillator_accelerations(params: Params, u, v, phase):
    r"""Accelerations of Eqs. (2a, 2b) at samples: `u`, `v` `(2, N)`, `phase` $= \omega\tau$
    `(N,)` (the stiffness is $p + q\cos 2\omega\tau$). **Returns:** `(2, N)`."""
    a1, a2 = accelerations(params, u[0], v[0], u[1], v[1], jnp.cos(2.0 * phase))
    return jnp.stack([a1, a2])


def oscillator_pointwise_jacobian(params: Params, u, v, phase):
    r"""Accelerations `(2, N)` and their pointwise derivatives `(2, 2, N)`
    $\partial\ddot u_i/\partial u_j$, $\partial\ddot u_i/\partial u_j'$ of Eqs. (2a, 2b)
    (`accelerations_and_jacobian`)."""
    (a1, a2), (j11, j12, j13, j31, j33, j34) = accelerations_and_jacobian(
        params, u[0], v[0], u[1], v[1], jnp.cos(2.0 * phase)
    )
    zero = jnp.zeros_like(j11)
    Gu = jnp.stack([jnp.stack([j11, j13]), jnp.stack([j31, j33])])
    Gv = jnp.stack([jnp.stack([j12, zero]), jnp.stack([zero, j34])])
    return jnp.stack([a1, a2]), Gu, Gv


# Models with a hand-written pointwise Jacobian (`HarmonicBalance.blocks`); others use
# `jax.linearize`.
POINTWISE_JACOBIANS = {oscillator_accelerations: oscillator_pointwise_jacobian}


def check_sizes(H, N, k) -> None:
    r"""`InputError` unless $H$, $N$, $k$ are positive integers with $N \ge 2H + 2k + 1$."""
    for name, value in (("harmonics", H), ("samples", N), ("period", k)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(f"{name} must be a positive integer, got {value!r}")
    if N < 2 * H + 2 * k + 1:
        raise InputError(
            f"samples must be at least 2H + 2k + 1 = {2 * H + 2 * k + 1} "
            f"(H = {H}, k = {k}), got {N}"
        )


def default_samples(harmonics: int, friction: bool, period: int = 1) -> int:
    """The default number of AFT samples $N$ per response period (docs/harmonic.md)."""
    base = 16 * _basis.size(harmonics) * int(period)
    n = 1 << (base - 1).bit_length()
    return max(n, SAMPLES_FRICTION * int(period)) if friction else max(n, 64)


@dataclasses.dataclass(frozen=True)
class HarmonicBalance:
    r"""The harmonic-balance problem of Eqs. (ndeqs): $H$ harmonics of $\Omega = \omega/k$, AFT
    with $N$ samples per response period $kT$.

    A hashable, static description (it is a static argument of compiled functions); calling it,
    `problem(z, params)`, returns the residual, so it is a `flow` for `continue_branch`.

    **Fields:**

    - `harmonics`: $H \ge 1$.
    - `samples`: $N \ge 2H + 2k + 1$.
    - `period`: $k$, the response period in excitation periods $T = 2\pi/\omega$ (1: the
      principal parametric resonance, response frequency ω while the stiffness varies at 2ω;
      2: subharmonic responses of frequency ω/2).
    - `model`: `model(params, u, v, phase) -> u''`, accelerations at the samples (`u`, `v`
      `(dof, N)`, `phase` = ωτ `(N,)`); default the paper's Eqs. (2a, 2b). Any second-order
      system $u'' = a(u, u', \omega\tau)$ whose `params` has a field `omega` can be given
      (a plain function: it must be hashable).
    - `dof`: number of degrees of freedom of `model` (2).
    """

    harmonics: int
    samples: int
    period: int = 1
    model: Callable = oscillator_accelerations
    dof: int = 2

    def __post_init__(self):
        check_sizes(self.harmonics, self.samples, self.period)

    @property
    def size(self) -> int:
        """Number of unknowns, $n_{dof}(2H+1)$."""
        return self.dof * _basis.size(self.harmonics)

    def response_frequency(self, params: Params):
        r"""$\Omega = \omega/k$."""
        return params.omega / self.period

    def response_period(self, params: Params):
        r"""$kT = 2\pi k/\omega$, the period over which Floquet multipliers are taken."""
        return 2.0 * jnp.pi * self.period / params.omega

    def coefficients(self, z):
        """The coefficients as `(dof, 2H+1)`."""
        return jnp.reshape(z, (self.dof, -1))

    def synthesise(self, c):
        r"""Samples $u(\theta_n) = Ec$ `(..., N)` of coefficients `c` `(..., 2H+1)`."""
        return c @ jnp.asarray(_basis.synthesis(self.harmonics, self.samples)).T

    def project(self, r):
        r"""Coefficients $Pr$ `(..., 2H+1)` of samples `r` `(..., N)` ($PE = I$)."""
        return r @ jnp.asarray(_basis.projection(self.harmonics, self.samples)).T

    def _sampled(self, z, params, zv):
        c = self.coefficients(z)
        W = self.response_frequency(params)
        D = jnp.asarray(_basis.derivative(self.harmonics))
        dc = c @ D.T
        u = self.synthesise(c)
        v = W * self.synthesise(dc) + self.synthesise(self.coefficients(zv))
        phase = jnp.asarray(self.period * _basis.phases(self.harmonics, self.samples))
        return c, dc, u, v, phase, W, D

    def time_residual(self, z, params: Params, zv=None):
        r"""$r(\theta_n)$ `(dof, N)`; `zv` adds $E\,c_v$ to the velocities (Hill's method)."""
        zv = jnp.zeros_like(z) if zv is None else zv
        c, dc, u, v, phase, W, D = self._sampled(z, params, zv)
        return W * W * self.synthesise(dc @ D.T) - self.model(params, u, v, phase)

    def residual(self, z, params: Params, zv=None):
        r"""The Galerkin residual $R = P\,r$, `(2(2H+1),)`.

        The inertia term is taken in coefficient space ($P E = I$ for $N > 2H$, so
        $P\,\Omega^2\partial_\theta^2 u = \Omega^2 D^2 c$ exactly); the model's accelerations go
        through the samples. It is differentiable by JAX in every argument; its Jacobians in
        `z` and `zv` are cheaper from `blocks`.
        """
        z = jnp.asarray(z)
        zv = jnp.zeros_like(z) if zv is None else jnp.asarray(zv, dtype=z.dtype)
        c, dc, u, v, phase, W, D = self._sampled(z, params, zv)
        inertia = W * W * (dc @ D.T)
        return jnp.reshape(inertia - self.project(self.model(params, u, v, phase)), (-1,))

    def blocks(self, z, params: Params, zv=None):
        r"""$(R, \partial R/\partial z, \partial R/\partial c_v)$ by the analytic AFT Jacobian.

        The model is pointwise in the samples (an acceleration at $\theta_n$ depends on the
        state at $\theta_n$ only), so its Jacobian is a diagonal $g_{ij}(\theta_n)$ per pair of
        degrees of freedom — the hand-written entries of `accelerations_and_jacobian` for the
        paper's equations, else one `jax.linearize` with $2n_{dof}$ unit tangents — and each
        block is $P\,\mathrm{diag}(g)\,E$, instead of a Jacobian through the whole AFT.
        """
        z = jnp.asarray(z)
        zv = jnp.zeros_like(z) if zv is None else jnp.asarray(zv, dtype=z.dtype)
        c, dc, u, v, phase, W, D = self._sampled(z, params, zv)
        pointwise = POINTWISE_JACOBIANS.get(self.model)
        if pointwise is not None:
            acc, Gu, Gv = pointwise(params, u, v, phase)  # (i, j, N): d a_i / d u_j
        else:
            acc, lin = jax.linearize(lambda uu, vv: self.model(params, uu, vv, phase), u, v)
            unit = jnp.eye(self.dof, dtype=u.dtype)[:, :, None] * jnp.ones_like(u[0])
            zero = jnp.zeros_like(u)
            Gu = jnp.swapaxes(jax.vmap(lambda e: lin(e, zero))(unit), 0, 1)
            Gv = jnp.swapaxes(jax.vmap(lambda e: lin(zero, e))(unit), 0, 1)
        dof, m = self.dof, _basis.size(self.harmonics)
        Mu = _basis.weighted_products(Gu, self.harmonics, self.samples)
        Mv = _basis.weighted_products(Gv, self.harmonics, self.samples)
        # (i, j, k, l) -> (i k, j l)
        Jv = -jnp.reshape(jnp.transpose(Mv, (0, 2, 1, 3)), (dof * m, dof * m))
        Ju = -jnp.reshape(jnp.transpose(Mu + W * (Mv @ D), (0, 2, 1, 3)), (dof * m, dof * m))
        Ju = Ju + jnp.kron(jnp.eye(dof, dtype=D.dtype), W * W * (D @ D))
        R = jnp.reshape(W * W * (dc @ D.T) - self.project(acc), (-1,))
        return R, Ju, Jv

    def __call__(self, z, params: Params):
        return self.residual(z, params)

    def jacobian(self, z, params: Params):
        r"""$\partial R/\partial z$ `(n, n)` (the analytic AFT Jacobian, `blocks`)."""
        return self.blocks(z, params)[1]

    def hill_blocks(self, z, params: Params):
        r"""$(J_0, \Delta_1)$ of Hill's quadratic eigenvalue problem
        $(\lambda^2 I + \lambda\Delta_1 + J_0)\,p = 0$.

        A perturbation $e^{\lambda\tau}Ep$ turns $d/d\tau$ into $\lambda + \Omega D$, so
        $J_0 = \partial R/\partial z$ and $\Delta_1 = 2\Omega D + \partial R/\partial c_v$, the
        latter the projected velocity Jacobian (damping and the friction slope
        $\sigma\alpha f'(\alpha v)$), both from the same analytic AFT Jacobian (`blocks`).
        """
        _, J0, Jv = self.blocks(z, params)
        D = jnp.asarray(_basis.derivative(self.harmonics))
        W = self.response_frequency(params)
        Dblk = jnp.kron(jnp.eye(self.dof, dtype=D.dtype), D)
        return J0, 2.0 * W * Dblk + Jv


def make_problem(
    harmonics: int, samples: int | None = None, *, friction: bool = True, period: int = 1
) -> HarmonicBalance:
    """A `HarmonicBalance` with `samples` defaulting to `default_samples`."""
    if samples is None:
        samples = default_samples(harmonics, friction, period)
    return HarmonicBalance(harmonics=int(harmonics), samples=int(samples), period=int(period))

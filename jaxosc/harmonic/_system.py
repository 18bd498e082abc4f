r"""Harmonic balance of any `System`, from its first-order vector field.

A periodic response of period $kT$ ($T$ = `system.period(params)`, response frequency
$\Omega = 2\pi/kT$, phase $\theta = \Omega t$) of $y' = f(t, y; p)$ is truncated to $H$
harmonics of Ω in every state component,
$y_i(\theta) = c_{i,0} + \sum_{j=1}^{H} c_{i,2j-1}\cos j\theta + c_{i,2j}\sin j\theta$, the
unknowns $z = (c_1, \dots, c_n)$ of length $n(2H+1)$. With $d/dt = \Omega\,d/d\theta$ the
Galerkin residual is

$$R_i = \Omega\,D c_i - P\,f_i(\theta_n/\Omega, Ec;\ p),$$

the field sampled at the $N$ phases $\theta_n$ (AFT; `_basis`), and its Jacobian is exact:
the field is pointwise in the samples, so $\partial R/\partial z = I \otimes \Omega D -
[P\,\mathrm{diag}(g_{ij})\,E]_{ij}$ with $g_{ij}(\theta_n) = \partial f_i/\partial y_j$ from
`jax.jacfwd` of the field at each sample. No phase condition: the forcing fixes the phase.

**Hill's method, first order.** A perturbation $e^{\lambda t}Ep$ of a solution turns $d/dt$
into $\lambda + \Omega D$, so $\lambda p = -(\partial R/\partial z)\,p$: the $n(2H+1)$
eigenvalues of $-\partial R/\partial z$ are the Floquet exponents $\lambda_i + im\Omega$ and
their copies, of which the $n$ central ones are selected by the same criteria as for the
second-order problem (`_hill.floquet_exponents`; `exponent_count` = n), and the multipliers
are $e^{\lambda kT}$.
"""

import dataclasses
import functools
import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..model._system import System
from . import _basis
from ._problem import check_sizes


def default_system_samples(harmonics: int, period: int = 1) -> int:
    """AFT samples $N$ for a smooth System: $16(2H+1)k$ rounded up to a power of two, at
    least 64 (the oscillator's default without friction)."""
    base = 16 * _basis.size(harmonics) * int(period)
    return max(1 << (base - 1).bit_length(), 64)


@dataclasses.dataclass(frozen=True)
class SystemBalance:
    r"""The harmonic-balance problem of a `System`'s first-order field: $H$ harmonics of
    $\Omega = 2\pi/kT$ in each of its `dim` components, AFT with $N$ samples per response
    period $kT$.

    Hashable and static, like `HarmonicBalance`; `problem(z, params)` is the residual, so it is a
    `flow` for the continuation core, and `blocks`, `hill_matrix` and `exponent_count` are what
    Newton, continuation and Hill's method use.

    **Fields:** `system`; `harmonics` $H \ge 1$; `samples` $N \ge 2H + 2k + 1$; `period` $k$.
    """

    system: System
    harmonics: int
    samples: int
    period: int = 1

    def __post_init__(self):
        check_sizes(self.harmonics, self.samples, self.period)
        if not isinstance(self.system, System):
            raise InputError(f"system must be a jaxosc System, got {type(self.system).__name__}")

    @property
    def dof(self) -> int:
        """Blocks of $2H+1$ coefficients: the state dimension $n$."""
        return self.system.dim

    @property
    def exponent_count(self) -> int:
        """Floquet exponents of an orbit: $n$."""
        return self.system.dim

    @property
    def size(self) -> int:
        """Number of unknowns, $n(2H+1)$."""
        return self.dof * _basis.size(self.harmonics)

    def response_period(self, params):
        """$kT$, the period over which the multipliers are taken."""
        return self.period * self.system.period(params)

    def response_frequency(self, params):
        r"""$\Omega = 2\pi/kT$."""
        return 2.0 * jnp.pi / self.response_period(params)

    def coefficients(self, z):
        """The coefficients as `(n, 2H+1)`."""
        return jnp.reshape(z, (self.dof, -1))

    def _sampled(self, z, params):
        c = self.coefficients(jnp.asarray(z))
        E = jnp.asarray(_basis.synthesis(self.harmonics, self.samples))
        W = self.response_frequency(params)
        t = jnp.asarray(_basis.phases(self.harmonics, self.samples)) / W
        return c, (c @ E.T).T, t, W  # y samples (N, n)

    def _project(self, r):
        return r @ jnp.asarray(_basis.projection(self.harmonics, self.samples)).T

    def _rate(self, c, W):
        return W * (c @ jnp.asarray(_basis.derivative(self.harmonics)).T)

    def time_residual(self, z, params):
        r"""$\Omega\,\partial_\theta y - f$ at the samples, `(n, N)`."""
        c, y, t, W = self._sampled(z, params)
        E = jnp.asarray(_basis.synthesis(self.harmonics, self.samples))
        return self._rate(c, W) @ E.T - self.system.field(t, y, params).T

    def residual(self, z, params):
        r"""The Galerkin residual $R = \Omega D c - P f$, `(n(2H+1),)`."""
        c, y, t, W = self._sampled(z, params)
        f = self.system.field(t, y, params).T  # (n, N)
        return jnp.reshape(self._rate(c, W) - self._project(f), (-1,))

    def blocks(self, z, params):
        r"""$(R, \partial R/\partial z, \text{None})$: the exact AFT Jacobian from the pointwise
        field Jacobian (`jax.jacfwd` at every sample)."""
        c, y, t, W = self._sampled(z, params)

        def field(yy, tt):
            out = self.system.field(tt, yy, params)
            return out, out

        G, f = jax.vmap(jax.jacfwd(field, has_aux=True))(y, t)  # (N, n, n), (N, n)
        G, f = jnp.transpose(G, (1, 2, 0)), f.T  # (i, j, N): d f_i / d y_j
        n, m = self.dof, _basis.size(self.harmonics)
        M = _basis.weighted_products(G, self.harmonics, self.samples)  # (i, j, m, m)
        D = jnp.asarray(_basis.derivative(self.harmonics))
        J = jnp.kron(jnp.eye(n, dtype=D.dtype), W * D) - jnp.reshape(
            jnp.transpose(M, (0, 2, 1, 3)), (n * m, n * m)
        )
        R = jnp.reshape(self._rate(c, W) - self._project(f), (-1,))
        return R, J, None

    def __call__(self, z, params):
        return self.residual(z, params)

    def jacobian(self, z, params):
        r"""$\partial R/\partial z$ `(n(2H+1), n(2H+1))` (exact, `blocks`)."""
        return self.blocks(z, params)[1]

    def hill_matrix(self, z, params):
        r"""$-\partial R/\partial z$, whose eigenvalues are Hill's exponents (per unit time)."""
        return -self.jacobian(z, params)

    def images(self, X):
        r"""The same response `X = (z, λ)` shifted by $mT$, $m = 1..k-1$ (a response of period
        $kT$ of a $T$-periodic System is one again $T$ later): harmonic $j$ turned by
        $2\pi jm/k$."""
        X = np.asarray(X, dtype=float)
        c = X[:-1].reshape(self.dof, -1)
        j = np.arange(1, self.harmonics + 1)
        out = []
        for m in range(1, self.period):
            phi = 2.0 * np.pi * j * m / self.period
            a, b = c[:, 1::2], c[:, 2::2]
            d = c.copy()
            d[:, 1::2] = a * np.cos(phi) + b * np.sin(phi)
            d[:, 2::2] = b * np.cos(phi) - a * np.sin(phi)
            out.append(np.append(d.reshape(-1), X[-1]))
        return out

    def state_at(self, z, params, t):
        """The state `(..., n)` of the response `z` at times `t`."""
        c = np.asarray(z, dtype=float).reshape(self.dof, -1)
        W = float(self.response_frequency(params))
        th = W * np.asarray(t, dtype=float)[..., None]
        j = np.arange(1, self.harmonics + 1)
        y = c[:, 0] + np.einsum("...j,nj->...n", np.cos(j * th), c[:, 1::2])
        return y + np.einsum("...j,nj->...n", np.sin(j * th), c[:, 2::2])


def make_system_problem(
    system: System, harmonics: int, samples: int | None = None, *, period: int = 1
) -> SystemBalance:
    """A `SystemBalance` with `samples` defaulting to `default_system_samples`."""
    if samples is None:
        samples = default_system_samples(harmonics, period)
    return SystemBalance(system, int(harmonics), int(samples), int(period))


# Steps allowed to the adaptive integration of a starting motion (`time_seed`), and the
# fewest fixed RK4 steps per forcing period of the first try.
SEED_MAX_STEPS = 1 << 17
SEED_STEPS_PER_PERIOD = 256


def _seed_field(t, y, args):
    system, params = args
    return system.field(t, y, params)


@functools.partial(jax.jit, static_argnames=("system", "substeps", "samples"))
def _rk4_motion(system, params, y0, dt, settle_steps, *, substeps, samples):
    """RK4 with step `dt`: `settle_steps` steps, then `samples` states `substeps` apart."""

    def step(i, y):
        t = i * dt
        f = lambda tt, yy: system.field(tt, yy, params)  # noqa: E731
        k1 = f(t, y)
        k2 = f(t + 0.5 * dt, y + 0.5 * dt * k1)
        k3 = f(t + 0.5 * dt, y + 0.5 * dt * k2)
        k4 = f(t + dt, y + dt * k3)
        return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    y = jax.lax.fori_loop(0, settle_steps, step, y0)

    def sample(carry, _):
        i, y = carry
        y_next = jax.lax.fori_loop(i, i + substeps, step, y)
        return (i + substeps, y_next), y

    _, ys = jax.lax.scan(sample, (settle_steps, y), None, length=samples)
    return ys


def _adaptive_motion(problem, params, y0, settle, rtol):
    system, k, N = problem.system, problem.period, problem.samples
    T = float(system.period(params))
    ts = settle * T + k * T * np.arange(N) / N
    # times, tolerances and parameters as arrays (not static), and one module-level field: one
    # compiled solve serves every seed of a run
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_seed_field),
        diffrax.Tsit5(),
        jnp.asarray(0.0),
        jnp.asarray(ts[-1]),
        None,
        jnp.asarray(y0, dtype=float),
        args=(system, params),
        saveat=diffrax.SaveAt(ts=jnp.asarray(ts)),
        stepsize_controller=diffrax.PIDController(
            rtol=jnp.asarray(rtol), atol=jnp.asarray(rtol * 1e-2)
        ),
        max_steps=SEED_MAX_STEPS,
        throw=False,
    )
    return np.asarray(sol.ys)


def time_seed(problem: SystemBalance, params, y0, *, settle: int = 100, rtol: float = 1e-8):
    r"""Starting coefficients `(n(2H+1),)` from the motion: `settle` forcing periods
    integrated from `y0`, then the next $kT$ sampled at the AFT phases and projected.

    The motion is integrated by fixed-step RK4 (at least `SEED_STEPS_PER_PERIOD` steps per
    forcing period, a whole number between samples; compiled in a fraction of a second), and
    again by diffrax's adaptive Tsit5 (`rtol`) where that diverges or is not finite (a stiff
    System). NaN where both fail (the caller skips the start).
    """
    system, k, N = problem.system, problem.period, problem.samples
    T = float(system.period(params))
    substeps = max(1, -(-SEED_STEPS_PER_PERIOD * k // N))
    dt = k * T / (N * substeps)
    settle_steps = -(-settle // k) * N * substeps  # whole response periods
    y0 = jnp.asarray(y0, dtype=float)

    def usable(ys):
        return ys.shape[0] == N and np.all(np.isfinite(ys)) and np.max(np.abs(ys)) <= system.bound

    ys = np.asarray(_rk4_motion(system, params, y0, dt, settle_steps, substeps=substeps, samples=N))
    if not usable(ys):
        ys = _adaptive_motion(problem, params, y0, settle, rtol)
        if not usable(ys):
            return np.full(problem.size, math.nan)
    return _basis.coefficients_from_samples(ys.T, problem.harmonics).reshape(-1)


def rest_solves(problem: SystemBalance, params, tol: float = 1e-12) -> bool:
    """Whether the rest state $z = 0$ solves the equations at `params` (a parametrically
    excited system, not a forced one)."""
    W = problem.response_frequency(params)
    t = jnp.asarray(_basis.phases(problem.harmonics, problem.samples)) / W
    f = np.asarray(problem.system.field(t, jnp.zeros((problem.samples, problem.dof)), params))
    return bool(np.all(np.isfinite(f)) and np.max(np.abs(f)) < tol)

r"""The real Fourier basis of harmonic balance and the alternating frequency–time (AFT) maps.

A displacement with response period $kT$ ($T = 2\pi/\omega$, response frequency
$\Omega = \omega/k$, phase $\theta = \Omega\tau$) is truncated to $H$ harmonics,

$$u(\theta) = a_0 + \sum_{j=1}^{H} a_j\cos j\theta + b_j\sin j\theta,$$

stored as the $2H+1$ coefficients $(a_0, a_1, b_1, \dots, a_H, b_H)$. The unknowns of the
2-DOF problem are the two blocks stacked, $z = (c_{u_1}, c_{u_2})$, of length $2(2H+1)$.
AFT samples $N \ge 2H+1$ equidistant phases $\theta_n = 2\pi n/N$: synthesis $u = Ec$,
derivative $\partial_\theta \to D$, and the discrete projection $P = E^{+}$ (trapezoidal rule:
weights $1/N$ for $a_0$ and $2/N$ for the others), exact for trigonometric polynomials of
degree $< N - H$.

The AFT Jacobian blocks are $P\,\mathrm{diag}(g)\,E$ for the pointwise derivatives $g$ of the
accelerations (`weighted_products`). $E$ and $P$ are applied as dense products: measured, an
FFT (`jnp.fft.rfft`) made every compiled program larger (about twice the XLA compile time at
small N) for no gain at the sizes used (2H + 1 ≤ 129 rows).
"""

import functools

import jax.numpy as jnp
import numpy as np


def size(harmonics: int) -> int:
    """Coefficients per degree of freedom, $2H + 1$."""
    return 2 * int(harmonics) + 1


@functools.cache
def _matrices(harmonics: int, samples: int):
    H, N = int(harmonics), int(samples)
    theta = 2.0 * np.pi * np.arange(N) / N
    j = np.arange(1, H + 1)
    E = np.empty((N, 2 * H + 1))
    E[:, 0] = 1.0
    E[:, 1::2] = np.cos(np.outer(theta, j))
    E[:, 2::2] = np.sin(np.outer(theta, j))
    P = E.T * (2.0 / N)
    P[0] = 1.0 / N
    D = np.zeros((2 * H + 1, 2 * H + 1))
    for jj in range(1, H + 1):
        a, b = 2 * jj - 1, 2 * jj
        D[b, a] = -jj  # d/dθ cos jθ = -j sin jθ
        D[a, b] = jj  # d/dθ sin jθ = j cos jθ
    for M in (E, P, D, theta):
        M.setflags(write=False)
    return E, P, D, theta


def synthesis(harmonics: int, samples: int) -> np.ndarray:
    """$E$ `(N, 2H+1)`: coefficients → samples at $\\theta_n = 2\\pi n/N$."""
    return _matrices(harmonics, samples)[0]


def projection(harmonics: int, samples: int) -> np.ndarray:
    """$P$ `(2H+1, N)`: samples → coefficients (discrete Fourier projection, $PE = I$)."""
    return _matrices(harmonics, samples)[1]


def derivative(harmonics: int) -> np.ndarray:
    """$D$ `(2H+1, 2H+1)`: coefficients of $u$ → coefficients of $\\partial u/\\partial\\theta$."""
    return _matrices(harmonics, 2 * int(harmonics) + 1)[2]


def phases(harmonics: int, samples: int) -> np.ndarray:
    """The sample phases $\\theta_n$ `(N,)`."""
    return _matrices(harmonics, samples)[3]


def weighted_products(g, harmonics: int, samples: int):
    r"""$P\,\mathrm{diag}(g)\,E$ `(..., 2H+1, 2H+1)` for samples `g` `(..., N)`: the
    projection of $g(\theta)$ times each basis function (the AFT Jacobian of a pointwise
    factor $g$)."""
    E = jnp.asarray(synthesis(harmonics, samples))
    P = jnp.asarray(projection(harmonics, samples))
    return (P * jnp.asarray(g)[..., None, :]) @ E


def first_harmonic(z, harmonics: int) -> np.ndarray:
    r"""Amplitudes $\sqrt{a_1^2 + b_1^2}$ of the response frequency, per DOF.

    **Arguments:** `z` `(..., dof(2H+1))`. **Returns:** `(..., dof)`: $(a_1, a_2)$ of the paper.
    """
    z = np.asarray(z)
    m = size(harmonics)
    c = z.reshape(z.shape[:-1] + (-1, m))
    return np.hypot(c[..., 1], c[..., 2])


def harmonic_amplitudes(z, harmonics: int) -> np.ndarray:
    """Amplitudes of harmonics $0..H$ per DOF, `(..., 2, H+1)` ($|a_0|$ first)."""
    z = np.asarray(z)
    m = size(harmonics)
    c = z.reshape(z.shape[:-1] + (-1, m))
    return np.concatenate([np.abs(c[..., :1]), np.hypot(c[..., 1::2], c[..., 2::2])], axis=-1)


def coefficients_from_samples(u, harmonics: int) -> np.ndarray:
    """Fourier coefficients `(..., 2H+1)` of equidistant samples `u` `(..., N)` over one period
    (the first sample at θ = 0, the endpoint excluded)."""
    u = np.asarray(u, dtype=float)
    return np.einsum("kn,...n->...k", projection(harmonics, u.shape[-1]), u)


def state_at(z, harmonics: int, omega_response, theta=0.0) -> np.ndarray:
    r"""The state $(u_1, u_1', u_2, u_2', \dots)$ at phase θ ($\tau = \theta/\Omega$),
    `(..., 2 dof)`; velocities per unit τ."""
    z = np.asarray(z, dtype=float)
    H, m = int(harmonics), size(harmonics)
    c = z.reshape(z.shape[:-1] + (-1, m))
    j = np.arange(1, H + 1)
    th = np.asarray(theta, dtype=float)[..., None, None]
    cos, sin = np.cos(j * th), np.sin(j * th)
    u = c[..., 0] + np.sum(c[..., 1::2] * cos + c[..., 2::2] * sin, axis=-1)
    du = np.sum(j * (-c[..., 1::2] * sin + c[..., 2::2] * cos), axis=-1)
    v = np.asarray(omega_response)[..., None] * du
    return np.stack([u, v], axis=-1).reshape(u.shape[:-1] + (-1,))


def from_cxa(z_cxa, harmonics: int) -> np.ndarray:
    r"""HB coefficients of the averaged motion $u_j = A_je^{i\omega\tau} + c.c.$ (k = 1).

    $a_1 = 2\,\mathrm{Re}A_j$, $b_1 = -2\,\mathrm{Im}A_j$; all other harmonics zero.
    **Arguments:** `z_cxa` `(..., 4)` = $(\mathrm{Re}A_1, \mathrm{Im}A_1, \mathrm{Re}A_2,
    \mathrm{Im}A_2)$. **Returns:** `(..., 2(2H+1))`.
    """
    z_cxa = np.asarray(z_cxa, dtype=float)
    m = size(harmonics)
    out = np.zeros(z_cxa.shape[:-1] + (2, m))
    out[..., 0, 1], out[..., 0, 2] = 2 * z_cxa[..., 0], -2 * z_cxa[..., 1]
    out[..., 1, 1], out[..., 1, 2] = 2 * z_cxa[..., 2], -2 * z_cxa[..., 3]
    return out.reshape(z_cxa.shape[:-1] + (2 * m,))


def resize(z, harmonics_from: int, harmonics_to: int) -> np.ndarray:
    """Coefficients of `harmonics_from` harmonics, zero-padded or truncated to `harmonics_to`."""
    z = np.asarray(z, dtype=float)
    m0, m1 = size(harmonics_from), size(harmonics_to)
    c = z.reshape(z.shape[:-1] + (-1, m0))
    out = np.zeros(c.shape[:-1] + (m1,))
    n = min(m0, m1)
    out[..., :n] = c[..., :n]
    return out.reshape(z.shape[:-1] + (-1,))

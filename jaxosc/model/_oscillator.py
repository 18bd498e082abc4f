r"""Equations of motion: the non-dimensional Eqs. (ndeqs) and the dimensional Eq. (equ1).

Everything here is elementwise in the state components, so the same code runs on one state,
on a structure-of-arrays batch (each component an array of shape `(N,)`) and under `vmap`,
`jit` and `grad`. Parameters are always arguments.
"""

from typing import ClassVar

import jax.numpy as jnp

from .._errors import InputError
from .._fastmath import rsqrt
from ._params import PARAM_NAMES, Params, PhysicalParams, apply_overrides, case_params
from ._system import Symmetry, System


def friction_and_slope(law: str, x):
    r"""Friction law $f(x)$ and its slope $f'(x)$ at $x = \alpha v$.

    - `"smooth"`: $f_{0r}(x) = x/\sqrt{x^2+1}$ (Eq. smoothedDryFriction), $f' = (x^2+1)^{-3/2}$;
    - `"tanh"`: $\tanh x$, $f' = 1 - \tanh^2 x$;
    - `"none"`: 0.

    One reciprocal square root serves both value and slope of the smooth law (`_fastmath.rsqrt`:
    vectorised on CPUs without AVX-512 too).
    """
    if law == "smooth":
        s = rsqrt(x * x + 1.0)
        return x * s, s * s * s
    if law == "tanh":
        f = jnp.tanh(x)
        return f, 1.0 - f * f
    if law == "none":
        zero = jnp.zeros_like(x)
        return zero, zero
    raise ValueError(f"unknown friction law {law!r}")


def spring_and_stiffness(params: Params, u, cart: int):
    r"""Non-dimensional magnetic restoring force $g_i(u)$ and stiffness $g_i'(u)$ of cart `cart`.

    `"poly"` (Eq. 3.2a): $g_1 = (1-p)u + \kappa_{13}u^3 + \kappa_{15}u^5$,
    $g_2 = \kappa_{21}u + \kappa_{23}u^3 + \kappa_{25}u^5$.
    `"rational"` (Eq. 3.2b): $g_i = F_i[(1 + D(1-u))^{-4} - (1 + D(1+u))^{-4}]$.
    """
    if params.spring == "poly":
        if cart == 1:
            k1, k3, k5 = params.kappa11, params.kappa13, params.kappa15
        else:
            k1, k3, k5 = params.kappa21, params.kappa23, params.kappa25
        u2 = u * u
        force = u * (k1 + u2 * (k3 + u2 * k5))
        stiffness = k1 + u2 * (3.0 * k3 + 5.0 * k5 * u2)
        return force, stiffness
    scale = params.magnet_f1 if cart == 1 else params.magnet_f2
    D = params.magnet_d
    left = 1.0 / (1.0 + D * (1.0 - u))
    right = 1.0 / (1.0 + D * (1.0 + u))
    l2, r2 = left * left, right * right
    force = scale * (l2 * l2 - r2 * r2)
    stiffness = 4.0 * scale * D * (l2 * l2 * left + r2 * r2 * right)
    return force, stiffness


def accelerations(params: Params, u1, v1, u2, v2, cos2):
    r"""$(u_1'', u_2'')$ of Eqs. (2a, 2b) given $\cos 2\omega\tau$ (`cos2`), elementwise."""
    k = params.p + params.q * cos2
    f1, _ = friction_and_slope(params.friction, params.alpha * v1)
    f2, _ = friction_and_slope(params.friction, params.alpha * v2)
    g1, _ = spring_and_stiffness(params, u1, 1)
    g2, _ = spring_and_stiffness(params, u2, 2)
    du = u1 - u2
    a1 = -2.0 * params.zeta1 * v1 - params.sigma1 * f1 - k * du - g1
    a2 = -2.0 * params.zeta2 * v2 - params.sigma2 * f2 + params.mu * k * du - g2
    return a1, a2


def accelerations_and_jacobian(params: Params, u1, v1, u2, v2, cos2):
    r"""Accelerations and the nonzero entries of the Jacobian of Eqs. (ndeqs), elementwise.

    Returns `(a1, a2), (j11, j12, j13, j31, j33, j34)` where the tangent dynamics are
    $\delta a_1 = j_{11}\delta u_1 + j_{12}\delta v_1 + j_{13}\delta u_2$ and
    $\delta a_2 = j_{31}\delta u_1 + j_{33}\delta u_2 + j_{34}\delta v_2$. Sharing the friction
    and spring evaluations with the state makes a tangent step much cheaper than `jax.jvp`.
    """
    k = params.p + params.q * cos2
    f1, df1 = friction_and_slope(params.friction, params.alpha * v1)
    f2, df2 = friction_and_slope(params.friction, params.alpha * v2)
    g1, dg1 = spring_and_stiffness(params, u1, 1)
    g2, dg2 = spring_and_stiffness(params, u2, 2)
    du = u1 - u2
    mk = params.mu * k
    a1 = -2.0 * params.zeta1 * v1 - params.sigma1 * f1 - k * du - g1
    a2 = -2.0 * params.zeta2 * v2 - params.sigma2 * f2 + mk * du - g2
    j11 = -k - dg1
    j12 = -2.0 * params.zeta1 - params.sigma1 * params.alpha * df1
    j13 = k
    j31 = mk
    j33 = -mk - dg2
    j34 = -2.0 * params.zeta2 - params.sigma2 * params.alpha * df2
    return (a1, a2), (j11, j12, j13, j31, j33, j34)


def vector_field(tau, y, params: Params):
    r"""Right-hand side of Eqs. (ndeqs) as a first-order system.

    **Arguments:**

    - `tau`: non-dimensional time $\tau = \omega_n t$.
    - `y`: state $(u_1, u_1', u_2, u_2')$, shape `(..., 4)`.
    - `params`: a `Params` (leaves broadcastable against `y[..., 0]`).

    **Returns:** $dy/d\tau$, same shape as `y`.
    """
    y = jnp.asarray(y)
    u1, v1, u2, v2 = y[..., 0], y[..., 1], y[..., 2], y[..., 3]
    a1, a2 = accelerations(params, u1, v1, u2, v2, jnp.cos(2.0 * params.omega * tau))
    return jnp.stack([v1, a1, v2, a2], axis=-1)


def jacobian(tau, y, params: Params):
    """Exact 4×4 Jacobian $\\partial f/\\partial y$ of `vector_field`, shape `(..., 4, 4)`."""
    y = jnp.asarray(y)
    u1, v1, u2, v2 = y[..., 0], y[..., 1], y[..., 2], y[..., 3]
    _, (j11, j12, j13, j31, j33, j34) = accelerations_and_jacobian(
        params, u1, v1, u2, v2, jnp.cos(2.0 * params.omega * tau)
    )
    zero = jnp.zeros_like(j11)
    one = jnp.ones_like(j11)
    rows = [
        [zero, one, zero, zero],
        [j11, j12, j13, zero],
        [zero, zero, zero, one],
        [j31, zero, j33, j34],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def divergence(tau, y, params: Params):
    r"""Trace of the Jacobian, $-2\zeta_1 - \sigma_1\alpha f'(\alpha u_1') - 2\zeta_2 -
    \sigma_2\alpha f'(\alpha u_2')$ (its time average is the sum of the Lyapunov exponents)."""
    y = jnp.asarray(y)
    _, df1 = friction_and_slope(params.friction, params.alpha * y[..., 1])
    _, df2 = friction_and_slope(params.friction, params.alpha * y[..., 3])
    return (
        -2.0 * params.zeta1
        - params.sigma1 * params.alpha * df1
        - 2.0 * params.zeta2
        - params.sigma2 * params.alpha * df2
    )


def energy(y, params: Params):
    r"""Mechanical energy of the unforced, undamped system ($q = \zeta = \sigma = 0$), per $m_1$.

    $E = \tfrac12 u_1'^2 + \tfrac1\mu\tfrac12 u_2'^2 + \tfrac{p}{2}(u_1-u_2)^2 + G_1(u_1)
    + \tfrac1\mu G_2(u_2)$ with $G_i' = g_i$; conserved when $q = \zeta_i = \sigma_i = 0$.
    """
    y = jnp.asarray(y)
    u1, v1, u2, v2 = y[..., 0], y[..., 1], y[..., 2], y[..., 3]

    def potential(u, cart):
        if params.spring == "poly":
            k1, k3, k5 = (
                (params.kappa11, params.kappa13, params.kappa15)
                if cart == 1
                else (params.kappa21, params.kappa23, params.kappa25)
            )
            return 0.5 * k1 * u**2 + 0.25 * k3 * u**4 + k5 * u**6 / 6.0
        scale = params.magnet_f1 if cart == 1 else params.magnet_f2
        D = params.magnet_d
        return scale / (3.0 * D) * ((1 + D * (1 - u)) ** -3 + (1 + D * (1 + u)) ** -3)

    inv_mu = 1.0 / params.mu
    return (
        0.5 * v1**2
        + 0.5 * inv_mu * v2**2
        + 0.5 * params.p * (u1 - u2) ** 2
        + potential(u1, 1)
        + inv_mu * potential(u2, 2)
    )


def physical_vector_field(t, x, phys: PhysicalParams, Omega, friction: str = "smooth"):
    r"""Right-hand side of the dimensional Eq. (equ1) in SI units.

    $m_i\ddot x_i + c_i\dot x_i + T_i f(\alpha\dot x_i/(\omega_n\delta_1)) \pm K(t)(x_1 - x_2)
    + F_{si}(x_i) = 0$ with $K(t) = (k_\xi + k_\eta)/2 + (k_\xi - k_\eta)/2\cos 2\Omega t$ and
    the polynomial springs (Eq. 3.2a). The smoothing acts on the non-dimensional velocity, as in
    the paper's simulations, so this field is exactly Eq. (ndeqs) rescaled.

    **Arguments:** `t` (s), `x` = $(x_1, \dot x_1, x_2, \dot x_2)$ (m, m/s), shape `(..., 4)`,
    `phys`, `Omega` (beam angular velocity, rad/s), the friction law.

    **Returns:** $dx/dt$ (m/s, m/s²).
    """
    x = jnp.asarray(x)
    x1, w1, x2, w2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    k = 0.5 * (phys.k_xi + phys.k_eta) + 0.5 * (phys.k_xi - phys.k_eta) * jnp.cos(2 * Omega * t)
    scale = phys.alpha / (phys.omega_n * phys.delta1)
    f1, _ = friction_and_slope(friction, scale * w1)
    f2, _ = friction_and_slope(friction, scale * w2)
    s1 = x1 * (phys.k11 + x1**2 * (phys.k13 + x1**2 * phys.k15))
    s2 = x2 * (phys.k21 + x2**2 * (phys.k23 + x2**2 * phys.k25))
    a1 = -(phys.c1 * w1 + phys.T1 * f1 + k * (x1 - x2) + s1) / phys.m1
    a2 = -(phys.c2 * w2 + phys.T2 * f2 + k * (x2 - x1) + s2) / phys.m2
    return jnp.stack([w1, a1, w2, a2], axis=-1)


# --------------------------------------------------------------------------------------------
# The paper's oscillator as a `System` for the engine.


class Oscillator(System):
    r"""The paper's 2-DOF parametrically excited oscillator, Eqs. (ndeqs), as a `System`.

    State $(u_1, u_1', u_2, u_2')$; forcing angle $2\omega\tau$ (the stiffness
    $p + q\cos 2\omega\tau$); forcing period $T = 2\pi/\omega$ (two turns of the forcing angle,
    the period of the principal parametric resonance); parameters a `Params`. The tangent is
    the hand-written sparse Jacobian of `accelerations_and_jacobian` (sharing the friction and
    spring slopes with the state evaluation, measured much cheaper than `jax.jvp`).
    """

    names: ClassVar[tuple[str, ...]] = ("u1", "v1", "u2", "v2")
    bounded: ClassVar[tuple[int, ...]] = (0, 2)
    maxima: ClassVar[tuple[tuple[int, int | None], ...]] = ((0, 2), (2, None))
    param_names: ClassVar[tuple[str, ...]] = PARAM_NAMES
    # y -> -y half a period later (symmetric orbits: the parametric resonance's) and at once
    # (the image of an asymmetric orbit); the stiffness cos 2 omega tau repeats after T / 2.
    symmetry: ClassVar[tuple] = (Symmetry(shift=0.5), Symmetry(shift=0.0))

    def vector_field(self, params, y, forcing):
        u1, v1, u2, v2 = y
        a1, a2 = accelerations(params, u1, v1, u2, v2, forcing[0])
        return (v1, a1, v2, a2)

    def tangent(self, params, y, forcing, tangents):
        u1, v1, u2, v2 = y
        (a1, a2), jac = accelerations_and_jacobian(params, u1, v1, u2, v2, forcing[0])
        j11, j12, j13, j31, j33, j34 = jac
        dts = [
            (dv1, j11 * du1 + j12 * dv1 + j13 * du2, dv2, j31 * du1 + j33 * du2 + j34 * dv2)
            for du1, dv1, du2, dv2 in tangents
        ]
        return (v1, a1, v2, a2), dts, j12 + j34

    def trace(self, params, y, forcing):
        return divergence(None, jnp.stack(jnp.broadcast_arrays(*y), axis=-1), params)

    def period(self, params):
        return 2.0 * jnp.pi / params.omega

    def forcing_rate(self, params):
        return 2.0 * params.omega

    def default_params(self):
        return case_params("A", omega=1.0)

    def apply_overrides(self, params, overrides):
        return apply_overrides(params, overrides)

    def check(self, params):
        if not isinstance(params, Params):
            raise InputError(f"params must be a jaxosc.Params, got {type(params).__name__}")
        return params.check()


OSCILLATOR = Oscillator()

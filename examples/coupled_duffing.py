r"""Two identical Duffing oscillators, coupled by a linear spring and forced alike, as a
jaxosc `System` with two degrees of freedom:

$$x_i'' + \delta x_i' + \alpha x_i + \beta x_i^3 + \kappa(x_i - x_j) = \gamma\cos\omega t,
\qquad (i, j) = (1, 2), (2, 1),$$

state $(x_1, v_1, x_2, v_2)$, forcing period $T = 2\pi/\omega$. Its symmetries
(`System.symmetry`): the exchange of the oscillators $(x_1, v_1, x_2, v_2) \mapsto
(x_2, v_2, x_1, v_1)$, and $y \mapsto -y$ half a period later (odd restoring forces under
$\cos\omega t$). On the synchronous orbits $x_1 = x_2$ the equations reduce to one Duffing
oscillator; the synchronous orbits lose the exchange symmetry where the antisymmetric mode
$\xi = x_1 - x_2$, $\xi'' + \delta\xi' + (\alpha + 2\kappa + 3\beta x^2)\xi = 0$ (a Hill
equation), has a Floquet multiplier $+1$: a branch point of symmetry breaking.

    python -m jaxosc.floquet --system examples/coupled_duffing.py:CoupledDuffing \
        --ic 0.3,0,0.3,0 --settle 20 --continue --range 0.6,2.0 --json
"""

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from jaxosc import Symmetry, System


def _f(x):
    return jnp.asarray(x, dtype=float)


class CoupledDuffingParams(eqx.Module):
    """Parameters of the coupled Duffing oscillators (array leaves: they may be batched)."""

    delta: jnp.ndarray = eqx.field(converter=_f, default=0.1)
    alpha: jnp.ndarray = eqx.field(converter=_f, default=1.0)
    beta: jnp.ndarray = eqx.field(converter=_f, default=1.0)
    kappa: jnp.ndarray = eqx.field(converter=_f, default=0.05)
    gamma: jnp.ndarray = eqx.field(converter=_f, default=0.3)
    omega: jnp.ndarray = eqx.field(converter=_f, default=1.2)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)


class CoupledDuffing(System):
    r"""Two coupled, identically forced Duffing oscillators, state $(x_1, v_1, x_2, v_2)$."""

    names: ClassVar[tuple[str, ...]] = ("x1", "v1", "x2", "v2")
    maxima: ClassVar[tuple] = ((0, 2), (2, None))  # maxima of x1 (with x2 there), of x2
    param_names: ClassVar[tuple[str, ...]] = ("delta", "alpha", "beta", "kappa", "gamma", "omega")
    symmetry: ClassVar[tuple] = (
        Symmetry(permutation=(2, 3, 0, 1), signs=1.0),  # the oscillators exchanged
        Symmetry(shift=0.5),  # y -> -y half a period later
    )
    label: ClassVar[str] = "coupled Duffing oscillators"
    frequency_range: ClassVar[tuple[float, float]] = (0.6, 2.0)
    initial_state: ClassVar[tuple[float, ...]] = (0.3, 0.0, 0.3, 0.0)

    def vector_field(self, params, y, forcing):
        x1, v1, x2, v2 = y
        force = params.gamma * forcing[0]
        spring = params.kappa * (x1 - x2)

        def restoring(x, v):
            return params.delta * v + params.alpha * x + params.beta * x**3

        a1 = force - restoring(x1, v1) - spring
        a2 = force - restoring(x2, v2) + spring
        return (v1, a1, v2, a2)

    def trace(self, params, y, forcing):
        return jnp.broadcast_to(-2.0 * params.delta, jnp.shape(y[0]))

    def period(self, params):
        return 2.0 * jnp.pi / params.omega

    def forcing_rate(self, params):
        return params.omega

    def default_params(self):
        return CoupledDuffingParams()

r"""The forced Duffing oscillator as a jaxosc `System`.

$$x'' + \delta x' + \alpha x + \beta x^3 = \gamma\cos\omega t,$$

state $(x, v = x')$, forcing period $T = 2\pi/\omega$. With $\delta = 0.05$, $\alpha = 0$,
$\beta = 1$, $\gamma = 7.5$, $\omega = 1$ this is Ueda's equation with its chaotic attractor.

Use it from the command line, e.g.

    python -m jaxosc.orbit --system examples/duffing.py:Duffing --set gamma=7.5 --ic 3,0

or from Python: `jaxosc.integrate(Duffing().default_params(), (3.0, 0.0), system=Duffing())`.
"""

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from jaxosc import Symmetry, System


def _f(x):
    return jnp.asarray(x, dtype=float)


class DuffingParams(eqx.Module):
    """Parameters of the Duffing equation (array leaves: they may carry a batch axis)."""

    delta: jnp.ndarray = eqx.field(converter=_f, default=0.05)
    alpha: jnp.ndarray = eqx.field(converter=_f, default=0.0)
    beta: jnp.ndarray = eqx.field(converter=_f, default=1.0)
    gamma: jnp.ndarray = eqx.field(converter=_f, default=7.5)
    omega: jnp.ndarray = eqx.field(converter=_f, default=1.0)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)


class Duffing(System):
    r"""$x'' + \delta x' + \alpha x + \beta x^3 = \gamma\cos\omega t$ with state $(x, v)$."""

    names: ClassVar[tuple[str, ...]] = ("x", "v")
    maxima: ClassVar[tuple] = ((0, None),)  # maxima of x
    param_names: ClassVar[tuple[str, ...]] = ("delta", "alpha", "beta", "gamma", "omega")
    # y -> -y half a period later: an odd restoring force under cos(omega t)
    symmetry: ClassVar = Symmetry(shift=0.5)

    def vector_field(self, params, y, forcing):
        x, v = y
        cos_wt = forcing[0]
        a = params.gamma * cos_wt - params.delta * v - params.alpha * x - params.beta * x**3
        return (v, a)  # `v` itself: the engine does not store it twice

    # The tangent is left to the default (`jax.linearize` of `vector_field`).

    def trace(self, params, y, forcing):
        return jnp.broadcast_to(-params.delta, jnp.shape(y[0]))

    def period(self, params):
        return 2.0 * jnp.pi / params.omega

    def forcing_rate(self, params):
        return params.omega

    def default_params(self):
        return DuffingParams()

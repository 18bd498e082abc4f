r"""The damped Mathieu equation as a jaxosc `System`.

$$x'' + 2\zeta x' + (\delta + 2\varepsilon\cos 2t)\,x = 0,$$

state $(x, v = x')$, coefficient period $\pi$ (forcing angle $2t$, one turn per period). Its
rest state $x = 0$ is unstable inside the Ince–Strutt tongues, which start at $\delta = n^2$
for $\varepsilon = 0$; the first one, $\delta \approx 1 \pm \varepsilon$ for small damping,
has Floquet multipliers through $-1$ at its edges. Used by `jaxosc.stability_chart` tests:

    python -m jaxosc.stability_chart --system examples/mathieu.py:Mathieu --plane delta,eps \
        --range 0.5,1.5,0,0.5 --no-orbits --json
"""

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from jaxosc import System


def _f(x):
    return jnp.asarray(x, dtype=float)


class MathieuParams(eqx.Module):
    """Parameters of the damped Mathieu equation."""

    delta: jnp.ndarray = eqx.field(converter=_f, default=1.0)
    eps: jnp.ndarray = eqx.field(converter=_f, default=0.2)
    zeta: jnp.ndarray = eqx.field(converter=_f, default=0.02)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)


class Mathieu(System):
    r"""$x'' + 2\zeta x' + (\delta + 2\varepsilon\cos 2t)x = 0$ with state $(x, v)$."""

    names: ClassVar[tuple[str, ...]] = ("x", "v")
    maxima: ClassVar[tuple] = ((0, None),)
    param_names: ClassVar[tuple[str, ...]] = ("delta", "eps", "zeta")
    frequency: ClassVar[str] = "delta"

    def vector_field(self, params, y, forcing):
        x, v = y
        a = -2.0 * params.zeta * v - (params.delta + 2.0 * params.eps * forcing[0]) * x
        return (v, a)

    def trace(self, params, y, forcing):
        return jnp.broadcast_to(-2.0 * params.zeta, jnp.shape(y[0]))

    def period(self, params):
        return jnp.pi + 0.0 * params.delta

    def forcing_rate(self, params):
        return 2.0 + 0.0 * params.delta

    def default_params(self):
        return MathieuParams()

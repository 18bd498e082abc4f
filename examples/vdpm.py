r"""The Van der Pol oscillator with a parametrically modulated stiffness as a jaxosc `System`.

$$x'' - \mu(1 - x^2)\,x' + (\delta + \varepsilon\cos 2\omega t)\,x = 0,$$

state $(x, v = x')$, period $T = 2\pi/\omega$ (the stiffness turns twice per period, as in the
paper's oscillator). The self-excited oscillation (amplitude near 2, frequency near
$\sqrt\delta$) locks to half the modulation frequency inside the principal tongue,
$|\omega^2 - \delta| \lesssim \varepsilon/2$ for small $\mu$, where it is periodic with period
$T$; outside it drifts against the modulation and the stroboscopic points fill a closed curve
(quasi-periodic motion). With $\varepsilon = 0$ the modulation is gone and no orbit of period
$T$ exists but the rest state (the limit cycle has its own period $2\pi/\sqrt\delta$).

    python -m jaxosc.bifurcation --system examples/vdpm.py:VdPM --omega-start 1.0 \
        --omega-up 1.12 --omega-down 0.9 --points 25 --transient 30 --json
"""

import dataclasses
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from jaxosc import System


def _f(x):
    return jnp.asarray(x, dtype=float)


class VdPMParams(eqx.Module):
    """Parameters of the Van der Pol–Mathieu equation."""

    mu: jnp.ndarray = eqx.field(converter=_f, default=0.1)
    delta: jnp.ndarray = eqx.field(converter=_f, default=1.0)
    eps: jnp.ndarray = eqx.field(converter=_f, default=0.2)
    omega: jnp.ndarray = eqx.field(converter=_f, default=1.0)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)


class VdPM(System):
    r"""$x'' - \mu(1 - x^2)x' + (\delta + \varepsilon\cos 2\omega t)x = 0$ with state $(x, v)$."""

    names: ClassVar[tuple[str, ...]] = ("x", "v")
    maxima: ClassVar[tuple] = ((0, None),)
    param_names: ClassVar[tuple[str, ...]] = ("mu", "delta", "eps", "omega")

    def vector_field(self, params, y, forcing):
        x, v = y
        a = params.mu * (1.0 - x * x) * v - (params.delta + params.eps * forcing[0]) * x
        return (v, a)

    def trace(self, params, y, forcing):
        return params.mu * (1.0 - y[0] * y[0])

    def period(self, params):
        return 2.0 * jnp.pi / params.omega

    def forcing_rate(self, params):
        return 2.0 * params.omega

    def default_params(self):
        return VdPMParams()

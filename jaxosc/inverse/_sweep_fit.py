r"""Sweep-curve residuals: measured up/down amplitude curves against the batched RK sweep.

The model curve is the phase-continuous sweep of `jaxosc.analyses._sweep.scan_sweep` (the traceable
core of `frequency_sweep`): at each beam speed $\Omega_k$ it integrates `transient` whole
excitation periods and records the √2·RMS amplitudes over `periods` more, carrying the state
to the next speed. Each direction starts from the same state `y0` at its first speed (with
dry friction the state of rest sticks, so a sweep must start from a moving state to find the
large-amplitude branch). Forward-mode derivatives go through the whole sweep.

Amplitudes are smooth in the parameters along a branch but jump where the measured sweep jumps
(folds): the fit is meaningful when the model visits the same branches as the data, i.e. from
starting values that reproduce the data's jumps roughly.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..analyses._sweep import scan_sweep
from ..engine._integrate import Config
from ..model._cases import CASE_STATE
from ..model._params import PhysicalParams, to_nondimensional
from ._measurements import SweepCurves

DEFAULT_SWEEP_STATE = CASE_STATE["B"]


class SweepBlock(eqx.Module):
    """Residuals of measured sweep curves (RMS-scaled, per cart, weighted)."""

    omega_up: jax.Array
    omega_down: jax.Array
    data_up: jax.Array
    data_down: jax.Array
    scale: jax.Array
    weight: jax.Array
    y0: jax.Array
    delta1: float = eqx.field(static=True)
    config: Config = eqx.field(static=True)
    friction: str = eqx.field(static=True)

    @classmethod
    def build(
        cls,
        curves: SweepCurves,
        phys: PhysicalParams,
        *,
        weight: float = 1.0,
        friction: str = "smooth",
        transient: int = 60,
        periods: int = 20,
        steps_per_period: int = 100,
        y0=DEFAULT_SWEEP_STATE,
    ):
        """From measured `curves` (SI) with the model sweep settings (per beam speed)."""
        delta1 = float(phys.delta1)
        w_up, a_up = curves.part("up")
        w_dn, a_dn = curves.part("down")
        data = np.concatenate([a_up, a_dn]) / delta1
        scale = np.sqrt(np.mean(data * data, axis=0))
        if np.any(scale <= 0):
            raise InputError("a cart's sweep amplitudes are all zero; nothing to fit")
        config = Config(
            steps_per_period=steps_per_period, transient=transient, periods=periods, rms=True
        )
        return cls(
            jnp.asarray(w_up),
            jnp.asarray(w_dn),
            jnp.asarray(a_up / delta1),
            jnp.asarray(a_dn / delta1),
            jnp.asarray(scale),
            jnp.asarray(float(weight)),
            jnp.asarray(y0, float),
            delta1,
            config,
            friction,
        )

    def amplitudes(self, phys: PhysicalParams):
        """Model amplitudes $(a_1, a_2)$ ($x/\\delta_1$) of the up and down sweeps."""
        params = to_nondimensional(phys, 1.0, friction=self.friction)
        omega_n = phys.omega_n
        y = self.y0[None]
        up = down = jnp.zeros((0, 2))
        if self.omega_up.size:
            obs, _ = scan_sweep(params, y, (self.omega_up / omega_n)[None], self.config)
            up = obs["amplitude"][0]
        if self.omega_down.size:
            obs, _ = scan_sweep(params, y, (self.omega_down / omega_n)[None], self.config)
            down = obs["amplitude"][0]
        return up, down

    def __call__(self, phys: PhysicalParams):
        up, down = self.amplitudes(phys)
        model = jnp.concatenate([up, down])
        data = jnp.concatenate([self.data_up, self.data_down])
        r = jnp.sqrt(self.weight) * (model - data) / self.scale
        return jnp.where(jnp.isfinite(r), r, 1e3)

    def curves(self, phys: PhysicalParams, residual) -> dict:
        """Measured and fitted curves in SI units, for plots (from the final residual)."""
        r = np.asarray(residual).reshape(-1, 2)
        data = np.concatenate([np.asarray(self.data_up), np.asarray(self.data_down)])
        fit = data + r * np.asarray(self.scale) / np.sqrt(float(self.weight))
        n_up = int(self.omega_up.size)
        return {
            "omega": np.concatenate([np.asarray(self.omega_up), np.asarray(self.omega_down)]),
            "direction": np.array(["up"] * n_up + ["down"] * int(self.omega_down.size)),
            "data": data * self.delta1,
            "fit": fit * self.delta1,
        }

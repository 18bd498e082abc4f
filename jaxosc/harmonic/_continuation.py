r"""Harmonic-balance solution curves as a problem of the continuation core.

`HarmonicCurve` hands $R(z; \lambda) = 0$ (`HarmonicBalance` is the residual) to
`continuation.continue_branch`: pseudo-arclength, and the two test functions that are
properties of the solution curve, right for harmonic balance as for any algebraic system —
the fold $t_\lambda$ and the branch point $\det\binom{DR}{t^T}$ (located by Moore's extended
system). Stability is not the core's
business here: $\partial R/\partial z$ says nothing about the orbit's Floquet exponents, so the
curve reports every point as stable and no spectrum, and Hill's method decides afterwards
(`_branch.py`). `switch_starts` gives the starting points of the other branch through a
located branch point. The curve's linearisation $[\partial R/\partial z,
\partial R/\partial\lambda]$ and its corrector (the core's optimistix Newton iteration, written
out in `_solve.newton`) use the analytic AFT Jacobian (`HarmonicBalance.blocks`) instead of
`jax.jacfwd` through the AFT; the finished branch is linearised in small batches
(`jacobian_batch`).
"""

from collections.abc import Callable
from typing import ClassVar, NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..continuation import (
    AbstractProblem,
    ContinuationSettings,
    SpecialPoint,
    branch_switch_starts,
    continue_branch,
)
from ..continuation._problem import singular_ratio, with_value
from ._solve import linearise, newton_on_plane


class HarmonicCurve(AbstractProblem):
    """The roots of a harmonic-balance residual `flow(z, params)` in the parameter chosen by
    `where`, for the continuation core (compiled path)."""

    flow: Callable = eqx.field(static=True)
    where: Callable = eqx.field(static=True)

    compiled: ClassVar[bool] = True
    test_kinds: ClassVar[tuple] = ("fold", "branch_point")
    odd_tests: ClassVar[tuple] = (True, True)
    singular_kinds: ClassVar[tuple] = ("branch_point",)
    jacobian_batch: ClassVar[int] = 8

    def residual(self, x, value, params):
        return self.flow(x, with_value(params, self.where, value))

    def linearise(self, X, params):
        """$DR = [\\partial R/\\partial z, \\partial R/\\partial\\lambda]$ from the analytic AFT
        Jacobian (`HarmonicBalance.blocks`) where the flow has one, else by `jax.jacfwd`."""
        if not hasattr(self.flow, "blocks"):
            return super().linearise(X, params)
        return linearise(self.flow, X, params, self.where)[1]

    def correct(self, Xp, normal, params, settings):
        """Newton on $\\{R(X) = 0, n\\cdot(X - X_p) = 0\\}$ with the analytic Jacobian (the
        iterates of the core's optimistix corrector, `_solve.newton`)."""
        if not hasattr(self.flow, "blocks"):
            return super().correct(Xp, normal, params, settings)
        X, ok, steps = newton_on_plane(
            self.flow,
            Xp,
            normal,
            params,
            self.where,
            rtol=settings.rtol,
            atol=settings.atol,
            max_steps=settings.max_newton,
        )
        return X, ok, steps, self.linearise(X, params)

    def stable(self, J):
        return jnp.ones(J.shape[:-2], bool)  # decided by Hill's method, not here

    def test_functions(self, J, t):
        bp = jnp.linalg.det(jnp.concatenate([J, t[None, :]], axis=0))
        return jnp.stack([t[-1], bp])

    def spectrum(self, J):
        J = np.asarray(J)
        return np.zeros(J.shape[:-2] + (0,), complex)

    def special_point(self, j, X, t, J, ta, tb, index, period=1):
        J = np.asarray(J)
        return SpecialPoint(
            kind=self.test_kinds[j],
            value=float(X[-1]),
            state=X[:-1],
            tangent=t,
            eigenvalues=np.zeros(0, complex),
            check=singular_ratio(J[:, : J.shape[0]]),
            beta=np.nan,
            index=index,
            jacobian=J,
        )


class CurvePoint(NamedTuple):
    """A located fold or branch point: `kind`, `X = (z, λ)`, segment `index`, `handle` (the
    core's `SpecialPoint`, for `switch_starts`)."""

    kind: str
    X: np.ndarray
    index: int
    handle: object


class Curve(NamedTuple):
    """A continued solution curve: `X` `(N, n+1)` (last column λ), unit `tangent` `(N, n+1)`,
    `status` (why each end stopped, see `continuation.Branch`), `points` (`CurvePoint`s)."""

    X: np.ndarray
    tangent: np.ndarray
    status: tuple
    points: tuple


def _settings(max_step):
    return ContinuationSettings(max_step=max_step, step=min(0.01, max_step))


def trace_branch(
    problem,
    z0,
    lam0,
    params,
    *,
    where,
    lam_range,
    direction: int = 0,
    tangent=None,
    max_step: float = 0.025,
    max_points: int = 2000,
    stop_at_zero: bool = True,
    z_bound: float = np.inf,
) -> Curve:
    r"""Continue the HB solutions through $(z_0, \lambda_0)$ over `lam_range`, folds and
    branch points located. `direction` ±1 for one side, 0 for both; `tangent` to start along
    a given direction (branch switching). Raises `ValueError` when the start does not converge.
    """
    branch = continue_branch(
        HarmonicCurve(flow=problem, where=where),
        z0,
        lam0,
        params,
        value_range=tuple(lam_range),
        direction=direction,
        tangent=tangent,
        settings=_settings(max_step),
        max_points=max_points,
        stop_at_zero=stop_at_zero,
        z_bound=z_bound,
    )
    points = tuple(
        CurvePoint(sp.kind, np.concatenate([sp.state, [sp.value]]), sp.index, sp)
        for sp in branch.special_points
    )
    return Curve(np.asarray(branch.X), np.asarray(branch.tangent), tuple(branch.status), points)


def switch_starts(problem, point: CurvePoint, params, *, where, max_step: float = 0.025):
    """Starting points `(X, tangent)` on both halves of the other branch through a branch
    point (the null vector of $DR$ orthogonal to the current tangent)."""
    return branch_switch_starts(
        HarmonicCurve(flow=problem, where=where), point.handle, params, settings=_settings(max_step)
    )

r"""The error of the Hill multipliers in the AFT samples $N$, estimated by doubling $N$.

With the paper's friction layer the nonlinear force converges slowly in $N$ (docs/harmonic.md),
and the multipliers more slowly than the orbit: at the default $N = 4096$ a torus point of
case A lies $2\cdot10^{-4}$ away in ω from where $N = 16384$ puts it. `multiplier_error`
re-solves points of a response with twice the samples and compares the moduli of the
multipliers there; the command doubles $N$ until that change is within its tolerance.
"""

import dataclasses
import math

import numpy as np

from ._branch import where_omega
from ._hill import floquet_multipliers
from ._solve import solve_harmonic_balance, with_parameter

# The default tolerance on the multipliers' moduli, and the points re-solved per branch.
MULTIPLIER_TOL = 1e-4
POINTS_PER_BRANCH = 8
SINGULAR_KINDS = ("fold", "branch_point")


@dataclasses.dataclass(frozen=True)
class MultiplierError:
    """The estimate: `error` (the largest change of a multiplier's modulus, NaN where no point
    was re-solved), `samples` (the coarse N), `fine_samples`, `points` (points compared),
    `worst` (the parameter value of the largest change)."""

    error: float
    samples: int
    fine_samples: int
    points: int
    worst: float

    def to_json(self) -> dict:
        return {
            "samples": self.samples,
            "fine_samples": self.fine_samples,
            "multiplier_error": self.error,
            "points": self.points,
            "worst_omega": self.worst,
        }


def multiplier_error(
    response, params, *, where=where_omega, points_per_branch: int = POINTS_PER_BRANCH
) -> MultiplierError:
    r"""The change of the Hill multipliers' moduli when `response`'s points are solved again
    with twice its AFT samples: at its Neimark–Sacker and period-doubling points and at
    `points_per_branch` points spread along each branch (both ends included), each re-solved
    by Newton from its coefficients at the same parameter value. (Folds and branch points are
    left out: the solution at a fixed parameter value is singular there, so its moduli move
    like the square root of the point's own shift.) The change estimates the error of the
    coarse multipliers."""
    coarse = response.problem
    fine = dataclasses.replace(coarse, samples=2 * coarse.samples)
    points = []
    for b in response.branches:
        n = len(b.parameter)
        if n == 0:
            continue
        idx = np.unique(np.linspace(0, n - 1, min(n, points_per_branch)).round().astype(int))
        points += [(b.z[i], float(b.parameter[i]), b.multipliers[i]) for i in idx]
    for _, sp in response.special_points():
        # at a fold or branch point the solution at a fixed parameter value is singular, and
        # the moduli there move like the square root of the point's own shift in N
        if sp.kind not in SINGULAR_KINDS:
            points.append((sp.z, float(sp.parameter), sp.multipliers))
    error, worst, count = -math.inf, math.nan, 0
    for z, lam, mu in points:
        p = with_parameter(params, where, lam)
        sol = solve_harmonic_balance(fine, np.asarray(z), p)
        if not bool(sol.converged):
            continue
        mu_fine = np.asarray(floquet_multipliers(fine, sol.z, p))
        change = float(np.max(np.abs(np.sort(np.abs(mu_fine)) - np.sort(np.abs(mu)))))
        count += 1
        if change > error:
            error, worst = change, lam
    return MultiplierError(error if count else math.nan, coarse.samples, fine.samples, count, worst)

r"""Branches of harmonic-balance solutions: continuation, Hill stability, special points.

Along a continued branch (`_continuation.trace_branch`) every point gets its four Floquet
exponents by Hill's method (one `vmap` over the branch). Special points:

- **fold** and **branch point** (a multiplier +1): located by the continuation core on its
  test functions $t_\lambda$ and $\det\binom{DR}{t^T}$ (the HB Jacobian $DR$ is singular
  exactly where $I - M$ is, $M$ the monodromy over $kT$);
- **period doubling** (a real multiplier −1): sign change of $\prod_i(1 + \mu_i)$;
- **Neimark–Sacker** (a complex pair crossing $|\mu| = 1$): sign change of
  $\prod_{i<j}(\mu_i\mu_j - 1)$, kept only when the pair that crosses is complex (not a neutral
  saddle $\mu_i\mu_j = 1$ of two reals);

the last two located by the Illinois method along the secant between the bracketing points,
each trial corrected onto the branch in the plane normal to the secant. The trivial state
$z = 0$ solves the equations for every ω; its branch points (the tongue edges, where the
branches meet it) are the sign changes of $\det DR(0; \lambda)$, refined by bisection.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._lapack import map_lapack
from .._stored import stored
from ._basis import first_harmonic
from ._continuation import trace_branch
from ._hill import floquet_exponents, multiplier_tests
from ._problem import HarmonicBalance
from ._solve import correct_on_plane, with_parameter

# Points per compiled batch of Hill exponents along a branch.
EXPONENT_BATCH = 32

KINDS = ("fold", "branch_point", "neimark_sacker", "period_doubling")


def where_omega(p):
    """The default lens: continuation in the forcing frequency ω."""
    return p.omega


@dataclasses.dataclass(frozen=True)
class HarmonicSpecialPoint:
    """A located special point: `kind` (one of `KINDS`), `parameter` (λ), `z`, first-harmonic
    amplitudes `a1`, `a2` (of the first two blocks of `z`: for a `SystemBalance` its first two
    state components), `multipliers` `(4,)` (`(n,)` for a System), `index` (between points
    `index`, `index+1` of its branch; -1 for the trivial state)."""

    kind: str
    parameter: float
    z: np.ndarray
    a1: float
    a2: float
    multipliers: np.ndarray
    index: int


class HarmonicBranch(eqx.Module):
    r"""One continued branch of HB solutions, ordered along the arclength.

    **Fields:** `parameter` `(N,)`; `z` `(N, 2(2H+1))`; `tangent` `(N, 2(2H+1)+1)`;
    `exponents` `(N, 4)` (Hill, per unit τ); `multipliers` `(N, 4)` ($e^{\lambda kT}$, by
    decreasing modulus); `stable` `(N,)`; `amplitudes` `(N, 2)` (first harmonic of $\omega/k$;
    for a `SystemBalance` of dimension n: `(N, n)` exponents, multipliers and amplitudes);
    `special_points`; `status` (why each end stopped); `problem` (the `HarmonicBalance`).
    """

    parameter: np.ndarray
    z: np.ndarray
    tangent: np.ndarray
    exponents: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    amplitudes: np.ndarray
    special_points: tuple
    status: tuple
    problem: HarmonicBalance = eqx.field(static=True)

    @property
    def X(self) -> np.ndarray:
        return np.concatenate([self.z, self.parameter[:, None]], axis=1)


@stored(static_argnames=("problem", "where"))
def _exponents_batch(problem, Z, lam, params, where):
    def one(z, lv):
        return floquet_exponents(problem, z, with_parameter(params, where, lv))

    return map_lapack(one, Z, lam)  # one eigenproblem per LAPACK call (`_lapack`)


def exponents_along(problem, Z, lam, params, where=where_omega):
    """Hill exponents `(N, 4)` at points `Z` `(N, n)`, parameter values `lam` `(N,)` (in
    batches of `EXPONENT_BATCH`, the last one padded, so that branches of any length share one
    compiled function)."""
    Z, lam = np.asarray(Z, float), np.asarray(lam, float)
    b = EXPONENT_BATCH
    size = b * max(1, -(-len(Z) // b))
    pad = size - len(Z)
    Zp = np.concatenate([Z, np.repeat(Z[-1:], pad, axis=0)])
    lp = np.concatenate([lam, np.repeat(lam[-1:], pad)])
    out = [
        np.asarray(
            _exponents_batch(
                problem, jnp.asarray(Zp[i : i + b]), jnp.asarray(lp[i : i + b]), params, where
            )
        )
        for i in range(0, size, b)
    ]
    return np.concatenate(out)[: len(Z)]


def _omegas(params, where, lam):
    lam = jnp.asarray(np.asarray(lam, float))
    return np.asarray(jax.vmap(lambda v: with_parameter(params, where, v).omega)(lam))


def _response_periods(problem, params, where, lam):
    """$kT$ at the parameter values `lam` `(N,)`."""
    if isinstance(problem, HarmonicBalance):
        return 2.0 * np.pi * problem.period / _omegas(params, where, lam)
    lam = jnp.asarray(np.asarray(lam, float))
    periods = jax.vmap(lambda v: problem.response_period(with_parameter(params, where, v)))(lam)
    return np.broadcast_to(np.asarray(periods, float), lam.shape)


def _multipliers(problem, lam_exp, params, where, lam):
    period = _response_periods(problem, params, where, lam)
    mu = np.exp(lam_exp * period[:, None])
    order = np.argsort(-np.abs(mu), axis=-1)
    return np.take_along_axis(mu, order, axis=-1)


def _illinois(g, g0, g1, tol=1e-10, max_iter=60):
    a, b, ga, gb, side = 0.0, 1.0, g0, g1, 0
    s, out = b, None
    for _ in range(max_iter):
        s = (a * gb - b * ga) / (gb - ga)
        out = g(s)
        if out is None:
            return None
        gs = out[0]
        if gs == 0.0 or abs(b - a) < tol:
            break
        if np.sign(gs) == np.sign(gb):
            b, gb = s, gs
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = s, gs
            if side == 1:
                gb *= 0.5
            side = 1
    return out


def _locate_multiplier_points(problem, X, mu, params, where):
    tests = np.asarray(multiplier_tests(jnp.asarray(mu)))
    found = []
    for k in range(len(X) - 1):
        for j, kind in ((0, "period_doubling"), (1, "neimark_sacker")):
            g0, g1 = tests[k, j], tests[k + 1, j]
            if not (np.isfinite(g0) and np.isfinite(g1)) or np.sign(g0) == np.sign(g1):
                continue
            chord = X[k + 1] - X[k]
            normal = chord / np.linalg.norm(chord)

            def g(s, j=j, k=k, chord=chord, normal=normal):
                Y, ok = correct_on_plane(
                    problem, jnp.asarray(X[k] + s * chord), jnp.asarray(normal), params, where
                )
                if not bool(ok):
                    return None
                Y = np.asarray(Y)
                lam = exponents_along(problem, Y[None, :-1], Y[None, -1], params, where)
                m = _multipliers(problem, lam, params, where, Y[None, -1])[0]
                return float(np.asarray(multiplier_tests(jnp.asarray(m)))[j]), Y, m

            out = _illinois(g, float(g0), float(g1))
            if out is None:
                continue
            _, Y, m = out
            if kind == "neimark_sacker":
                near = np.argsort(np.abs(np.abs(m) - 1.0))[:2]
                off = np.max(np.abs(np.abs(m[near]) - 1))
                if np.min(np.abs(m[near].imag)) < 1e-6 or off > 1e-3:
                    continue  # a neutral saddle, or not a crossing of the unit circle
            else:
                if np.min(np.abs(m + 1.0)) > 1e-3:
                    continue
            found.append((kind, Y, m, k))
    return found


def _special(problem, kind, Y, m, index):
    a = first_harmonic(Y[:-1], problem.harmonics)
    return HarmonicSpecialPoint(
        kind=kind,
        parameter=float(Y[-1]),
        z=np.asarray(Y[:-1]),
        a1=float(a[0]),
        a2=float(a[1]) if len(a) > 1 else float("nan"),
        multipliers=np.asarray(m),
        index=int(index),
    )


def continue_harmonic_balance(
    problem: HarmonicBalance,
    z0,
    params,
    *,
    where=where_omega,
    lam_range=(0.0, np.inf),
    direction: int = 0,
    tangent=None,
    max_step: float = 0.025,
    max_points: int = 2000,
    lam0=None,
) -> HarmonicBranch:
    r"""Continue HB solutions from `z0` in the parameter chosen by `where` (default ω).

    **Arguments:**

    - `problem`: a `HarmonicBalance` (harmonics, AFT samples, response period k).
    - `z0` `(2(2H+1),)`: a point on or near the branch at the parameter value `lam0`
      (default: the value in `params`); it is first corrected at fixed λ.
    - `params`: a `Params`; `where` a lens such as `lambda p: p.q`.
    - `lam_range`: `(lo, hi)`; `direction` (+1/−1 one side, 0 both) or a `tangent` `(n+1,)`.
    - `max_step`: largest arclength step in $(z, \lambda)$; `max_points` per side.

    **Returns:** a `HarmonicBranch` with Hill stability and located folds, branch points,
    Neimark–Sacker and period-doubling points. A side stops at the range, a closed loop, or
    where it passes through the trivial state $z = 0$.
    """
    lam0 = float(np.asarray(where(params))) if lam0 is None else float(lam0)
    curve = trace_branch(
        problem,
        z0,
        lam0,
        params,
        where=where,
        lam_range=lam_range,
        direction=direction,
        tangent=tangent,
        max_step=max_step,
        max_points=max_points,
    )
    return finish_branch(problem, curve, params, where)[0]


def finish_branch(problem, curve, params, where):
    """Hill stability and multiplier special points of a traced `Curve`; returns
    `(HarmonicBranch, curve)`."""
    X = curve.X
    lam = exponents_along(problem, X[:, :-1], X[:, -1], params, where)
    mu = _multipliers(problem, lam, params, where, X[:, -1])
    points = []
    for cp in curve.points:
        lx = exponents_along(problem, cp.X[None, :-1], cp.X[None, -1], params, where)
        m = _multipliers(problem, lx, params, where, cp.X[None, -1])[0]
        points.append(_special(problem, cp.kind, cp.X, m, cp.index))
    for kind, Y, m, k in _locate_multiplier_points(problem, X, mu, params, where):
        points.append(_special(problem, kind, Y, m, k))
    points.sort(key=lambda sp: (sp.index, sp.parameter))
    return HarmonicBranch(
        parameter=X[:, -1],
        z=X[:, :-1],
        tangent=curve.tangent,
        exponents=lam,
        multipliers=mu,
        stable=np.max(lam.real, axis=1) < 0,
        amplitudes=first_harmonic(X[:, :-1], problem.harmonics),
        special_points=tuple(points),
        status=curve.status,
        problem=problem,
    ), curve

r"""The harmonic-balance frequency response: every branch over an ω range.

Starting points come from the averaged (CxA) branches (`averaging.frequency_response_branches`,
three points on each), turned into HB coefficients by `from_cxa` and corrected at fixed ω, or
from given seeds. Each start not on a branch already traced (or on its image $z \to -z$, the
same motion half a period later) is continued both ways; at every branch point off the
trivial state the other branch is started (branch switching, `switch_depth` levels).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._lapack import map_lapack
from .._stored import stored
from ._basis import first_harmonic, from_cxa
from ._branch import HarmonicBranch, HarmonicSpecialPoint, finish_branch, where_omega
from ._continuation import switch_starts, trace_branch
from ._hill import floquet_exponents
from ._problem import HarmonicBalance
from ._solve import solve_harmonic_balance, with_parameter
from ._system import rest_solves


class HarmonicResponse(eqx.Module):
    """All HB branches found over a parameter range.

    **Fields:** `branches` (tuple of `HarmonicBranch`); `trivial_parameter`, `trivial_stable`
    (Hill stability of the trivial state $z = 0$ on a grid); `trivial_points` (its branch
    points, `HarmonicSpecialPoint`s with `index` −1); `problem`; `lam_range`.
    """

    branches: tuple
    trivial_parameter: np.ndarray
    trivial_stable: np.ndarray
    trivial_points: tuple
    problem: HarmonicBalance = eqx.field(static=True)
    lam_range: tuple = (0.0, 0.0)

    def special_points(self, unique: bool = True):
        """`(branch index, point)` for every special point; −1 marks the trivial state.

        With `unique`, a point found again on another branch (a branch point where a switched
        branch starts) is listed once, and a fold at a branch point (the tip of a pitchfork's
        switched branch, where its λ turns) is dropped in favour of the branch point.
        """
        out = [(-1, sp) for sp in self.trivial_points]
        for i, b in enumerate(self.branches):
            out += [(i, sp) for sp in b.special_points]
        if not unique:
            return out

        def same(a, b):
            return abs(a.parameter - b.parameter) < 1e-7 and np.allclose(a.z, b.z, atol=1e-6)

        bps = [sp for _, sp in out if sp.kind == "branch_point"]
        kept = []
        for i, sp in out:
            if sp.kind == "fold" and any(same(sp, bp) for bp in bps):
                continue
            if any(sp.kind == k.kind and same(sp, k) for _, k in kept):
                continue
            kept.append((i, sp))
        return kept


def _near_polyline(X, P, tol):
    A, B = P[:-1], P[1:]
    d = B - A
    u = np.clip(
        np.einsum("ij,ij->i", X[None] - A, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300),
        0.0,
        1.0,
    )
    dist = np.linalg.norm(A + u[:, None] * d - X[None], axis=1)
    return float(np.min(dist)) < tol if len(P) > 1 else float(np.linalg.norm(P[0] - X)) < tol


def on_known(X, branches, tol=1e-3):
    """Whether `X = (z, λ)` lies on one of `branches` or on its image $z \\to -z$."""
    for b in branches:
        for sign in (1.0, -1.0):
            Y = X.copy()
            Y[:-1] *= sign
            if _near_polyline(Y, b.X, tol * (1.0 + np.linalg.norm(Y))):
                return True
    return False


@stored(static_argnames=("problem", "where"))
def _trivial_at(problem, lam, params, where):
    def one(lv):
        p = with_parameter(params, where, lv)
        z0 = jnp.zeros(problem.size, dtype=jnp.result_type(float))
        s, _ = jnp.linalg.slogdet(problem.jacobian(z0, p))
        if isinstance(problem, HarmonicBalance):
            om = p.omega
        else:  # ω such that 2πk/ω is the response period
            om = 2.0 * jnp.pi * problem.period / problem.response_period(p)
        return s, floquet_exponents(problem, z0, p), om

    # two LAPACK calls per point: one point at a time (`_lapack`), never a batched pair
    return map_lapack(one, lam)


def trivial_points(problem, params, lam_range, *, where=where_omega, grid: int = 201):
    """Hill stability of $z = 0$ on a grid and its branch points (sign changes of
    $\\det DR(0)$, refined on nested grids of the same size to 1e-12)."""
    lo, hi = lam_range
    lam = np.linspace(lo, hi, grid)
    sgn, exps, _ = (np.asarray(x) for x in _trivial_at(problem, jnp.asarray(lam), params, where))
    points = []
    for k in np.flatnonzero(sgn[:-1] * sgn[1:] < 0):
        a, b = lam[k], lam[k + 1]
        mu = None
        while b - a > 1e-12 * (1 + abs(b)):
            sub = np.linspace(a, b, grid)
            out = _trivial_at(problem, jnp.asarray(sub), params, where)
            s, e, om = (np.asarray(x) for x in out)
            i = int(np.flatnonzero(s[:-1] * s[1:] <= 0)[0]) if np.any(s[:-1] * s[1:] <= 0) else 0
            a, b = sub[i], sub[i + 1]
            mu = np.exp(e[i] * 2 * np.pi * problem.period / om[i])
        points.append(
            HarmonicSpecialPoint(
                "branch_point", 0.5 * (a + b), np.zeros(problem.size), 0.0, 0.0, mu, -1
            )
        )
    return lam, np.max(exps.real, axis=1) < 0, tuple(points)


def cxa_seeds(params, lam_range, problem, per_branch: int = 3):
    """Starting points `(z, ω)` from the averaged branches (k = 1 only)."""
    from ..averaging._response import frequency_response_branches

    response = frequency_response_branches(params, lam_range[0], lam_range[1])
    seeds = []
    for b in response.branches:
        n = len(b.lam)
        for i in np.unique(np.linspace(0, n - 1, per_branch + 2)[1:-1].round().astype(int)):
            seeds.append((from_cxa(b.z[i], problem.harmonics), float(b.lam[i])))
    return seeds


def _images(problem, X):
    """The other forms of the response `X` a `SystemBalance` of period k > 1 has (shifted by
    whole forcing periods); none for the oscillator's problem."""
    return problem.images(X) if hasattr(problem, "images") else ()


def harmonic_response(
    problem: HarmonicBalance,
    params,
    lam_range,
    *,
    where=where_omega,
    seeds=None,
    max_step: float = 0.025,
    max_points: int = 2000,
    switch_depth: int = 1,
    log=None,
) -> HarmonicResponse:
    r"""Every HB branch reached from `seeds` over `lam_range`, with Hill stability.

    **Arguments:**

    - `problem`: a `HarmonicBalance`; `params`; `where` the continued leaf (default ω).
    - `lam_range`: `(lo, hi)`.
    - `seeds`: `[(z, λ), ...]` starting coefficients; default (k = 1, continuation in ω): three
      points of each averaged (CxA) branch.
    - `max_step`, `max_points`: step control; `switch_depth`: levels of branch switching.
    - `log`: optional callable receiving progress messages.

    **Returns:** a `HarmonicResponse`.
    """
    say = log or (lambda msg: None)
    lo, hi = float(lam_range[0]), float(lam_range[1])
    if seeds is None:
        if not isinstance(problem, HarmonicBalance):
            raise ValueError("a System's harmonic balance needs seeds (e.g. from `time_seed`)")
        if problem.period != 1:
            raise ValueError("CxA seeds exist for k = 1 only; give seeds for subharmonics")
        seeds = cxa_seeds(params, (lo, hi), problem)
    branches: list[HarmonicBranch] = []
    curves = []

    def add(curve, depth):
        branch, curve = finish_branch(problem, curve, params, where)
        branches.append(branch)
        curves.append((curve, depth))
        say(
            f"branch {len(branches) - 1}: {len(branch.parameter)} points, "
            f"{branch.parameter.min():.4f}..{branch.parameter.max():.4f}"
        )

    for z, lv in seeds:
        p = with_parameter(params, where, lv)
        sol = solve_harmonic_balance(problem, z, p)
        z = np.asarray(sol.z)
        X = np.concatenate([z, [lv]])
        if not bool(sol.converged) or np.max(first_harmonic(z, problem.harmonics)) < 1e-6:
            continue
        if on_known(X, branches) or any(on_known(Y, branches) for Y in _images(problem, X)):
            continue
        try:
            curve = trace_branch(
                problem,
                z,
                lv,
                p,
                where=where,
                lam_range=(lo, hi),
                max_step=max_step,
                max_points=max_points,
            )
        except ValueError:
            continue
        add(curve, 0)
    i = 0
    while i < len(curves):
        curve, depth = curves[i]
        i += 1
        if depth >= switch_depth:
            continue
        for cp in curve.points:
            if cp.kind != "branch_point" or np.linalg.norm(cp.X[:-1]) < 1e-6:
                continue
            for Xs, ts in switch_starts(problem, cp, params, where=where, max_step=max_step):
                if on_known(np.asarray(Xs), branches) or any(
                    on_known(Y, branches) for Y in _images(problem, Xs)
                ):
                    continue
                try:
                    new = trace_branch(
                        problem,
                        Xs[:-1],
                        Xs[-1],
                        params,
                        where=where,
                        lam_range=(lo, hi),
                        tangent=ts,
                        max_step=max_step,
                        max_points=max_points,
                    )
                except ValueError:
                    continue
                add(new, depth + 1)
    if isinstance(problem, HarmonicBalance) or rest_solves(
        problem, with_parameter(params, where, 0.5 * (lo + hi))
    ):
        tl, ts, tp = trivial_points(problem, params, (lo, hi), where=where)
    else:  # a forced System: the rest state is no solution
        tl, ts, tp = np.zeros(0), np.zeros(0, bool), ()
    return HarmonicResponse(
        branches=tuple(branches),
        trivial_parameter=tl,
        trivial_stable=ts,
        trivial_points=tp,
        problem=problem,
        lam_range=(lo, hi),
    )

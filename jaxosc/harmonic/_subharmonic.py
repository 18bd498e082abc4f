r"""Subharmonic branches: responses of period $2kT$ started without given seeds.

A solution of period $kT$ is also one of period $2kT$: in the doubled basis (harmonics of
$\Omega/2$, `doubled`) it occupies the even harmonics only (`embed`). The doubled Jacobian
then splits into an even and an odd block (a product of even harmonics maps odd ones to odd
ones), and the odd block is singular exactly where a Floquet multiplier over $kT$ is −1: at a
**period-doubling** point of the $kT$ branch, and at a $2kT$ **tongue edge** of the trivial
state $z = 0$. At such a point the branch of period $2kT$ leaves along the odd null vector
$\varphi$ (a pitchfork in the doubled problem: the halves $\pm\varphi$ are the same motion
shifted by $kT$). `subharmonic_starts` returns the points and directions; `subharmonic_response`
continues each with the project's continuation core from $X^* + h(\varphi, 0)$, corrected in
the hyperplane normal to $\varphi$: it cannot fall back onto the $kT$ branch, whose odd part is
zero, and, unlike the doubling point itself, is a regular point of the pseudo-arclength
system.
"""

import numpy as np

from ._basis import first_harmonic, size
from ._branch import finish_branch, where_omega
from ._continuation import trace_branch
from ._problem import HarmonicBalance, default_samples
from ._response import HarmonicResponse, on_known, trivial_points
from ._solve import linearise, with_parameter


def doubled(problem: HarmonicBalance, *, friction: bool | None = None) -> HarmonicBalance:
    """The problem of period $2k$: $2H$ harmonics of $\\Omega/2$ (the same harmonics of ω and
    more), $2N$ samples (the same resolution per excitation period)."""
    samples = 2 * problem.samples
    if friction is not None:
        samples = max(samples, default_samples(2 * problem.harmonics, friction, 2 * problem.period))
    return HarmonicBalance(
        harmonics=2 * problem.harmonics,
        samples=samples,
        period=2 * problem.period,
        model=problem.model,
        dof=problem.dof,
    )


def embed(z, harmonics: int) -> np.ndarray:
    """Coefficients of $H$ harmonics of Ω as $2H$ harmonics of Ω/2 (harmonic $h \\to 2h$)."""
    z = np.asarray(z, dtype=float)
    m0, m1 = size(harmonics), size(2 * harmonics)
    c = z.reshape(z.shape[:-1] + (-1, m0))
    out = np.zeros(c.shape[:-1] + (m1,))
    out[..., 0] = c[..., 0]
    for h in range(1, harmonics + 1):
        out[..., 4 * h - 1], out[..., 4 * h] = c[..., 2 * h - 1], c[..., 2 * h]
    return out.reshape(z.shape[:-1] + (-1,))


def odd_mask(problem: HarmonicBalance) -> np.ndarray:
    """Which unknowns of `problem` are odd harmonics, `(n,)` bool."""
    j = np.concatenate([[0], np.repeat(np.arange(1, problem.harmonics + 1), 2)])
    return np.tile(j % 2 == 1, problem.dof)


def odd_null_vector(problem2: HarmonicBalance, z2, lam, params, where=where_omega):
    """`(phi, ratio_odd, ratio_even)`: the unit null vector of the odd block of $DR$ at an even
    point `z2` of the doubled problem (zeros on the even harmonics), and the smallest singular
    value over the largest of the odd and of the even block."""
    import jax.numpy as jnp

    X = jnp.asarray(np.concatenate([np.asarray(z2, float), [float(lam)]]))
    _, DR = linearise(problem2, X, params, where)
    J = np.asarray(DR)[:, :-1]
    odd = odd_mask(problem2)
    _, so, vt = np.linalg.svd(J[np.ix_(odd, odd)])
    se = np.linalg.svd(J[np.ix_(~odd, ~odd)], compute_uv=False)
    phi = np.zeros(J.shape[0])
    phi[odd] = vt[-1]
    return phi, float(so[-1] / so[0]), float(se[-1] / se[0])


def subharmonic_starts(
    problem, params, lam_range, *, response=None, where=where_omega, step: float = 5e-3
):
    """`(problem2, starts, trivial)`: the doubled problem, starting points
    `[(X, tangent, origin)]` of branches of period $2k$ (`origin`: "period_doubling" or
    "tongue_edge") — the period-doubling points of `response` (a `HarmonicResponse` of
    `problem`, optional) and the tongue edges of $z = 0$ in the doubled problem whose null
    vector is odd — and `trivial_points` of the doubled problem. Each start lies `step` along
    the odd null vector from its point (the corrector puts it onto the new branch)."""
    problem2 = doubled(problem)
    starts = []
    points = []
    if response is not None:
        points += [
            (sp, embed(sp.z, problem.harmonics), "period_doubling")
            for _, sp in response.special_points()
            if sp.kind == "period_doubling"
        ]
    trivial = trivial_points(problem2, params, lam_range, where=where)
    points += [(sp, np.zeros(problem2.size), "tongue_edge") for sp in trivial[2]]
    for sp, z2, origin in points:
        phi, r_odd, r_even = odd_null_vector(problem2, z2, sp.parameter, params, where)
        if not r_odd < min(1e-6, r_even):
            continue  # the even block is the singular one: a kT point, not a doubling
        # the start a step h along phi: at the doubling point itself the pseudo-arclength
        # system is singular (a pitchfork), on the new branch beside it it is not
        t = np.concatenate([phi, [0.0]])
        X = np.concatenate([z2, [sp.parameter]]) + step * t
        starts.append((X, t, origin))
    return problem2, starts, trivial


def subharmonic_response(
    problem: HarmonicBalance,
    params,
    lam_range,
    *,
    response=None,
    where=where_omega,
    max_step: float = 0.025,
    max_points: int = 2000,
    log=None,
) -> HarmonicResponse:
    r"""Branches of period $2k$ of `problem` ($k$ its period) over `lam_range`, started at the
    period-doubling points of `response` (a `HarmonicResponse` of `problem`) and at the
    tongue edges of $z = 0$ of period $2kT$ (`subharmonic_starts`). **Returns:** a
    `HarmonicResponse` of the doubled problem (`doubled(problem)`: $2H$ harmonics of Ω/2).
    """
    say = log or (lambda msg: None)
    lo, hi = float(lam_range[0]), float(lam_range[1])
    problem2, starts, (tl, ts, tp) = subharmonic_starts(
        problem, params, (lo, hi), response=response, where=where
    )
    branches = []
    for X, t, origin in starts:
        if on_known(X, branches):
            continue
        p = with_parameter(params, where, X[-1])
        try:
            curve = trace_branch(
                problem2,
                X[:-1],
                X[-1],
                p,
                where=where,
                lam_range=(lo, hi),
                tangent=t,
                max_step=max_step,
                max_points=max_points,
            )
        except ValueError:
            continue
        if np.max(first_harmonic(curve.X[:, :-1], problem2.harmonics)) < 1e-8:
            continue
        branch, _ = finish_branch(problem2, curve, params, where)
        branches.append(branch)
        say(
            f"period-{problem2.period} branch {len(branches) - 1} from a {origin} at "
            f"{X[-1]:.5f}: {len(branch.parameter)} points, "
            f"{branch.parameter.min():.4f}..{branch.parameter.max():.4f}"
        )
    return HarmonicResponse(
        branches=tuple(branches),
        trivial_parameter=tl,
        trivial_stable=ts,
        trivial_points=tp,
        problem=problem2,
        lam_range=(lo, hi),
    )

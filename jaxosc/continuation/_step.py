r"""One step of a continuation: its settings, the tangent, and the correction onto the branch.

`Settings` and these pieces are shared by the drivers (`_core.py`) and the root search for
special points (`_special.py`), which corrects its trials onto the branch with `probe`.
"""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ._problem import problem_jit


@dataclasses.dataclass(frozen=True)
class Settings:
    """Step control of a continuation (hashable, static).

    **Fields:** `step` (initial arclength step), `min_step`, `max_step`, `grow` (factor after
    an easy correction, at most `easy` iterations), `max_newton` (corrector iterations),
    `min_cos` (smallest cosine between consecutive tangents), `max_correction` (largest
    distance of the corrected point from the predictor, in steps), `max_advance` (largest
    distance from the previous point, in steps; both distances are checked by both drivers,
    `accept_step`, and `math.inf` turns either off), `rtol`, `atol` (corrector tolerances),
    `chunk` (attempts per compiled call); special points: `locate_tol + locate_rtol·s` (width
    of the final bracket on an interval of arclength s), `locate_steps` (root-search
    iterations), `noise` (a sign change counts only when one of the two values exceeds it),
    `keep_unlocated` (what a failed trial of the search means, see `locate_special_points`).
    """

    step: float = 0.01
    min_step: float = 1e-7
    max_step: float = 0.025
    grow: float = 1.4
    easy: int = 4
    max_newton: int = 12
    min_cos: float = 0.98
    max_correction: float = 0.5
    max_advance: float = math.inf
    rtol: float = 1e-11
    atol: float = 1e-12
    chunk: int = 32
    locate_tol: float = 1e-13
    locate_rtol: float = 1e-13
    locate_steps: int = 80
    noise: float = 0.0
    keep_unlocated: bool = False


ContinuationSettings = Settings  # the package-level name


def accept_step(converged, iterations, correction, advance, cos, h, settings: Settings, xp=jnp):
    r"""The step control of both continuation drivers: accept the corrected point or not, and
    the next step.

    **Arguments:** `converged` (the corrector's flag), `iterations` (its Newton iterations),
    `correction` $= \|Y - (X + h t)\|$ (corrected point from predictor), `advance`
    $= \|Y - X\|$ (from the previous point), `cos` $= t_{new}\cdot t$ (consecutive tangents;
    pass $-\infty$ where the corrector failed and no tangent was computed), the step `h`,
    `settings`; `xp`: `jax.numpy` (traced, the compiled driver) or `numpy` (the host driver).

    A point is accepted when the corrector converged, `cos > min_cos`, `correction <
    max_correction·h + 10·atol` and `advance < max_advance·h` (`math.inf` turns either
    distance check off). After an accepted point the step grows by `grow` (at most
    `max_step`) when the corrector took at most `easy` iterations, else stays; after a refused
    one it halves.

    **Returns:** `(accepted, next step, dead)`, `dead` where the next step is below
    `min_step` (the side ends).
    """
    ok = (
        converged
        & (cos > settings.min_cos)
        & (correction < settings.max_correction * h + 10 * settings.atol)
        & (advance < settings.max_advance * h)
    )
    easy = iterations <= settings.easy
    grown = xp.where(easy, xp.minimum(h * settings.grow, settings.max_step), h)
    h_new = xp.where(ok, grown, 0.5 * h)
    return ok, h_new, h_new < settings.min_step


def _tangent(DH, t_prev):
    M = jnp.concatenate([DH, t_prev[None, :]], axis=0)
    rhs = jnp.zeros(DH.shape[1], DH.dtype).at[-1].set(1.0)
    t = jnp.linalg.solve(M, rhs)
    return t / jnp.linalg.norm(t)


def tangent_host(DH, previous=None, sign=1.0) -> np.ndarray:
    """Unit null vector of $DR$ `(n, n+1)` on the host, oriented along `previous` (or with
    the sign of its value component = `sign`)."""
    A = np.asarray(DH)
    if previous is not None:
        rhs = np.zeros(A.shape[0] + 1)
        rhs[-1] = 1.0
        try:
            t = np.linalg.solve(np.vstack([A, previous[None]]), rhs)
        except np.linalg.LinAlgError:
            t = np.linalg.svd(A)[2][-1]
        t = t / np.linalg.norm(t)
        return t if np.dot(t, previous) >= 0 else -t
    t = np.linalg.svd(A)[2][-1]
    return t if np.sign(t[-1] or 1.0) == np.sign(sign) else -t


@problem_jit("settings")
def _project(Xp, normal, t_orient, params, *, problem, settings: Settings):
    """Correct `Xp` onto the branch in the hyperplane normal to `normal` through `Xp`."""
    Y, ok, _, J = problem.correct(Xp, normal, params, settings)
    t = _tangent(problem.extended(J), t_orient)
    return Y, t, ok, problem.stable(J), problem.test_functions(J, t), J


def probe(problem, X0, t0, s, params, settings: Settings):
    """The branch point at projected arclength `s` from `X0` along `t0`: `(X, t, ok, stable,
    tests, J)` (host arrays for host problems)."""
    if not problem.compiled:
        X0, t0 = np.asarray(X0), np.asarray(t0)
        X, ok, _, J = problem.correct(X0 + s * t0, t0, params, settings)
        if not ok:
            return X, t0, False, False, None, J
        t = tangent_host(problem.extended(J), t0)
        return X, t, True, problem.stable(J), problem.test_functions(J, t), J
    # the predictor on the host: no eager device operations (each one a compiled program)
    X0, t0 = np.asarray(X0), np.asarray(t0)
    return _project(X0 + np.float64(s) * t0, t0, t0, params, problem=problem, settings=settings)


@problem_jit()
def _linearise(X, params, *, problem):
    return problem.linearise(X, params)


def segment_distance(P, A, B):
    d = B - A
    u = np.clip(np.dot(P - A, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(A + u * d - P))

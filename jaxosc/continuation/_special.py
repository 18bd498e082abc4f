r"""Special points on continued branches: the one root search, location, branch switching.

Where a test function recorded along a branch changes sign between two points, the point is
located by `illinois` (regula falsi, Illinois variant) on the arclength $s$ along the earlier
point's tangent, each trial point corrected onto the branch in the hyperplane normal to the
tangent (the same projection as a continuation step), until the bracket is
`locate_tol + locate_rtol·s` wide. The problem then classifies the zero (`special_point`:
kind, condition residual, or rejection). Kinds a problem lists in `singular_kinds` are located
by the problem's own extended system instead: for equilibria, branch points by Newton on
Moore's system (the pseudo-arclength corrector is singular there, so a search along the branch
would stall).

At a simple branch point of equilibria the other branch is tangent to the null vector of $DF$
orthogonal to the current tangent; both of its halves are started from there
(`branch_switch_starts`). Starts already on a known branch are recognised by `on_branch`.
"""

import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ._branch import Branch, SpecialPoint
from ._problem import as_problem, problem_jit, singular_ratio
from ._stability import eigenvalues
from ._step import Settings, _linearise, _project, probe, segment_distance


def illinois(g, a, b, ga, gb, *, tol, max_steps, best=None, polish=False):
    """Root of a scalar function on `[a, b]`, `ga = g(a)` and `gb = g(b)` of opposite signs,
    by the Illinois variant of regula falsi (the retained end's value is halved when the same
    end is kept twice).

    **Arguments:** `g(s)` → `(value, payload)`, or None where it cannot be evaluated (the
    search stops there); `tol` (stop when the bracket is this narrow), `max_steps`; `best`
    (returned when nothing better was evaluated); `polish` (one more secant evaluation in the
    final bracket).

    **Returns:** `(s, payload)` of the last evaluation (or `best`).
    """
    side = 0
    for _ in range(max_steps):
        if abs(b - a) <= tol or gb == ga:
            break
        s = b - gb * (b - a) / (gb - ga)
        if not a < s < b:
            s = 0.5 * (a + b)
        out = g(s)
        if out is None:
            return best
        best = (s, out[1])
        gs = out[0]
        if gs == 0.0:
            return best
        if np.sign(gs) == np.sign(gb):
            b, gb = s, gs
            if side == 1:
                ga *= 0.5
            side = 1
        else:
            a, ga = s, gs
            if side == -1:
                gb *= 0.5
            side = -1
    else:
        return best
    if polish and gb != ga:
        s = b - gb * (b - a) / (gb - ga)
        out = g(s)
        if out is not None:
            best = (s, out[1])
    return best


def locate_special_points(
    problem,
    branch: Branch,
    params,
    *,
    where=None,
    settings: Settings = Settings(),
    period: int = 1,
    locate: bool = True,
    steps=None,
) -> tuple:
    """Locate the special points between consecutive points of `branch`.

    Each sign change of a test function (finite values, one of them above `settings.noise`)
    is refined by `illinois` along the arclength (each trial corrected onto the branch). A
    trial whose correction fails: with `settings.keep_unlocated` the search stops and keeps
    its last converged trial (the later point where none converged, or when `locate` is
    False); without it the search goes on and the point is dropped unless its last trial
    converged. `problem` may be a flow
    (equilibria, lens `where`). `steps` `(N-1,)`: the predictor steps that led to each next
    point, the arclength of each interval (default: the projection of the interval on the
    earlier tangent, the same up to the corrector's round-off).

    **Returns:** a tuple of `SpecialPoint`, ordered along the branch.
    """
    problem = as_problem(problem, where)
    X, T, tests = branch.X, branch.tangent, branch.tests
    singular = problem.singular_kinds
    found = []
    for k in range(len(X) - 1):
        s1 = float(np.dot(T[k], X[k + 1] - X[k]) if steps is None else steps[k])
        if not s1 > 0:
            continue
        for j, kind in enumerate(problem.test_kinds):
            g0, g1 = float(tests[k, j]), float(tests[k + 1, j])
            if not (np.isfinite(g0) and np.isfinite(g1)) or np.sign(g0) == np.sign(g1):
                continue
            if max(abs(g0), abs(g1)) <= settings.noise:
                continue
            if kind in singular:
                sp = locate_branch_point(problem, params, settings, X, T, k, g0, g1)
                if sp is not None:
                    found.append(sp)
                continue

            keep = settings.keep_unlocated

            def g(s, j=j, k=k, keep=keep):
                Y, t, ok, _, te, J = probe(problem, X[k], T[k], s, params, settings)
                if not bool(ok) and keep:
                    return None
                return float(np.asarray(te)[j]), (np.asarray(Y), np.asarray(t), J, bool(ok))

            first = g(s1) if locate else None
            if first is None:
                Y, t, J, ok = X[k + 1], T[k + 1], None, True
            else:
                gb = first[0] if first[1][3] else g1
                _, (Y, t, J, ok) = illinois(
                    g,
                    0.0,
                    s1,
                    g0,
                    gb,
                    best=(s1, first[1]),
                    tol=settings.locate_tol + settings.locate_rtol * s1,
                    max_steps=settings.locate_steps,
                )
            if not ok:
                continue
            if J is None:
                J = np.asarray(_linearise_any(problem, Y, params))
            sp = problem.special_point(j, Y, t, J, T[k], T[k + 1], k, period=period)
            if sp is not None:
                found.append(sp)
    return tuple(found)


def _linearise_any(problem, X, params):
    if problem.compiled:
        return _linearise(np.asarray(X), params, problem=problem)
    return problem.linearise(X, params)


@problem_jit("settings")
def _moore(X, psi, params, *, problem, settings: Settings):
    r"""Newton on Moore's system $\{F(X) + \mu\psi = 0,\ DF(X)^T\psi = 0,\ \psi\cdot\psi = 1\}$
    for $(X, \mu, \psi)$, regular at a simple branch point (where $\mu = 0$), although the
    pseudo-arclength corrector is singular there."""
    m = X.shape[0]

    def G(Y, args):
        Xy, mu, v = Y[:m], Y[m], Y[m + 1 :]
        f, pullback = jax.vjp(lambda x: problem.H(x, args), Xy)
        return jnp.concatenate([f + mu * v, pullback(v)[0], (jnp.dot(v, v) - 1.0)[None]])

    solver = optx.Newton(rtol=settings.rtol, atol=settings.atol, linear_solver=lx.LU())
    Y0 = jnp.concatenate([X, jnp.zeros(1, X.dtype), psi])
    sol = optx.root_find(G, solver, Y0, params, max_steps=4 * settings.max_newton, throw=False)
    Y = sol.value
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(Y))
    return Y[:m], ok, problem.linearise(Y[:m], params)


def locate_branch_point(problem, params, settings, X, T, k, g0, g1):
    """A branch point of equilibria between points `k`, `k+1`, by Newton on Moore's system."""
    n = X.shape[1] - 1
    f = g0 / (g0 - g1)
    guess = X[k] + f * (X[k + 1] - X[k])
    DH = np.asarray(_linearise(guess, params, problem=problem))
    psi = np.linalg.svd(DH[:, :n])[0][:, -1]
    Y, ok, DH = _moore(guess, psi, params, problem=problem, settings=settings)
    Y, DH = np.asarray(Y), np.asarray(DH)
    step = np.linalg.norm(X[k + 1] - X[k])
    if not bool(ok) or segment_distance(Y, X[k], X[k + 1]) > 0.5 * step + 1e-9:
        return None
    t = T[k] + f * (T[k + 1] - T[k])
    t = t / np.linalg.norm(t)
    J = DH[:, :n]
    return SpecialPoint(
        kind="branch_point",
        value=float(Y[-1]),
        state=Y[:-1],
        tangent=t,
        eigenvalues=eigenvalues(J),
        check=singular_ratio(J),
        index=k,
        jacobian=DH,
        amplitude_of=problem.amplitude_map,
    )


def switch_direction(DR, tangent):
    """At a simple branch point, the unit direction of the other branch: within the (near)
    two-dimensional null space of $DR$ `(n, n+1)`, orthogonal to the current `tangent`.
    **Returns:** `(n+1,)`."""
    _, _, vt = np.linalg.svd(np.asarray(DR))
    t = tangent / np.linalg.norm(tangent)
    cands = [v - np.dot(v, t) * t for v in vt[-2:]]
    psi = max(cands, key=np.linalg.norm)
    return psi / np.linalg.norm(psi)


def switch_directions(bp: SpecialPoint):
    """`switch_direction` at a located branch point of equilibria ($DF$ and the tangent)."""
    return switch_direction(bp.jacobian, bp.tangent)


def branch_switch_starts(
    problem,
    bp: SpecialPoint,
    params,
    *,
    where=None,
    h: float = 5e-3,
    settings: Settings = Settings(),
) -> list:
    """Starting points `(X, t)` on both halves of the other branch through `bp`.

    The predictor $X^* \\pm h\\psi$ is corrected in the hyperplane normal to ψ; a correction
    that falls back onto the original branch (its offset along the old tangent is not small
    compared with h) is discarded.
    """
    problem = as_problem(problem, where)
    psi = switch_directions(bp)
    Xb = np.concatenate([bp.state, [bp.value]])
    starts = []
    for sign in (1.0, -1.0):
        d = sign * psi
        Y, t, ok, *_ = _project(Xb + h * d, d, d, params, problem=problem, settings=settings)
        Y, t = np.asarray(Y), np.asarray(t)
        if bool(ok) and abs(np.dot(Y - Xb, bp.tangent)) < 0.5 * h:
            starts.append((Y, t))
    return starts


def on_branch(
    X,
    branch: Branch,
    params,
    problem,
    *,
    where=None,
    symmetric: bool = False,
    tol: float = 1e-6,
    settings: Settings = Settings(),
) -> bool:
    """Whether the point `X = (x, value)` lies on `branch` (with `symmetric`: or on its image
    $x \\to -x$). The nearest branch point is projected onto the branch at `X`'s arclength,
    so the answer does not depend on the spacing of the stored points."""
    problem = as_problem(problem, where)
    X = np.asarray(X, dtype=float)
    BX = branch.X
    for sign in (1.0, -1.0) if symmetric else (1.0,):
        P = X.copy()
        P[:-1] *= sign
        dist = np.linalg.norm(BX - P, axis=1)
        k = int(np.argmin(dist))
        if dist[k] > 4 * settings.max_step:
            continue
        for kk in {max(k - 1, 0), k, min(k + 1, len(BX) - 1)}:
            s = float(np.dot(branch.tangent[kk], P - BX[kk]))
            # only within the traced extent: beyond an end the curve may go on (through a
            # branch point, say) into a part this branch does not contain
            back = np.linalg.norm(BX[kk] - BX[kk - 1]) if kk > 0 else 0.0
            ahead = np.linalg.norm(BX[kk + 1] - BX[kk]) if kk + 1 < len(BX) else 0.0
            if not (-back - 1e-9 <= s <= ahead + 1e-9):
                continue
            Y, *_ = probe(problem, BX[kk], branch.tangent[kk], s, params, settings)
            if np.linalg.norm(np.asarray(Y) - P) < tol * (1 + np.linalg.norm(P)):
                return True
    return False

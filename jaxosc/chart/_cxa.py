r"""Curves of special points of the CxA slow flow in two parameters (ω and one more).

Each curve is the solution curve of a defining system continued by the core's host loop
(`continuation/_codim1.py`), its unknowns $y$ ending with the first plane parameter and its
value the second:

- *fold*: $y = (z, a)$, $G = (F(z), g)$ with $g$ the bordered test function of $D_zF$
  (`_sensitivity.bordered_test`, borders the singular vectors of the last refresh);
- *Hopf*: the same with the bialternate product $2D_zF \odot I$ (singular where two
  eigenvalues sum to zero); the parts where the pair is real (a neutral saddle, $\lambda_1
  \lambda_2 < 0$) are dropped, their meeting points with the Hopf parts reported as
  Bogdanov–Takens points;
- *branch point* of a symmetric branch (case B, equal carts: the slow flow commutes with
  $S: (A_1, A_2) \to (-A_2, -A_1)$): on the invariant subspace $z = B_s s$, $G = (B_s^T F,
  g)$ with $g$ the bordered test of the antisymmetric block $B_a^T D_zF B_a$ (a regular root:
  the pitchfork of the full system is not one of the fold system);
- *tongue edge* of the trivial state $A = 0$ (a root without friction): $y = (a)$,
  $G = \det D_zF(0)$, the equation `trivial_branch_points` solves at fixed second parameter.

Seeds are the special points `frequency_response_branches` finds at a few values of the
second parameter.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._stored import stored
from ..averaging._response import cxa_problem, frequency_response_branches
from ..continuation._codim1 import DefiningProblem, trace_curve
from ..continuation._core import segment_distance
from ..continuation._curves import Codim2Point, Curve
from ..continuation._sensitivity import bialternate, bordered_test
from ._rest import _set, curve_settings

_R2 = 1.0 / np.sqrt(2.0)
SYMMETRIC = ((_R2, 0.0), (0.0, _R2), (-_R2, 0.0), (0.0, -_R2))  # A1 = -A2
ANTISYMMETRIC = ((_R2, 0.0), (0.0, _R2), (_R2, 0.0), (0.0, _R2))  # A1 = A2


class CxaDefining(eqx.Module):
    r"""The defining system of one kind of CxA curve, `G(y, b, (params, border_b, border_c))`.

    **Fields:** `kind` (`"fold"`, `"hopf"`, `"branch_point"`, `"tongue_edge"`); `friction`
    (the CxA friction averaging); `names` (the plane, `(a, b)`)."""

    kind: str = eqx.field(static=True)
    friction: str = eqx.field(static=True)
    names: tuple = eqx.field(static=True)

    def params(self, a, b, params):
        return _set(_set(params, self.names[0], a), self.names[1], b)

    def state(self, y):
        """The slow-flow state $z$ `(4,)` of the unknowns `y` (without the plane parameter)."""
        if self.kind == "tongue_edge":
            return jnp.zeros(4, dtype=y.dtype)
        if self.kind == "branch_point":
            return jnp.asarray(SYMMETRIC, dtype=y.dtype) @ y[:2]
        return y[:4]

    def matrix(self, y, b, params):
        flow = cxa_problem(self.friction).flow
        p = self.params(y[-1], b, params)
        J = jax.jacfwd(flow)(self.state(y), p)
        if self.kind == "hopf":
            return bialternate(J)
        if self.kind == "branch_point":
            Ba = jnp.asarray(ANTISYMMETRIC, dtype=J.dtype)
            return Ba.T @ J @ Ba
        return J

    def __call__(self, y, b, args):
        params, bb, cc = args
        if self.kind == "tongue_edge":
            return jnp.linalg.det(self.matrix(y, b, params))[None]
        flow = cxa_problem(self.friction).flow
        F = flow(self.state(y), self.params(y[-1], b, params))
        if self.kind == "branch_point":
            F = jnp.asarray(SYMMETRIC, dtype=F.dtype).T @ F
        g = bordered_test(self.matrix(y, b, params), bb, cc)
        return jnp.concatenate([F, g[None]])


@stored(static_argnames=("fn",))
def _matrix(fn, y, b, params):
    return fn.matrix(y, b, params)


@stored(static_argnames=("fn",))
def _jacobians(fn, Y, B, params):
    flow = cxa_problem(fn.friction).flow
    return jax.vmap(lambda y, b: jax.jacfwd(flow)(fn.state(y), fn.params(y[-1], b, params)))(Y, B)


def _borders(fn, X, params):
    M = np.asarray(_matrix(fn, jnp.asarray(X[:-1]), X[-1], params))
    U, _, Vt = np.linalg.svd(M)
    return U[:, -1], Vt[-1]


def is_symmetric(params, friction: str = "sign") -> bool:
    r"""Whether the slow flow commutes with $S: (A_1, A_2) \to (-A_2, -A_1)$ at `params`
    (equal carts, as case B), checked at a few random states."""
    flow = cxa_problem(friction).flow
    S = np.array([[0, 0, -1, 0], [0, 0, 0, -1], [-1, 0, 0, 0], [0, -1, 0, 0]], float)
    rng = np.random.default_rng(0)
    for z in 0.3 * rng.standard_normal((3, 4)):
        lhs = np.asarray(flow(jnp.asarray(S @ z), params))
        rhs = S @ np.asarray(flow(jnp.asarray(z), params))
        if not np.allclose(lhs, rhs, rtol=1e-12, atol=1e-13):
            return False
    return True


def _seeds(params, names, box, levels, friction):
    """Special points of `frequency_response_branches` at a few values of the plane's other
    parameter: `[(kind, z, (a, b))]`."""
    iw = names.index("omega")
    other = names[1 - iw]
    lo, hi = (box[0], box[1]) if iw == 0 else (box[2], box[3])
    olo, ohi = (box[2], box[3]) if iw == 0 else (box[0], box[1])
    out = []
    for f in levels:
        v = olo + f * (ohi - olo)
        p = params.replace(**{other: float(v)})
        try:
            resp = frequency_response_branches(p, lo, hi, friction=friction)
        except InputError:
            continue
        for _, sp in resp.special_points():
            w = float(sp.value)
            point = (w, v) if iw == 0 else (v, w)
            out.append((sp.kind, np.asarray(sp.state, dtype=float), point))
    return out


def _known(point, z, curves, tol):
    for X, Z in curves:
        P = X[:, -2:]
        for k in range(len(P) - 1):
            if segment_distance(np.asarray(point), P[k], P[k + 1]) < tol:
                d = min(np.linalg.norm(Z[k] - z), np.linalg.norm(Z[k] + z))
                if d < 0.05:
                    return True
    return False


def _hopf_parts(fn, X, params, status):
    """Split a Hopf curve where its pair turns real: `(parts, bt_points)`."""
    J = np.asarray(_jacobians(fn, jnp.asarray(X[:, :-1]), jnp.asarray(X[:, -1]), params))
    ev = np.linalg.eigvals(J)
    kappa = np.empty(len(X))
    for i, e in enumerate(ev):
        n = len(e)
        _, a, b = min((abs(e[a] + e[b]), a, b) for a in range(n) for b in range(a + 1, n))
        kappa[i] = (e[a] * e[b]).real
    bts, parts, start = [], [], None
    for i in range(len(X)):
        if kappa[i] > 0 and start is None:
            start = i
        if i > 0 and np.sign(kappa[i]) != np.sign(kappa[i - 1]):
            f = kappa[i - 1] / (kappa[i - 1] - kappa[i])
            bts.append(X[i - 1, -2:] + f * (X[i, -2:] - X[i - 1, -2:]))
        if (kappa[i] <= 0 or i == len(X) - 1) and start is not None:
            stop = i + 1 if kappa[i] > 0 else i
            if stop - start >= 2:
                ends = (
                    status[0] if start == 0 else "bogdanov_takens",
                    status[1] if stop == len(X) else "bogdanov_takens",
                )
                parts.append((X[start:stop], ends))
            start = None
    return parts, bts


def _cusps(X, source, kind):
    """Cusps of a fold curve: interior points where the curve's speed in the plane nearly
    vanishes against its speed in state space (a local minimum below 0.1)."""
    if len(X) < 5:
        return []
    d = X[2:] - X[:-2]
    r = np.linalg.norm(d[:, -2:], axis=1) / np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    out = []
    for k in range(1, len(r) - 1):
        if r[k] < 0.1 and r[k] <= r[k - 1] and r[k] <= r[k + 1]:
            out.append(Codim2Point("cusp", X[k + 1, -2:].copy(), source, f"on a {kind} curve"))
    return out


def cxa_curves(
    params,
    names,
    box,
    *,
    friction: str = "sign",
    levels=(0.1, 0.3, 0.55, 0.8, 0.98),
    max_points: int = 400,
    progress=None,
) -> tuple:
    r"""Fold, Hopf, branch-point and tongue-edge curves of the CxA slow flow in the window.

    **Arguments:** `params` (a `Params`); `names` (the plane, one of them `"omega"`); `box`
    `(a0, a1, b0, b1)`; `friction` (CxA averaging); `levels` (fractions of the other
    parameter's range where `frequency_response_branches` gives the seeds); `max_points` per
    side; `progress(n)` per accepted point.

    **Returns:** `(curves, codim2)`: tuples of `Curve` (`source="cxa"`, `states` the slow-flow
    state $z$ at each point) and `Codim2Point`.
    """
    names = tuple(names)
    if "omega" not in names:
        return (), ()
    settings = curve_settings(box)
    scale = max(box[1] - box[0], box[3] - box[2])
    box = tuple(float(v) for v in box)
    symmetric = is_symmetric(params, friction)
    traced = {k: [] for k in ("fold", "hopf", "branch_point", "tongue_edge")}
    curves, codim2 = [], []
    for kind, z, point in _seeds(params, names, box, levels, friction):
        trivial = not np.any(z)
        if kind == "branch_point":
            if trivial:
                kind = "tongue_edge"
            elif not symmetric or np.linalg.norm(np.asarray(ANTISYMMETRIC).T @ z) > 1e-6:
                continue  # a branch point off the symmetric branch: not followed here
        if _known(point, z, traced[kind], 2e-3 * scale):
            continue
        fn = CxaDefining(kind=kind, friction=friction, names=names)
        if kind == "tongue_edge":
            y0 = np.array([point[0]])
        elif kind == "branch_point":
            y0 = np.append(np.asarray(SYMMETRIC).T @ z, point[0])
        else:
            y0 = np.append(z, point[0])
        m = {"tongue_edge": 1, "branch_point": 2}.get(kind, 6 if kind == "hopf" else 4)
        bb, cc = np.ones(m) / np.sqrt(m), np.ones(m) / np.sqrt(m)
        args = (params, jnp.asarray(bb), jnp.asarray(cc))
        if kind != "tongue_edge":
            bb, cc = _borders(fn, np.append(y0, point[1]), params)
            args = (params, jnp.asarray(bb), jnp.asarray(cc))
        zero = {"fold": 4, "hopf": 4, "branch_point": 2}.get(kind, 0)
        problem = DefiningProblem(
            G=fn, box=box, refresh=0 if kind == "tongue_edge" else 25, zero=zero
        )

        def update(X, a, fn=fn):
            b, c = _borders(fn, X, a[0])
            return (a[0], jnp.asarray(b), jnp.asarray(c))

        try:
            X, status = trace_curve(
                problem,
                y0,
                point[1],
                args,
                settings=settings,
                update=update,
                max_points=max_points,
                progress=progress,
            )
        except (ValueError, np.linalg.LinAlgError):
            continue
        Z = np.asarray(jax.vmap(fn.state)(jnp.asarray(X[:, :-1])))
        traced[kind].append((X, Z))
        parts = [(X, status)]
        if kind == "hopf":
            parts, bts = _hopf_parts(fn, X, params, status)
            codim2 += [Codim2Point("bogdanov_takens", p, "cxa", "hopf meets fold") for p in bts]
        for Xp, st in parts:
            Zp = np.asarray(jax.vmap(fn.state)(jnp.asarray(Xp[:, :-1])))
            curve = Curve(kind=kind, source="cxa", points=Xp[:, -2:], states=Zp, status=st)
            if kind == "fold":
                curve = _with_codim2(curve, _cusps(Xp, "cxa", kind))
            curves.append(curve)
    for c in curves:
        codim2 += list(c.codim2)
    codim2 += _touches(curves, 2e-3 * scale)
    return tuple(curves), tuple(codim2)


def _images(Z):
    S = np.array([[0, 0, -1, 0], [0, 0, 0, -1], [-1, 0, 0, 0], [0, -1, 0, 0]], float)
    return (Z, -Z, Z @ S.T, -Z @ S.T)


def _touches(curves, tol, state_tol=0.02):
    """Points where two CxA curves of different kinds meet in the plane at the same state
    (modulo $z \to -z$ and the swap of equal carts): the closest such pair of points of each
    two curves, as `"curves_meet"`."""
    out = []
    for i in range(len(curves)):
        for j in range(i + 1, len(curves)):
            a, b = curves[i], curves[j]
            if a.kind == b.kind or a.states is None or b.states is None:
                continue
            d = np.linalg.norm(a.points[:, None, :] - b.points[None, :, :], axis=-1)
            dz = np.min(
                [
                    np.linalg.norm(a.states[:, None, :] - Zb[None], axis=-1)
                    for Zb in _images(b.states)
                ],
                axis=0,
            )
            ok = (d < tol) & (dz < state_tol)
            if ok.any():
                k, m = np.unravel_index(np.argmin(np.where(ok, d + dz, np.inf)), d.shape)
                point = 0.5 * (a.points[k] + b.points[m])
                out.append(Codim2Point("curves_meet", point, "cxa", f"{a.kind} meets {b.kind}"))
    return out


def _with_codim2(curve, points):
    import dataclasses

    return dataclasses.replace(curve, codim2=tuple(curve.codim2) + tuple(points))

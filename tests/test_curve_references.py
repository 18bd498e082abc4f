"""Points of the full equations' torus, branch-point and period-doubling curves against
scipy: the orbit by Newton on a DOP853 period map with its variational equations (rtol 1e-11,
the equations typed again here in NumPy), the curve's parameter by brentq on the multiplier
condition. The project's side is the curves' own corrector (`OrbitCurveProblem.correct`, the
bordered defining system every point of `orbit_curves` is a root of) at the reference's level
of the second parameter.

- torus: case B without friction at q = 0.26, where the pair |mu| = 1 (Neimark-Sacker);
- branch point: case B's symmetric orbit (carts exchanged, (u1, v1, u2, v2) -> -(u2, v2, u1,
  v1)) at q = 0.26, where its antisymmetric multiplier is +1;
- period doubling: the double-well Duffing oscillator x'' + 0.3x' - x + x^3 = gamma cos 1.2t
  (`examples/duffing.py`), whose right-well orbit has a multiplier -1 near gamma = 0.2656.
"""

import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import paper_jacobian, paper_rhs
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import jaxosc
from jaxosc.continuation._core import Settings
from jaxosc.orbits._curves import _LENSES, OrbitCurveProblem, _options, _symmetric_options
from jaxosc.orbits._defining import OrbitPointSystem
from jaxosc.orbits._shooting import Shooting

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from duffing import Duffing, DuffingParams  # noqa: E402

SETTINGS = Settings(rtol=1e-11, atol=1e-11, max_newton=12)
Q = 0.26
EXCHANGE = -np.array([[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]], float)


def _paper_variational(params):
    """Eqs. (2a, 2b) and their Jacobian in NumPy (tests/helpers.py): y' = f, M' = J M."""
    f, jac = paper_rhs(params), paper_jacobian(params)

    def rhs(t, Y):
        y, M = Y[:4], Y[4:].reshape(4, 4)
        return np.concatenate([f(t, y), (jac(t, y) @ M).ravel()])

    return rhs, 2 * np.pi / float(params.omega)


def _duffing_variational(gamma, omega=1.2):
    def rhs(t, Y):
        x, v = Y[:2]
        J = np.array([[0.0, 1.0], [1.0 - 3.0 * x**2, -0.3]])
        M = Y[2:].reshape(2, 2)
        a = gamma * np.cos(omega * t) - 0.3 * v + x - x**3
        return np.concatenate([[v, a], (J @ M).ravel()])

    return rhs, 2 * np.pi / omega


def _orbit(variational, y0, basis=None):
    """Newton on the DOP853 period map: `(y0, M)` of the periodic orbit near `y0`; with
    `basis` (orthonormal columns) the orbit is sought in that subspace (regular at a
    symmetry-breaking point, where M - I is singular off it)."""
    rhs, T = variational
    n = len(y0)
    B = np.eye(n) if basis is None else basis
    y = B @ (B.T @ np.asarray(y0, float))
    for _ in range(30):
        Y0 = np.concatenate([y, np.eye(n).ravel()])
        end = solve_ivp(rhs, (0, T), Y0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
        M = end[n:].reshape(n, n)
        dy = B @ np.linalg.solve(B.T @ (M - np.eye(n)) @ B, -B.T @ (end[:n] - y))
        y = y + dy
        if np.max(np.abs(dy)) < 1e-11:
            break
    else:
        raise AssertionError("scipy shooting did not converge")
    Y0 = np.concatenate([y, np.eye(n).ravel()])
    end = solve_ivp(rhs, (0, T), Y0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    return y, end[n:].reshape(n, n)


def _root(condition, variational_at, lo, hi, y0, basis=None):
    """brentq on `condition(M)` over the parameter in [lo, hi], the orbit followed from `y0`."""
    state = {"y": np.asarray(y0, float)}

    def g(value):
        y, M = _orbit(variational_at(value), state["y"], basis)
        state["y"] = y
        return condition(M)

    value = brentq(g, lo, hi, xtol=1e-10)
    return value, _orbit(variational_at(value), state["y"], basis)[0]


def _ns_condition(M):
    mu = np.linalg.eigvals(M)
    pair = mu[np.abs(mu.imag) > 1e-9]
    return float(np.max(np.abs(pair)) - 1.0)


def _exchange_basis(sign):
    ev, vecs = np.linalg.eigh(EXCHANGE)
    return vecs[:, ev * sign > 0]


def _antisymmetric_condition(M):
    Qm = _exchange_basis(-1)
    return float(np.linalg.det(Qm.T @ (M - np.eye(4)) @ Qm))


def _correct_at(problem, X0, params, fixed):
    """The curve's corrector from `X0` with the coordinate `fixed` of the unknowns held."""
    normal = np.zeros(len(X0))
    normal[fixed] = 1.0
    X, ok, _, _ = problem.correct(np.asarray(X0, float), normal, params, SETTINGS)
    assert ok
    return X


@pytest.fixture(scope="module")
def case_b():
    params = jaxosc.case_params("B", omega=1.08, friction=False).replace(q=Q)
    at = lambda w: _paper_variational(params.replace(omega=w))  # noqa: E731
    # starting states of scipy's Newton: the asymmetric orbit at omega = 1.0813 and the
    # symmetric one at 1.05 (from shooting, rounded)
    asym = (-0.0736077, 0.4777183, 0.0599170, -0.6730745)
    sym = (-0.0535337, 0.4798429, 0.0535337, -0.4798429)
    w_ns, y_ns = _root(_ns_condition, at, 1.0805, 1.0825, asym)
    w_bp, y_bp = _root(_antisymmetric_condition, at, 1.05, 1.0813, sym, _exchange_basis(1))
    base = OrbitPointSystem(b=jnp.zeros(6), c=jnp.zeros(6), config=Shooting(steps_per_period=400))
    where = _LENSES.setdefault("q", lambda p: p.q)
    return params, base, where, (w_ns, y_ns), (w_bp, y_bp)


def test_torus_curve_point_is_a_neimark_sacker_point_of_scipy(case_b):
    """The torus curve at q = 0.26 (1.081278 from a separate code) against brentq on
    |mu| - 1 of the DOP853 monodromy: to 2e-6 in omega (the 400-step RK4 map)."""
    params, base, where, (w_ns, y_ns), _ = case_b
    assert 1.0805 < w_ns < 1.082
    problem = OrbitCurveProblem(
        base=base, opts=_options(4, select=2), where=where, box=(1, 1.2, 0, 1)
    )
    X = _correct_at(problem, np.append(y_ns, [w_ns + 2e-3, Q]), params, -1)
    assert X[-1] == pytest.approx(Q, abs=1e-12)
    assert abs(X[-2] - w_ns) < 2e-6, (X[-2], w_ns)
    np.testing.assert_allclose(X[:4], y_ns, atol=1e-5)


def test_branch_point_curve_point_is_a_symmetry_breaking_of_scipy(case_b):
    """The branch-point curve of case B's symmetric orbit at q = 0.26 against brentq on the
    determinant of the antisymmetric block of M - I (DOP853): to 2e-6 in omega."""
    params, base, where, _, (w_bp, y_bp) = case_b
    assert np.max(np.abs(EXCHANGE @ y_bp - y_bp)) < 1e-9  # the symmetric orbit
    opts = _symmetric_options(base, params.replace(q=Q), y_bp, w_bp, 4)
    assert opts is not None and float(opts.span) == 1.0  # the exchange of the carts
    problem = OrbitCurveProblem(base=base, opts=opts, where=where, box=(1, 1.2, 0, 1))
    X = _correct_at(problem, np.append(y_bp, [w_bp + 2e-3, Q]), params, -1)
    assert abs(X[-2] - w_bp) < 2e-6, (X[-2], w_bp)
    np.testing.assert_allclose(X[:4], y_bp, atol=1e-5)


def test_period_doubling_curve_point_of_the_double_well_duffing():
    """Period doubling of the double-well Duffing orbit: the curve in (omega, gamma) at
    omega = 1.2 and 1.22 against brentq in gamma on det(M + I) of the DOP853 monodromy."""
    system = Duffing()
    params = DuffingParams(delta=0.3, alpha=-1.0, beta=1.0, gamma=0.26, omega=1.2)
    base = OrbitPointSystem(
        b=jnp.zeros(2),
        c=jnp.zeros(2),
        field=system.field,
        period=system.period,
        config=Shooting(steps_per_period=400),
        n=2,
        amplitudes=(0,),
    )
    where = _LENSES.setdefault("gamma", lambda p: p.gamma)
    problem = OrbitCurveProblem(
        base=base, opts=_options(2, select=1), where=where, box=(1, 1.4, 0.1, 0.4)
    )
    settle = solve_ivp(
        _duffing_variational(0.26)[0], (0, 60 * 2 * np.pi / 1.2), [1, 0, 1, 0, 0, 1],
        method="DOP853", rtol=1e-10, atol=1e-12,
    ).y[:2, -1]  # fmt: skip
    y = settle
    for omega in (1.2, 1.22):
        at = lambda g, w=omega: _duffing_variational(g, w)  # noqa: E731
        y, _ = _orbit(at(0.26), y)
        gamma, y_pd = _root(lambda M: float(np.linalg.det(M + np.eye(2))), at, 0.26, 0.275, y)
        if omega == 1.2:
            assert 0.265 < gamma < 0.2665
        X = _correct_at(problem, np.append(y_pd, [omega, gamma - 2e-3]), params, -2)
        assert X[-2] == pytest.approx(omega, abs=1e-12)
        assert abs(X[-1] - gamma) < 2e-6, (omega, X[-1], gamma)
        np.testing.assert_allclose(X[:2], y_pd, atol=1e-5)

"""Periodic orbits of a user's System: shooting, continuation in any parameter, special points,
their gradients and symmetries, on the two coupled Duffing oscillators of examples/.

References nobody here wrote: scipy's DOP853 at rtol 1e-11 (the flow with its variational
equation from a hand-written Jacobian), scipy's root finders on it (shooting, the fold's
extended system, the branch point of symmetry breaking as the parameter where the Hill
equation of the antisymmetric mode, xi'' + delta xi' + (alpha + 2 kappa + 3 beta x^2) xi = 0,
has a multiplier 1), central differences of those scipy roots, Liouville's formula (the
multipliers multiply to exp(-2 delta T): the divergence is -2 delta), and a closed form: the
synchronous orbits x1 = x2 do not feel the coupling, so a fold of them does not move with
kappa.
"""

import importlib.util
import json
from pathlib import Path

import jax
import numpy as np
import pytest
from helpers import run_command
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, root

from jaxosc import floquet
from jaxosc.model._system import validate_system
from jaxosc.orbits import OrbitContinuation, Shooting, continue_periodic_orbits, find_periodic_orbit
from jaxosc.orbits._defining import orbit_point_gradients

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "coupled_duffing.py"
SPEC = f"{EXAMPLE}:CoupledDuffing"


def _module(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MODULE = _module(EXAMPLE, "coupled_duffing_example")
SYSTEM = validate_system(MODULE.CoupledDuffing())
CONFIG = Shooting(steps_per_period=64, method="rk4")
W0 = 1.6  # on the resonant (upper) branch, between the symmetry breaking and the fold


def harmonic_balance_amplitude(p, w):
    """The largest one-harmonic amplitude A of x'' + d x' + a x + b x^3 = g cos wt:
    ((a - w^2 + 3/4 b A^2)^2 + (d w)^2) A^2 = g^2 (a starting guess only)."""
    d, a, b, g = (float(getattr(p, n)) for n in ("delta", "alpha", "beta", "gamma"))
    c = np.roots([(0.75 * b) ** 2, 1.5 * b * (a - w * w), (a - w * w) ** 2 + (d * w) ** 2, -g * g])
    return float(np.sqrt(max(r.real for r in c if abs(r.imag) < 1e-9 and r.real > 0)))


def scipy_flow(p, y0, w, kappa=None):
    """(y(T), M) of the coupled oscillators at frequency w from y0 at t = 0 (DOP853)."""
    d, a, b, g = (float(getattr(p, n)) for n in ("delta", "alpha", "beta", "gamma"))
    k = float(p.kappa) if kappa is None else kappa

    def rhs(t, z):
        x1, v1, x2, v2 = z[:4]
        P = z[4:].reshape(4, 4)
        force = g * np.cos(w * t)
        a1 = force - d * v1 - a * x1 - b * x1**3 - k * (x1 - x2)
        a2 = force - d * v2 - a * x2 - b * x2**3 + k * (x1 - x2)
        J = np.array(
            [
                [0, 1, 0, 0],
                [-(a + 3 * b * x1**2 + k), -d, k, 0],
                [0, 0, 0, 1],
                [k, 0, -(a + 3 * b * x2**2 + k), -d],
            ]
        )
        return np.concatenate([[v1, a1, v2, a2], (J @ P).ravel()])

    z0 = np.concatenate([y0, np.eye(4).ravel()])
    sol = solve_ivp(rhs, (0, 2 * np.pi / w), z0, method="DOP853", rtol=1e-11, atol=1e-11)
    return sol.y[:4, -1], sol.y[4:, -1].reshape(4, 4)


def scipy_orbit(p, guess, w, kappa=None):
    sol = root(
        lambda y: scipy_flow(p, y, w, kappa)[0] - y,
        guess,
        jac=lambda y: scipy_flow(p, y, w, kappa)[1] - np.eye(4),
        tol=1e-12,
    )
    assert np.max(np.abs(sol.fun)) < 1e-10, sol.message
    return sol.x


def scipy_branch_point(p, y_guess, w_guess, kappa=None, width=0.01):
    """The frequency where the synchronous orbit's antisymmetric multiplier is 1 (brentq on
    the Hill monodromy's det(H - I), the orbit re-shot by scipy at every trial)."""
    state = [np.asarray(y_guess, float)]

    def hill(w):
        y = scipy_orbit(p, state[0], w, kappa)
        state[0] = y
        M = scipy_flow(p, y, w, kappa)[1]
        # antisymmetric block: xi = x1 - x2 and its velocity
        Q = np.array([[1, 0, -1, 0], [0, 1, 0, -1]]) / np.sqrt(2)
        H = Q @ M @ Q.T
        return float(np.linalg.det(H - np.eye(2)))

    return brentq(hill, w_guess - width, w_guess + width, xtol=1e-12)


@pytest.fixture(scope="module")
def branch():
    p = SYSTEM.default_params().replace(omega=W0)
    A = harmonic_balance_amplitude(p, W0)
    orb = find_periodic_orbit(p, (0.0, A * W0, 0.0, A * W0), config=CONFIG, system=SYSTEM)
    assert bool(orb.converged)
    cont = OrbitContinuation(max_step=0.15, max_points=60, max_depth=0)
    (br,) = continue_periodic_orbits(
        p, orb, bounds=(1.55, 1.82), direction=0, config=CONFIG, settings=cont, system=SYSTEM
    )
    return p, orb, br


def test_orbit_against_scipy_and_liouville(branch):
    p, orb, br = branch
    y = scipy_orbit(p, orb.state + 1e-3, W0)
    np.testing.assert_allclose(orb.state, y, atol=1e-4)  # rk4, 64 steps per period
    mult = np.sort_complex(np.linalg.eigvals(scipy_flow(p, y, W0)[1]))
    np.testing.assert_allclose(np.sort_complex(orb.multipliers), mult, atol=1e-4)
    # Liouville along the whole branch: prod(mu) = exp(-2 delta T)
    T = 2 * np.pi / br.value
    prod = np.prod(br.eigenvalues, axis=1)
    np.testing.assert_allclose(prod.real, np.exp(-2 * float(p.delta) * T), rtol=5e-5)  # rk4
    np.testing.assert_allclose(prod.imag, 0.0, atol=1e-12)


def test_fold_and_symmetry_breaking_against_scipy(branch):
    p, _, br = branch
    kinds = sorted(sp.kind for sp in br.special_points)
    assert kinds == ["branch_point", "fold"], kinds
    fold = next(sp for sp in br.special_points if sp.kind == "fold")
    bp = next(sp for sp in br.special_points if sp.kind == "branch_point")
    # the fold by scipy: the extended system (phi(y) - y, det(M - I)) in (y, w)

    def extended(z):
        y1, M = scipy_flow(p, z[:4], z[4])
        return np.concatenate([y1 - z[:4], [np.linalg.det(M - np.eye(4))]])

    z = root(extended, np.append(fold.state, fold.value + 2e-3), tol=1e-12).x
    assert abs(fold.value - z[4]) < 5e-5, (fold.value, z[4])  # rk4, 64 steps per period
    # the branch point: synchronous, where the antisymmetric mode's multiplier is 1
    assert np.allclose(bp.state[:2], bp.state[2:], atol=1e-6)
    w_bp = scipy_branch_point(p, bp.state, bp.value)
    # located again on the exchange-symmetric problem (the test-function search alone stops
    # about 2e-5 off at a pitchfork); rk4 at 64 steps per period leaves ~5e-6
    assert abs(bp.value - w_bp) < 1e-5, (bp.value, w_bp)
    assert np.min(np.abs(bp.eigenvalues - 1.0)) < 1e-8  # a multiplier at +1
    # the branch stopped at the window on both sides
    assert br.status == ("bounds", "bounds")


@pytest.mark.slow
def test_gradient_of_a_synchronous_fold(branch):
    p, _, br = branch
    fold = next(sp for sp in br.special_points if sp.kind == "fold")
    g = orbit_point_gradients(fold, p, ("kappa", "gamma"), config=CONFIG, system=SYSTEM)
    assert g.reason is None and abs(g.value["kappa"]) < 1e-10  # x1 = x2: no coupling force
    assert g.value["gamma"] > 0  # a hardening spring: more forcing, a later jump down


@pytest.mark.slow
def test_gradient_of_a_symmetry_breaking_branch_point(branch):
    """The branch point is a regular point of the exchange-symmetric problem (Q+ rows of the
    residual, Q- part of the state zero, the antisymmetric block of M - I singular)."""
    p, _, br = branch
    bp = next(sp for sp in br.special_points if sp.kind == "branch_point")
    g = orbit_point_gradients(bp, p, ("kappa",), config=CONFIG, system=SYSTEM)
    assert g.reason is None, g.reason
    h, k = 2e-3, float(p.kappa)
    fd = (
        scipy_branch_point(p, bp.state, bp.value, kappa=k + h)
        - scipy_branch_point(p, bp.state, bp.value, kappa=k - h)
    ) / (2 * h)
    print("exchange branch point", bp.value, g.value["kappa"], fd)
    assert abs(g.value["kappa"] - fd) < 2e-3 * abs(fd), (g.value["kappa"], fd)


def test_symmetry_checked_numerically():
    from jaxosc import Symmetry
    from jaxosc._errors import InputError

    class Lopsided(MODULE.CoupledDuffing):
        # a quadratic term breaks y -> -y; the exchange still holds
        def vector_field(self, params, y, forcing):
            v1, a1, v2, a2 = super().vector_field(params, y, forcing)
            return (v1, a1 + 0.1 * y[0] ** 2, v2, a2 + 0.1 * y[2] ** 2)

    with pytest.raises(InputError, match="symmetry does not hold"):
        validate_system(Lopsided())

    class Exchange(Lopsided):
        symmetry = Symmetry(permutation=(2, 3, 0, 1), signs=1.0)

    validate_system(Exchange())

    class NotInvolution(MODULE.CoupledDuffing):
        symmetry = Symmetry(permutation=(1, 2, 3, 0), signs=1.0)

    with pytest.raises(InputError, match="involution|permutation"):
        validate_system(NotInvolution())


def _floquet_argv(tmp_path):
    base = ["--system", SPEC, "--steps-per-period", "64", "--no-plot", "--out", str(tmp_path)]
    return base + ["--set", "omega=1.0", "--ic", "0.3,0,0.3,0", "--settle", "20", "--json"]


@pytest.mark.slow
def test_floquet_continue_in_any_parameter_cli(capsys, tmp_path):
    """`floquet --continue --param gamma`: the special points carry type and value (no
    omega: gamma is not the frequency)."""
    base = _floquet_argv(tmp_path)
    code, out, err = run_command(
        floquet,
        base + ["--continue", "--param", "gamma", "--range", "0.25,0.35", "--switch-depth", "0"],
        capsys,
    )
    assert code == 0, err
    payload = json.loads(out)
    assert payload["param"] == "gamma"
    br = payload["branches"][0]
    assert "omega" not in br and min(br["value"]) <= 0.25 + 1e-9 and max(br["value"]) >= 0.35
    for sp in payload["special_points"]:
        assert "omega" not in sp and {"type", "value"} <= set(sp)


def test_floquet_continue_bad_param_cli(capsys, tmp_path):
    """A bad --param, a missing or wrong window: one line, exit 2, before any work."""
    base = _floquet_argv(tmp_path)
    for extra, fragment in (
        (["--continue", "--param", "nope", "--range", "0,1"], "unknown parameter"),
        (["--continue", "--param", "gamma"], "--range"),
        (["--param", "gamma"], "needs --continue"),
        (["--continue", "--param", "gamma", "--range", "0.5,0.6"], "outside the window"),
    ):
        code, out, err = run_command(floquet, base + extra, capsys)
        assert code == 2 and out == "" and fragment in err, (extra, err)
        assert len(err.strip().splitlines()) == 1, err


DUFFING_MODULE = _module(ROOT / "examples" / "duffing.py", "duffing_example_orbits")


def scipy_half_map(p, y0, gamma, delta):
    """phi_{T/2}(y0) and its Jacobian for x'' + delta x' + alpha x + beta x^3 = gamma cos wt."""
    a, b, w = float(p.alpha), float(p.beta), float(p.omega)

    def rhs(t, z):
        x, v = z[:2]
        P = z[2:].reshape(2, 2)
        J = np.array([[0, 1], [-(a + 3 * b * x**2), -delta]])
        acc = gamma * np.cos(w * t) - delta * v - a * x - b * x**3
        return np.concatenate([[v, acc], (J @ P).ravel()])

    z0 = np.concatenate([y0, np.eye(2).ravel()])
    sol = solve_ivp(rhs, (0, np.pi / w), z0, method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


def scipy_symmetric_branch_point(p, guess, delta, bracket):
    """gamma where the symmetric orbit (-phi_{T/2}(y) = y) loses the symmetry: the half-period
    map -phi_{T/2} has a multiplier -1, det(I - D phi_{T/2}) = 0 (brentq)."""
    state = [np.asarray(guess, float)]

    def test(gamma):
        sol = root(lambda y: scipy_half_map(p, y, gamma, delta)[0] + y, state[0], tol=1e-13)
        state[0] = sol.x
        return float(np.linalg.det(np.eye(2) - scipy_half_map(p, sol.x, gamma, delta)[1]))

    g = brentq(test, *bracket, xtol=1e-13)
    test(g)
    return g, state[0]


@pytest.mark.slow
def test_gradient_of_a_half_period_symmetry_breaking():
    """Duffing's y -> -y half a period later: its branch point is a period doubling of the
    half-period map, located and differentiated in gamma; d gamma*/d delta against central
    differences of scipy's location."""
    from jaxosc.continuation._branch import SpecialPoint

    system = validate_system(DUFFING_MODULE.Duffing())
    delta = 0.2
    p = system.default_params().replace(alpha=1.0, delta=delta, omega=1.0)
    g0, y0 = scipy_symmetric_branch_point(p, (0.5, 2.0), delta, (2.6, 2.8))
    sp = SpecialPoint(kind="branch_point", value=g0, state=y0, eigenvalues=np.ones(2))
    cfg = Shooting(steps_per_period=48, method="rk8")
    g = orbit_point_gradients(
        sp, p.replace(gamma=g0), ("delta",), config=cfg, system=system, param="gamma"
    )
    assert g.reason is None, g.reason
    h = 1e-3
    fd = (
        scipy_symmetric_branch_point(p, y0, delta + h, (g0 - 0.02, g0 + 0.02))[0]
        - scipy_symmetric_branch_point(p, y0, delta - h, (g0 - 0.02, g0 + 0.02))[0]
    ) / (2 * h)
    print("half-period branch point", g0, g.value["delta"], fd)
    assert abs(g.value["delta"] - fd) < 1e-4 * abs(fd), (g.value["delta"], fd)


def scipy_duffing_flow(p, y0, gamma, periods=1.0):
    """phi_T(y0) and M for Duffing's equation (DOP853)."""
    d, a, b, w = (float(getattr(p, n)) for n in ("delta", "alpha", "beta", "omega"))

    def rhs(t, z):
        x, v = z[:2]
        P = z[2:].reshape(2, 2)
        J = np.array([[0, 1], [-(a + 3 * b * x**2), -d]])
        return np.concatenate([[v, gamma * np.cos(w * t) - d * v - a * x - b * x**3],
                               (J @ P).ravel()])  # fmt: skip

    z0 = np.concatenate([y0, np.eye(2).ravel()])
    sol = solve_ivp(rhs, (0, periods * 2 * np.pi / w), z0, method="DOP853", rtol=1e-12,
                    atol=1e-12)  # fmt: skip
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


def test_period_doubling_of_a_double_well_duffing():
    """x'' + 0.3x' - x + x^3 = gamma cos 1.2t: the orbit in one well period-doubles near
    gamma = 0.2656 (continued in gamma, not the frequency); against scipy's root of
    det(M + I) along the scipy-shot orbit."""
    system = validate_system(DUFFING_MODULE.Duffing())
    p = system.default_params().replace(delta=0.3, alpha=-1.0, beta=1.0, gamma=0.22, omega=1.2)
    cfg = Shooting(steps_per_period=64, method="rk4")
    orb = find_periodic_orbit(p, (1.0, 0.0), settle=40, config=cfg, system=system)
    assert bool(orb.converged)
    cont = OrbitContinuation(max_step=0.02, max_points=40, max_depth=0)
    (br,) = continue_periodic_orbits(
        p, orb, bounds=(0.22, 0.3), param="gamma", config=cfg, settings=cont, system=system
    )
    pd = [sp for sp in br.special_points if sp.kind == "period_doubling"]
    assert pd, [sp.kind for sp in br.special_points]
    state = [np.asarray(pd[0].state)]

    def test(gamma):
        sol = root(lambda y: scipy_duffing_flow(p, y, gamma)[0] - y, state[0], tol=1e-13)
        state[0] = sol.x
        return float(np.linalg.det(scipy_duffing_flow(p, sol.x, gamma)[1] + np.eye(2)))

    g_pd = brentq(test, pd[0].value - 0.005, pd[0].value + 0.005, xtol=1e-12)
    print("period doubling", pd[0].value, g_pd)
    assert abs(g_pd - 0.2656) < 5e-4, g_pd  # the value quoted for this equation
    assert abs(pd[0].value - g_pd) < 1e-4, (pd[0].value, g_pd)  # rk4, 64 steps per period
    assert np.min(np.abs(pd[0].eigenvalues + 1.0)) < 1e-6

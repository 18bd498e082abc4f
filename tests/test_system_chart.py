"""Curves of periodic-orbit special points in two parameters for a user's `System`
(`orbit_curves(system=...)`, `stability_chart --system`), against re-locations by scipy: the
orbit by Newton on a DOP853 period map with its variational equations (rtol 1e-10, the
Duffing equation typed again here in NumPy), the point by brentq on the multiplier condition
at the curve point's other coordinate.

- period doubling: the double-well Duffing x'' + 0.3x' - x + x^3 = gamma cos(omega t), whose
  orbit in one well has a multiplier -1 near gamma = 0.2656 at omega = 1.2; its curve in the
  plane (gamma, omega) (the forcing amplitude as the continued first axis);
- fold: the hardening Duffing x'' + 0.1x' + x + x^3 = gamma cos(omega t) in (omega, gamma),
  re-located along the branch parametrised by x(0) (the fold is a turning point in omega).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from jaxosc import stability_chart
from jaxosc.orbits import orbit_curves

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
sys.path.insert(0, str(EXAMPLES))
from duffing import Duffing, DuffingParams  # noqa: E402

DUFFING = f"{EXAMPLES / 'duffing.py'}:Duffing"
RTOL = 1e-10


def duffing_map(y0, omega, gamma, delta, alpha, beta=1.0, span=1.0):
    r"""$\varphi_T(y_0)$, $M$ and $\partial\varphi_T/\partial\omega$ of
    $x'' + \delta x' + \alpha x + \beta x^3 = \gamma\cos\omega t$ over `span` of
    $T = 2\pi/\omega$, in the rescaled time $\tau = \omega t \in [0, 2\pi\,$`span`$]$
    (DOP853)."""

    def rhs(tau, z):
        x, v = z[:2]
        M = z[2:6].reshape(2, 2)
        s = z[6:]
        F = np.array([v, gamma * np.cos(tau) - delta * v - alpha * x - beta * x**3]) / omega
        J = np.array([[0.0, 1.0], [-(alpha + 3 * beta * x**2), -delta]]) / omega
        return np.concatenate([F, (J @ M).ravel(), J @ s - F / omega])

    z0 = np.concatenate([y0, np.eye(2).ravel(), np.zeros(2)])
    tau = (0, 2 * np.pi * span)
    end = solve_ivp(rhs, tau, z0, method="DOP853", rtol=RTOL, atol=1e-12).y[:, -1]
    return end[:2], end[2:6].reshape(2, 2), end[6:]


def shoot(y0, omega, gamma, delta, alpha):
    """The period-1 orbit near `y0` (Newton on the DOP853 map): `(y0, M)`."""
    y = np.asarray(y0, float)
    for _ in range(30):
        y1, M, _ = duffing_map(y, omega, gamma, delta, alpha)
        dy = np.linalg.solve(M - np.eye(2), -(y1 - y))
        y = y + dy
        if np.max(np.abs(dy)) < 1e-11:
            return y, duffing_map(y, omega, gamma, delta, alpha)[1]
    raise AssertionError("scipy shooting did not converge")


def shoot_at_x0(x0, v0, omega, gamma, delta, alpha):
    """The period-1 orbit with x(0) = `x0` (unknowns v(0) and omega): `(v0, omega, M)`."""
    for _ in range(30):
        y1, M, dw = duffing_map(np.array([x0, v0]), omega, gamma, delta, alpha)
        r = y1 - np.array([x0, v0])
        J = np.column_stack([M[:, 1] - np.array([0.0, 1.0]), dw])
        dv, dom = np.linalg.solve(J, -r)
        v0, omega = v0 + dv, omega + dom
        if max(abs(dv), abs(dom)) < 1e-11:
            return v0, omega, duffing_map(np.array([x0, v0]), omega, gamma, delta, alpha)[1]
    raise AssertionError("scipy shooting at fixed x(0) did not converge")


@pytest.fixture(scope="module")
def double_well():
    """The double-well Duffing's curves in (gamma, omega) (one seed: the right-well orbit)."""
    params = DuffingParams(delta=0.3, alpha=-1.0, beta=1.0, gamma=0.26, omega=1.2)
    box = (0.24, 0.29, 1.15, 1.25)
    curves, codim2 = orbit_curves(
        params, ("gamma", "omega"), box, system=Duffing(), guesses=((1.0, 0.0),),
        omegas=(0.26,), max_points=40,
    )  # fmt: skip
    return curves, codim2, box


def test_period_doubling_curve_of_the_double_well_duffing(double_well):
    """The period-doubling curve crosses the window; at omega = 1.2 it is at gamma near
    0.2656, and two of its points are re-located by brentq in gamma on det(M + I) at their
    omega to 1e-5 (400 RK4 steps per period; a 1 % error of the curve is 2.7e-3)."""
    curves, codim2, box = double_well
    pds = [c for c in curves if c.kind == "period_doubling"]
    assert len(pds) == 1 and pds[0].source == "floquet"
    P, S = np.asarray(pds[0].points), np.asarray(pds[0].states)
    assert pds[0].status == ("range", "range") and S.shape == (len(P), 2)
    assert np.isclose(P[:, 1].min(), box[2]) and np.isclose(P[:, 1].max(), box[3])
    i = np.argsort(P[:, 1])
    assert 0.2652 < np.interp(1.2, P[i, 1], P[i, 0]) < 0.2660
    for k in (len(P) // 3, (2 * len(P)) // 3):
        gamma_c, omega_c = P[k]
        state = [S[k]]

        def test(gamma, omega=omega_c, state=state):
            y, M = shoot(state[0], omega, gamma, 0.3, -1.0)
            state[0] = y
            return float(np.linalg.det(M + np.eye(2)))

        gamma = brentq(test, gamma_c - 2e-3, gamma_c + 2e-3, xtol=1e-12)
        print("period doubling", omega_c, gamma_c, gamma, gamma - gamma_c)
        assert abs(gamma - gamma_c) < 1e-5, (k, gamma_c, omega_c, gamma)
    assert [p.kind for p in codim2] == ["end", "end"]


@pytest.fixture(scope="module")
def hardening():
    params = DuffingParams(delta=0.1, alpha=1.0, beta=1.0, gamma=0.1, omega=1.2)
    box = (1.0, 1.6, 0.08, 0.12)
    curves, _ = orbit_curves(
        params, ("omega", "gamma"), box, system=Duffing(), guesses=((0.5, 0.0),),
        omegas=(1.2,), max_points=40, kinds=("fold",),
    )  # fmt: skip
    return curves, box


def test_fold_curves_of_the_hardening_duffing(hardening):
    """Both folds of the resonance peak (jump up, jump down) as curves across the window in
    gamma; a point of each re-located by brentq in x(0) on det(M - I) along the scipy branch
    at the point's gamma: omega to 1e-5 (a 1 % error is 1.2e-2)."""
    curves, box = hardening
    folds = sorted((c for c in curves if c.kind == "fold"), key=lambda c: c.points[0][0])
    assert len(folds) == 2
    for c in folds:
        P, S = np.asarray(c.points), np.asarray(c.states)
        assert np.isclose(P[:, 1].min(), box[2]) and np.isclose(P[:, 1].max(), box[3])
        k = len(P) // 2
        omega_c, gamma_c = P[k]
        found = {}

        def test(x0, v0=S[k][1], omega=omega_c, gamma=gamma_c, found=found):
            v0, found["omega"], M = shoot_at_x0(x0, v0, omega, gamma, 0.1, 1.0)
            return float(np.linalg.det(M - np.eye(2)))

        x0 = brentq(test, S[k][0] - 0.02, S[k][0] + 0.02, xtol=1e-12)
        test(x0)
        print("fold", gamma_c, omega_c, found["omega"], found["omega"] - omega_c)
        assert abs(found["omega"] - omega_c) < 1e-5, (omega_c, gamma_c, found["omega"])
    # jump up below the jump down, both moving right as the forcing grows
    assert folds[0].points[-1][0] < folds[1].points[-1][0]


def shoot_symmetric(y0, omega, gamma, delta, alpha):
    """The orbit with y(T/2) = -y(0) near `y0`: `(y0, H)`, H the half-period map's Jacobian."""
    y = np.asarray(y0, float)
    for _ in range(30):
        y1, H, _ = duffing_map(y, omega, gamma, delta, alpha, span=0.5)
        dy = np.linalg.solve(-H - np.eye(2), y1 + y)
        y = y + dy
        if np.max(np.abs(dy)) < 1e-11:
            return y, duffing_map(y, omega, gamma, delta, alpha, span=0.5)[1]
    raise AssertionError("scipy shooting of the symmetric orbit did not converge")


@pytest.mark.slow
def test_branch_point_curve_of_a_half_period_symmetry():
    """Duffing's y -> -y half a period later (`Symmetry(shift=0.5)`): the symmetric orbit of
    x'' + 0.2x' + x + x^3 = gamma cos(omega t) loses the symmetry where the half-period map
    -phi_{T/2} has a multiplier -1; the branch-point curve in (gamma, omega) against brentq
    in gamma on det(I - D phi_{T/2}) of the scipy symmetric orbit at a point's omega: 1e-5
    (slow: the seeding continuation re-locates its branch point on the symmetric problem, whose
    second-derivative pass compiles for several seconds)."""
    params = DuffingParams(delta=0.2, alpha=1.0, beta=1.0, gamma=2.7, omega=1.0)
    box = (2.5, 2.9, 0.95, 1.05)
    curves, _ = orbit_curves(
        params, ("gamma", "omega"), box, system=Duffing(), guesses=((0.5, 2.0),),
        omegas=(2.7,), max_points=30, kinds=("branch_point",),
    )  # fmt: skip
    (bp,) = [c for c in curves if c.kind == "branch_point"]
    P, S = np.asarray(bp.points), np.asarray(bp.states)
    assert bp.status == ("range", "range")
    k = len(P) // 2
    gamma_c, omega_c = P[k]
    state = [S[k]]
    y_half = duffing_map(S[k], omega_c, gamma_c, 0.2, 1.0, span=0.5)[0]
    assert np.max(np.abs(y_half + S[k])) < 1e-5  # the curve's orbit is the symmetric one

    def test(gamma, omega=omega_c, state=state):
        y, H = shoot_symmetric(state[0], omega, gamma, 0.2, 1.0)
        state[0] = y
        return float(np.linalg.det(np.eye(2) - H))

    gamma = brentq(test, gamma_c - 0.02, gamma_c + 0.02, xtol=1e-12)
    print("branch point", omega_c, gamma_c, gamma, gamma - gamma_c)
    assert abs(gamma - gamma_c) < 1e-5, (omega_c, gamma_c, gamma)


def test_cli_draws_the_orbit_curves_of_a_system(capsys, tmp_path):
    """`stability_chart --system` with the first axis gamma: exit 0, the period-doubling curve
    in the JSON, the figure written (the System named as `module:NAME`, the module the
    fixtures imported: their compiled programs serve the command too)."""
    argv = ["--system", "duffing:Duffing", "--set", "delta=0.3", "--set", "alpha=-1"]
    argv += ["--set", "gamma=0.26", "--set", "omega=1.2", "--ic", "1,0", "--plane", "gamma,omega"]
    argv += ["--range", "0.24,0.29,1.15,1.25", "--max-points", "20", "--json"]
    argv += ["--out", str(tmp_path)]
    code = stability_chart.main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    payload = json.loads(out)
    assert payload["plane"] == ["gamma", "omega"]
    kinds = {c["type"] for c in payload["curves"] if c["source"] == "floquet"}
    assert "period_doubling" in kinds, payload["curves"]
    assert not any("full-equation" in n for n in payload["notes"]), payload["notes"]
    assert any(f.endswith(".png") and Path(f).is_file() for f in payload["files"])
    assert any(f.endswith(".npz") and Path(f).is_file() for f in payload["files"])


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--plane", "omega,nope", "--ic", "1,0"], "unknown parameter 'nope'"),
        (["--plane", "gamma,omega"], "no initial_state"),
    ],
)
def test_cli_bad_plane_or_missing_state_exit_2(extra, fragment, capsys, tmp_path):
    argv = ["--system", DUFFING, *extra, "--range", "0.2,0.3,1.1,1.3", "--out", str(tmp_path)]
    code = stability_chart.main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err


class BareDuffing(Duffing):
    """The Duffing equation with no `maxima` (no amplitude components) and no symmetry."""

    maxima = ()
    symmetry = None


def scipy_fold(gamma, guess, delta=0.1, alpha=1.0):
    """`(omega, x0, v0)` of the hardening Duffing's fold near `guess` at `gamma`: brentq in
    x(0) on det(M - I) along the scipy branch parametrised by x(0)."""
    x_g, v_g, w_g = guess
    found = {}

    def test(x0):
        found["v0"], found["omega"], M = shoot_at_x0(x0, v_g, w_g, gamma, delta, alpha)
        return float(np.linalg.det(M - np.eye(2)))

    x0 = brentq(test, x_g - 0.02, x_g + 0.02, xtol=1e-12)
    test(x0)
    return found["omega"], x0, found["v0"]


def test_special_points_and_gradients_of_a_system_without_maxima():
    """A System without `maxima`: the continuation's folds and their gradients (the amplitude
    outputs empty), against scipy: the fold's omega re-located by brentq, d omega*/d gamma
    against central differences of that re-location (h = 1e-3)."""
    from jaxosc.model._system import validate_system
    from jaxosc.orbits import (
        OrbitContinuation,
        Shooting,
        continue_periodic_orbits,
        find_periodic_orbit,
    )
    from jaxosc.orbits._defining import orbit_point_gradients

    system = validate_system(BareDuffing())
    p = DuffingParams(delta=0.1, alpha=1.0, beta=1.0, gamma=0.1, omega=1.2)
    cfg = Shooting(steps_per_period=64, method="rk4")
    orb = find_periodic_orbit(p, (-0.23, 0.08), config=cfg, system=system, settle=0)
    assert orb.converged
    cont = OrbitContinuation(max_step=0.03, max_points=60, max_depth=0)
    branches = continue_periodic_orbits(
        p, orb, bounds=(1.1, 1.3), param="omega", direction=0, config=cfg, settings=cont,
        system=system,
    )  # fmt: skip
    folds = [sp for br in branches for sp in br.special_points if sp.kind == "fold"]
    assert len(folds) == 2
    fold = max(folds, key=lambda sp: sp.value)  # the jump down
    g = orbit_point_gradients(fold, p.replace(omega=fold.value), ("gamma",), config=cfg,
                              system=system)  # fmt: skip
    assert g.reason is None and g.amplitude["gamma"].shape == (0,)
    guess = (*np.asarray(fold.state), fold.value)
    omega, _, _ = scipy_fold(0.1, guess)
    h = 1e-3
    fd = (scipy_fold(0.1 + h, guess)[0] - scipy_fold(0.1 - h, guess)[0]) / (2 * h)
    print("fold without maxima", fold.value, omega, g.value["gamma"], fd)
    assert abs(fold.value - omega) < 1e-5, (fold.value, omega)  # 1 % is 1.2e-2 (RK4: 1.4e-6)
    assert abs(g.value["gamma"] - fd) < 1e-3 * abs(fd), (g.value["gamma"], fd)


def test_the_image_of_a_state_under_the_half_period_symmetry():
    """`_symmetry_images` (the crossings' same-orbit test) maps a state y at (omega, gamma) by
    Duffing's y -> -y half a period later: -phi_{T/2}(y), against scipy's DOP853 flow."""
    import jax.numpy as jnp

    from jaxosc.model._system import ParamLens, symmetries_at, validate_system
    from jaxosc.orbits._curves import _symmetry_images
    from jaxosc.orbits._defining import OrbitPointSystem, point_parts
    from jaxosc.orbits._shooting import Shooting

    system = validate_system(Duffing())
    params = DuffingParams(delta=0.1, alpha=1.0, beta=1.0, gamma=0.1, omega=1.2)
    base = OrbitPointSystem(b=jnp.zeros(1), c=jnp.zeros(1), n=2,
                            config=Shooting(steps_per_period=64, method="rk8"),
                            **point_parts(system, "omega"))  # fmt: skip
    images = _symmetry_images(base, ParamLens("gamma"), params, symmetries_at(system, params))
    y = np.array([0.3, -0.2])
    (image,) = images(y, np.array([1.3, 0.12]))
    expected = -duffing_map(y, 1.3, 0.12, 0.1, 1.0, span=0.5)[0]
    np.testing.assert_allclose(image, expected, atol=1e-9)

"""Harmonic balance of any System (first-order field, AFT, Hill stability, continuation).

References nobody here wrote: scipy's DOP853 at rtol 1e-11 with the variational equations,
shooting by fsolve on the period map (the orbit, its Fourier amplitudes, its monodromy
matrix), and the fold relocated by brentq on det(M - I) along the shooting branch (the
position x(0) fixed, (v(0), omega) solved). The hardening Duffing oscillator
x'' + 0.2x' + x + x^3 = 0.5 cos(omega t) of examples/duffing.py has a resonance bent to the
right with two folds (omega = 1.4231 and 1.6577).
"""

import functools
import json
from pathlib import Path

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve, root

from jaxosc import harmonic_balance
from jaxosc.harmonic import (
    continue_harmonic_balance,
    floquet_multipliers,
    solve_harmonic_balance,
)
from jaxosc.harmonic._system import make_system_problem
from jaxosc.model._system import ParamLens, load_system

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
DUFFING = f"{ROOT / 'examples' / 'duffing.py'}:Duffing"
COUPLED = f"{ROOT / 'examples' / 'coupled_duffing.py'}:CoupledDuffing"
DELTA, ALPHA, BETA, GAMMA = 0.2, 1.0, 1.0, 0.5


def _rhs(t, Y, w):
    x, v = Y[0], Y[1]
    J = np.array([[0.0, 1.0], [-ALPHA - 3 * BETA * x * x, -DELTA]])
    a = GAMMA * np.cos(w * t) - DELTA * v - ALPHA * x - BETA * x**3
    return np.concatenate([[v, a], (J @ Y[2:].reshape(2, 2)).ravel()])


def _flow(y0, w, t_eval=None):
    Y0 = np.concatenate([y0, np.eye(2).ravel()])
    return solve_ivp(_rhs, (0.0, 2 * np.pi / w), Y0, method="DOP853", rtol=1e-11, atol=1e-13,
                     args=(w,), t_eval=t_eval)  # fmt: skip


def period_map(y0, w):
    s = _flow(y0, w)
    return s.y[:2, -1], s.y[2:, -1].reshape(2, 2)


def shoot(w, guess):
    """The scipy orbit at w (fsolve on the period map) and its monodromy matrix."""
    y = fsolve(lambda y: period_map(y, w)[0] - y, guess, xtol=1e-13)
    return y, period_map(y, w)[1]


def harmonic_amplitudes_of(y0, w, harmonics=(1, 3)):
    N = 256
    s = _flow(y0, w, t_eval=2 * np.pi / w * np.arange(N) / N)
    c = np.fft.rfft(s.y[0]) / N * 2
    return np.abs(c[list(harmonics)])


def shooting_fold(y0, w0):
    """The fold of the scipy branch: the root of the extended shooting system
    (phi(y) - y, det(M - I)) in (y, omega), from (y0, w0)."""

    def F(u):
        yT, M = period_map(u[:2], u[2])
        return np.append(yT - u[:2], np.linalg.det(M - np.eye(2)))

    sol = root(F, np.append(y0, w0), tol=1e-13)
    assert sol.success, sol.message
    return float(sol.x[2])


@pytest.fixture(scope="module")
def duffing():
    """One HB branch of the hardening Duffing oscillator (H = 11) over omega 1.0..1.8."""
    system = load_system(DUFFING)
    params = system.default_params().replace(delta=DELTA, alpha=ALPHA, beta=BETA, gamma=GAMMA)
    problem = make_system_problem(system, 11)
    p = params.replace(omega=1.0)
    sol = solve_harmonic_balance(problem, np.zeros(problem.size), p)
    assert bool(sol.converged)
    branch = continue_harmonic_balance(
        problem, sol.z, p, where=ParamLens("omega"), lam_range=(1.0, 1.8), max_step=0.1
    )
    return system, params, problem, branch


def _solve_near(duffing, w, stable):
    _, params, problem, branch = duffing
    on = np.flatnonzero(branch.stable == stable)
    i = on[np.argmin(np.abs(branch.parameter[on] - w))]
    p = params.replace(omega=w)
    sol = solve_harmonic_balance(problem, branch.z[i], p)
    assert bool(sol.converged)
    return p, np.asarray(sol.z)


def test_duffing_orbit_amplitudes_match_scipy_shooting(duffing):
    """The first and third harmonics of x at omega = 1.2 (upper branch) to 1e-6 of the scipy
    orbit's (measured: 1e-13)."""
    _, _, problem, _ = duffing
    p, z = _solve_near(duffing, 1.2, True)
    y, _ = shoot(1.2, problem.state_at(z, p, 0.0))
    c = z.reshape(2, -1)
    hb = np.array([np.hypot(c[0, 1], c[0, 2]), np.hypot(c[0, 5], c[0, 6])])
    ref = harmonic_amplitudes_of(y, 1.2)
    assert hb[0] > 1.0 and hb[1] > 0.02
    np.testing.assert_allclose(hb, ref, rtol=0, atol=1e-6)
    np.testing.assert_allclose(problem.state_at(z, p, 0.0), y, rtol=0, atol=1e-6)


def test_duffing_fold_matches_the_shooting_fold(duffing):
    """The upper fold of the HB branch (continuation core) against the scipy shooting's fold
    (det(M - I) = 0 on the orbit), to 1e-5 (measured: 1e-12)."""
    _, params, problem, branch = duffing
    folds = sorted(sp.parameter for sp in branch.special_points if sp.kind == "fold")
    assert len(folds) == 2 and 1.40 < folds[0] < 1.45 and 1.62 < folds[1] < 1.70, folds
    sp = next(s for s in branch.special_points if s.parameter == folds[1])
    y0 = problem.state_at(sp.z, params.replace(omega=sp.parameter), 0.0)
    w_ref = shooting_fold(y0 + 1e-3, sp.parameter + 2e-3)
    assert abs(sp.parameter - w_ref) < 1e-5, (sp.parameter, w_ref)
    # and the fold is where one multiplier is +1
    assert np.min(np.abs(sp.multipliers - 1.0)) < 1e-5


@pytest.mark.parametrize("w, stable", [(1.2, True), (1.55, False)])
def test_duffing_hill_multipliers_match_the_scipy_monodromy(duffing, w, stable):
    """Floquet multipliers by Hill's method (the eigenvector criterion, n = 2 of the 2(2H+1)
    exponents) against the eigenvalues of scipy's monodromy matrix, to 1e-4 (measured: 1e-9),
    at a stable point (a complex pair) and an unstable one (the middle branch, a real
    multiplier above 1)."""
    _, _, problem, branch = duffing
    p, z = _solve_near(duffing, w, stable)
    _, M = shoot(w, problem.state_at(z, p, 0.0))
    ref = np.linalg.eigvals(M)
    mu = np.asarray(floquet_multipliers(problem, z, p))
    key = lambda m: (np.round(np.abs(m), 6), m.imag)  # noqa: E731
    mu, ref = sorted(mu, key=key), sorted(ref, key=key)
    np.testing.assert_allclose(mu, ref, rtol=0, atol=1e-4)
    assert (np.max(np.abs(ref)) < 1) == stable
    # Liouville: the product of the multipliers is exp(-delta T)
    assert abs(np.prod(mu) - np.exp(-DELTA * 2 * np.pi / w)) < 1e-8


def test_assembled_jacobian_equals_autodiff_through_the_aft(duffing):
    """The AFT Jacobian assembled from the pointwise field Jacobian equals `jax.jacfwd` of the
    whole residual (at a random point, to round-off): its blocks' layout is that of z."""
    _, params, problem, _ = duffing
    z = np.random.default_rng(3).normal(scale=0.3, size=problem.size)
    p = params.replace(omega=1.3)
    J = jax.jit(problem.jacobian)(z, p)
    J_ad = jax.jit(jax.jacfwd(problem.residual))(z, p)
    np.testing.assert_allclose(J, J_ad, rtol=0, atol=1e-11 * np.max(np.abs(J_ad)))


def test_figure_labels_from_the_system(duffing):
    """The branches' figure: axes named after the System's component and parameter."""
    import matplotlib

    matplotlib.use("Agg")
    from jaxosc.harmonic import HarmonicResponse
    from jaxosc.plots import plot_system_harmonic

    system, _, problem, branch = duffing
    response = HarmonicResponse((branch,), np.zeros(0), np.zeros(0, bool), (), problem, (1, 1.8))
    fig = plot_system_harmonic(response, system, "omega")
    (ax,) = fig.axes
    assert ax.get_xlabel() == "$\\omega$" and ax.get_ylabel().endswith("$x$")
    assert "Duffing" in fig._suptitle.get_text() and "u_" not in ax.get_ylabel()
    assert len(ax.lines) > 3  # the runs of the branch, the legend's proxies, the folds


def run(argv, capsys):
    code = harmonic_balance.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_coupled_oscillators_through_the_command(capsys, tmp_path):
    """The 2-DOF coupled Duffing oscillators through `harmonic_balance --system`: exit 0, the
    JSON's branches named after the System's components, the data file and the figure."""
    flags = "--harmonics 3 --range 0.6,1.0 --switch-depth 0 --max-step 0.1 --multiplier-tol 0"
    argv = ["--system", COUPLED, *flags.split(), "--json", "--out", str(tmp_path)]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert payload["param"] == "omega" and payload["range"] == [0.6, 1.0]
    (branch,) = payload["branches"]
    assert set(branch["amplitudes"]) == {"x1", "v1", "x2", "v2"}
    assert branch["omega"] == branch["value"] and all(branch["stable"])
    # below resonance the oscillators move in step (the synchronous orbit)
    np.testing.assert_allclose(branch["amplitudes"]["x1"], branch["amplitudes"]["x2"], atol=1e-8)
    files = payload["files"]
    assert any(f.endswith(".npz") for f in files) and any(f.endswith(".png") for f in files)
    assert all(Path(f).exists() for f in files)
    data = np.load(next(f for f in files if f.endswith(".npz")))
    assert data["branch0_z"].shape[1] == 4 * 7


def test_system_bad_input_exits_2(capsys, tmp_path):
    """What the System cannot give or the command cannot do for it: one line, exit 2."""
    base = ["--system", DUFFING, "--no-plot", "--out", str(tmp_path)]
    cases = [
        (base, "frequency_range"),  # Duffing gives none: --range needed
        (base + ["--range", "1,2", "--compare-cxa"], "--compare-cxa"),
        (base + ["--range", "1,2", "--subharmonics"], "--subharmonics"),
        (base + ["--range", "1,2", "--param", "nope"], "unknown parameter"),
        (base + ["--param", "gamma"], "--range"),
        (base + ["--range", "2,1"], "LO below HI"),
        (base + ["--range", "1,2", "--ic", "1,2,3"], "--ic"),
        (base + ["--omega-min", "1"], "--range"),
        (["--param", "gamma", "--no-plot"], "--system"),
        (["--period", "2", "--no-plot"], "--system"),
        (base + ["--range", "1,2", "--period", "0"], "--period"),
    ]
    for argv, fragment in cases:
        code, out, err = run(argv, capsys)
        assert code == 2 and out == "", (argv, err)
        assert fragment in err and len(err.strip().splitlines()) == 1, (argv, err)


def _double_well_map(y, g, periods):
    """The state after `periods` forcing periods of Holmes's x'' + 0.3x' - x + x^3 =
    g cos 1.2t and its monodromy, by scipy DOP853 (rtol 1e-11) on the variational equations
    typed here in NumPy."""
    w, d = 1.2, 0.3

    def rhs(t, Y):
        x, v = Y[0], Y[1]
        J = np.array([[0.0, 1.0], [1.0 - 3 * x * x, -d]])
        return np.concatenate([[v, g * np.cos(w * t) - d * v + x - x**3],
                               (J @ Y[2:].reshape(2, 2)).ravel()])  # fmt: skip

    Y0 = np.concatenate([y, np.eye(2).ravel()])
    s = solve_ivp(rhs, (0, periods * 2 * np.pi / w), Y0, method="DOP853", rtol=1e-11,
                  atol=1e-13)  # fmt: skip
    return s.y[:2, -1], s.y[2:, -1].reshape(2, 2)


@pytest.mark.slow
def test_double_well_duffing_period_doubling_in_gamma_matches_shooting(capsys, tmp_path):
    """Continuation in a parameter other than the frequency (`--param gamma`): Holmes's
    double-well Duffing x'' + 0.3x' - x + x^3 = gamma cos 1.2t, its right-well orbit from the
    motion at gamma = 0.2, period-doubles near gamma = 0.2656; the located point against brentq
    on det(M + I) along scipy's shooting branch in gamma (to 1e-5), its multipliers against
    that monodromy (to 1e-4)."""
    sets = [f"--set={kv}" for kv in ("alpha=-1", "delta=0.3", "omega=1.2", "gamma=0.2")]
    flags = "--param gamma --range 0.2,0.28 --ic 1,0 --harmonics 8 --no-plot --json"
    argv = ["--system", DUFFING, *sets, *flags.split(), "--out", str(tmp_path)]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    (pd,) = [sp for sp in payload["special_points"] if sp["type"] == "period_doubling"]
    assert "omega" not in pd and pd["param"] == "gamma"
    w, d = 1.2, 0.3
    pmap = functools.partial(_double_well_map, periods=1)

    system = load_system(DUFFING)
    problem = make_system_problem(system, 8)
    params = system.default_params().replace(alpha=-1.0, delta=d, omega=w, gamma=pd["value"])
    branch0 = np.load(next(f for f in payload["files"] if f.endswith(".npz")))
    i = int(np.argmin(np.abs(branch0["branch0_value"] - pd["value"])))
    sol = solve_harmonic_balance(problem, branch0["branch0_z"][i], params)
    guess = problem.state_at(np.asarray(sol.z), params, 0.0)

    def det(g):
        y = fsolve(lambda y: pmap(y, g)[0] - y, guess, xtol=1e-13)
        guess[:] = y
        return np.linalg.det(pmap(y, g)[1] + np.eye(2))

    g_ref = brentq(det, pd["value"] - 3e-3, pd["value"] + 3e-3, xtol=1e-12)
    assert abs(pd["value"] - g_ref) < 1e-5, (pd["value"], g_ref)
    mu = sorted(complex(*m).real for m in pd["multipliers"])
    y = fsolve(lambda y: pmap(y, pd["value"])[0] - y, guess, xtol=1e-13)
    ref = sorted(np.linalg.eigvals(pmap(y, pd["value"])[1]).real)
    np.testing.assert_allclose(mu, ref, atol=1e-4)


@pytest.mark.slow
def test_double_well_duffing_period_two_branch_doubles_again(capsys, tmp_path):
    """`--period 2`: the period-2T branch past that period doubling (H = 12 harmonics of
    omega/2, started from the motion at gamma = 0.266) is found once (not again shifted by T)
    and period-doubles at gamma = 0.28669, against brentq on det(M + I) of scipy's 2T map
    (to 1e-6; measured 9e-8)."""
    sets = [f"--set={kv}" for kv in ("alpha=-1", "delta=0.3", "omega=1.2", "gamma=0.275")]
    flags = "--param gamma --range 0.266,0.29 --period 2 --ic 1,0 --harmonics 12 --no-plot"
    argv = ["--system", DUFFING, *sets, *flags.split(), "--multiplier-tol", "0", "--json",
            "--out", str(tmp_path)]  # fmt: skip
    code, out, err = run(argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert payload["period"] == 2 and len(payload["branches"]) == 1
    (pd,) = [sp for sp in payload["special_points"] if sp["type"] == "period_doubling"]
    w, d = 1.2, 0.3
    map2 = functools.partial(_double_well_map, periods=2)

    system = load_system(DUFFING)
    problem = make_system_problem(system, 12, period=2)
    params = system.default_params().replace(alpha=-1.0, delta=d, omega=w, gamma=pd["value"])
    data = np.load(next(f for f in payload["files"] if f.endswith(".npz")))
    i = int(np.argmin(np.abs(data["branch0_value"] - pd["value"])))
    guess = problem.state_at(data["branch0_z"][i], params, 0.0)

    def det(g):
        y = fsolve(lambda y: map2(y, g)[0] - y, guess, xtol=1e-13)
        guess[:] = y
        return np.linalg.det(map2(y, g)[1] + np.eye(2))

    g_ref = brentq(det, pd["value"] - 2e-3, pd["value"] + 2e-3, xtol=1e-12)
    assert abs(pd["value"] - g_ref) < 1e-6, (pd["value"], g_ref)

"""Shooting, Floquet multipliers and continuation of periodic orbits (_floquet, _po_continuation).

References nobody here wrote: scipy `solve_ivp(DOP853)` monodromies at tight tolerance, scipy's
Mathieu characteristic values (tongue boundaries), the damped Mathieu growth rate q/2 - zeta,
the period-doubling cascade of the double-well Duffing oscillator published by Jordan & Smith
(Nonlinear ODEs, 4th ed., Sec. 13.3: x'' + 0.3x' - x + x^3 = G cos 1.2t is period 1 at G = 0.20,
period 2 at G = 0.28, period 4 at G = 0.29), and time-domain simulations.
"""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import paper_jacobian, paper_rhs
from scipy.integrate import solve_ivp
from scipy.special import mathieu_a, mathieu_b

from jaxosc import case_params, integrate
from jaxosc.orbits._continuation import OrbitContinuation, continue_orbits
from jaxosc.orbits._floquet import Shooting, find_periodic_orbit, shoot_periodic_orbit

# Guesses near orbits of case A without friction at omega = 1.3 (upper and lower branch).
A_STABLE = (0.32, -1.07, -0.06, 0.09)
A_UNSTABLE = (0.76, -0.47, -0.145, 0.042)


class Mathieu(eqx.Module):
    a: jax.Array
    q: jax.Array
    zeta: jax.Array


def mathieu_field(t, y, m):
    # y'' + 2 zeta y' + (a - 2 q cos 2t) y = 0, period pi
    return jnp.stack([y[1], -2 * m.zeta * y[1] - (m.a - 2 * m.q * jnp.cos(2 * t)) * y[0]])


def mathieu_period(m):
    return jnp.pi


def mathieu_a_lens(m):
    return m.a


MATHIEU_SHOOTING = Shooting(steps_per_period=400)


class Duffing(eqx.Module):
    gamma: jax.Array


def duffing_field(t, y, d):
    x, v = y
    return jnp.stack([v, -0.3 * v + x - x**3 + d.gamma * jnp.cos(1.2 * t)])


def duffing_period(d):
    return 2 * jnp.pi / 1.2


def duffing_gamma_lens(d):
    return d.gamma


def scipy_monodromy(rhs, jac, y0, t0, t1):
    """State and monodromy by DOP853 at rtol 1e-12 on the state plus variational equation."""
    n = len(y0)

    def full(t, z):
        y, P = z[:n], z[n:].reshape(n, n)
        return np.concatenate([rhs(t, y), (jac(t, y) @ P).ravel()])

    z0 = np.concatenate([y0, np.eye(n).ravel()])
    sol = solve_ivp(full, (t0, t1), z0, method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:n, -1], sol.y[n:, -1].reshape(n, n)


def sorted_eigs(M):
    w = np.linalg.eigvals(M)
    return w[np.lexsort((np.angle(w), -np.abs(w)))]


# --------------------------------------------------------------------------------------------
# Damped Mathieu equation


@pytest.mark.parametrize("a, q, zeta", [(1.0, 0.4, 0.05), (2.5, 1.0, 0.1), (0.3, 0.2, 0.0)])
def test_mathieu_multipliers_match_scipy(a, q, zeta):
    args = Mathieu(a=jnp.asarray(a), q=jnp.asarray(q), zeta=jnp.asarray(zeta))
    orb = shoot_periodic_orbit(
        mathieu_field,
        mathieu_period,
        [0.3, -0.2],
        args,
        where=mathieu_a_lens,
        config=MATHIEU_SHOOTING,
    )
    assert orb.converged and np.max(np.abs(orb.state)) < 1e-12  # the trivial orbit
    rhs = lambda t, y: np.array([y[1], -2 * zeta * y[1] - (a - 2 * q * np.cos(2 * t)) * y[0]])
    jac = lambda t, y: np.array([[0.0, 1.0], [-(a - 2 * q * np.cos(2 * t)), -2 * zeta]])
    _, M = scipy_monodromy(rhs, jac, np.zeros(2), 0.0, np.pi)
    ref = sorted_eigs(M)
    np.testing.assert_allclose(orb.multipliers, ref, atol=1e-8)
    # Liouville: det M = exp(-2 zeta pi)
    np.testing.assert_allclose(np.prod(orb.multipliers).real, np.exp(-2 * zeta * np.pi), rtol=1e-9)


@pytest.mark.parametrize("q", [0.5, 1.0])
def test_mathieu_tongue_boundaries_are_located_period_doublings(q):
    # The first instability tongue of y'' + (a - 2q cos 2t) y = 0 lies between the Mathieu
    # characteristic values b1(q) and a1(q); on its boundaries a multiplier is -1.
    args = Mathieu(a=jnp.asarray(0.8), q=jnp.asarray(q), zeta=jnp.asarray(0.0))
    branches = continue_orbits(
        mathieu_field,
        mathieu_period,
        mathieu_a_lens,
        args,
        np.zeros(2),
        bounds=(-0.3, 2.5),
        direction=0,
        config=MATHIEU_SHOOTING,
        settings=OrbitContinuation(step=0.05, max_step=0.1, max_depth=0),
    )
    assert len(branches) == 1
    pd = sorted(s.parameter for s in branches[0].special_points if s.kind == "period_doubling")
    assert len(pd) == 2
    np.testing.assert_allclose(pd, [mathieu_b(1, q), mathieu_a(1, q)], atol=1e-6)
    assert not any(s.kind == "neimark_sacker" for s in branches[0].special_points)


def test_damped_mathieu_growth_rate():
    # At the centre of the first tongue the Floquet exponent is q/2 - zeta + O(q^2).
    for q, zeta in ((0.1, 0.02), (0.05, 0.01)):
        args = Mathieu(a=jnp.asarray(1.0), q=jnp.asarray(q), zeta=jnp.asarray(zeta))
        orb = shoot_periodic_orbit(
            mathieu_field,
            mathieu_period,
            [0.0, 0.0],
            args,
            where=mathieu_a_lens,
            config=MATHIEU_SHOOTING,
        )
        rate = np.log(np.abs(orb.multipliers[0])) / np.pi
        assert abs(rate - (q / 2 - zeta)) < q**2 / 50
        assert not orb.stable


# --------------------------------------------------------------------------------------------
# Period doubling of the forced Duffing oscillator


def test_duffing_period_doubling_cascade_near_published_values():
    config = Shooting(steps_per_period=200)
    start = shoot_periodic_orbit(
        duffing_field,
        duffing_period,
        [1.0, 0.0],
        Duffing(gamma=jnp.asarray(0.20)),
        where=duffing_gamma_lens,
        settle=200,
        config=config,
    )
    assert start.converged and start.stable  # period 1 at G = 0.20
    branches = continue_orbits(
        duffing_field,
        duffing_period,
        duffing_gamma_lens,
        Duffing(gamma=jnp.asarray(0.20)),
        start,
        bounds=(0.15, 0.295),
        config=config,
        settings=OrbitContinuation(step=0.01, max_step=0.02, max_depth=1, max_points=120),
    )
    pd1 = [s for s in branches[0].special_points if s.kind == "period_doubling"]
    assert len(pd1) == 1 and 0.20 < pd1[0].parameter < 0.28
    np.testing.assert_allclose(pd1[0].multipliers.real.min(), -1.0, atol=1e-5)
    born = [b for b in branches if b.period == 2]
    assert len(born) == 1 and born[0].stable[1]
    pd2 = [s for s in born[0].special_points if s.kind == "period_doubling"]
    assert len(pd2) == 1 and 0.28 < pd2[0].parameter < 0.29

    # Independent check by simulation (DOP853): just below the located value the strobe
    # settles on one point, just above it alternates between two.
    g1 = pd1[0].parameter
    T = 2 * np.pi / 1.2
    for gamma, expect_two in ((g1 - 0.01, False), (g1 + 0.01, True)):
        rhs = lambda t, y, g=gamma: [y[1], -0.3 * y[1] + y[0] - y[0] ** 3 + g * np.cos(1.2 * t)]
        y0 = np.asarray(pd1[0].state) + 1e-3
        ts = T * np.arange(250, 254)
        sol = solve_ivp(rhs, (0, ts[-1]), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=ts)
        x = sol.y[0]
        assert abs(x[2] - x[0]) < 1e-5 and abs(x[3] - x[1]) < 1e-5
        assert (abs(x[1] - x[0]) > 1e-3) == expect_two


# --------------------------------------------------------------------------------------------
# The oscillator


def oscillator_rhs_and_jacobian(p):
    """Eqs. (2a, 2b) written out from the paper, with the smoothed friction x/sqrt(x^2+1), and
    their Jacobian (tests/helpers.py)."""
    return paper_rhs(p), paper_jacobian(p)


@pytest.mark.parametrize(
    "friction, omega, guess, spp, tol",
    [
        (False, 1.3, A_STABLE, 400, 1e-7),
        (False, 1.3, A_UNSTABLE, 400, 1e-7),
        (True, 1.15, (0.2626, -0.8009, -0.0668, 0.0996), 12800, 1e-6),
    ],
)
def test_oscillator_orbit_and_multipliers_match_scipy(friction, omega, guess, spp, tol):
    params = case_params("A", omega=omega, friction=friction)
    orb = find_periodic_orbit(params, guess, steps_per_period=spp)
    assert orb.converged and orb.residual < 1e-10
    assert np.linalg.norm(orb.state - np.asarray(guess)) < 0.05
    rhs, jac = oscillator_rhs_and_jacobian(params)
    y1, M = scipy_monodromy(rhs, jac, orb.state, 0.0, 2 * np.pi / omega)
    np.testing.assert_allclose(y1, orb.state, atol=10 * tol)  # periodic for scipy too
    np.testing.assert_allclose(orb.multipliers, sorted_eigs(M), atol=tol)


def test_stable_orbit_attracts_and_unstable_orbit_repels():
    params = case_params("A", omega=1.3, friction=False)
    orbits = find_periodic_orbit(params, np.array([A_STABLE, A_UNSTABLE]))
    assert orbits.converged.all()
    assert orbits.stable.tolist() == [True, False]
    stable, unstable = orbits.state
    # Stable: a perturbation of 1e-2 decays like |mu_max|^n.
    sol = integrate(params, stable + 1e-2, periods=200, steps_per_period=400)
    dist = np.max(np.abs(np.asarray(sol.strobe) - stable), axis=-1)
    assert dist[-1] < 1e-2 * orbits.spectral_radius[0] ** 200 * 100
    assert dist[-1] < 1e-8
    # Unstable: a perturbation of 1e-8 along the unstable eigenvector grows by mu_max per period.
    w, V = np.linalg.eig(orbits.monodromy[1])
    v = np.real(V[:, np.argmax(np.abs(w))])
    sol = integrate(
        params, unstable + 1e-8 * v / np.linalg.norm(v), periods=40, steps_per_period=400
    )
    dist = np.max(np.abs(np.asarray(sol.strobe) - unstable), axis=-1)
    growth = dist[8] / dist[4]
    np.testing.assert_allclose(growth, orbits.spectral_radius[1] ** 4, rtol=0.02)
    assert dist[-1] > 0.1


def test_multipliers_do_not_depend_on_the_sampling_phase():
    params = case_params("A", omega=1.3, friction=False)
    base = find_periodic_orbit(params, A_STABLE)
    T = 2 * np.pi / 1.3
    rhs, _ = oscillator_rhs_and_jacobian(params)
    for phase in (0.25, 0.6):
        # the same orbit sampled later: scipy carries the phase-0 state to tau = phase * T
        sol = solve_ivp(rhs, (0, phase * T), base.state, method="DOP853", rtol=1e-12, atol=1e-13)
        guess = sol.y[:, -1] + 1e-3
        orb = find_periodic_orbit(params, guess, phase=phase)
        assert orb.converged
        np.testing.assert_allclose(orb.state, sol.y[:, -1], atol=1e-8)
        np.testing.assert_allclose(orb.multipliers, base.multipliers, atol=1e-9)
        assert np.max(np.abs(orb.state - base.state)) > 0.1


def test_batch_over_omega_and_guesses_matches_single_solves():
    params = case_params("A", omega=1.3, friction=False)
    omegas = jnp.array([1.3, 1.32])
    batch = find_periodic_orbit(params.replace(omega=omegas), np.array([A_STABLE, A_UNSTABLE]))
    assert batch.state.shape == (2, 4) and batch.multipliers.shape == (2, 4)
    np.testing.assert_allclose(batch.parameter, omegas)
    for i, (omega, guess) in enumerate(zip((1.3, 1.32), (A_STABLE, A_UNSTABLE), strict=True)):
        one = find_periodic_orbit(params.replace(omega=omega), guess)
        np.testing.assert_allclose(batch.state[i], one.state, atol=1e-12)
        np.testing.assert_allclose(batch.multipliers[i], one.multipliers, atol=1e-10)
    assert batch.stable.tolist() == [True, False]


def test_diverging_guess_is_flagged_not_poisoning_the_batch():
    params = case_params("A", omega=1.3, friction=False)
    orbits = find_periodic_orbit(params, np.array([A_STABLE, (50.0, 0, 0, 0)]))
    assert orbits.converged.tolist() == [True, False]
    assert orbits.stable.tolist() == [True, False]
    assert np.all(np.isfinite(orbits.multipliers[0]))


def test_bad_settings_raise_input_error():
    from jaxosc import InputError

    params = case_params("A", omega=1.3, friction=False)
    with pytest.raises(InputError):
        find_periodic_orbit(params, A_STABLE, period=0)
    with pytest.raises(InputError):
        find_periodic_orbit(params, A_STABLE, method="euler")
    with pytest.raises(InputError):
        find_periodic_orbit(params, (1.0, 2.0))
    with pytest.raises(InputError):
        OrbitContinuation(step=1.0, max_step=0.1)


# --------------------------------------------------------------------------------------------
# Command line


def test_cli_single_orbit_json(tmp_path, capsys):
    from jaxosc.floquet import main

    code = main(
        [
            "--case",
            "A",
            "--no-friction",
            "--omega",
            "1.3",
            "--ic",
            "0.32,-1.07,-0.06,0.09",
            "--out",
            str(tmp_path),
            "--no-plot",
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("omega", "period", "orbit", "multipliers", "stable", "converged"):
        assert key in out
    assert out["converged"] and out["stable"] and out["period"] == 1
    assert len(out["orbit"]) == 4 and len(out["multipliers"]) == 4
    assert all(len(m) == 2 for m in out["multipliers"])
    assert max(np.hypot(*m) for m in out["multipliers"]) < 1
    # the moduli checked at twice the steps: 400 and 800 agree far below the tolerance
    assert out["multipliers_resolved"] and 0 <= out["multiplier_error"] < 1e-6
    assert [r["steps_per_period"] for r in out["resolutions"]] == [400, 800]
    assert out["steps_per_period"] == 800


def test_multipliers_resolved_from_a_coarse_grid_against_dop853():
    """Case A without friction at ω = 1.3 from 25 RK4 steps per period: the refinement doubles
    the steps until two resolutions agree to 1e-4 in modulus, and the moduli it returns lie
    within its error estimate (and 1e-4) of the DOP853 monodromy's (rtol 1e-12); with a
    tolerance of 0 nothing is refined."""
    from jaxosc.orbits._floquet import resolve_multipliers

    params = case_params("A", omega=1.3, friction=False)
    config = Shooting(steps_per_period=25)
    orb = find_periodic_orbit(params, A_STABLE, config=config)
    assert orb.converged
    res = resolve_multipliers(params, orb, config=config)
    rhs, jac = oscillator_rhs_and_jacobian(params)
    _, M = scipy_monodromy(rhs, jac, res.orbit.state, 0.0, 2 * np.pi / 1.3)
    ref = np.sort(np.abs(np.linalg.eigvals(M)))[::-1]
    err = np.max(np.abs(np.abs(res.orbit.multipliers) - ref))
    coarse = np.max(np.abs(np.abs(orb.multipliers) - ref))
    assert res.resolved and res.error <= 1e-4 and err <= res.error and err < 1e-4
    assert coarse > 1e-4  # the start was not good enough
    steps = [n for n, _ in res.history]
    assert steps == [25 * 2**i for i in range(len(steps))] and len(steps) >= 3
    assert res.config.steps_per_period == steps[-1] and res.chosen.steps_per_period == steps[-2]
    off = resolve_multipliers(params, orb, config=config, tol=0)
    assert off.orbit is orb and not off.resolved and np.isnan(off.error)


@pytest.mark.parametrize(
    "argv",
    [
        ["--omega", "-1"],
        ["--ic", "1,2,3"],
        ["--period", "0"],
        ["--set", "bogus=1"],
        ["--case", "C"],
        ["--continue", "--omega-min", "1.5", "--omega-max", "1.2"],
        ["--steps-per-period", "2"],
    ],
)
def test_cli_bad_input_exits_2(argv, tmp_path, capsys):
    from jaxosc.floquet import main

    assert main(argv + ["--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


@pytest.mark.slow
def test_compare_cxa_where_averaging_mislabels_stability():
    # Case A without friction: on part of the main branch the averaged slow flow has a weak
    # instability (a Hopf pair). The Floquet multipliers call the orbit stable there, and a
    # simulation started next to the orbit decides: it converges back.
    from jaxosc.orbits._compare import compare_with_cxa

    params = case_params("A", omega=1.3, friction=False)
    cmp = compare_with_cxa(params, 1.0, 1.3, points=12, continue_branches=False)
    wrong = [d for d in cmp.disagreements if d["cxa"] == "unstable" and d["floquet"] == "stable"]
    assert wrong and all(1.05 < d["omega_min"] <= d["omega_max"] < 1.25 for d in wrong)
    seed = cmp.seeds[wrong[0]["cxa_branch"]]
    inside = (seed["omega"] >= wrong[0]["omega_min"]) & (seed["omega"] <= wrong[0]["omega_max"])
    j = np.flatnonzero(inside & seed["matched"])[0]
    omega = seed["omega"][j]
    params = params.replace(omega=omega)
    orb = find_periodic_orbit(params, seed["state"][j])
    assert orb.converged and orb.stable
    np.testing.assert_allclose(orb.spectral_radius, seed["spectral_radius"][j], rtol=1e-3)
    sol = integrate(params, orb.state + 1e-2, periods=300, steps_per_period=400)
    assert np.max(np.abs(np.asarray(sol.strobe)[-1] - orb.state)) < 1e-8
    # the trivial state's upper tongue edge: averaged and Floquet values close but distinct
    assert len(cmp.tongue["floquet"]) == 1
    assert 0 < abs(cmp.tongue["cxa"][-1] - cmp.tongue["floquet"][-1]) < 5e-3


@pytest.mark.slow
def test_cli_compare_cxa(tmp_path, capsys):
    from jaxosc.floquet import main

    code = main(
        [
            "--case",
            "A",
            "--no-friction",
            "--compare-cxa",
            "--omega",
            "1.3",
            "--ic",
            ",".join(map(str, A_STABLE)),
            "--omega-min",
            "1.0",
            "--omega-max",
            "1.3",
            "--cxa-points",
            "12",
            "--max-points",
            "25",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    cmp = out["comparison"]
    for key in ("agreement", "disagreements", "seeds", "orbit_branches", "tongue"):
        assert key in cmp
    assert cmp["orbit_branches"] and cmp["agreement"]["compared"] > 10
    assert any(f.endswith("floquet_vs_cxa_A_nofr.png") for f in out["files"])


def test_branch_chunks_round_trip_through_a_checkpoint(tmp_path):
    from jaxosc.continuation import Branch, SpecialPoint
    from jaxosc.io._checkpoint import Checkpoint
    from jaxosc.orbits._compare import branch_arrays, branches_from_arrays

    rng = np.random.default_rng(0)
    sp = SpecialPoint(
        kind="neimark_sacker",
        value=1.2,
        state=rng.normal(size=4),
        eigenvalues=rng.normal(size=4) + 1j * rng.normal(size=4),
        index=3,
        period=1,
    )
    branches = [
        Branch(
            value=np.linspace(1, 2, 6),
            state=rng.normal(size=(6, 4)),
            eigenvalues=rng.normal(size=(6, 4)) + 0j,
            stable=np.arange(6) < 3,
            iterations=np.arange(6),
            special_points=(sp,),
            period=1,
            phase=0.25,
            origin="start",
            status=("bounds", "trivial"),
        ),
        Branch(
            value=np.linspace(1, 2, 3),
            state=rng.normal(size=(3, 4)),
            eigenvalues=np.ones((3, 4)) + 0j,
            stable=np.ones(3, bool),
            iterations=np.ones(3, int),
            special_points=(),
            period=2,
            phase=0.0,
            origin="period_doubling@1.5",
            status=("start", "bounds"),
        ),
    ]
    amps = [rng.normal(size=(6, 2)), rng.normal(size=(3, 2))]
    store = Checkpoint(tmp_path, "floquet-test", {"x": 1})
    store.save(0, branch_arrays(branches, amps))
    back, back_amps = branches_from_arrays(Checkpoint(tmp_path, "floquet-test", {"x": 1}).load(0))
    for a, b, x, y in zip(branches, back, amps, back_amps, strict=True):
        for name in ("value", "state", "eigenvalues", "stable", "iterations"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.period, a.phase, a.origin, a.termination) == (
            b.period,
            b.phase,
            b.origin,
            b.termination,
        )
        np.testing.assert_array_equal(x, y)
        assert len(a.special_points) == len(b.special_points)
    s = back[0].special_points[0]
    assert (s.kind, s.index, s.period, s.value) == ("neimark_sacker", 3, 1, 1.2)
    np.testing.assert_array_equal(s.eigenvalues, sp.eigenvalues)


@pytest.mark.slow
def test_cli_continue_writes_branches_and_figure(tmp_path, capsys):
    from jaxosc.floquet import main

    argv = [
        "--case",
        "A",
        "--no-friction",
        "--omega",
        "1.3",
        "--ic",
        ",".join(map(str, A_STABLE)),
        "--continue",
        "--omega-min",
        "1.25",
        "--omega-max",
        "1.35",
        "--max-points",
        "12",
        "--switch-depth",
        "0",
        "--out",
        str(tmp_path),
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (branch,) = out["branches"]
    omega = np.asarray(branch["omega"])
    assert branch["period"] == 1 and all(branch["stable"])
    assert omega.min() < 1.26 and omega.max() > 1.34  # both directions, to the window's edges
    assert np.all(np.asarray(branch["spectral_radius"]) < 1)
    # under the continuation's own name, not the single orbit's
    assert any(f.endswith("floquet_branch_A_w1.3_nofr.png") for f in out["files"])
    assert not any("floquet_A_w" in f for f in out["files"])
    assert not (tmp_path / ".checkpoints" / "floquet-continue").exists() or not any(
        (tmp_path / ".checkpoints").glob("floquet-continue-*/chunk-*")
    )


@pytest.mark.parametrize("case, friction", [("A", True), ("A", False), ("B", False)])
def test_cli_default_guess_converges(case, friction, tmp_path, capsys):
    # Newton from the raw default states does not converge for these; the default settles
    # 100 periods first (as the paper's orbit figures). The orbit found must be periodic for
    # scipy's DOP853 on the equations written out from the paper.
    from jaxosc.floquet import main

    argv = ["--case", case, "--out", str(tmp_path), "--no-plot", "--json"]
    argv += ["--steps-per-period", "400"] if friction else ["--no-friction"]
    argv += ["--multiplier-tol", "0"]  # the orbit is checked here, not its multipliers
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] and out["residual"] < 1e-10
    params = case_params(case, omega=out["omega"], friction=friction)
    rhs, jac = oscillator_rhs_and_jacobian(params)
    y1, _ = scipy_monodromy(rhs, jac, np.asarray(out["orbit"]), 0.0, 2 * np.pi / out["omega"])
    np.testing.assert_allclose(y1, out["orbit"], atol=1e-3 if friction else 1e-6)


def test_cli_continue_from_a_guess_that_does_not_converge_is_an_error(tmp_path, capsys):
    from jaxosc.floquet import main

    argv = [
        "--case",
        "A",
        "--no-friction",
        "--settle",
        "0",
        "--continue",
        "--out",
        str(tmp_path),
        "--no-plot",
        "--json",
    ]
    assert main(argv) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "did not converge" in err[0]
    out = json.loads(captured.out)
    assert out["converged"] is False and out["branches"] == [] and "error" in out
    assert not list(tmp_path.glob("*.npz"))

"""Harmonic balance: closed forms nobody here wrote, scipy DOP853 orbits, Floquet multipliers."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import paper_rhs, scipy_reference

import jaxosc
from jaxosc import harmonic as hb
from jaxosc._errors import InputError
from jaxosc.harmonic._basis import resize


class Forced(eqx.Module):
    omega: jax.Array
    zeta: jax.Array
    beta: jax.Array
    gamma: jax.Array


def forced_duffing(p, u, v, phase):
    """x'' + 2ζx' + x + βx³ = Γ cos ωt (β = 0: the linear oscillator)."""
    return p.gamma * jnp.cos(phase) - 2.0 * p.zeta * v - u - p.beta * u**3


class Mathieu(eqx.Module):
    omega: jax.Array
    a: jax.Array
    q: jax.Array
    zeta: jax.Array


def damped_mathieu(p, u, v, phase):
    """y'' + 2ζy' + (a − 2q cos 2t)y = 0 (t = τ, ω = 1)."""
    return -2.0 * p.zeta * v - (p.a - 2.0 * p.q * jnp.cos(2.0 * phase)) * u


def _forced(omega, zeta, beta, gamma=1.0):
    return Forced(*(jnp.asarray(x, float) for x in (omega, zeta, beta, gamma)))


@pytest.mark.parametrize("omega", [0.5, 0.97, 1.6])
def test_linear_oscillator_one_harmonic_is_exact(omega):
    zeta = 0.05
    prob = hb.HarmonicBalance(1, 8, model=forced_duffing, dof=1)
    sol = hb.solve_harmonic_balance(prob, np.zeros(3), _forced(omega, zeta, 0.0))
    assert bool(sol.converged)
    amp = hb.first_harmonic(np.asarray(sol.z), 1)[0]
    exact = 1.0 / np.sqrt((1 - omega**2) ** 2 + (2 * zeta * omega) ** 2)
    assert abs(amp - exact) < 1e-12 * exact
    # more harmonics stay zero: the response is exactly one harmonic
    prob5 = hb.HarmonicBalance(5, 32, model=forced_duffing, dof=1)
    z5 = np.asarray(hb.solve_harmonic_balance(prob5, np.zeros(11), _forced(omega, zeta, 0)).z)
    assert np.max(np.abs(z5[3:])) < 1e-13 and abs(hb.first_harmonic(z5, 5)[0] - exact) < 1e-12


def test_linear_oscillator_hill_exponents_are_the_damped_eigenvalues():
    omega, zeta = 1.3, 0.05
    prob = hb.HarmonicBalance(4, 32, model=forced_duffing, dof=1)
    p = _forced(omega, zeta, 0.0)
    z = hb.solve_harmonic_balance(prob, np.zeros(9), p).z
    exact = -zeta + 1j * np.sqrt(1 - zeta**2)
    mu = np.asarray(hb.floquet_multipliers(prob, z, p))
    expected = np.exp(np.array([exact, np.conj(exact)]) * 2 * np.pi / omega)
    assert np.allclose(np.sort_complex(mu), np.sort_complex(expected), atol=1e-12)


@pytest.mark.parametrize("omega, beta, zeta", [(1.2, 0.5, 0.02), (0.8, 1.0, 0.1), (1.5, 0.3, 0.0)])
def test_duffing_first_order_hb_closed_form(omega, beta, zeta):
    """H = 1: [(1 − ω²)a + ¾βa³]² + (2ζωa)² = Γ² (the classical first-order HB response,
    undamped: the backbone-shifted curve Γ = (1 − ω²)a + ¾βa³)."""
    gamma = 0.3
    prob = hb.HarmonicBalance(1, 16, model=forced_duffing, dof=1)
    sol = hb.solve_harmonic_balance(
        prob, np.array([0.0, 0.5, 0.0]), _forced(omega, zeta, beta, gamma)
    )
    assert bool(sol.converged)
    a = hb.first_harmonic(np.asarray(sol.z), 1)[0]
    lhs = ((1 - omega**2) * a + 0.75 * beta * a**3) ** 2 + (2 * zeta * omega * a) ** 2
    assert abs(lhs - gamma**2) < 1e-12


def test_duffing_higher_harmonics_converge_to_the_scipy_orbit():
    """The forced Duffing orbit: the HB state at t = 0 against a DOP853 orbit (stroboscopic
    fixed point), error shrinking with H."""
    omega, zeta, beta, gamma = 1.4, 0.05, 1.0, 1.0
    p = _forced(omega, zeta, beta, gamma)

    def rhs(t, y):
        return [y[1], gamma * np.cos(omega * t) - 2 * zeta * y[1] - y[0] - beta * y[0] ** 3]

    # settle on the attracting orbit: 400 periods (the transient decays as e^(-90))
    y = scipy_reference(rhs, [1.0, 0.0], 400 * 2 * np.pi / omega, rtol=1e-10, atol=1e-12).y[:, -1]
    errors = []
    z = np.array([0.0, 1.0, 0.0])
    for H in (1, 3, 5, 7, 9):
        prob = hb.HarmonicBalance(H, 64, model=forced_duffing, dof=1)
        sol = hb.solve_harmonic_balance(prob, resize(z, (len(z) - 1) // 2, H), p)
        z = np.asarray(sol.z)
        st = hb.state_at(z, H, omega)
        errors.append(np.max(np.abs(st - y)))
    # geometric convergence (measured ÷10-20 per two harmonics: the odd harmonics)
    assert errors[-1] < 1e-5, errors
    assert all(b < 0.2 * a for a, b in zip(errors[:-1], errors[1:], strict=True)), errors


def test_damped_mathieu_hill_multipliers_match_scipy_monodromy():
    """Hill's method at the trivial solution against a DOP853 monodromy over T = 2π (both
    selection criteria), inside and outside the first tongue."""
    for a, q, zeta in ((1.0, 0.4, 0.05), (2.5, 1.0, 0.1), (0.6, 0.2, 0.02)):

        def rhs(t, y, a=a, q=q, zeta=zeta):
            return [y[1], -2 * zeta * y[1] - (a - 2 * q * np.cos(2 * t)) * y[0]]

        M = np.column_stack([scipy_reference(rhs, e, 2 * np.pi).y[:, -1] for e in np.eye(2)])
        exact = np.sort_complex(np.linalg.eigvals(M))
        prob = hb.HarmonicBalance(12, 64, model=damped_mathieu, dof=1)
        p = Mathieu(*(jnp.asarray(x, float) for x in (1.0, a, q, zeta)))
        for crit in ("eigenvector", "imag"):
            mu = np.asarray(hb.floquet_multipliers(prob, jnp.zeros(25), p, criterion=crit))
            assert np.allclose(np.sort_complex(mu), exact, atol=1e-8), (a, q, crit, mu, exact)


def test_aft_jacobian_matches_finite_differences():
    params = jaxosc.case_params("A", omega=1.2, friction=True)
    # a smooth friction layer resolved by the samples: αΩ|u'| small enough near reversals
    params = params.replace(alpha=30.0, spring="rational")
    prob = hb.HarmonicBalance(3, 256)
    rng = np.random.default_rng(0)
    z = 0.3 * rng.standard_normal(prob.size)
    J = np.asarray(prob.jacobian(jnp.asarray(z), params))
    residual = jax.jit(prob.residual)  # one compiled residual for the 4n differences
    h = 1e-6
    fd = np.column_stack(
        [
            (
                np.asarray(residual(jnp.asarray(z + h * e), params))
                - np.asarray(residual(jnp.asarray(z - h * e), params))
            )
            / (2 * h)
            for e in np.eye(prob.size)
        ]
    )
    assert np.max(np.abs(J - fd)) < 1e-6 * (1 + np.max(np.abs(J)))
    # the analytic AFT Jacobian is JAX's derivative of the AFT residual to round-off (one
    # jvp in a random direction), with the hand-written derivatives of the paper's equations
    # and with the generic linearisation of any model
    generic = hb.HarmonicBalance(3, 256, model=lambda p, u, v, ph: prob.model(p, u, v, ph))
    d = jnp.asarray(rng.standard_normal(prob.size))
    jvp = jax.jit(lambda x, dx: jax.jvp(lambda y: prob.residual(y, params), (x,), (dx,))[1])
    ref = np.asarray(jvp(jnp.asarray(z), d))
    for pr in (prob, generic):
        Jd = np.asarray(jax.jit(pr.jacobian)(jnp.asarray(z), params)) @ np.asarray(d)
        assert np.max(np.abs(Jd - ref)) < 1e-13 * np.max(np.abs(ref))
    # Hill's velocity block is the projected velocity Jacobian: finite differences of the
    # residual in the velocity coefficients
    J0, D1 = prob.hill_blocks(jnp.asarray(z), params)
    W = 1.2
    D = np.kron(np.eye(2), hb._basis.derivative(3))
    zv = np.zeros(prob.size)
    cv = np.column_stack(
        [
            (
                np.asarray(residual(jnp.asarray(z), params, jnp.asarray(zv + h * e)))
                - np.asarray(residual(jnp.asarray(z), params, jnp.asarray(zv - h * e)))
            )
            / (2 * h)
            for e in np.eye(prob.size)
        ]
    )
    assert np.max(np.abs(np.asarray(D1) - 2 * W * D - cv)) < 1e-6 * (1 + np.max(np.abs(cv)))
    assert np.allclose(np.asarray(J0), J)


def _shoot(params, guess, spp):
    orb = jaxosc.find_periodic_orbit(params, guess, steps_per_period=spp)
    assert bool(orb.converged)
    return orb


def _scipy_period_map(params, y0, rtol=1e-12):
    T = 2 * np.pi / float(params.omega)
    return scipy_reference(paper_rhs(params), y0, T, rtol=rtol, atol=1e-12).y[:, -1]


def test_paper_orbit_five_harmonics_against_dop853_shooting():
    """Case A without friction at ω = 1.3: the periodic orbit of Eqs. (2a, 2b) re-typed in
    NumPy, by Newton (fsolve) on a DOP853 period map (rtol 1e-10), and the HB solution with
    H = 5: the harmonics 0..5 of both carts agree to 1e-4 (measured 3e-6; a 1 % error in q
    moves them by 4e-3), the HB state is a periodic point of DOP853 to 2e-3, and Hill's
    multipliers are the DOP853 monodromy's to 1e-4 (7e-5)."""
    from scipy.optimize import fsolve

    params = jaxosc.case_params("A", omega=1.3, friction=False)
    T = 2 * np.pi / 1.3
    rhs = paper_rhs(params)
    period_map = lambda y: scipy_reference(rhs, y, T, rtol=1e-10, atol=1e-12).y[:, -1]  # noqa: E731
    y = fsolve(lambda y: period_map(y) - y, [0.32, -1.07, -0.06, 0.09], xtol=1e-12)
    assert np.max(np.abs(period_map(y) - y)) < 1e-9
    samples = scipy_reference(rhs, y, T, rtol=1e-10, atol=1e-12, t_eval=np.arange(256) * T / 256)
    H = 5
    ref = np.concatenate([hb.coefficients_from_samples(samples.y[j], H) for j in (0, 2)])
    prob = hb.make_problem(H, friction=False)
    sol = hb.solve_harmonic_balance(prob, ref, params)
    assert bool(sol.converged)
    assert np.max(np.abs(np.asarray(sol.z) - ref)) < 1e-4
    y_hb = hb.state_at(np.asarray(sol.z), H, 1.3)
    assert np.max(np.abs(period_map(y_hb) - y_hb)) < 2e-3
    # Hill's multipliers at this same ω against the DOP853 monodromy (rtol 1e-12): the largest
    # |μ| 0.906208 against 0.906278, H = 5's truncation (docs/harmonic.md)
    from test_floquet import oscillator_rhs_and_jacobian, scipy_monodromy

    _, M = scipy_monodromy(*oscillator_rhs_and_jacobian(params), y, 0.0, T)
    ref = np.sort(np.abs(np.linalg.eigvals(M)))[::-1]
    mu = np.sort(np.abs(np.asarray(hb.floquet_multipliers(prob, sol.z, params))))[::-1]
    assert abs(ref[0] - 0.906278) < 1e-6, ref
    assert np.max(np.abs(mu - ref)) < 1e-4


def test_multiplier_error_in_the_samples_tracks_the_aliasing_error():
    """`multiplier_error` (points solved again with twice the AFT samples) at N = 14 < 6H,
    where the quintic springs alias: the estimate lies within a factor 3 of the moduli's
    actual error against N = 512 (converged to round-off in N; measured 1.7e-6)."""
    import types

    from jaxosc.harmonic._resolution import multiplier_error

    params = jaxosc.case_params("A", omega=1.3, friction=False)
    T = 2 * np.pi / 1.3
    samples = scipy_reference(  # starting coefficients: the orbit sampled by DOP853
        paper_rhs(params), [0.31832063, -1.07130097, -0.06085292, 0.0898942], T, rtol=1e-10,
        t_eval=np.arange(256) * T / 256,
    ).y  # fmt: skip
    z0 = np.concatenate([hb.coefficients_from_samples(samples[j], 5) for j in (0, 2)])
    moduli = {}
    for N in (512, 14):
        prob = hb.make_problem(5, N, friction=False)
        sol = hb.solve_harmonic_balance(prob, z0, params)
        assert bool(sol.converged)
        mu = np.asarray(hb.floquet_multipliers(prob, sol.z, params))
        moduli[N] = np.sort(np.abs(mu))
    branch = types.SimpleNamespace(
        parameter=np.array([1.3]), z=np.asarray(sol.z)[None], multipliers=mu[None]
    )
    response = types.SimpleNamespace(problem=prob, branches=(branch,), special_points=lambda: ())
    estimate = multiplier_error(response, params)
    true = np.max(np.abs(moduli[14] - moduli[512]))
    assert estimate.points == 1 and estimate.samples == 14 and estimate.fine_samples == 28
    assert true > 1e-6 and true / 3 < estimate.error < 3 * true, (true, estimate)


@pytest.mark.slow
def test_paper_orbit_converges_to_dop853_with_harmonics():
    """Case A, no friction, ω = 1.3 (stable orbit of docs/floquet.md): the HB state at τ = 0
    is a periodic point of a DOP853 integration of Eqs. (2a, 2b) re-typed in NumPy, to a
    tolerance shrinking with H; its Hill multipliers are the shooting orbit's."""
    params = jaxosc.case_params("A", omega=1.3, friction=False)
    orb = _shoot(params, (0.32, -1.07, -0.06, 0.09), 400)
    ts, ys = jaxosc.orbit_trajectory(params, orb.state, steps_per_period=256)
    u = ys[:-1, [0, 2]].T
    errs = []
    for H in (1, 3, 5, 7, 9):
        prob = hb.make_problem(H, friction=False)
        z0 = np.concatenate([hb.coefficients_from_samples(u[j], H) for j in range(2)])
        sol = hb.solve_harmonic_balance(prob, z0, params)
        assert bool(sol.converged)
        y0 = hb.state_at(np.asarray(sol.z), H, 1.3)
        errs.append(np.max(np.abs(_scipy_period_map(params, y0) - y0)))
    # measured 5e-2, 5e-3, 1e-3, 9e-5, ...: the quintic springs at |u| ~ 1 spread the orbit
    # over many harmonics
    assert errs[0] > 1e-2 and errs[-1] < 5e-5, errs
    assert all(b < 0.3 * a for a, b in zip(errs[:-1], errs[1:], strict=True)), errs
    mu = np.asarray(hb.floquet_multipliers(prob, sol.z, params))
    ref = orb.multipliers
    assert np.allclose(np.sort_complex(mu), np.sort_complex(ref), atol=1e-6), (mu, ref)


@pytest.mark.slow
def test_paper_orbit_with_friction_against_shooting():
    """Case A with friction (α = 1e3), ω = 1.15: HB (H = 7, default N) against the shooting
    orbit (6400 RK4 steps) in state and multipliers."""
    params = jaxosc.case_params("A", omega=1.15, friction=True)
    orb = _shoot(params, (0.2626, -0.8009, -0.0668, 0.0996), 6400)
    ts, ys = jaxosc.orbit_trajectory(params, orb.state, steps_per_period=6400)
    u = ys[:-1, [0, 2]].T
    prob = hb.make_problem(7, friction=True)
    z0 = np.concatenate([hb.coefficients_from_samples(u[j], 7) for j in range(2)])
    sol = hb.solve_harmonic_balance(prob, z0, params)
    y0 = hb.state_at(np.asarray(sol.z), 7, 1.15)
    assert np.max(np.abs(y0 - orb.state)) < 1e-4
    mu = np.abs(np.asarray(hb.floquet_multipliers(prob, sol.z, params)))
    assert np.allclose(mu, np.sort(np.abs(orb.multipliers))[::-1], atol=2e-3), mu


@pytest.mark.slow
def test_batch_over_q_equals_single_evaluations():
    params = jaxosc.case_params("B", omega=1.1, friction=False)
    prob = hb.HarmonicBalance(3, 64)
    qs = jnp.linspace(0.1, 0.3, 5)
    batch = params.replace(q=qs)
    rng = np.random.default_rng(1)
    Z = jnp.asarray(0.2 * rng.standard_normal((5, prob.size)))
    R, J = hb.residual_batch(prob, Z, batch)
    stable, top, lam = hb.hill_stability_batch(prob, Z, batch)
    sol = hb.solve_batch(prob, Z, batch)
    for i in range(5):
        p = params.replace(q=float(qs[i]))
        assert np.allclose(R[i], prob.residual(Z[i], p), atol=1e-14)
        assert np.allclose(J[i], prob.jacobian(Z[i], p), atol=1e-13)
        s1, t1, _ = hb.hill_stability(prob, Z[i], p)
        assert bool(s1) == bool(stable[i]) and abs(float(t1) - float(top[i])) < 1e-10
        one = hb.solve_harmonic_balance(prob, Z[i], p)
        if bool(one.converged):
            assert np.allclose(sol.z[i], one.z, atol=1e-10)


def test_bad_problem_raises_input_error():
    with pytest.raises(InputError):
        hb.HarmonicBalance(5, 10)
    with pytest.raises(InputError):
        hb.HarmonicBalance(0, 64)


def test_duffing_continuation_folds_and_stability_match_the_closed_form():
    """H = 1 continuation of x'' + 2ζx' + x + βx³ = Γ cos ωt through its hysteresis: every
    point satisfies the closed form F(a, ω) = 0, the located folds satisfy ∂F/∂a = 0, and
    Hill's method labels the middle (saddle) branch unstable, the outer ones stable."""
    zeta, beta, gamma = 0.02, 0.5, 0.1
    prob = hb.HarmonicBalance(1, 16, model=forced_duffing, dof=1)
    p = _forced(1.0, zeta, beta, gamma)
    z0 = np.asarray(hb.solve_harmonic_balance(prob, np.array([0.0, 0.1, 0.0]), p).z)
    br = hb.continue_harmonic_balance(prob, z0, p, lam_range=(0.8, 1.8), max_step=0.05)
    a, w = br.amplitudes[:, 0], br.parameter

    def F(a, w):
        return ((1 - w**2) * a + 0.75 * beta * a**3) ** 2 + (2 * zeta * w * a) ** 2 - gamma**2

    def dFda(a, w):
        s = (1 - w**2) * a + 0.75 * beta * a**3
        return 2 * s * (1 - w**2 + 2.25 * beta * a**2) + 8 * (zeta * w) ** 2 * a

    assert np.max(np.abs(F(a, w))) < 1e-12
    folds = [sp for sp in br.special_points if sp.kind == "fold"]
    assert len(folds) == 2
    for sp in folds:
        assert abs(dFda(sp.a1, sp.parameter)) < 1e-8 * gamma
        assert np.min(np.abs(sp.multipliers - 1.0)) < 1e-6  # a multiplier +1 at the fold
    # folds lie between points index and index + 1: the segment between them is the saddle
    i1, i2 = sorted(sp.index for sp in folds)
    assert not br.stable[i1 + 1 : i2 + 1].any()
    assert br.stable[: i1 + 1].all() and br.stable[i2 + 1 :].all()


def test_cli_bad_input_exits_2(capsys, tmp_path):
    from jaxosc.cli.harmonic_balance import main

    for argv in (
        ["--harmonics", "0"],
        ["--case", "C"],
        ["--omega-min", "1.5", "--omega-max", "1.2"],
        ["--harmonics", "5", "--samples", "8"],
        ["--set", "zeta1=-1"],
    ):
        assert main([*argv, "--out", str(tmp_path), "--no-plot"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and "\n" not in err


@pytest.mark.slow
def test_cli_json_branches_and_special_points(capsys, tmp_path):
    import json

    from jaxosc.cli.harmonic_balance import main

    argv = [
        "--case",
        "A",
        "--no-friction",
        "--harmonics",
        "3",
        "--omega-min",
        "1.2",
        "--omega-max",
        "1.4",
        "--json",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["harmonics"] == 3 and out["samples"] >= 7
    assert out["branches"] and all(
        len(b["omega"]) == len(b["a1"]) == len(b["a2"]) == len(b["stable"]) for b in out["branches"]
    )
    assert {"png", "npz"} <= {f.rsplit(".", 1)[-1] for f in out["files"]}
    # the main branch of case A without friction is stable at 1.3 (Floquet: |mu| = 0.906)
    assert any(
        s
        for b in out["branches"]
        for w, a, s in zip(b["omega"], b["a1"], b["stable"], strict=True)
        if abs(w - 1.3) < 0.02 and a > 0.5
    )


def test_hb_overlay_bad_value_exits_2_and_failure_keeps_the_main_result(capsys, monkeypatch):
    """`--hb 0` is refused before any work; an overlay that raises is one warning line and
    `(None, None)`, so the command writes its main result without it."""
    from jaxosc.cli import bifurcation, frequency_response, harmonic_balance as cli_hb

    for main in (frequency_response.main, bifurcation.main):
        assert main(["--hb", "0", "--no-plot"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and "--hb" in err and "\n" not in err

    def boom(*args, **kwargs):
        raise RuntimeError("no convergence\nsecond line")

    monkeypatch.setattr(hb, "harmonic_response", boom)
    params = jaxosc.case_params("A", friction=False)
    assert cli_hb.overlay(params, 1.2, 1.3, 1) == (None, None)
    err = capsys.readouterr().err.strip()
    assert err == "warning: HB overlay skipped: RuntimeError: no convergence"


@pytest.mark.slow
def test_frequency_response_hb_overlay(capsys, tmp_path):
    """`frequency_response --hb 2`: the JSON gains "hb" with harmonic_balance's keys, the data
    file its arrays under hb_, and the figure is written."""
    import json

    from jaxosc.cli.frequency_response import main
    from jaxosc.io import load_data

    argv = ["--case", "A", "--no-friction", "--omega-min", "1.25", "--omega-max", "1.35"]
    assert main([*argv, "--hb", "2", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    h = out["hb"]
    assert {"branches", "special_points", "trivial", "harmonics", "samples"} <= set(h)
    assert h["harmonics"] == 2 and h["branches"]
    assert {"omega", "a1", "a2", "stable", "ends", "spectral_radius"} <= set(h["branches"][0])
    npz = next(f for f in out["files"] if f.endswith(".npz"))
    arrays, _ = load_data(npz)
    assert "hb_trivial_omega" in arrays and "hb_branch0_z" in arrays
    assert any(f.endswith(".png") for f in out["files"])


@pytest.mark.slow
def test_bifurcation_hb_overlay(capsys, tmp_path):
    """`bifurcation --mode brute --hb 2`: the JSON gains "hb" beside the diagram, the data file
    its arrays under hb_, and the figure is written."""
    import json

    from jaxosc.cli.bifurcation import main
    from jaxosc.io import load_data

    argv = ["--case", "A", "--no-friction", "--mode", "brute", "--omega-min", "1.25"]
    argv += ["--omega-max", "1.35", "--points", "16", "--transient", "20", "--periods", "10"]
    assert main([*argv, "--no-cxa", "--hb", "2", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["brute"]["omega"]) == 16 and out.get("cxa") is None
    h = out["hb"]
    assert h["harmonics"] == 2 and h["branches"]
    assert {"omega", "a1", "a2", "stable", "ends", "spectral_radius"} <= set(h["branches"][0])
    npz = next(f for f in out["files"] if f.endswith(".npz"))
    arrays, _ = load_data(npz)
    assert "hb_trivial_omega" in arrays and "brute_omega" in arrays
    assert any(f.endswith(".png") for f in out["files"])


class DoubleWell(eqx.Module):
    omega: jax.Array
    delta: jax.Array
    gamma: jax.Array


def double_well(p, u, v, phase):
    """x'' + δx' − x + x³ = γ cos ωt (Holmes's Duffing oscillator)."""
    return p.gamma * jnp.cos(phase) - p.delta * v + u - u**3


def _double_well_monodromy(gamma, y0, periods):
    """DOP853 (rtol 1e-11) of the state and its variational equations over `periods` T."""
    T = 2 * np.pi / 1.2

    def rhs(t, Y):
        x, v = Y[:2]
        M = Y[2:].reshape(2, 2)
        J = np.array([[0.0, 1.0], [1.0 - 3.0 * x**2, -0.3]])
        return np.concatenate([[v, gamma * np.cos(1.2 * t) - 0.3 * v + x - x**3], (J @ M).ravel()])

    Y0 = np.concatenate([y0, np.eye(2).ravel()])
    end = scipy_reference(rhs, Y0, periods * T, rtol=1e-11, atol=1e-12).y[:, -1]
    return end[:2], np.linalg.eigvals(end[2:].reshape(2, 2))


@pytest.mark.slow
def test_period_two_branch_from_a_period_doubling_matches_scipy_shooting():
    """Holmes's Duffing oscillator (δ = 0.3, ω = 1.2) continued in γ: the period-1 orbit of the
    right well period-doubles (a multiplier −1 of a DOP853 monodromy there), and the branch of
    period 2T started from that point without any given seed is a 2T-periodic orbit of DOP853
    (not a T-periodic one) whose Hill multipliers are the monodromy's over 2T."""
    where = lambda q: q.gamma  # noqa: E731
    p = DoubleWell(*(jnp.asarray(x, float) for x in (1.2, 0.3, 0.2)))
    T = 2 * np.pi / 1.2
    settle = scipy_reference(
        lambda t, y: [y[1], 0.2 * np.cos(1.2 * t) - 0.3 * y[1] + y[0] - y[0] ** 3],
        [1.0, 0.0],
        61 * T,
        rtol=1e-10,
        t_eval=60 * T + T * np.arange(64) / 64,
    )
    prob = hb.HarmonicBalance(6, 64, model=double_well, dof=1)
    z0 = hb.coefficients_from_samples(settle.y[0], 6)
    br = hb.continue_harmonic_balance(prob, z0, p, where=where, lam_range=(0.2, 0.3), direction=1)
    (pd,) = [sp for sp in br.special_points if sp.kind == "period_doubling"]
    _, mu = _double_well_monodromy(pd.parameter, hb.state_at(pd.z, 6, 1.2), 1)
    assert np.min(np.abs(mu + 1.0)) < 1e-3
    resp = hb.HarmonicResponse(
        branches=(br,),
        trivial_parameter=np.zeros(0),
        trivial_stable=np.zeros(0, bool),
        trivial_points=(),
        problem=prob,
        lam_range=(0.2, 0.3),
    )
    sub = hb.subharmonic_response(prob, p, (0.2, 0.3), response=resp, where=where)
    (b,) = sub.branches
    assert sub.problem.period == 2 and b.parameter.min() > pd.parameter - 1e-9
    gamma = 0.275
    i = int(np.argmin(np.abs(b.parameter - gamma)))
    pg = DoubleWell(p.omega, p.delta, jnp.asarray(gamma))
    sol = hb.solve_harmonic_balance(sub.problem, b.z[i], pg)
    assert bool(sol.converged)
    y0 = hb.state_at(np.asarray(sol.z), 12, 0.6)
    y2, mu2 = _double_well_monodromy(gamma, y0, 2)
    y1, _ = _double_well_monodromy(gamma, y0, 1)
    assert np.max(np.abs(y2 - y0)) < 1e-4 and np.max(np.abs(y1 - y0)) > 1e-2
    mu_hb = np.asarray(hb.floquet_multipliers(sub.problem, sol.z, pg))
    assert np.allclose(np.sort_complex(mu_hb), np.sort_complex(mu2), atol=1e-3)


@pytest.mark.slow
def test_case_b_with_friction_branch_point_is_a_multiplier_one_of_shooting():
    """Case B with friction (H = 3, N = 4096): the pitchfork of the symmetric branch, located
    by harmonic balance, is where the shooting orbit of the same equations (6400 RK4 steps per
    period) has a Floquet multiplier +1 (the multiplier moves by about 40 per unit ω there)."""
    params = jaxosc.case_params("B", friction=True)
    prob = hb.make_problem(3, friction=True)
    resp = hb.harmonic_response(prob, params.replace(omega=1.075), (1.075, 1.092))
    bps = [sp for i, sp in resp.special_points() if sp.kind == "branch_point" and i >= 0]
    assert bps
    sp = bps[0]
    assert abs(sp.a1 - sp.a2) < 1e-6  # on the symmetric branch
    p = params.replace(omega=sp.parameter)
    orb = _shoot(p, hb.state_at(sp.z, 3, sp.parameter), 6400)
    assert np.min(np.abs(np.asarray(orb.multipliers) - 1.0)) < 5e-3

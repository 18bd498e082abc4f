"""Pseudo-arclength continuation of the CxA slow flow: the single-DOF limit against the
classical averaged response, Newton cross-checks, located special points, case B symmetry."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxosc import case_params
from jaxosc.averaging._cxa import amplitudes, slow_flow
from jaxosc.averaging._response import FLOWS, frequency_response_branches, trivial_branch_points
from jaxosc.averaging._steady import steady_state
from jaxosc.continuation._core import continue_branch
from jaxosc.continuation._special import on_branch

FLOW = FLOWS["sign"]


def one_dof(**changes):
    """Cart 2 held fixed: mu = 0 decouples it, and cart 1 obeys
    u'' + 2 zeta u' + (1 + q cos 2 w t) u + k3 u^3 + k5 u^5 = 0."""
    return case_params("A", friction=False).replace(mu=0.0, **changes)


def classical_gap(params, omega, a):
    """Residual of the classical averaged response of that oscillator (A = a/2 e^{i alpha}):
    (3/4 k3 a^2 + 5/8 k5 a^4 + 1 - w^2)^2 + (2 zeta w)^2 = q^2/4, and which root ("+": the
    larger amplitude) the point is on."""
    k3, k5, q, z = (float(getattr(params, n)) for n in ("kappa13", "kappa15", "q", "zeta1"))
    lam = 0.75 * k3 * a**2 + 0.625 * k5 * a**4
    gap = (lam + 1 - omega**2) ** 2 + (2 * z * omega) ** 2 - q * q / 4
    return gap, lam > omega**2 - 1


@pytest.fixture(scope="module")
def single():
    params = one_dof()
    return params, frequency_response_branches(params, 0.8, 1.6, seed_omegas=())


def test_single_dof_tongue_edges():
    # det J(0) = 0 where (w^2 - 1)^2 + 4 zeta^2 w^2 = q^2/4, i.e.
    # w^2 = 1 - 2 zeta^2 +- sqrt((1 - 2 zeta^2)^2 - 1 + q^2/4); ~ 1 +- q/4 for small q, zeta.
    for q, zeta, tol in ((0.02, 1e-3, 3e-4), (0.2448, 0.04239, None)):
        params = one_dof(q=q, zeta1=zeta)
        found = [bp.lam for bp in trivial_branch_points(params, 0.8, 1.2)]
        c = 1 - 2 * zeta**2
        exact = np.sqrt([c - np.sqrt(c * c - 1 + q * q / 4), c + np.sqrt(c * c - 1 + q * q / 4)])
        np.testing.assert_allclose(found, exact, atol=1e-11)
        if tol:
            np.testing.assert_allclose(found, [1 - q / 4, 1 + q / 4], atol=tol)


def test_single_dof_branch_is_the_classical_response(single):
    params, resp = single
    assert len(resp.branches) == 1
    br = resp.branches[0]
    amp = np.asarray(amplitudes(br.z))
    assert np.max(amp[:, 1]) < 1e-12  # cart 2 stays at rest
    gap, plus = classical_gap(params, br.lam, amp[:, 0])
    assert np.max(np.abs(gap)) < 1e-11
    # it leaves the trivial state at both tongue edges, passing the fold in between
    edges = [bp.lam for bp in resp.trivial_points]
    assert br.lam[0] == pytest.approx(edges[0], abs=1e-12)
    assert br.lam[-1] == pytest.approx(edges[1], abs=1e-12)
    # classical stability: the larger-amplitude ("+") root is stable, the other a saddle
    inner = (amp[:, 0] > 0.05) & (np.abs(br.lam - resp.branches[0].special_points[0].lam) > 0.01)
    np.testing.assert_array_equal(br.stable[inner], plus[inner])


def test_single_dof_fold_location(single):
    # The two roots meet where q^2/4 = (2 zeta w)^2: w = q/(4 zeta), with
    # 3/4 k3 a^2 + 5/8 k5 a^4 = w^2 - 1.
    params, resp = single
    folds = [sp for sp in resp.branches[0].special_points if sp.kind == "fold"]
    assert len(folds) == 1
    q, zeta = float(params.q), float(params.zeta1)
    w = q / (4 * zeta)
    k3, k5 = float(params.kappa13), float(params.kappa15)
    a2 = (-0.75 * k3 + np.sqrt((0.75 * k3) ** 2 + 4 * 0.625 * k5 * (w * w - 1))) / (2 * 0.625 * k5)
    assert folds[0].lam == pytest.approx(w, abs=1e-9)
    assert float(amplitudes(folds[0].z)[0]) == pytest.approx(np.sqrt(a2), abs=1e-8)
    assert folds[0].check < 1e-10


def test_continuation_in_another_parameter():
    # where= lens: continue the single-DOF response in q at fixed w = 1.1.
    w = 1.1
    params = one_dof(omega=w)
    guess = steady_state(params, np.array([0.3, -0.1, 0.0, 0.0]))
    assert bool(guess.converged)
    br = continue_branch(
        FLOW,
        guess.z,
        float(params.q),
        params,
        where=lambda p: p.q,
        value_range=(0.12, 0.4),
        locate=False,
    )
    assert br.lam.min() < 0.2 and br.lam.max() == pytest.approx(0.4)
    amp = np.asarray(amplitudes(br.z))[:, 0]
    for qk, a in zip(br.lam, amp, strict=True):
        gap, _ = classical_gap(params.replace(q=qk), w, a)
        assert abs(gap) < 1e-11


@pytest.fixture(scope="module")
def case_a():
    params = case_params("A", friction=False)
    return params, frequency_response_branches(params, 0.9, 1.7, seed_omegas=())


def test_continuation_reproduces_newton(case_a):
    params, resp = case_a
    br = resp.branches[0]
    rng = np.random.default_rng(3)
    for k in rng.choice(np.arange(2, len(br.lam) - 2), size=6, replace=False):
        p = params.replace(omega=float(br.lam[k]))
        sol = steady_state(p, br.z[k] * (1 + 1e-3 * rng.normal(size=4)))
        assert bool(sol.converged)
        np.testing.assert_allclose(np.asarray(sol.z), br.z[k], atol=1e-8)
        np.testing.assert_allclose(np.asarray(sol.amplitude), amplitudes(br.z[k]), atol=1e-8)


def _check_point(params, sp):
    p = params.replace(omega=sp.lam)
    assert np.max(np.abs(np.asarray(slow_flow(sp.z, p)))) < 1e-10
    J = np.asarray(jax.jacfwd(slow_flow)(sp.z, p))
    ev = np.linalg.eigvals(J)
    if sp.kind in ("fold", "branch_point"):
        sv = np.linalg.svd(J, compute_uv=False)
        assert sv[-1] / sv[0] < 1e-10
        assert np.min(np.abs(ev)) < 1e-9
    else:  # a pair +- i beta
        pair = ev[np.argsort(np.abs(ev.real))[:2]]
        assert np.max(np.abs(pair.real)) < 1e-9
        assert abs(pair[0].imag + pair[1].imag) < 1e-9 and abs(pair[0].imag) > 1e-3
        assert abs(pair[0].imag) == pytest.approx(sp.beta, rel=1e-8)


def test_case_a_special_points_satisfy_their_conditions(case_a):
    params, resp = case_a
    kinds = [sp.kind for _, sp in resp.special_points()]
    assert kinds.count("fold") >= 1 and kinds.count("hopf") >= 2
    for _, sp in resp.special_points():
        if np.linalg.norm(sp.z) > 0:
            _check_point(params, sp)
    # the stability label flips across each located Hopf point along the branch
    br = resp.branches[0]
    for sp in br.special_points:
        if sp.kind == "hopf":
            assert br.stable[sp.index - 1] != br.stable[sp.index + 2]


@pytest.fixture(scope="module")
def case_b():
    out = {}
    for friction in (False, True):
        params = case_params("B", friction=friction)
        out[friction] = params, frequency_response_branches(params, 1.0, 1.15, seed_omegas=(1.06,))
    return out


def _pitchfork(resp):
    bps = [
        sp
        for _, sp in resp.special_points()
        if sp.kind == "branch_point" and np.linalg.norm(sp.z) > 0
    ]
    return bps


def test_case_b_pitchfork_and_symmetry(case_b):
    params, resp = case_b[False]
    bps = _pitchfork(resp)
    assert len({round(sp.lam, 8) for sp in bps}) == 1
    bp = bps[0]
    assert bp.lam == pytest.approx(1.08, abs=0.006)  # paper: "omega = 1.08 ... pitchfork"
    _check_point(params, bp)
    sym = [br for br in resp.branches if np.allclose(*amplitudes(br.z).T, atol=1e-9)]
    asym = [br for br in resp.branches if br not in sym]
    assert len(sym) == 1 and len(asym) == 2
    # symmetric branch: a1 = a2 everywhere, stable before the pitchfork, unstable after
    br = sym[0]
    before = br.lam < bp.lam - 1e-3
    assert np.all(br.stable[before & (br.lam > 1.025)])
    assert not np.any(br.stable[br.lam > bp.lam + 1e-3])
    # asymmetric branches: mirror images (a1 <-> a2) starting at the pitchfork
    a, b = (np.asarray(amplitudes(x.z)) for x in asym)
    for x in asym:
        assert x.lam[0] == pytest.approx(bp.lam, abs=1e-12)
        assert np.all(x.lam >= bp.lam - 1e-12)
    assert np.min(np.abs(a[5:, 0] - a[5:, 1])) > 1e-3
    for w, pair in zip(asym[0].lam[3:], a[3:], strict=True):
        k = np.argmin(np.abs(asym[1].lam - w))
        if abs(asym[1].lam[k] - w) < 1e-12:
            np.testing.assert_allclose(b[k], pair[::-1], atol=1e-9)
    # exchanging the carts maps one onto the other (up to A -> -A)
    assert on_branch(
        np.concatenate([_swap(asym[0].z[7]), [asym[0].lam[7]]]),
        asym[1],
        params,
        FLOW,
        symmetric=True,
    )


def _swap(z):
    return np.concatenate([z[2:], z[:2]])


def test_case_b_hopf_on_the_asymmetric_branches(case_b):
    # paper: "On the two stable branches of the pitchfork, the response becomes unstable
    # starting from omega = 1.1 ... a Hopf bifurcation"
    for friction in (False, True):
        params, resp = case_b[friction]
        hopf = [sp for _, sp in resp.special_points() if sp.kind == "hopf"]
        assert hopf, friction
        for sp in hopf:
            assert sp.lam == pytest.approx(1.1, abs=0.01)
            _check_point(params, sp)


def test_case_b_friction_shifts_the_pitchfork_right(case_b):
    # paper: "For the case with friction, the pitchfork shifts to the right."
    w0 = _pitchfork(case_b[False][1])[0].lam
    w1 = _pitchfork(case_b[True][1])[0].lam
    assert w1 > w0 + 1e-3


def test_friction_branch_avoids_zero_amplitude(case_b):
    params, resp = case_b[True]
    assert resp.sticking and not resp.trivial_points
    for br in resp.branches:
        assert np.min(np.asarray(amplitudes(br.z))) > 1e-2


def _rational_spring_branches(**options):
    # Eq. (3.2b) holds for |u| < 1; its smaller linear stiffness (Taylor 5548 N/m against the
    # fitted 5997) moves the tongue of case A down.
    params = case_params("A", friction=False, spring="rational")
    resp = frequency_response_branches(params, 0.9, 1.3, **options)
    poly = [bp.lam for bp in trivial_branch_points(case_params("A", friction=False), 0.9, 1.3)]
    edges = [bp.lam for bp in resp.trivial_points]
    assert len(edges) == 2 and edges[0] < poly[0] and edges[1] < poly[1]
    assert resp.branches
    for br in resp.branches:
        assert np.max(np.linalg.norm(br.z, axis=1)) < 0.5 + 0.03


def test_illinois_finds_known_roots():
    # The core's one root search: the real cube root of 2, and the Dottie number
    # (the fixed point of cos, 0.7390851332151607).
    from jaxosc.continuation import illinois

    f = lambda x: x**3 - 2.0
    s, _ = illinois(lambda x: (f(x), None), 0.0, 2.0, f(0.0), f(2.0), tol=1e-15, max_steps=200)
    assert s == pytest.approx(2.0 ** (1 / 3), abs=1e-14)
    g = lambda x: np.cos(x) - x
    s, _ = illinois(lambda x: (g(x), x), 0.0, 1.0, g(0.0), g(1.0), tol=1e-15, max_steps=200)
    assert s == pytest.approx(0.7390851332151607, abs=1e-14)
    # a failed evaluation stops the search and returns the best point so far
    s, _ = illinois(
        lambda x: None, 0.0, 1.0, g(0.0), g(1.0), tol=1e-15, max_steps=200, best=(1.0, None)
    )
    assert s == 1.0


class _HopfParams(eqx.Module):
    lam: jax.Array


def _hopf_normal_form(z, p):
    x, y = z[0], z[1]
    r2 = x * x + y * y
    return jnp.stack([p.lam * x - y - x * r2, x + p.lam * y - y * r2])


def test_a_new_problem_plugs_in_hopf_normal_form():
    # x' = lam x - y - x r^2, y' = x + lam y - y r^2: the origin loses stability at lam = 0
    # through a Hopf bifurcation with frequency 1 (eigenvalues lam +- i).
    from jaxosc.continuation import EquilibriumProblem

    problem = EquilibriumProblem(flow=_hopf_normal_form, where=lambda p: p.lam)
    params = _HopfParams(lam=jnp.asarray(-0.5))
    br = continue_branch(problem, np.zeros(2), -0.5, params, value_range=(-0.5, 0.5))
    assert br.value.min() == pytest.approx(-0.5) and br.value.max() == pytest.approx(0.5)
    assert np.all(br.stable[br.value < -1e-9]) and not np.any(br.stable[br.value > 1e-9])
    (hopf,) = [sp for sp in br.special_points if sp.kind == "hopf"]
    assert hopf.value == pytest.approx(0.0, abs=1e-12)
    assert hopf.beta == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(np.sort(br.eigenvalues[0].imag), [-1.0, 1.0], atol=1e-12)


def test_rational_spring_branches_from_the_tongue_edges_stay_inside_the_gap():
    """The branches born at the two tongue edges only (no multistart search)."""
    _rational_spring_branches(seed_omegas=())


@pytest.mark.slow
def test_rational_spring_branches_stay_inside_the_gap():
    _rational_spring_branches()


def test_one_step_rule_for_both_drivers():
    # The rule as documented (Settings, accept_step), written out here case by case, traced
    # (the compiled driver) and with NumPy (the host driver): the same decision and step.
    from jaxosc.continuation._step import Settings, accept_step

    s = Settings(max_step=0.02, min_step=1e-3, grow=1.5, easy=3, min_cos=0.9, max_correction=0.5)
    h = 0.016
    cases = [  # (converged, iterations, correction, advance, cos) -> (accepted, next step)
        ((True, 2, 0.1 * h, h, 0.99), (True, 0.02)),  # easy: grows, capped at max_step
        ((True, 5, 0.1 * h, h, 0.99), (True, h)),  # hard: keeps the step
        ((True, 2, 0.6 * h, h, 0.99), (False, h / 2)),  # too far from the predictor
        ((True, 2, 0.1 * h, h, 0.8), (False, h / 2)),  # a sharp turn
        ((False, 2, 0.0, h, -np.inf), (False, h / 2)),  # the corrector failed
    ]
    traced = jax.jit(accept_step, static_argnames="settings")
    for args, (accepted, step) in cases:
        for ok, h_new, dead in (accept_step(*args, h, s, xp=np), traced(*args, h, settings=s)):
            assert bool(ok) == accepted and np.isclose(float(h_new), step, rtol=1e-15)
            assert not bool(dead)
    off = Settings(max_correction=np.inf, max_advance=2.0, min_step=1e-3)
    assert bool(accept_step(True, 2, 10.0, 0.01, 1.0, 0.01, off, xp=np)[0])  # check off
    assert not bool(accept_step(True, 2, 0.0, 0.03, 1.0, 0.01, off, xp=np)[0])  # advance > 2h
    assert bool(accept_step(False, 2, 0.0, 0.0, -np.inf, 1.5e-3, off, xp=np)[2])  # below min

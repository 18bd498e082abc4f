"""Curves of orbit special points in two parameters (orbits/_curves.py): the fold curve in
(ω, q) against folds re-located independently (scipy `fsolve` on the standard extended
system at fixed q, and `continue_periodic_orbits` at fixed q)."""

import jax.numpy as jnp
import numpy as np
import pytest
from test_orbit_gradients import fold_start, relocate_fold

from jaxosc.continuation._core import Settings
from jaxosc.model._params import case_params
from jaxosc.orbits import continue_periodic_orbits, find_periodic_orbit, orbit_curves
from jaxosc.orbits._continuation import OrbitContinuation
from jaxosc.orbits._curves import _LENSES, OrbitCurveProblem, _options
from jaxosc.orbits._defining import OrbitPointSystem
from jaxosc.orbits._shooting import Shooting


@pytest.mark.slow
def test_one_corrector_step_lands_on_the_fold_at_another_q():
    """From case A's fold (no friction) at its q, the curve corrector on the plane
    q + 0.01 lands on the fold fsolve finds there."""
    spp = 200
    params = case_params("A").without_friction()
    z = fold_start(params, False, spp)
    dq = 0.01
    zq = relocate_fold(params.replace(q=params.q + dq), z, spp)
    base = OrbitPointSystem(b=jnp.zeros(6), c=jnp.zeros(6), config=Shooting(steps_per_period=spp))
    where = _LENSES.setdefault("q", lambda p: p.q)
    problem = OrbitCurveProblem(base=base, opts=_options(4), where=where, box=(1, 2, 0, 1))
    normal = np.zeros(6)
    normal[-1] = 1.0
    Xp = np.append(z[:5], float(params.q) + dq)
    X, ok, _, (DG, _) = problem.correct(Xp, normal, params, Settings(rtol=1e-12, atol=1e-12))
    assert ok and DG.shape == (5, 6)
    assert X[-1] == pytest.approx(float(params.q) + dq, abs=1e-12)
    assert X[4] == pytest.approx(zq[4], abs=1e-9)
    np.testing.assert_allclose(X[:4], zq[:4], atol=1e-7)


@pytest.mark.slow
def test_fold_curve_passes_through_folds_at_five_q():
    """The fold curve of case A without friction in (ω, q) against the folds that
    `continue_periodic_orbits` locates at five values of q (its own test-function search)."""
    spp = 200
    params = case_params("A").without_friction()
    q0 = float(params.q)
    box = (1.4, 2.0, q0 - 0.03, q0 + 0.03)  # dω/dq ≈ 5.8 along the fold
    guess = (-0.78094543, 1.55919081, 0.07207576, -0.06278624)
    curves, codim2 = orbit_curves(
        params, ("omega", "q"), box, kinds=("fold",), steps_per_period=spp,
        slices=(q0,), omegas=(1.7,), guesses=(guess,), settle=0, step=0.005, max_step=0.01,
    )  # fmt: skip
    folds = [c for c in curves if c.kind == "fold"]
    assert folds and all(c.source == "floquet" for c in folds)
    pts = np.concatenate([c.points for c in folds])
    assert pts[:, 1].min() <= box[2] + 1e-9 and pts[:, 1].max() >= box[3] - 1e-9
    assert any(c.kind == "end" for c in codim2)
    cfg = Shooting(steps_per_period=spp)
    cont = OrbitContinuation(max_step=0.03, max_points=200, max_depth=0)
    states = np.concatenate([c.states for c in folds])
    i = np.argsort(pts[:, 1])
    for q in np.linspace(q0 - 0.025, q0 + 0.025, 5):
        # the curve's point at this q (linear interpolation between neighbouring points)
        w_curve = np.interp(q, pts[i, 1], pts[i, 0])
        y = [np.interp(q, pts[i, 1], states[i, j]) for j in range(4)]
        pq = params.replace(q=q, omega=w_curve - 0.005)  # the branch lies below the fold
        orb = find_periodic_orbit(pq, y, config=cfg)
        assert orb.converged and np.linalg.norm(orb.state) > 0.5
        (br,) = continue_periodic_orbits(
            pq, orb, omega_min=1.45, omega_max=1.95, direction=0, config=cfg, settings=cont
        )
        ws = [s.value for s in br.special_points if s.kind == "fold"]
        assert ws, q
        assert min(abs(w - w_curve) for w in ws) < 1e-4, (q, ws, w_curve)


def test_cusps_of_a_projection_and_no_cusps_from_jitter():
    """The plane projection (s², s³) of the twisted cubic has its one cusp at s = 0; a monotone
    curve whose tangent flips for one step (round-off while crawling) has none."""
    from jaxosc.orbits._curves import _cusps

    s = np.linspace(-1, 1, 40)
    X = np.stack([s, s**2, s**3], 1)
    t = np.stack([np.ones_like(s), 2 * s, 3 * s**2], 1)
    t /= np.linalg.norm(t, axis=1)[:, None]
    found = _cusps(X, t)
    assert len(found) == 1 and np.linalg.norm(found[0]) < 2e-3
    q = np.linspace(0, 1, 41)
    q[20] = q[19] - 1e-4
    Y = np.stack([np.zeros_like(q), q, q], 1)
    d = np.gradient(Y, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    d[20] = -d[19]
    assert _cusps(Y, d) == []


def test_no_cusps_from_saw_teeth():
    """A curve that runs on while turning back and forth in teeth 1e-3 long (a fixed-step map
    that moves in small jumps) has no cusp; the twisted cubic's cusp is kept with that reach."""
    from jaxosc.orbits._curves import CUSP_REACH, _cusps

    lam = 1e-3
    s = np.linspace(0, 0.05, 1001)
    p = s + 0.4 * lam * np.sin(2 * np.pi * s / lam)
    dp = 1 + 0.8 * np.pi * np.cos(2 * np.pi * s / lam)
    X = np.stack([s, p, 0.5 * p], 1)
    t = np.stack([np.ones_like(s), dp, 0.5 * dp], 1)
    t /= np.linalg.norm(t, axis=1)[:, None]
    assert len(_cusps(X, t)) > 10  # every tooth turns twice over five points
    assert _cusps(X, t, reach=CUSP_REACH) == []
    s = np.linspace(-1, 1, 40)
    X = np.stack([s, 1.2 * s**2, 0.5 * s**3], 1)
    t = np.stack([np.ones_like(s), 2.4 * s, 1.5 * s**2], 1)
    t /= np.linalg.norm(t, axis=1)[:, None]
    found = _cusps(X, t, reach=CUSP_REACH, scale=(1.2, 0.5))
    assert len(found) == 1 and np.linalg.norm(found[0]) < 2e-3


@pytest.mark.slow
def test_fold_curve_with_friction_crosses_the_window():
    """Case A with friction: the fold curve through (1.07, 0.1665), traced on
    `FRICTION_CURVE_STEPS` (1600) steps per period, crosses the window from edge to edge in a
    few dozen points with no cusp (on the default grid of 400 it crawls through saw teeth and
    runs out of points)."""
    from jaxosc.continuation._codim1 import trace_curve
    from jaxosc.orbits._curves import CUSP_REACH, FRICTION_CURVE_STEPS, _cusps

    params = case_params("A", omega=1.0, friction=True).check()
    X0 = np.array([0.301374675648, -0.377075979176, -0.08794841631, 0.076061649707, 1.07018155])
    q0 = 0.166526564012
    box = (0.95, 1.2, 0.12, 0.32)
    settings = Settings(
        step=0.02, min_step=1e-6, max_step=0.05, grow=1.3, easy=4, max_newton=10,
        min_cos=0.9, max_advance=2.0, rtol=1e-10, atol=1e-10,
    )  # fmt: skip
    config = Shooting(steps_per_period=FRICTION_CURVE_STEPS)
    base = OrbitPointSystem(b=jnp.zeros(6), c=jnp.zeros(6), config=config)
    where = _LENSES.setdefault("q", lambda p: p.q)
    problem = OrbitCurveProblem(base=base, opts=_options(4), where=where, box=box)
    X, _, t, status = trace_curve(
        problem, X0, q0, params, settings=settings, max_points=150, full=True
    )
    assert status == ("range", "range") and len(X) < 120
    assert _cusps(X, t, reach=CUSP_REACH, scale=(0.25, 0.2)) == []
    assert np.all(np.linalg.norm(np.diff(X, axis=0), axis=1) > 1e-4)  # no crawl


def test_crossings_meet_only_where_the_curves_are_one_orbit():
    """Two curves whose projections cross at (0.5, 0.5): different states there (two orbits)
    give no codimension-two point but a note naming the crossing; the same state there (up
    to a symmetry's image of it, for the second pair) gives one `curves_meet` point."""
    from jaxosc.continuation import Curve
    from jaxosc.orbits._curves import _crossings

    s = np.linspace(0.0, 1.0, 5)
    P = np.column_stack([s, s])
    Q = np.column_stack([s, 1.0 - s])
    ya = np.column_stack([s, 1.0 + 0 * s])  # (0.5, 1) at the crossing
    fold = Curve("fold", "floquet", P, states=ya)
    for states, images, meets in (
        (np.column_stack([1.0 - s, -1.0 + 0 * s]), None, False),  # (0.5, -1): another orbit
        (np.column_stack([0.5 + 0 * s, 1.0 + 0 * s]), None, True),  # the same orbit
        (np.column_stack([-0.5 + 0 * s, -1.0 + 0 * s]), None, False),
        (np.column_stack([-0.5 + 0 * s, -1.0 + 0 * s]), lambda y, p: [-y], True),  # its image
    ):
        for kind in ("torus", "fold"):  # any two kinds, or one kind twice
            other = Curve(kind, "floquet", Q, states=states)
            codim2, notes = _crossings((fold, other), images)
            if meets:
                assert [c.kind for c in codim2] == ["curves_meet"] and notes == []
                np.testing.assert_allclose(codim2[0].point, (0.5, 0.5), atol=1e-12)
                assert "same orbit" in codim2[0].detail
            else:
                assert codim2 == [] and len(notes) == 1
                assert "(0.5, 0.5)" in notes[0] and "different orbits" in notes[0], notes
    # without states nothing can be confirmed: a note
    codim2, notes = _crossings((Curve("fold", "floquet", P), Curve("torus", "floquet", Q)))
    assert codim2 == [] and len(notes) == 1

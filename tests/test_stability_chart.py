"""The stability chart: tongue edges against references computed here (scipy), the CxA curves
against the one-parameter frequency response, and the command's contract."""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import run_command
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from jaxosc import stability_chart

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
MATHIEU = f"{EXAMPLES / 'mathieu.py'}:Mathieu"


# --------------------------------------------------------------------------------------------
# The damped Mathieu equation x'' + 2 zeta x' + (delta + 2 eps cos 2t) x = 0 (zeta = 0.02).


def mathieu_det(delta, eps, zeta=0.02):
    """det(M + I) of the monodromy over pi, by scipy DOP853 at rtol 1e-11."""

    def f(t, y):
        x, v, x2, v2 = y
        k = delta + 2 * eps * np.cos(2 * t)
        return [v, -2 * zeta * v - k * x, v2, -2 * zeta * v2 - k * x2]

    sol = solve_ivp(f, (0, np.pi), [1, 0, 0, 1], method="DOP853", rtol=1e-11, atol=1e-13)
    M = sol.y[:, -1].reshape(2, 2).T
    return np.linalg.det(M + np.eye(2))


def test_mathieu_first_tongue_against_scipy(capsys, tmp_path):
    argv = ["--system", MATHIEU, "--plane", "delta,eps", "--range", "0.6,1.4,0,0.3"]
    argv += ["--no-orbits", "--no-plot", "--json", "--out", str(tmp_path)]
    code, out, err = run_command(stability_chart, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert payload["plane"] == ["delta", "eps"]
    assert set(payload) >= {"plane", "curves", "codim2_points"}
    assert any("--no-orbits" in n for n in payload["notes"])
    edges = [c for c in payload["curves"] if c["type"] == "tongue_edge"]
    assert len(edges) == 1  # the first tongue only in this window; one curve, both edges
    c = edges[0]
    assert c["source"] == "floquet" and c["detail"] == "multiplier -1"
    P = np.asarray(c["points"])
    # the tip: eps_min ~ 2 zeta sqrt(delta) (first order); both ends on the top edge
    assert 0.03 < P[:, 1].min() < 0.05
    assert np.allclose(P[[0, -1], 1], 0.3)
    for k in (2, len(P) // 3, len(P) - 3):
        delta, eps = P[k]
        lo, hi = delta - 0.02, delta + 0.02
        root = brentq(lambda d, eps=eps: mathieu_det(d, eps), lo, hi, xtol=1e-13)
        assert abs(root - delta) < 1e-6, (k, delta, eps, root)
    for p in payload["codim2_points"]:
        assert set(p) >= {"type", "point"} and len(p["point"]) == 2
    # both ends on the window's top: two ends, no codimension-two point
    assert payload["codim2_points"] == []
    assert [e["point"][1] for e in payload["ends"]] == pytest.approx([0.3, 0.3])
    assert {e["source"] for e in payload["ends"]} == {"floquet"}


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--plane", "omega,nope"], "unknown parameter 'nope'"),
        (["--plane", "q,q"], "names 'q' twice"),
        (["--plane", "omega"], "two parameter names"),
        (["--plane", "omega,q,mu"], "two parameter names"),
        (["--range", "0.9,nan,0,0.5"], "finite"),
        (["--range", "1.3,0.9,0,0.5"], "X0 < X1"),
        (["--range", "0.9,1.3,0.5,0"], "X0 < X1"),
        (["--range", "0.9,1.3,0"], "four numbers"),
        (["--plane", "q,mu"], "--range"),
        (["--range", "-1,1.3,0,0.5"], "omega"),
        (["--lle-map", "many"], "--lle-map"),
        (["--lle-map", "1"], "--lle-map"),
        (["--max-points", "1"], "--max-points"),
    ],
)
def test_bad_plane_or_range_exit_2(argv, fragment, capsys, tmp_path):
    code, out, err = run_command(
        stability_chart, ["--case", "B", *argv, "--no-orbits", "--out", str(tmp_path)], capsys
    )
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err


def test_orbit_curves_hook(monkeypatch):
    """`_orbit_curves` calls `jaxosc.orbits.orbit_curves(params, plane, box, system=...,
    progress=..., notes=...)` and returns its notes with the curves; a failure there is one
    logged line and no curves, not a crash."""
    from jaxosc import orbits
    from jaxosc.cli import stability_chart as cli

    seen = {}

    def fake(params, plane, box, *, system, progress=None, notes=None):
        seen.update(plane=plane, box=box, system=system)
        notes.append("two curves cross on different orbits")
        return (), ()

    monkeypatch.setattr(orbits, "orbit_curves", fake)
    assert cli._orbit_curves("p", ("omega", "q"), (0, 1, 0, 1), system="s") == (
        (),
        (),
        ("two curves cross on different orbits",),
    )
    assert seen == {"plane": ("omega", "q"), "box": (0, 1, 0, 1), "system": "s"}

    def broken(*args, **kwargs):
        raise FloatingPointError("no seed converged")

    monkeypatch.setattr(orbits, "orbit_curves", broken)
    lines = []
    assert cli._orbit_curves("p", ("omega", "q"), (0, 1, 0, 1), system="s", log=lines.append) == (
        (),
        (),
        (),
    )
    assert len(lines) == 1 and "no seed converged" in lines[0]


def test_curve_cleaning_flags_nonfinite():
    from jaxosc.chart._chart import clean
    from jaxosc.continuation import Curve

    c = Curve("fold", "cxa", np.array([[1.0, 0.1], [np.nan, 0.2], [1.2, np.inf], [1.3, 0.4]]))
    (out,) = clean([c, Curve("hopf", "cxa", np.full((2, 2), np.nan))])
    assert out.flagged and out.points.shape == (2, 2) and out.to_json()["flagged"]


# --------------------------------------------------------------------------------------------
# The oscillator without friction: rest-state edges against growth or decay of a tiny state.


def _linear_growth(params, omega, q, periods=200):
    """Growth per excitation period of a state of the linearised Eqs. (ndeqs) (written
    out here), scipy DOP853: exp of the least-squares slope of log |y| at the strobe times
    (near an edge outside the tongue the multipliers are a nearly real complex pair, whose
    slow beat a ratio of two windows would mistake for growth)."""
    p = {k: float(getattr(params, k)) for k in ("p", "mu", "zeta1", "zeta2", "kappa21")}
    k11 = 1.0 - p["p"]  # kappa11 (Eq. 3.2a)

    def f(t, y):
        u1, v1, u2, v2 = y
        k = p["p"] + q * np.cos(2 * omega * t)
        a1 = -2 * p["zeta1"] * v1 - k * (u1 - u2) - k11 * u1
        a2 = -2 * p["zeta2"] * v2 + p["mu"] * k * (u1 - u2) - p["kappa21"] * u2
        return [v1, a1, v2, a2]

    T = 2 * np.pi / omega
    ts = T * np.arange(periods + 1)
    sol = solve_ivp(
        f, (0, ts[-1]), [1.0, 0, -1.0, 0], t_eval=ts, method="DOP853", rtol=1e-10, atol=1e-30
    )
    slope = np.polyfit(np.arange(periods + 1), np.log(np.linalg.norm(sol.y, axis=0)), 1)[0]
    return float(np.exp(slope))


def _edges_at(curve_points, q):
    """The omegas where the polyline crosses q (the tongue's two edges)."""
    P = np.asarray(curve_points)
    out = []
    for k in range(len(P) - 1):
        (w0, q0), (w1, q1) = P[k], P[k + 1]
        if (q0 - q) * (q1 - q) <= 0 and q0 != q1:
            out.append(w0 + (q - q0) / (q1 - q0) * (w1 - w0))
    return sorted(out)


def _rest_edges_case_b():
    from jaxosc.chart import rest_state_edges
    from jaxosc.model._oscillator import OSCILLATOR
    from jaxosc.model._params import case_params

    params = case_params("B", omega=1.0, friction=False)
    curves = rest_state_edges(OSCILLATOR, params, ("omega", "q"), (0.9, 1.3, 0.0, 0.5))
    return params, curves


def _linear_monodromy_det(params, omega, q):
    """det(M + I), M the monodromy over pi/omega of the linearised Eqs. (ndeqs) about rest
    (written out here, scipy DOP853 at rtol 1e-11)."""
    p = {k: float(getattr(params, k)) for k in ("p", "mu", "zeta1", "zeta2", "kappa21")}

    def f(t, Y):
        u1, v1, u2, v2 = Y.reshape(4, 4)
        k = p["p"] + q * np.cos(2 * omega * t)
        a1 = -2 * p["zeta1"] * v1 - k * (u1 - u2) - (1.0 - p["p"]) * u1
        a2 = -2 * p["zeta2"] * v2 + p["mu"] * k * (u1 - u2) - p["kappa21"] * u2
        return np.concatenate([v1, a1, v2, a2])

    sol = solve_ivp(
        f, (0, np.pi / omega), np.eye(4).ravel(), method="DOP853", rtol=1e-11, atol=1e-13
    )
    return float(np.linalg.det(sol.y[:, -1].reshape(4, 4) + np.eye(4)))


def test_rest_edges_of_the_paper_model_against_brentq():
    """Case B without friction: the rest state's principal tongue edges in (omega, q) on a small
    window; at a point of each the omega of the curve equals brentq's root of det(M + I) of
    the linearised equations (DOP853) at that q, to 1e-6."""
    from jaxosc import case_params
    from jaxosc.chart import rest_state_edges
    from jaxosc.model._oscillator import OSCILLATOR

    params = case_params("B", omega=1.1, friction=False)
    curves = rest_state_edges(OSCILLATOR, params, ("omega", "q"), (1.0, 1.3, 0.15, 0.2))
    assert len(curves) == 2 and all(c.detail == "multiplier -1" for c in curves)
    for c in curves:
        w, q = c.points[len(c.points) // 2]
        root = brentq(
            lambda x, q=q: _linear_monodromy_det(params, x, q), w - 0.01, w + 0.01, xtol=1e-13
        )
        assert abs(root - w) < 1e-6, (w, q, root)


def test_cxa_fold_curve_point_against_brentq_on_the_slow_flow():
    """Case A without friction: the CxA fold curve's corrector at the case's q against the
    fold re-located by scipy: the steady states of the slow flow by fsolve along the branch
    (parametrised by Re A1), the fold by brentq on det of their Jacobian; to 1e-8 in omega."""
    import jax
    import jax.numpy as jnp
    from scipy.optimize import fsolve

    from jaxosc import case_params
    from jaxosc.averaging._response import cxa_problem
    from jaxosc.chart._cxa import CxaDefining, _borders
    from jaxosc.chart._rest import curve_settings
    from jaxosc.continuation._codim1 import DefiningProblem

    params = case_params("A", omega=1.6, friction=False)
    q = float(params.q)
    flow = jax.jit(cxa_problem("sign").flow)
    jac = jax.jit(jax.jacfwd(cxa_problem("sign").flow))
    state = {"y": np.array([-0.40, 0.04, 0.016, 1.638])}  # (Im A1, A2, omega), rounded

    def steady(s):
        def F(y):
            return np.asarray(flow(jnp.asarray([s, *y[:3]]), params.replace(omega=y[3])))

        y = fsolve(F, state["y"], xtol=1e-12)
        assert np.max(np.abs(F(y))) < 1e-11
        state["y"] = y
        return y

    def det(s):
        y = steady(s)
        return float(
            np.linalg.det(np.asarray(jac(jnp.asarray([s, *y[:3]]), params.replace(omega=y[3]))))
        )

    s = brentq(det, -0.43, -0.37, xtol=1e-13)
    y = steady(s)
    z_ref, w_ref = np.array([s, *y[:3]]), y[3]
    assert 1.63 < w_ref < 1.645
    fn = CxaDefining(kind="fold", friction="sign", names=("omega", "q"))
    box = (1.2, 1.8, 0.1, 0.3)
    X0 = np.append(z_ref + 1e-3, [w_ref + 1e-3, q])
    b, c = _borders(fn, X0, params)
    problem = DefiningProblem(G=fn, box=box, refresh=25, zero=4)
    normal = np.zeros(6)
    normal[-1] = 1.0
    X, ok, _, _ = problem.correct(
        X0, normal, (params, jnp.asarray(b), jnp.asarray(c)), curve_settings(box)
    )
    assert ok and X[-1] == pytest.approx(q, abs=1e-12)
    assert abs(X[-2] - w_ref) < 1e-8, (X[-2], w_ref)
    np.testing.assert_allclose(X[:4], z_ref, atol=1e-7)


@pytest.mark.slow
def test_rest_edges_case_b_against_growth_and_decay():
    params, curves = _rest_edges_case_b()
    assert len(curves) == 1
    P = np.asarray(curves[0].points)
    qs = np.linspace(0.09, 0.4, 20)
    for q in qs:
        # the curve's polyline within 1e-3 of the curve: 0.5 % in omega is well outside that
        w_lo, w_hi = _edges_at(P, q)[:2]
        assert _linear_growth(params, w_lo * 0.995, q) < 1.0  # outside: decays
        assert _linear_growth(params, w_lo * 1.005, q) > 1.0  # inside: grows
        assert _linear_growth(params, w_hi * 0.995, q) > 1.0
        assert _linear_growth(params, w_hi * 1.005, q) < 1.0


# --------------------------------------------------------------------------------------------
# CxA curves against the frequency response at fixed q (what `--set q=...` computes).


@pytest.mark.slow
@pytest.mark.parametrize("friction", [True, False])
def test_cxa_curves_against_frequency_response(friction):
    from jaxosc.averaging import frequency_response_branches, trivial_branch_points
    from jaxosc.chart import cxa_curves
    from jaxosc.model._params import case_params

    params = case_params("B", omega=1.0, friction=friction)
    box = (0.9, 1.3, 0.0, 0.5)
    curves, _ = cxa_curves(params, ("omega", "q"), box)
    kinds = {c.kind for c in curves}
    assert ("fold" in kinds) == friction and ("tongue_edge" in kinds) == (not friction)
    for q in (0.15, 0.22, 0.33, 0.41):
        p = params.replace(q=q)
        resp = frequency_response_branches(p, 0.9, 1.3)
        found = {"fold": [], "hopf": [], "branch_point": [], "tongue_edge": []}
        for _, sp in resp.special_points():
            trivial = not np.any(sp.state)
            found["tongue_edge" if trivial else sp.kind].append(sp.value)
        if not friction:
            assert np.allclose(
                sorted(found["tongue_edge"]),
                [bp.value for bp in trivial_branch_points(p, 0.9, 1.3)],
            )
        for c in curves:
            for w in _edges_at(c.points, q):
                if min(abs(w - box[0]), abs(w - box[1])) < 1e-9:
                    continue
                ref = np.asarray(found[c.kind])
                assert ref.size and np.min(np.abs(ref - w)) < 2e-4, (c.kind, q, w, ref)


@pytest.mark.slow
def test_rest_edges_case_a_with_combination_tongue():
    """Case A without friction: two principal tongues (multiplier -1) and the combination
    tongue between them (a complex pair on the unit circle); at each crossing of each edge
    with q = const, the linearised motion grows on exactly one side (0.5 % in omega)."""
    from jaxosc.chart import rest_state_edges
    from jaxosc.model._oscillator import OSCILLATOR
    from jaxosc.model._params import case_params

    params = case_params("A", omega=1.0, friction=False)
    curves = rest_state_edges(OSCILLATOR, params, ("omega", "q"), (0.6, 1.8, 0.0, 0.5))
    details = sorted(c.detail for c in curves)
    assert details == ["complex pair", "multiplier -1", "multiplier -1"]
    for q in (0.3, 0.4, 0.48):
        for c in curves:
            for w in _edges_at(c.points, q):
                below = _linear_growth(params, w * 0.995, q)
                above = _linear_growth(params, w * 1.005, q)
                assert (below > 1.0) != (above > 1.0), (c.detail, q, w, below, above)


def test_ends_and_meetings_are_sorted_by_model():
    """Every open end of a curve is listed once: on the window's edge or at the point cap as an
    end; inside the window within reach of another curve of the same model as a meeting
    (codimension-two); near only another model's curve as an end that names it."""
    from jaxosc.chart import chart_points
    from jaxosc.continuation import Curve

    box = (0.0, 1.0, 0.0, 1.0)
    floquet = Curve("fold", "floquet", np.array([[0.2, 0.3], [0.5, 0.5], [1.0, 0.7]]))
    cxa = Curve("fold", "cxa", np.array([[0.1, 0.0], [0.4, 0.4], [0.6, 1.0]]))
    codim2, ends = chart_points((floquet, cxa), box)
    assert codim2 == ()
    assert sorted(tuple(e.point) for e in ends) == [(0.1, 0.0), (0.2, 0.3), (0.6, 1.0), (1.0, 0.7)]
    edge = [e for e in ends if e.reason == "range"]
    assert sorted(tuple(e.point) for e in edge) == [(0.1, 0.0), (0.6, 1.0), (1.0, 0.7)]
    assert all(set(e.to_json()) >= {"point", "source", "detail"} for e in ends)
    closed = Curve("fold", "cxa", np.array([[0.3, 0.3], [0.4, 0.3]]), status=("closed", "closed"))
    assert chart_points((closed,), box) == ((), ())
    # a side that came back to its seed (its mirror image retraced): no end there; a curve
    # down from the edge and back up its own path: one end
    back = Curve("torus", "floquet", np.array([[0.5, 0.4], [0.5, 1.0]]), status=("closed", "range"))
    assert [tuple(e.point) for e in chart_points((back,), box)[1]] == [(0.5, 1.0)]
    twice = Curve("hopf", "cxa", np.array([[0.5, 1.0], [0.6, 0.5], [0.5, 1.0]]))
    assert [tuple(e.point) for e in chart_points((twice,), box)[1]] == [(0.5, 1.0)]


def test_a_side_cut_short_is_an_end_and_another_models_curve_is_no_meeting():
    """A curve whose side ran out of points next to another curve reports an end there with
    reason `max_points`; the same end stopped for another reason meets a curve of its own
    model (`curves_meet`), but not one of the other model (an end naming it)."""
    from jaxosc.chart import chart_points
    from jaxosc.continuation import Curve

    box = (0.0, 1.0, 0.0, 1.0)
    points = np.array([[0.0, 0.5], [0.499, 0.5]])
    for source, why, meets, reason in (
        ("cxa", "max_points", False, "max_points"),
        ("cxa", "min_step", False, "min_step"),
        ("floquet", "min_step", True, None),
    ):
        other = Curve("torus", source, np.array([[0.5, 0.0], [0.5, 1.0]]))
        floquet = Curve("fold", "floquet", points, status=("range", why))
        codim2, ends = chart_points((floquet, other), box)
        inner = [e for e in ends if tuple(e.point) == (0.499, 0.5)]
        if meets:
            assert [p.kind for p in codim2] == ["curves_meet"] and not inner
            assert "torus (floquet)" in codim2[0].detail
        else:
            assert codim2 == () and [e.reason for e in inner] == [reason], (why, ends)
            if why == "min_step":
                assert "another model" in inner[0].detail


def test_figure_marks_a_curve_cut_short_and_names_case_and_friction():
    """A side stopped at max_points is marked in the figure's legend; the title names the case
    and the friction."""
    import argparse

    from jaxosc.chart import StabilityChart, chart_points
    from jaxosc.cli.stability_chart import chart_title
    from jaxosc.continuation import Curve
    from jaxosc.plots import plot_stability_chart

    box = (0.0, 1.0, 0.0, 1.0)
    c = Curve(
        "torus", "floquet", np.array([[0.0, 0.2], [0.4, 0.5]]), status=("range", "max_points")
    )
    codim2, ends = chart_points((c,), box)
    chart = StabilityChart(("omega", "q"), box, (c,), codim2, ends=ends)
    assert [e.reason for e in chart.capped()] == ["max_points"]
    args = argparse.Namespace(system=None, no_friction=False, friction_law="smooth")
    title = chart_title(args, "B")
    assert title == "case B with friction (smooth law)"
    fig = plot_stability_chart(chart, title=title)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "curve stopped at max_points" in labels and ax.get_title() == title
    args.no_friction = True
    assert chart_title(args, "A") == "case A without friction"


def test_notes_of_the_orbit_curves_reach_the_chart(monkeypatch):
    """A piece that returns `(curves, codim2, notes)` (the full-equation curves) has its notes
    among the chart's, after the caller's own; a piece of two returns none."""
    from jaxosc.chart import _rest
    from jaxosc.chart._run import stability_chart as run_chart

    monkeypatch.setattr(_rest, "rest_state_edges", lambda *args: ())
    piece = lambda: ((), (), ("fold and torus curves cross at (1, 0.2) on different orbits",))
    chart = run_chart("p", ("omega", "q"), (0.9, 1.3, 0, 0.5), cxa=False, orbit_curves=piece,
                      notes=("first",))  # fmt: skip
    assert chart.notes == ("first", piece()[2][0])
    assert chart.to_json()["notes"] == list(chart.notes)
    chart = run_chart("p", ("omega", "q"), (0.9, 1.3, 0, 0.5), cxa=False,
                      orbit_curves=lambda: ((), ()))  # fmt: skip
    assert chart.notes == ()

"""Attractors over a parameter: fractions, twins, rest below the resonance, an independent
scipy computation of the basins, the integrity factor, the command and resuming."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import paper_rhs, run_command
from scipy.integrate import solve_ivp

import jaxosc
from jaxosc import attractors as attractors_cli
from jaxosc.analyses._basins import _cyclic_distance
from jaxosc.io._checkpoint import Checkpoint

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from duffing import Duffing  # noqa: E402

# Case B: only rest at 0.9 (below the resonance), rest and one symmetric pair of period-1
# orbits at 1.065, rest and two mirror pairs at 1.09 (the symmetry-breaking pitchfork).
OMEGAS = (0.9, 1.065, 1.09)
# (the special points of births and deaths: tested on the Duffing oscillator below)
KW = dict(grid=(12, 12), transient=150, periods=30, lle_periods=40, special_points=False)
N = 144


@pytest.fixture(scope="module")
def continued():
    params = jaxosc.case_params("B", omega=1.0)
    return params, jaxosc.continue_attractors(params, "omega", OMEGAS, batch=2 * N, **KW)


def test_fractions_add_up_to_one(continued):
    _, res = continued
    assert res.labels.shape == (3, 12, 12) and res.shape == (3,)
    total = np.nansum([a.fractions for a in res.attractors], axis=0) + res.unclassified
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    for p in range(3):  # the labels of the grid are the fractions
        for a in res.attractors:
            if a.present[p]:
                assert np.sum(res.labels[p] == a.id) / N == a.fractions[p]
                assert a.errors[p] == pytest.approx(
                    np.sqrt(a.fractions[p] * (1 - a.fractions[p]) / N)
                )


def test_only_rest_below_the_resonance(continued):
    _, res = continued
    present = [a for a in res.attractors if a.present[0]]
    assert [a.kind for a in present] == ["rest"]
    assert present[0].fractions[0] == 1.0
    # the whole window is its basin: the largest disc is the window's inscribed one, centred
    # at the grid point nearest the centre (half a spacing off), and so is the rest state's
    h = res.resolution[0]
    assert present[0].integrity_factor[0] == pytest.approx(1.5 - h / 2)
    assert present[0].local_integrity[0] == pytest.approx(1.5)


def test_mirror_twins_have_equal_fractions(continued):
    _, res = continued
    by_id = {a.id: a for a in res.attractors}
    twins = [a for a in res.attractors if a.twin_of is not None]
    # the symmetric pair at 1.065 continues to 1.09, where a second pair is born
    assert len(twins) == 2 and twins[0].present[1:].all() and twins[1].born == OMEGAS[2]
    for a in twins:
        b = by_id[a.twin_of]
        assert a.kind == b.kind == "periodic" and a.period == b.period
        both = a.present & b.present
        assert both.any()
        err = np.hypot(a.errors[both], b.errors[both])
        assert np.all(np.abs(a.fractions[both] - b.fractions[both]) <= 2 * err + 1e-12)
        # mirror-image basins: the same largest disc
        np.testing.assert_allclose(a.integrity_factor[both], b.integrity_factor[both])
        # the twin is the mirror image: its point is minus the other's
        for p in np.nonzero(both)[0]:
            d = _cyclic_distance(-a.state[p][None, None], b.state[p][None])[0]
            assert d < 1e-3 * max(1.0, np.max(np.abs(b.state[p])))


def test_born_and_dies(continued):
    _, res = continued
    rest = next(a for a in res.attractors if a.kind == "rest")
    assert rest.born is None and rest.dies is None  # present over the whole range
    for a in res.attractors:
        if a.kind == "periodic":
            assert a.born in OMEGAS[1:]  # none below the resonance
            assert not a.present[0]
            assert np.isnan(a.fractions[0]) and np.isnan(a.integrity_factor[0])


def test_resume_after_interruption_gives_the_same_result(continued, tmp_path):
    # Both runs here integrate the whole grid (symmetric=False); the fixture integrated half of
    # it and mirrored the other half (the default on this symmetric grid): the same result.
    params, res = continued

    def stop_after_first(done, total):
        if done == 1:
            raise KeyboardInterrupt

    settings = {"test": "attractors"}
    with pytest.raises(KeyboardInterrupt):
        jaxosc.continue_attractors(
            params,
            "omega",
            OMEGAS,
            batch=2 * N,
            symmetric=False,
            checkpoint=Checkpoint(tmp_path, "attractors", settings),
            progress=stop_after_first,
            **KW,
        )
    again = Checkpoint(tmp_path, "attractors", settings)
    second = jaxosc.continue_attractors(
        params, "omega", OMEGAS, batch=2 * N, symmetric=False, checkpoint=again, **KW
    )
    assert again.resumed == 1
    np.testing.assert_array_equal(second.labels, res.labels)
    assert len(second.attractors) == len(res.attractors)
    for a, b in zip(second.attractors, res.attractors, strict=True):
        assert (a.kind, a.period, a.twin_of, a.born, a.dies) == (
            b.kind,
            b.period,
            b.twin_of,
            b.born,
            b.dies,
        )
        np.testing.assert_array_equal(a.fractions, b.fractions)
        np.testing.assert_array_equal(a.integrity_factor, b.integrity_factor)
        np.testing.assert_array_equal(a.local_integrity, b.local_integrity)


@pytest.mark.slow
def test_oscillator_labels_match_scipy_at_interior_grid_points(continued):
    # Grid points whose four neighbours share their label (not on a basin boundary), two per
    # attractor at 1.065 and 1.09, integrated by DOP853 at rtol 1e-10 from the paper's
    # equations written out again (tests/helpers.py): the attractor each reaches.
    params, res = continued
    rng = np.random.default_rng(7)
    by_id = {a.id: a for a in res.attractors}
    gx, gy = np.meshgrid(*res.grid_axes, indexing="xy")
    for p in (1, 2):
        lab = res.labels[p]
        inner = np.zeros_like(lab, bool)
        inner[1:-1, 1:-1] = (
            (lab[1:-1, 1:-1] == lab[:-2, 1:-1])
            & (lab[1:-1, 1:-1] == lab[2:, 1:-1])
            & (lab[1:-1, 1:-1] == lab[1:-1, :-2])
            & (lab[1:-1, 1:-1] == lab[1:-1, 2:])
        )
        omega = OMEGAS[p]
        rhs = paper_rhs(params.replace(omega=omega))
        T = 2 * np.pi / omega
        for g in np.unique(lab[inner]):
            cells = np.argwhere(inner & (lab == g))
            for j, i in cells[rng.choice(len(cells), min(2, len(cells)), replace=False)]:
                y0 = [gx[j, i], 0.0, gy[j, i], 0.0]
                n = KW["transient"] + KW["periods"]
                sol = solve_ivp(
                    rhs, (0, n * T), y0, method="DOP853", rtol=1e-10, atol=1e-10, t_eval=[n * T]
                )
                end = sol.y[:, -1]
                a = by_id[int(g)]
                if a.kind == "rest":
                    assert np.max(np.abs(end[1::2])) < 1e-3
                else:
                    assert a.kind == "periodic" and a.period == 1
                    assert np.max(np.abs(end - a.state[p])) < 1e-3


# -- an independent computation: every grid point of a Duffing oscillator by scipy ----------

DUFFING = dict(delta=0.2, alpha=1.0, beta=1.0, gamma=0.5)
DUFFING_OMEGAS = (0.8, 1.5, 1.8)  # one attractor, two (the hardening fold), one
DUFFING_KW = dict(region=((-3, 3), (-3, 3)), grid=12, transient=60, periods=20, lle_periods=0)


@pytest.fixture(scope="module")
def duffing():
    system = Duffing()
    params = system.default_params().replace(**DUFFING)
    return jaxosc.continue_attractors(params, "omega", DUFFING_OMEGAS, system=system, **DUFFING_KW)


def _scipy_fractions(omega, states, periods):
    """Fractions of the grid reaching each distinct period-1 point, from DOP853 on all
    trajectories at once (the attractors told apart by their last stroboscopic point)."""
    d, a, b, g = (DUFFING[k] for k in ("delta", "alpha", "beta", "gamma"))
    n = states.shape[0]

    def rhs(t, y):
        x, v = y[:n], y[n:]
        return np.concatenate([v, g * np.cos(omega * t) - d * v - a * x - b * x**3])

    T = 2 * np.pi / omega
    sol = solve_ivp(
        rhs,
        (0.0, periods * T),
        np.concatenate([states[:, 0], states[:, 1]]),
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
        t_eval=[(periods - 1) * T, periods * T],
    )
    assert sol.success
    last, before = sol.y[:, -1].reshape(2, n).T, sol.y[:, -2].reshape(2, n).T
    assert np.max(np.abs(last - before)) < 1e-6  # every one settled on a period-1 orbit
    points = []
    counts = []
    for y in last:
        for i, q in enumerate(points):
            if np.max(np.abs(y - q)) < 1e-4:
                counts[i] += 1
                break
        else:
            points.append(y)
            counts.append(1)
    return np.array(points), np.array(counts) / n


def test_fractions_match_scipy_on_every_grid_point(duffing):
    res = duffing
    gx, gy = np.meshgrid(*res.grid_axes, indexing="xy")
    states = np.stack([gx.ravel(), gy.ravel()], axis=-1)
    for p, omega in enumerate(DUFFING_OMEGAS):
        points, fractions = _scipy_fractions(omega, states, 80)
        found = [a for a in res.attractors if a.present[p]]
        assert len(found) == len(points)
        for a in found:
            # the same orbit (the stroboscopic point) and the same share of the grid
            i = int(np.argmin(np.max(np.abs(points - a.state[p]), axis=1)))
            assert np.max(np.abs(points[i] - a.state[p])) < 1e-4
            assert abs(a.fractions[p] - fractions[i]) <= 1.5 / N  # one boundary point at most
    assert len([a for a in res.attractors if a.present[1]]) == 2  # bistable at 1.5


def _scipy_fold(omega, x, direction):
    """The fold where the period-1 orbit through `x` at `omega` ends, continued towards
    `direction`: shooting by DOP853 and scipy's `fsolve`, steps of 0.04, then bisection of
    the step where no orbit near the last one is left."""
    from scipy.optimize import fsolve

    d, a, b, g = (DUFFING[k] for k in ("delta", "alpha", "beta", "gamma"))

    def shoot(y, w):
        def rhs(t, s):
            return [s[1], g * np.cos(w * t) - d * s[1] - a * s[0] - b * s[0] ** 3]

        end = solve_ivp(rhs, (0, 2 * np.pi / w), y, method="DOP853", rtol=1e-12, atol=1e-12)
        return end.y[:, -1] - y

    def solve(y, w):
        z, _, ier, _ = fsolve(shoot, y, args=(w,), full_output=True, xtol=1e-12)
        ok = ier == 1 and np.max(np.abs(shoot(z, w))) < 1e-9 and np.max(np.abs(z - y)) < 0.25
        return z if ok else None

    x = solve(np.asarray(x, dtype=float), omega)
    assert x is not None
    step = 0.04 * direction
    while True:
        y = solve(x, omega + step)
        if y is None:
            break
        omega, x = omega + step, y
    good, bad = omega, omega + step
    for _ in range(8):
        mid = 0.5 * (good + bad)
        y = solve(x, mid)
        if y is None:
            bad = mid
        else:
            good, x = mid, y
    return 0.5 * (good + bad)


def test_death_and_birth_at_the_folds_of_the_hysteresis(duffing):
    res = duffing
    # the resonant branch dies after 1.5 at the jump down, the lower one is born before 1.5
    # at the jump up: the folds of the periodic-orbit continuation, against scipy's
    upper = next(a for a in res.attractors if a.dies == DUFFING_OMEGAS[1])
    lower = next(a for a in res.attractors if a.born == DUFFING_OMEGAS[1])
    for a, near, direction in ((upper, upper.dies_near, 1), (lower, lower.born_near, -1)):
        assert near is not None and near.kind == "fold" and near.source == "orbit"
        fold = _scipy_fold(DUFFING_OMEGAS[1], a.state[1], direction)
        assert abs(near.value - fold) < 1e-3
        assert near.distance == pytest.approx(abs(near.value - DUFFING_OMEGAS[1]))
    assert lower.dies_near is None  # present at the end of the range


def test_integrity_of_a_hand_made_basin():
    # A disc of radius 0.5 about (0.2, -0.1) labelled 1 inside a field of 0, and a small blob
    # of 1 in a corner, which does not widen the largest disc.
    x = np.linspace(-1.0, 1.0, 81)
    y = np.linspace(-1.0, 1.0, 61)
    gx, gy = np.meshgrid(x, y, indexing="xy")
    labels = np.where(np.hypot(gx - 0.2, gy + 0.1) < 0.5, 1, 0)
    labels[(gx < -0.8) & (gy > 0.8)] = 1
    h = max(x[1] - x[0], y[1] - y[0])
    r = jaxosc.integrity_factor(labels, (x, y), 1)
    assert 0.5 - h <= r <= 0.5 + h
    # the field around it, against a brute-force search over the grid
    inside = labels == 0
    pts = np.stack([gx[inside], gy[inside]], axis=-1)
    far = np.stack([gx[~inside], gy[~inside]], axis=-1)
    dist = np.min(np.linalg.norm(pts[:, None] - far[None], axis=-1), axis=1)
    edge = np.minimum.reduce([pts[:, 0] + 1, 1 - pts[:, 0], pts[:, 1] + 1, 1 - pts[:, 1]])
    assert jaxosc.integrity_factor(labels, (x, y), 0) == pytest.approx(
        np.max(np.minimum(dist, edge))
    )
    # centred at the attractor's point: the largest over its points; none outside its basin
    rl = jaxosc.local_integrity(labels, (x, y), 1, [(0.2, -0.1)])
    assert 0.5 - 1e-12 <= rl <= 0.5 + h
    assert jaxosc.local_integrity(labels, (x, y), 1, [(0.9, 0.9), (0.2, -0.1)]) == rl
    assert jaxosc.local_integrity(labels, (x, y), 1, [(0.9, 0.9)]) == 0.0
    # the window's edge bounds the disc; a point outside the window gives NaN
    whole = np.ones_like(labels)
    assert jaxosc.integrity_factor(whole, (x, y), 1) == pytest.approx(1.0)
    assert jaxosc.local_integrity(whole, (x, y), 1, [(0.6, 0.0)]) == pytest.approx(0.4)
    assert np.isnan(jaxosc.local_integrity(whole, (x, y), 1, [(2.0, 0.0)]))


# -- the command ------------------------------------------------------------------------------


def test_cli_counts_divergent_states(capsys, tmp_path):
    # Grid 0 and 1e6 on each axis: the states with a component at 1e6 diverge, the origin rests.
    argv = [
        "--case",
        "B",
        "--range",
        "1.0,1.1",
        "--steps",
        "2",
        "--grid",
        "2",
        "--region=0,1e6",
        "--transient",
        "2",
        "--periods",
        "6",
        "--lle-periods",
        "0",
        "--steps-per-period",
        "8",
        "--json",
        "--out",
        str(tmp_path),
    ]
    code, out, _ = run_command(attractors_cli, argv, capsys)
    assert code == 0
    data = json.loads(out)
    assert data["param"] == "omega" and data["values"] == [1.0, 1.1]
    kinds = {a["kind"]: a for a in data["attractors"]}
    assert kinds["divergent"]["fractions"] == [0.75, 0.75]
    assert kinds["rest"]["fractions"] == [0.25, 0.25]
    for a in data["attractors"]:
        assert {"id", "kind", "period", "twin_of", "fractions", "integrity_factor"} <= set(a)
        assert {"born", "dies", "local_integrity", "global_integrity", "errors"} <= set(a)
        assert a["born_near"] is None and a["dies_near"] is None  # no births, no deaths
    total = np.sum([a["fractions"] for a in data["attractors"]], axis=0) + data["unclassified"]
    np.testing.assert_allclose(total, 1.0)
    assert data["integrity_resolution"] == [1e6, 1e6]
    arrays, meta = jaxosc.load_data(tmp_path / "attractors_B_omega.npz")
    assert arrays["labels"].shape == (2, 2, 2)
    assert meta["command"] == "attractors"
    assert (tmp_path / "attractors_B_omega.png").exists()


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--param", "bogus"], "--param"),
        (["--param", "omega,omega"], "--param"),
        (["--param", "omega,q,mu"], "--param"),
        (["--param", "q"], "--range"),
        (["--range", "1.2,1.0"], "--range"),
        (["--range", "1.0"], "--range"),
        (["--param", "omega,q", "--range", "1,1.1"], "--range"),
        (["--steps", "0"], "--steps"),
        (["--steps", "x"], "--steps"),
        (["--steps", "2,3"], "--steps"),
        (["--grid", "1"], "--grid"),
        (["--grid", "a,b"], "--grid"),
        (["--region", "1,0"], "--region"),
        (["--set", "omega=1.1"], "--set omega"),
        (["--method", "dopri5"], "rk4 or rk8"),
    ],
)
def test_cli_bad_input(argv, text, capsys, tmp_path):
    code, out, err = run_command(
        attractors_cli, argv + ["--out", str(tmp_path), "--no-plot"], capsys
    )
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and text in err, err
    assert "Traceback" not in err

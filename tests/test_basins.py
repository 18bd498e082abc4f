"""Basins of attraction: symmetry of the equations, order invariance, single-trajectory runs."""

import json

import numpy as np
import pytest
from helpers import run_command

import jaxosc
from jaxosc import basins as basins_cli
from jaxosc.analyses._basins import _cyclic_distance
from jaxosc.io._checkpoint import Checkpoint

OMEGA = 1.09  # case B: rest and period-1 orbits coexist (the paper's pitchfork region)
KW = dict(transient=150, periods=30, lle_periods=40)


@pytest.fixture(scope="module")
def basins():
    params = jaxosc.case_params("B", omega=OMEGA)
    return params, jaxosc.basins_of_attraction(params, grid=(8, 8), **KW)


def test_multistable_with_mirror_pairs(basins):
    _, b = basins
    assert b.labels.shape == (8, 8)
    motions = [a.motion for a in b.attractors]
    assert motions.count("rest") == 1 and motions.count("periodic") >= 2
    assert sum(a.fraction for a in b.attractors) == pytest.approx(1.0)
    assert sum(a.count for a in b.attractors) == 64
    for a in b.attractors:
        if a.motion == "periodic":
            # u -> -u maps solutions to solutions: every cycle has its mirror, same amplitudes
            assert a.mirror is not None and a.mirror != a.label
            m = b.attractors[a.mirror]
            assert _cyclic_distance(-a.cycle[None], m.cycle)[0] < 1e-4
            np.testing.assert_allclose(m.amplitude, a.amplitude, rtol=1e-3)


def test_basins_are_point_symmetric(basins):
    # The initial state (u1, 0, u2, 0) -> (-u1, 0, -u2, 0) lands on the mirror attractor, and the
    # symmetric grid maps point (j, i) to (-j, -i).
    _, b = basins
    mirror = {a.label: (a.mirror if a.mirror is not None else a.label) for a in b.attractors}
    flipped = b.labels[::-1, ::-1]
    np.testing.assert_array_equal(np.vectorize(mirror.get)(b.labels), flipped)


def test_labels_invariant_to_order(basins):
    params, b = basins
    gx, gy = np.meshgrid(*b.axes, indexing="xy")
    states = np.stack([gx, 0 * gx, gy, 0 * gy], axis=-1).reshape(-1, 4)
    perm = np.random.default_rng(3).permutation(states.shape[0])
    labels, atts = jaxosc.identify_attractors(params, states[perm], **KW)
    np.testing.assert_array_equal(labels, b.labels.ravel()[perm])
    assert [(a.label, a.motion, a.period, a.count) for a in atts] == [
        (a.label, a.motion, a.period, a.count) for a in b.attractors
    ]


def test_labels_equal_single_trajectory_runs(basins):
    params, b = basins
    rng = np.random.default_rng(5)
    for label in np.unique(b.labels):
        a = b.attractors[label]
        j, i = np.argwhere(b.labels == label)[rng.integers(0, a.count)]
        y0 = (b.axes[0][i], 0.0, b.axes[1][j], 0.0)
        sol = jaxosc.integrate(
            params, y0, transient=KW["transient"], periods=KW["periods"], rms=True
        )
        strobe = np.asarray(sol.strobe)
        if a.motion == "rest":
            assert np.max(np.abs(strobe[:, 1::2])) < 1e-3
        elif a.motion == "periodic" and a.period:
            k = int(jaxosc.detect_period(strobe))
            assert k == a.period
            assert _cyclic_distance(strobe[None, -k:], a.cycle)[0] < 1e-3
            np.testing.assert_allclose(np.asarray(sol.amplitude), a.amplitude, rtol=2e-3)


def test_resume_gives_identical_labels(tmp_path, basins):
    params, b = basins
    gx, gy = np.meshgrid(*b.axes, indexing="xy")
    states = np.stack([gx, 0 * gx, gy, 0 * gy], axis=-1).reshape(-1, 4)
    ckpt = Checkpoint(tmp_path, "basins", {"t": 1})
    first, _ = jaxosc.identify_attractors(params, states, chunk=32, checkpoint=ckpt, **KW)
    chunks = sorted(ckpt.dir.glob("chunk-*.npz"))
    assert len(chunks) == 2
    chunks[0].unlink()
    again = Checkpoint(tmp_path, "basins", {"t": 1})
    second, _ = jaxosc.identify_attractors(params, states, chunk=32, checkpoint=again, **KW)
    assert again.resumed == 1
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, b.labels.ravel())


def test_cli(capsys, tmp_path, basins):
    _, b = basins
    argv = [
        "--case",
        "B",
        "--omega",
        str(OMEGA),
        "--grid",
        "8",
        "--transient",
        "150",
        "--periods",
        "30",
        "--lle-periods",
        "40",
        "--json",
        "--out",
        str(tmp_path),
    ]
    code, out, _ = run_command(basins_cli, argv, capsys)
    assert code == 0
    data = json.loads(out)
    assert data["grid"] == [8, 8] and data["plane"] == "u1,u2"
    assert [a["label"] for a in data["attractors"]] == [a.label for a in b.attractors]
    for a in data["attractors"]:
        assert {"label", "motion", "amplitude", "fraction"} <= set(a)
    assert sum(a["fraction"] for a in data["attractors"]) == pytest.approx(1.0)
    assert (tmp_path / f"basins_B_w{OMEGA:g}.png").exists()
    arrays, _ = jaxosc.load_data(tmp_path / f"basins_B_w{OMEGA:g}.npz")
    np.testing.assert_array_equal(arrays["labels"], b.labels)


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--plane", "u1,u1"], "--plane"),
        (["--plane", "u1,x"], "--plane"),
        (["--grid", "1"], "--grid"),
        (["--grid", "a,b"], "--grid"),
        (["--range", "1,0"], "--range"),
        (["--range", "1,2,3"], "--range"),
        (["--method", "dopri5"], "rk4 or rk8"),
        (["--periods", "2"], "--periods"),
    ],
)
def test_cli_bad_input(argv, text, capsys, tmp_path):
    code, out, err = run_command(basins_cli, argv + ["--out", str(tmp_path), "--no-plot"], capsys)
    assert code == 2 and out == "" and text in err and "Traceback" not in err

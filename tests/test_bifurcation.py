"""Bifurcation diagrams: the paper's statements on case A, scipy cross-checks, brute force, CLIs."""

import json

import numpy as np
import pytest
from helpers import paper_rhs, run_command
from scipy.integrate import solve_ivp

from jaxosc import Status, case_params, integrate
from jaxosc.analyses._bifurcation import (
    PAPER_DEFAULTS,
    bifurcation_diagram,
    brute_force_diagram,
    step_motions,
    summarize_sweep,
)
from jaxosc.bifurcation import main as bifurcation_main
from jaxosc.sweep import main as sweep_main

A = PAPER_DEFAULTS["A"]


@pytest.fixture(scope="module")
def diagram_A():
    # The paper's case A diagram with its defaults (100 transient and 50 recorded periods per
    # step, 200 steps per period, the initial state of Fig. 121), at 30 steps per direction.
    return bifurcation_diagram(
        case_params("A"),
        A["ic"],
        omega_start=A["omega_start"],
        omega_up=A["omega_up"],
        omega_down=A["omega_down"],
        points=30,
    )


def test_case_B_diagram_statements_at_30_steps():
    """Fig. bif2 (case B with friction, the paper's sweep settings) at 30 steps per direction:
    rest at low omega, a periodic branch from about 1.04, complex dynamics beyond about 1.09.
    The slow test repeats this through the command at its default 100 steps."""
    B = PAPER_DEFAULTS["B"]
    diag = bifurcation_diagram(
        case_params("B"),
        B["ic"],
        omega_start=B["omega_start"],
        omega_up=B["omega_up"],
        omega_down=B["omega_down"],
        points=30,
    )
    bwd, fwd = diag.backward, diag.forward
    om, a1 = np.asarray(bwd.value), np.asarray(bwd.amplitude)[:, 0]
    assert np.all(a1[om < 1.035] < 1e-3) and np.all(a1[(om > 1.045) & (om < 1.09)] > 0.2)
    motion = np.array([m[0] for m in step_motions(bwd)])
    assert all(m == "periodic" for m in motion[(om > 1.045) & (om < 1.09)]), motion
    complex_ = {"quasi-periodic", "chaotic"}
    assert complex_ & set(motion[om > 1.095])
    assert complex_ & {m[0] for m in step_motions(fwd)}


def test_case_A_forward_branch_is_periodic_up_to_a_jump_to_rest(diagram_A):
    fwd = diagram_A.forward
    labels = [m[0] for m in step_motions(fwd)]
    jump = labels.index("rest")
    assert set(labels[:jump]) == {"periodic"} and set(labels[jump:]) == {"rest"}
    assert 1.5 < fwd.value[jump - 1] < fwd.value[jump] < 1.7
    # the response grows along the branch (hardening spring) until it falls off it
    assert np.all(np.diff(fwd.amplitude[:jump, 0]) > 0)
    assert fwd.amplitude[jump - 1, 0] > 1.0 and fwd.amplitude[jump, 0] < 1e-3
    assert np.all(fwd.lle[:jump] < 0)


def test_case_A_backward_branch_loses_the_large_solution_near_omega_1(diagram_A):
    bwd = diagram_A.backward
    a1 = bwd.amplitude[:, 0]
    large = a1 > 0.3
    last = np.flatnonzero(large)[-1]
    assert np.all(large[: last + 1]) and np.all(a1[last + 1 :] < 1e-3)
    assert 0.97 < bwd.value[last + 1] < bwd.value[last] < 1.02
    labels = [m[0] for m in step_motions(bwd)]
    assert set(labels[: last + 1]) == {"periodic"}


def test_case_A_a2_stays_below_0_11(diagram_A):
    for branch in (diagram_A.forward, diagram_A.backward):
        assert np.all(branch.amplitude[:, 1] < 0.11)
        _, u2max = branch.points("u2")
        assert np.all(u2max < 0.11)
    assert summarize_sweep(diagram_A.backward)["max_amplitude"][1] > 0.09  # it gets close


@pytest.mark.parametrize(
    ("branch", "step"),
    [("forward", 10), pytest.param("backward", 12, marks=pytest.mark.slow), ("backward", 25)],
)
def test_case_A_points_agree_with_scipy(diagram_A, branch, step):
    # Step `step` restarted by DOP853 from the state the sweep carried into it.
    res = getattr(diagram_A, branch)
    omega = float(res.value[step])
    T = 2 * np.pi / omega
    ts = 100 * T + T / 200 * np.arange(1, 50 * 200 + 1)
    fine = np.linspace(ts[-1] - 5 * T, ts[-1], 20001)[:-1]
    sol = solve_ivp(
        paper_rhs(case_params("A"), omega),
        (0, ts[-1]),
        res.final[step - 1],
        method="DOP853",
        t_eval=np.union1d(ts, fine),
        rtol=1e-10,
        atol=1e-11,
    )
    on_grid = np.isin(sol.t, ts)
    amp = np.sqrt(2 * np.mean(sol.y[[0, 2]][:, on_grid] ** 2, axis=1))
    np.testing.assert_allclose(res.amplitude[step], amp, atol=2e-4)
    np.testing.assert_allclose(res.final[step], sol.y[:, -1], atol=5e-4)
    if amp[0] > 0.1:  # the recorded maxima of u1 match the maxima of the dense solution
        dense = sol.y[0, sol.t >= fine[0]]
        np.testing.assert_allclose(np.nanmax(res.maxima.u1[step]), dense.max(), atol=2e-4)


def test_brute_force_points_are_independent_fresh_runs():
    params = case_params("A")
    grid = np.array([0.95, 1.05, 1.15, 1.3])
    res = brute_force_diagram(params, A["ic"], grid, transient=20, periods=10, maxima=4)
    assert res.amplitude.shape == (4, 2) and res.lle.shape == (4,)
    for i, w in enumerate(grid):
        sol = integrate(
            params.replace(omega=w),
            A["ic"],
            transient=20,
            periods=10,
            rms=True,
            maxima=4,
            lyapunov=1,
            devices=1,
        )
        np.testing.assert_allclose(res.amplitude[i], sol.amplitude, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(res.lle[i], sol.lyapunov[0], rtol=1e-9)
        np.testing.assert_allclose(res.maxima.u1[i], sol.maxima.u1, rtol=1e-9)
    # a grid of initial states: axes (M, S)
    two = brute_force_diagram(
        params,
        np.array([A["ic"], [0.0, 0.0, 0.0, 0.0]]),
        grid,
        transient=20,
        periods=10,
        maxima=4,
        chunk=4,
    )
    assert two.amplitude.shape == (2, 4, 2)
    np.testing.assert_allclose(two.amplitude[0], res.amplitude, rtol=1e-9, atol=1e-14)
    assert np.all(two.amplitude[1] == 0.0) and np.all(two.status == Status.OK)


# --------------------------------------------------------------------------------------------
# Command-line tools, run in-process with small sizes.

SMALL = ["--points", "6", "--transient", "4", "--periods", "3"]
# brute mode on six frequencies 1.0 .. 1.2 (with SMALL), without λ1
BRUTE = ["--mode", "brute", "--omega-min", "1.0", "--omega-max", "1.2", "--no-lyapunov"]


def run_json(main, argv, capsys):
    code, out, err = run_command(main, argv + ["--json"], capsys)
    assert code == 0, err
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1
    return json.loads(lines[0])


def test_bifurcation_cli_json_and_files(tmp_path, capsys):
    payload = run_json(bifurcation_main, ["--case", "A", "--out", str(tmp_path)] + SMALL, capsys)
    assert payload["case"] == "A"
    for name, end in (("forward", A["omega_up"]), ("backward", A["omega_down"])):
        branch = payload[name]
        assert branch["omega"][0] == pytest.approx(A["omega_start"])
        assert branch["omega"][-1] == pytest.approx(end)
        for key in ("u1_max", "u2_at_u1_max", "u2_max", "lle", "motion", "status"):
            assert len(branch[key]) == 6, key
        assert all(
            len(a) == len(b) for a, b in zip(branch["u1_max"], branch["u2_at_u1_max"], strict=True)
        )
    files = payload["files"]
    assert {f.rsplit(".", 1)[1] for f in files} == {"npz", "png", "pdf"}
    assert all((tmp_path / f.rsplit("/", 1)[1]).exists() for f in files)
    assert not (tmp_path / ".checkpoints").exists() or not any(
        (tmp_path / ".checkpoints").iterdir()
    )
    from jaxosc import load_data

    arrays, meta = load_data(tmp_path / "bifurcation_A.npz")
    assert meta["settings"]["points"] == 6 and meta["params"]["mu"] == pytest.approx(0.52179, 1e-4)
    np.testing.assert_allclose(arrays["forward_omega"], payload["forward"]["omega"])


def test_case_A_sweep_maxima_follow_the_averaged_branch(diagram_A):
    """The CxA overlay: away from the tongue edge and the fold, the largest maximum of u1 on
    the periodic branch lies within 4 % of the averaged first-harmonic amplitude a1 of the
    stable CxA branch (computed by a separate code path: averaging and continuation)."""
    from jaxosc.averaging._response import branch_amplitudes, frequency_response_branches

    response = frequency_response_branches(case_params("A"), 0.9, 1.7)
    # the branch of cart 1 (the other branches are those of cart 2: a2 ~ 1)
    main = min(response.branches, key=lambda br: branch_amplitudes(br)[:, 1].max())
    amp = branch_amplitudes(main)
    # the stable upper part of the main branch, from the tongue edge to the fold
    upper = np.asarray(main.stable) & (amp[:, 0] > 0.45)
    lam, a1 = np.asarray(main.lam)[upper], amp[upper, 0]
    order = np.argsort(lam)
    checked = 0
    for sweep in (diagram_A.forward, diagram_A.backward):
        maxima = sweep.maxima_lists("u1")
        for omega, mx in zip(np.asarray(sweep.value), maxima, strict=True):
            if 1.05 < omega < 1.5 and mx:
                expected = np.interp(omega, lam[order], a1[order])
                assert max(mx) == pytest.approx(expected, rel=0.04), omega
                checked += 1
    assert checked >= 20


def test_bifurcation_cli_cxa_overlay(tmp_path, capsys):
    payload = run_json(
        bifurcation_main, ["--case", "A", "--no-plot", "--out", str(tmp_path)] + SMALL, capsys
    )
    kinds = [sp["type"] for sp in payload["cxa"]["special_points"]]
    assert "fold" in kinds and all(
        0.9 <= sp["omega"] <= 1.7 for sp in payload["cxa"]["special_points"]
    )
    from jaxosc import load_data

    arrays, _ = load_data(tmp_path / "bifurcation_A.npz")
    assert "cxa_branch0_omega" in arrays
    payload = run_json(
        bifurcation_main,
        ["--case", "A", "--no-cxa", "--no-plot", "--out", str(tmp_path)] + SMALL,
        capsys,
    )
    assert "cxa" not in payload


def test_bifurcation_cli_brute_and_no_lyapunov(tmp_path, capsys):
    payload = run_json(
        bifurcation_main,
        BRUTE + ["--no-plot", "--out", str(tmp_path)] + SMALL,
        capsys,
    )
    brute = payload["brute"]
    assert brute["omega"] == pytest.approx(np.linspace(1.0, 1.2, 6).tolist())
    assert brute["lle"] is None and len(brute["u1_max"]) == 6
    assert "cxa" not in payload  # brute mode overlays the CxA branches only with --cxa
    assert payload["trajectory_steps"] == 6 * (4 + 3) * 200
    assert payload["elapsed_s"] > 0
    assert [f.rsplit(".", 1)[1] for f in payload["files"]] == ["npz"]


def test_bifurcation_cli_human_summary(tmp_path, capsys):
    code = bifurcation_main(["--case", "B", "--no-plot", "--out", str(tmp_path)] + SMALL)
    out, err = capsys.readouterr()
    assert code == 0  # the summary is the result: stdout; progress and file lines: stderr
    assert "forward: 6 steps 1.11 -> 1.15" in out and "backward: 6 steps 1.11 -> 1" in out


def test_sweep_cli_json(tmp_path, capsys):
    payload = run_json(
        sweep_main,
        [
            "--case",
            "A",
            "--direction",
            "up",
            "--omega-min",
            "1.0",
            "--omega-max",
            "1.4",
            "--out",
            str(tmp_path),
        ]
        + SMALL,
        capsys,
    )
    assert set(payload) == {"up", "files", "elapsed_s", "resumed_chunks"}
    up = payload["up"]
    assert up["omega"] == pytest.approx(np.linspace(1.0, 1.4, 6).tolist())
    assert len(up["amplitude_u1"]) == len(up["amplitude_u2"]) == 6
    both = run_json(
        sweep_main,
        ["--omega-min", "0.8", "--omega-max", "1.8", "--no-plot", "--out", str(tmp_path)] + SMALL,
        capsys,
    )
    assert both["down"]["omega"] == pytest.approx(both["up"]["omega"][::-1])


@pytest.mark.parametrize(
    ("main", "argv", "words"),
    [
        (bifurcation_main, ["--case", "C"], "case"),
        (bifurcation_main, ["--points", "1"], "--points"),
        (bifurcation_main, ["--omega-up", "nan"], "--omega-up"),
        (bifurcation_main, ["--method", "tsit5"], "fixed-step"),
        (bifurcation_main, ["--ic", "1,2"], "--ic"),
        (
            bifurcation_main,
            ["--mode", "brute", "--omega-min", "2", "--omega-max", "1"],
            "--omega-min",
        ),
        (bifurcation_main, ["--set", "zeta9=1"], "zeta9"),
        (sweep_main, ["--omega-min", "-1"], "--omega-min"),
        (sweep_main, ["--direction", "sideways"], "direction"),
        (sweep_main, ["--periods", "0"], "--periods"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, main, argv, words):
    code = main(argv + ["--out", str(tmp_path), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and words in err


# --------------------------------------------------------------------------------------------
# The full-size diagrams (about 20 s each on 2 cores).


@pytest.mark.slow
def test_case_B_full_diagram_statements(tmp_path, capsys):
    payload = run_json(
        bifurcation_main, ["--case", "B", "--no-plot", "--out", str(tmp_path)], capsys
    )
    bwd, fwd = payload["backward"], payload["forward"]
    om, a1 = np.array(bwd["omega"]), np.array(bwd["amplitude_u1"])
    # trivial solution at low omega, a periodic branch from about 1.04
    assert np.all(a1[om < 1.035] < 1e-3) and np.all(a1[(om > 1.045) & (om < 1.09)] > 0.2)
    motion = np.array(bwd["motion"])
    assert all(m.startswith("periodic") for m in motion[(om > 1.045) & (om < 1.09)])
    # complex dynamics beyond about 1.09: quasi-periodic or chaotic steps on both branches
    complex_ = {"quasi-periodic", "chaotic"}
    assert complex_ & set(motion[om > 1.095]) and complex_ & set(fwd["motion"])


@pytest.mark.slow
def test_case_A_full_diagram_statements(tmp_path, capsys):
    payload = run_json(
        bifurcation_main, ["--case", "A", "--no-plot", "--out", str(tmp_path)], capsys
    )
    fwd, bwd = payload["forward"], payload["backward"]
    jumps = [t for t in fwd["summary"]["transitions"] if t["to"] == "rest"]
    assert len(fwd["summary"]["transitions"]) == 1 and 1.55 < jumps[0]["omega"][1] < 1.65
    drops = [t for t in bwd["summary"]["transitions"] if t["to"] == "rest"]
    assert len(bwd["summary"]["transitions"]) == 1 and 0.98 < drops[0]["omega"][1] < 1.01
    assert max(fwd["amplitude_u2"] + bwd["amplitude_u2"]) < 0.11


def test_timings_per_program_on_stderr_and_in_the_json(tmp_path, capsys):
    # sizes no other test uses, so that this run traces and compiles its batch program
    argv = BRUTE + ["--maxima", "3", "--points", "5"]
    code = bifurcation_main(
        argv + ["--no-plot", "--out", str(tmp_path), "--timings", "--json"] + SMALL
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    t = json.loads(out)["timings"]
    assert t["wall_s"] > 0 and t["programs"] and t["programs_traced"] >= 0
    assert t["trace_s"] + t["lower_s"] + t["compile_s"] > 0
    assert t["compile_s"] == pytest.approx(sum(p["compile_s"] for p in t["programs"]))
    # the batch of trajectories is one compiled (or loaded) program
    assert any(p["compiles"] >= 1 for p in t["programs"])
    assert err.splitlines()[-len(t["programs"][:12]) - 2].startswith("timings: ")


def test_a_bad_timings_variable_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("JAXOSC_TIMINGS", "maybe")
    assert bifurcation_main(["--out", str(tmp_path)] + SMALL) == 2
    assert capsys.readouterr().err.strip() == "error: JAXOSC_TIMINGS must be 0 or 1, got 'maybe'"

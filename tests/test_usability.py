"""What a new user meets first: negative numbers in flags, where results are printed, help
texts, `info`, default sweeps, output names, and the labels of the summaries. Real commands,
in-process, at small sizes."""

import json
import os
import types
from pathlib import Path

import numpy as np
import pytest
from helpers import run_command

import jaxosc
from jaxosc import basins, bifurcation, lyapunov, magnet, orbit, params, sweep
from jaxosc.cli import _common, info as info_cli

SMALL = ["--transient", "4", "--periods", "3"]


def run_json(module, argv, capsys):
    code, out, err = run_command(module, argv + ["--json"], capsys)
    assert code == 0, err
    assert out.count("\n") == 1
    return json.loads(out), err


# -- 1. negative numbers are written as they are -----------------------------------------------


def test_negative_initial_state_is_the_mirror_image(capsys, tmp_path):
    # The equations are odd in the state (odd springs and friction law, linear coupling), so the
    # trajectory from -y0 is exactly minus the one from y0: `--ic -0.2,...` must be read as it
    # is written, not refused and not mangled.
    base = [
        "--case",
        "B",
        "--omega",
        "1.09",
        "--lle-periods",
        "0",
        "--no-lyapunov",
        "--out",
        str(tmp_path),
        "--no-plot",
        *SMALL,
    ]
    plus, _ = run_json(orbit, base + ["--ic", "0.2,-0.98,-0.56,-0.045"], capsys)
    minus, _ = run_json(orbit, base + ["--ic", "-0.2,0.98,0.56,0.045"], capsys)
    np.testing.assert_allclose(minus["final_state"], -np.array(plus["final_state"]), atol=1e-12)
    same, _ = run_json(orbit, base + ["--ic=-0.2,0.98,0.56,0.045"], capsys)
    assert same["final_state"] == minus["final_state"]
    expo, _ = run_json(orbit, base + ["--ic", "-2e-1,9.8e-1,5.6e-1,4.5e-2"], capsys)
    assert expo["final_state"] == minus["final_state"]


def test_negative_range_of_basins(capsys, tmp_path):
    payload, _ = run_json(
        basins,
        [
            "--case",
            "B",
            "--grid",
            "3",
            "--range",
            "-1.5,1.5",
            "--transient",
            "2",
            "--periods",
            "6",
            "--lle-periods",
            "0",
            "--out",
            str(tmp_path),
            "--no-plot",
        ],
        capsys,
    )
    assert np.allclose(payload["range"], [[-1.5, 1.5], [-1.5, 1.5]])
    assert payload["grid"] == [3, 3]


@pytest.mark.parametrize(
    ("module", "argv", "words"),
    [
        (sweep, ["--omega-min", "-1e-3"], "--omega-min must be positive"),
        (sweep, ["--omega-start", "-.5"], "--omega-start must be positive"),
        (orbit, ["--omega", "-1.5"], "--omega"),
        (bifurcation, ["--omega-up", "-1"], "--omega-up"),
        (lyapunov, ["--map", "omega=-1:1:2,q=0:1:2"], "omega"),
        (basins, ["--range", "-1.5,-2"], "--range"),
    ],
)
def test_negative_values_reach_the_range_checks(module, argv, words, capsys, tmp_path):
    # Refused for their value (ω must be positive, LO < HI), never as "expected one argument".
    code, out, err = run_command(module, argv + ["--out", str(tmp_path), "--no-plot"], capsys)
    assert code == 2 and out == ""
    assert "expected one argument" not in err and words in err, err


# -- 3. info -----------------------------------------------------------------------------------


def test_info_json_names_the_machine(capsys):
    payload, _ = run_json(info_cli, [], capsys)
    for key in (
        "version",
        "devices",
        "instruction_set",
        "cpu_model",
        "cores",
        "xla_flags",
        "cache_dir",
        "machine",
    ):
        assert key in payload
    assert payload["version"] == jaxosc.__version__
    assert payload["instruction_set"] in ("AVX-512", "AVX2", "AVX", "SSE", "NEON", "SVE") or (
        payload["instruction_set"] == os.uname().machine.lower()
    )
    if hasattr(os, "sched_getaffinity"):
        assert payload["cores"] == len(os.sched_getaffinity(0))
    assert payload["device_count"] == len(payload["devices"]) >= 1
    if os.path.exists("/proc/cpuinfo"):
        text = open("/proc/cpuinfo").read()
        flags = next((ln for ln in text.splitlines() if ln.startswith("flags")), "").split()
        if "avx512f" in flags:
            assert payload["instruction_set"] == "AVX-512"
        elif "avx2" in flags:
            assert payload["instruction_set"] == "AVX2"
        names = [
            ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")
        ]
        if names:
            assert payload["cpu_model"] == names[0]


def test_info_human_readable_on_stdout(capsys):
    code, out, err = run_command(info_cli, [], capsys)
    assert code == 0 and err == ""
    assert "instruction_set" in out and "cache_dir" in out


# -- 4. results on stdout, logs on stderr ------------------------------------------------------


def test_params_and_magnet_print_results_on_stdout(capsys, tmp_path):
    code, out, err = run_command(params, ["--case", "B"], capsys)
    assert code == 0 and err == ""
    assert "mu = 1.0" in out and "kappa13" in out
    code, out, err = run_command(
        magnet, ["--degree", "3", "--no-plot", "--out", str(tmp_path)], capsys
    )
    assert code == 0 and err == ""
    assert "k3 =" in out and "rms_error" in out


def test_identify_prints_estimates_on_stdout(capsys, tmp_path):
    from jaxosc import identify, simulate

    csv = tmp_path / "m.csv"
    code, out, err = run_command(
        simulate,
        [
            "--case",
            "B",
            "--beam-speed",
            "33.3",
            "--duration",
            "0.3",
            "--rate",
            "100",
            "--noise",
            "0.01",
            "--method",
            "rk4",
            "--out",
            str(csv),
        ],
        capsys,
    )
    assert code == 0, err
    assert "beam speed 33.3" in out and "wrote" in err and "wrote" not in out
    code, out, err = run_command(
        identify,
        [
            "--data",
            str(csv),
            "--case",
            "B",
            "--fit",
            "T",
            "--segments",
            "1",
            "--max-steps",
            "3",
            "--no-plot",
            "--no-checkpoint",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0, err
    assert "T = " in out and "after" in out and "cost" in out
    assert "wrote" in err and "T = " not in err


# -- 5. default sweeps show the motion; all-rest sweeps say so -------------------------------


def test_default_sweep_starts_on_the_motion(capsys, tmp_path):
    payload, _ = run_json(
        sweep,
        [
            "--case",
            "B",
            "--points",
            "4",
            "--transient",
            "20",
            "--periods",
            "5",
            "--out",
            str(tmp_path),
            "--no-plot",
        ],
        capsys,
    )
    # The paper's case B diagram starts at omega = 1.11 and sweeps to 1.15 and 1.00 (Fig. bif2).
    assert payload["up"]["omega"][0] == pytest.approx(1.11)
    assert payload["down"]["omega"][0] == pytest.approx(1.11)
    assert payload["up"]["omega"][-1] == pytest.approx(1.15)
    assert payload["down"]["omega"][-1] == pytest.approx(1.00)
    assert payload["up"]["amplitude_u1"][0] > 0.1
    assert not payload["up"]["all_at_rest"] and not payload["down"]["all_at_rest"]


def test_all_rest_sweep_says_so(capsys, tmp_path):
    payload, err = run_json(
        sweep,
        [
            "--case",
            "B",
            "--omega-min",
            "0.8",
            "--omega-max",
            "0.85",
            "--points",
            "3",
            "--transient",
            "30",
            "--periods",
            "3",
            "--out",
            str(tmp_path),
            "--no-plot",
        ],
        capsys,
    )
    for d in ("up", "down"):
        assert payload[d]["all_at_rest"] and payload[d]["steps_at_rest"] == 3
        assert max(payload[d]["amplitude_u1"]) < 1e-3
        assert {"omega", "amplitude_u1", "amplitude_u2", "status"} <= set(payload[d])
    assert "stayed at rest" in err


def test_plot_of_rest_does_not_magnify_roundoff():
    from jaxosc.plots import plot_sweep

    rest = types.SimpleNamespace(value=np.linspace(0.8, 0.9, 5), amplitude=np.full((5, 2), 3e-14))
    fig = plot_sweep(rest, rest)
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        assert hi - lo > 0.05  # not a x1e-13 axis
        assert any("at rest" in t.get_text() for t in ax.texts)
    moving = types.SimpleNamespace(value=rest.value, amplitude=np.full((5, 2), 0.5))
    fig = plot_sweep(moving, None)
    assert not any(t.get_text() for ax in fig.axes for t in ax.texts)


# -- 6. promised flags ---------------------------------------------------------------------------


def test_magnet_takes_case(capsys, tmp_path):
    a, _ = run_json(magnet, ["--case", "A", "--no-plot", "--out", str(tmp_path)], capsys)
    b, _ = run_json(magnet, ["--case", "B", "--no-plot", "--out", str(tmp_path)], capsys)
    assert (a["case"], b["case"]) == ("A", "B")
    assert {k: v for k, v in a.items() if k != "case"} == {
        k: v for k, v in b.items() if k != "case"
    }
    code, out, err = run_command(magnet, ["--case", "C"], capsys)
    assert code == 2 and "unknown case" in err


@pytest.mark.parametrize("module", [sweep, bifurcation, lyapunov, basins])
def test_help_offers_only_accepted_methods(module, capsys):
    code, out, _ = run_command(module, ["--help"], capsys)
    assert code == 0 and "{rk4,rk8}" in out
    assert "tsit5" not in out and "dopri" not in out
    code, out, err = run_command(module, ["--method", "dopri5", "--no-plot"], capsys)
    assert code == 2 and "fixed-step" in err and "rk4 or rk8" in err


def test_adaptive_methods_still_offered_where_they_work(capsys):
    code, out, _ = run_command(orbit, ["--help"], capsys)
    assert code == 0 and "tsit5" in out and "dopri8" in out


# -- 7. jaxosc --help ----------------------------------------------------------------------------


def test_top_level_help_describes_every_command(capsys):
    assert _common.main(["--help"]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("  ")}
    for name in _common.COMMANDS + _common.TOOLS:
        assert name in lines, name
        words = lines[name].split()[1:]
        assert len(words) >= 3, lines[name]
    assert all(len(ln) <= 100 for ln in out.splitlines())
    assert "RMS" in lines["sweep"] and "Lyapunov" in lines["lyapunov"]


def test_python_dash_m_jaxosc_info():
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "jaxosc", "info", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["version"] == jaxosc.__version__


# -- 8. output names do not collide ------------------------------------------------------------


def test_friction_variants_get_their_own_files(capsys, tmp_path):
    base = [
        "--case",
        "B",
        "--omega",
        "1.09",
        "--no-lyapunov",
        "--lle-periods",
        "0",
        "--out",
        str(tmp_path),
        "--no-plot",
        *SMALL,
    ]
    assert orbit.main(base) == 0 and orbit.main(base + ["--no-friction"]) == 0
    capsys.readouterr()
    assert (tmp_path / "orbit_B_w1.09.npz").exists()
    assert (tmp_path / "orbit_B_w1.09_nofr.npz").exists()


def test_magnet_models_get_their_own_figures(capsys, tmp_path):
    a, _ = run_json(magnet, ["--out", str(tmp_path)], capsys)
    b, _ = run_json(magnet, ["--d", "40", "--out", str(tmp_path)], capsys)
    assert set(a["files"]).isdisjoint(b["files"])
    assert all(os.path.exists(f) for f in a["files"] + b["files"])


# -- 10, 11. summaries say what they show ----------------------------------------------------


def test_bifurcation_summary_names_its_quantities(capsys, tmp_path):
    argv = [
        "--case",
        "B",
        "--points",
        "3",
        "--no-cxa",
        "--no-lyapunov",
        "--no-plot",
        "--out",
        str(tmp_path),
        *SMALL,
    ]
    payload, _ = run_json(bifurcation, argv, capsys)
    code, out, _ = run_command(bifurcation, argv, capsys)
    assert code == 0 and "sqrt2*RMS" in out and "largest maximum of u1" in out
    largest = max(x for step in payload["forward"]["u1_max"] for x in step if x is not None)
    line = next(ln for ln in out.splitlines() if "largest maximum of u1" in ln)
    value = float(line.split("largest maximum of u1 = ")[1].split(",")[0])
    assert value == pytest.approx(largest, abs=1e-4)


def test_lyapunov_spectrum_sorted_and_sums_to_the_damping(capsys, tmp_path):
    # Without friction the flow's divergence is -2(zeta1 + zeta2) at every point, so the four
    # exponents add up to it (Liouville), whatever their order.
    argv = [
        "--case",
        "A",
        "--no-friction",
        "--omega",
        "1.3",
        "--spectrum",
        "--periods",
        "60",
        "--transient",
        "10",
        "--steps-per-period",
        "200",
        "--out",
        str(tmp_path),
        "--no-plot",
    ]
    payload, _ = run_json(lyapunov, argv, capsys)
    spectrum = payload["spectrum"]
    assert spectrum == sorted(spectrum, reverse=True)
    p = jaxosc.case_params("A")
    assert sum(spectrum) == pytest.approx(-2 * float(p.zeta1 + p.zeta2), rel=1e-6)
    code, out, _ = run_command(lyapunov, argv, capsys)
    shown = [float(x) for x in out.split("spectrum = [")[1].split("]")[0].split()]
    assert shown == sorted(shown, reverse=True)


def test_compare_friction_summary_labels_both_sets(capsys, tmp_path):
    from jaxosc import frequency_response

    code, out, err = run_command(
        frequency_response,
        [
            "--case",
            "A",
            "--omega-min",
            "1.0",
            "--omega-max",
            "1.3",
            "--compare-friction",
            "--no-plot",
            "--out",
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0, err
    heads = [ln for ln in out.splitlines() if ln.startswith("case A")]
    assert heads[0].startswith("case A, friction on:")
    assert heads[1].startswith("case A, friction off (--compare-friction):")
    assert all(
        ln.split(":")[0] in ("friction on", "friction off")
        for ln in err.splitlines()
        if "branch" in ln and "points" in ln
    )


def test_disagreements_of_one_branch_are_told_apart():
    from jaxosc.orbits._compare import CxaComparison, _disagreements

    # One CxA branch passing the same omega range twice (a mirror pair: a1 <-> a2), with the
    # same pair of labels on both passes.
    w = np.array([1.60, 1.62, 1.64, 1.70, 1.64, 1.62, 1.60])
    amp = np.array(
        [
            [0.14, 1.12],
            [0.14, 1.13],
            [0.14, 1.14],
            [0.5, 0.5],
            [1.14, 0.14],
            [1.13, 0.14],
            [1.12, 0.14],
        ]
    )
    differ = np.array([1, 1, 1, 0, 1, 1, 1], bool)
    seed = {
        "omega": w,
        "matched": np.ones(7, bool),
        "cxa_stable": ~differ,
        "floquet_stable": np.ones(7, bool),
        "cxa_amplitude": amp,
    }
    runs = _disagreements(0, seed)
    assert len(runs) == 2
    cmp = CxaComparison(
        response=None,
        seeds=[seed],
        branches=[],
        amplitudes=[],
        disagreements=runs,
        tongue={},
        omega_range=(1.6, 1.7),
    )
    lines = [ln for ln in cmp.summary_lines() if "CxA branch 0" in ln]
    assert len(lines) == 2 and lines[0] != lines[1]
    assert "a1 0.140" in lines[0] and "a1 1.140" in lines[1]


# -- motion labels follow the stroboscopic set; lambda_1 only where converged ---------------------

VDPM = str(Path(__file__).resolve().parents[1] / "examples" / "vdpm.py") + ":VdPM"


def _henon(n, a=1.4, b=0.3):
    x, y, out = 0.1, 0.1, []
    for _ in range(n + 100):
        x, y = 1 - a * x * x + y, b * x
        out.append((x, y, 0.5 * x - y, x * y))
    return np.array(out[100:])


def test_strobe_sets_of_known_structure():
    from jaxosc import classify_motion, on_closed_curve

    # x'' + 2 x = cos t (undamped): x = a cos(sqrt2 t) + b sin(sqrt2 t) + cos t, two
    # incommensurate frequencies; sampled at t = 2 pi j the state turns on an ellipse by
    # 2 pi sqrt2 per sample: a closed curve turned like a rotation, whatever the exponent says.
    j = np.arange(50)
    w0 = np.sqrt(2.0)
    t = 2 * np.pi * j
    x = 0.7 * np.cos(w0 * t) + 0.2 * np.sin(w0 * t) + 1.0
    v = -0.7 * w0 * np.sin(w0 * t) + 0.2 * w0 * np.cos(w0 * t)
    qp = np.stack([x, v], axis=1)
    assert on_closed_curve(qp)
    assert classify_motion(qp, velocities=(1,)) == ("quasi-periodic", None)
    assert classify_motion(qp, 0.01, lle_error=0.001, velocities=(1,)) == ("quasi-periodic", None)
    # x = cos(t/3) sampled at t = 2 pi j: period 3 (a finite set), even with lambda_1 > 0
    cycle = np.stack([np.cos(2 * np.pi * j / 3), -np.sin(2 * np.pi * j / 3) / 3], axis=1)
    assert classify_motion(cycle, velocities=(1,)) == ("periodic", 3)
    assert classify_motion(cycle, 0.02, velocities=(1,)) == ("periodic", 3)
    # the Henon attractor (lambda_1 = 0.419 per iterate) and the logistic map at r = 4
    # (lambda_1 = ln 2): neither a finite set nor a curve; chaotic only with a converged exponent
    henon = _henon(50)
    z = [0.3]
    for _ in range(149):
        z.append(4 * z[-1] * (1 - z[-1]))
    logistic = np.stack([np.array(z[100:]), np.array(z[100:]) ** 2], axis=1)
    for pts, lam, vel in ((henon, 0.419, (1, 3)), (logistic, np.log(2), (1,))):
        assert not on_closed_curve(pts)
        assert classify_motion(pts, velocities=vel) == ("undetermined", None)
        assert classify_motion(pts, lam, lle_error=0.05, velocities=vel) == ("chaotic", None)
        assert classify_motion(pts, lam, lle_error=0.4, velocities=vel) == ("undetermined", None)


def test_lle_batch_error_is_the_standard_error_of_batch_exponents():
    from jaxosc import lle_batch_error

    rng = np.random.default_rng(0)
    local = 0.05 + 0.02 * rng.standard_normal((3, 50))  # per-period exponents
    running = np.cumsum(local, axis=1) / np.arange(1, 51)
    batches = local.reshape(3, 5, 10).mean(axis=2)
    expected = batches.std(axis=1, ddof=1) / np.sqrt(5)
    np.testing.assert_allclose(lle_batch_error(running), expected, rtol=1e-12)
    assert np.isnan(lle_batch_error(running[:, :3])).all()


def test_ueda_chaos_is_chaotic_with_a_converged_exponent():
    # Ueda's attractor (Duffing, delta = 0.05, gamma = 7.5): lambda_1 = 0.100 per unit time;
    # 60 periods give a converged positive exponent and a strobe set that is no curve.
    import importlib.util

    from jaxosc import classify_motion, integrate, lle_batch_error

    path = Path(__file__).resolve().parents[1] / "examples" / "duffing.py"
    spec = importlib.util.spec_from_file_location("duffing_example", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ueda = module.Duffing()
    sol = integrate(
        ueda.default_params(),
        (3.0, 0.0),
        transient=20,
        periods=60,
        strobe=True,
        lyapunov=1,
        system=ueda,
    )
    lam = float(np.asarray(sol.lyapunov)[0])
    err = float(lle_batch_error(np.asarray(sol.lyapunov_running)[:, 0]))
    assert 0.05 < lam < 0.16 and err < 0.5 * lam
    strobe = np.asarray(sol.strobe)
    assert classify_motion(strobe, lam, lle_error=err, velocities=(1,)) == ("chaotic", None)
    assert classify_motion(strobe, velocities=(1,)) == ("undetermined", None)


def test_van_der_pol_mathieu_sweep_labels_follow_the_locking_tongue(capsys, tmp_path):
    # x'' - mu (1 - x^2) x' + (1 + eps cos 2 w t) x = 0 locks to w inside the principal tongue
    # |w^2 - 1| < eps/2 (first-order averaging, eps = 0.2) and drifts outside it: periodic-1
    # inside, quasi-periodic outside, never "chaotic" nor a periodic label without a period.
    payload, _ = run_json(
        bifurcation,
        [
            "--system", VDPM, "--omega-start", "1.0", "--omega-up", "1.12",
            "--omega-down", "0.9", "--points", "7", "--transient", "30", "--periods", "50",
            "--steps-per-period", "100", "--ic", "2,0", "--out", str(tmp_path), "--no-plot",
            "--no-checkpoint",
        ],
        capsys,
    )  # fmt: skip
    for key in ("forward", "backward"):
        branch = payload[key]
        assert len(branch["lle_error"]) == 7
        for w, label in zip(branch["omega"], branch["motion"], strict=True):
            detuning = abs(w * w - 1.0)
            if detuning < 0.09:
                assert label == "periodic-1", (w, label)
            elif detuning > 0.115:
                assert label == "quasi-periodic", (w, label)
            assert label in ("periodic-1", "quasi-periodic"), (w, label)


def test_unconverged_floquet_run_has_no_stability(capsys, tmp_path):
    # With eps = 0 the modulation is gone and the limit cycle (period near 2 pi) is no orbit of
    # period T = 2 pi/omega: shooting from it does not converge (to the rest state, the only
    # T-periodic orbit, Newton does not get from there).
    from jaxosc import floquet

    argv = ["--system", VDPM, "--set", "eps=0", "--ic", "2,0", "--settle", "50"]
    argv += ["--steps-per-period", "100"]
    argv += ["--out", str(tmp_path), "--no-plot"]
    code, out, _ = run_command(floquet, argv, capsys)
    assert code == 0 and "not converged" in out and "stability undetermined" in out
    assert "unstable" not in out and " stable" not in out
    # the data file holds the JSON payload: no stability there either
    _, meta = jaxosc.load_data(tmp_path / "floquet_VdPM_w1.npz")
    assert meta["result"]["converged"] is False and meta["result"]["stable"] is None


# -- help texts and outputs ----------------------------------------------------------------------


def test_no_help_text_says_default_none(capsys):
    import importlib

    for name in _common.COMMANDS + _common.TOOLS:
        module = importlib.import_module(f"jaxosc.cli.{name}")
        code, out, _ = run_command(module, ["--help"], capsys)
        assert code == 0, name
        text = " ".join(out.split())  # argparse wraps lines
        assert "default None" not in text and "(None)" not in text, name


def test_orbit_without_lyapunov_prints_no_exponent(capsys, tmp_path):
    argv = ["--case", "B", "--no-lyapunov", "--out", str(tmp_path), "--no-plot", *SMALL]
    code, out, _ = run_command(orbit, argv, capsys)
    assert code == 0 and "Lyapunov" not in out and "nan" not in out
    payload, _ = run_json(orbit, argv, capsys)
    assert payload["lle"] is None and payload["lle_error"] is None


def test_params_writes_its_table_only_when_asked(capsys, tmp_path):
    payload, _ = run_json(params, ["--case", "B"], capsys)
    assert "files" not in payload
    out = tmp_path / "p"
    written, err = run_json(params, ["--case", "B", "--out", str(out), "--no-plot"], capsys)
    (path,) = written["files"]
    lines = [ln for ln in Path(path).read_text().splitlines() if not ln.startswith("#")]
    assert lines[0] == "name,value"
    table = {k: float(v) for k, v in (ln.split(",") for ln in lines[1:])}
    assert table == {k: v for k, v in payload.items() if k != "case"}
    code, text, err = run_command(params, ["--case", "A", "--out", str(out)], capsys)
    assert code == 0 and "params_A.csv" in err and (out / "params_A.csv").exists()


def test_closed_orbit_branch_is_drawn_to_its_start():
    # A closed branch ends one step short of its start: the figure draws the closing step, so
    # the stable line has no gap there.
    from jaxosc.plots import plot_orbit_branches

    phi = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    stable = np.cos(phi) > -0.5
    branch = types.SimpleNamespace(
        value=1.2 + 0.1 * np.cos(phi),
        stable=stable,
        period=1,
        termination="closed",
        special_points=[],
    )
    amp = np.stack([0.5 + 0.2 * np.sin(phi), 0.1 + 0 * phi], axis=1)
    fig = plot_orbit_branches([branch], [amp], title="case A, with friction: test")
    solid = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "-"]
    ends = {(float(ln.get_xdata()[-1]), float(ln.get_ydata()[-1])) for ln in solid}
    assert (1.3, 0.5) in {(round(x, 12), round(y, 12)) for x, y in ends}
    assert fig._suptitle.get_text() == "case A, with friction: test"


def test_legends_name_only_the_special_points_drawn():
    from jaxosc.plots import plot_frequency_response

    def branch(kind):
        return types.SimpleNamespace(kind=kind, value=1.1, amplitude=np.array([0.5, 0.2]))

    points = [branch("fold"), branch("fold")]
    response = types.SimpleNamespace(
        branches=[],
        trivial=types.SimpleNamespace(value=np.array([0.9, 1.3]), stable=np.array([1, 1], bool)),
        special_points=lambda: list(enumerate(points)),
        omega_range=(0.9, 1.3),
    )
    grads = [{"gradients": {"q": 0.25, "T": None}}, {"gradients": {"q": None}}]
    fig = plot_frequency_response(response, gradients=grads, title="case A, no friction")
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "fold" in labels and "Hopf" not in labels and "branch point" not in labels
    texts = [t.get_text() for t in fig.texts]
    assert any("dω/dq = 0.25" in t and "T" not in t for t in texts)
    assert [t.get_text() for t in fig.axes[0].texts] == ["1"]

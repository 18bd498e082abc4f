"""Identification: CSV files, the shooting model against diffrax, gradients against finite
differences, recovery of k13, k15, T from noisy synthetic data, multiple against single
shooting, identifiability warnings, sweep and joint fits, and the simulate/identify commands."""

import json
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import paper_rhs, scipy_reference

from jaxosc import identify as identify_cli, simulate as simulate_cli
from jaxosc._errors import InputError
from jaxosc.inverse._identify import apply_unknowns, fit_joint, fit_sweep, fit_time_series
from jaxosc.inverse._measurements import (
    SweepCurves,
    TimeSeries,
    read_measurements,
    read_sweep,
    write_sweep,
    write_time_series,
)
from jaxosc.inverse._segments import make_layout, predict, states_from_data
from jaxosc.inverse._synthetic import (
    add_noise,
    simulate_measurements,
    simulate_sweep_measurements,
    trajectory_at,
)
from jaxosc.io._checkpoint import Checkpoint
from jaxosc.model._params import physical_case, to_nondimensional

TRUE = {"k13": 7.12e6, "k15": 6.70e10, "T": 1.512}
IC_B = (0.99, 0.88, 1.1, 0.0)
IC_A = (0.55, 0.22, 1.1, -1.1)
# Case B at Omega = 33.3 rad/s (omega = 1.079) settles on the parametric-resonance branch.
OMEGA_B = 33.3


def _record(phys, beam_speed, *, duration=2.0, rate=100.0, noise=0.01, seed=0, ic=IC_B):
    params = to_nondimensional(phys, beam_speed / phys.omega_n)
    return simulate_measurements(
        params, phys, ic, duration=duration, rate=rate, noise=noise, seed=seed
    )


def _far_start(truth, factor=2.0):
    return {"k13": factor * truth["k13"], "k15": truth["k15"] / factor, "T": factor * truth["T"]}


def _z_scores(fit, truth):
    return {n: (fit.estimates[n] - truth[n]) / fit.errors[n] for n in fit.names}


# --------------------------------------------------------------------------------------------
# Files.


def test_time_series_csv_round_trip(tmp_path):
    t = np.arange(30) / 100.0
    x = np.stack([np.sin(t), 1e-3 * np.cos(t)], axis=1)
    path = write_time_series(tmp_path / "a.csv", TimeSeries(t, x, {"beam_speed": 33.3}))
    back = read_measurements(path)
    assert isinstance(back, TimeSeries)
    np.testing.assert_allclose(back.t, t, rtol=1e-9)
    np.testing.assert_allclose(back.x, x, rtol=1e-9)
    assert back.meta["beam_speed"] == 33.3


def test_sweep_csv_round_trip(tmp_path):
    w = np.array([30.0, 31.0, 32.0, 32.0, 31.0, 30.0])
    amp = np.abs(np.random.default_rng(0).normal(size=(6, 2))) * 1e-2
    d = np.array(["up"] * 3 + ["down"] * 3)
    path = write_sweep(tmp_path / "s.csv", SweepCurves(w, amp, d, {"transient": 30}))
    back = read_measurements(path)
    assert isinstance(back, SweepCurves)
    np.testing.assert_allclose(back.amplitude, amp, rtol=1e-9)
    assert list(back.direction) == list(d) and back.meta["transient"] == 30
    np.testing.assert_allclose(back.part("down")[0], [32.0, 31.0, 30.0])


GOOD_ROWS = [f"{0.01 * i:.2f},{0.001 * i:.4f},0.0" for i in range(25)]
MALFORMED = {
    "missing column": ("t,x1\n" + "\n".join(r.rsplit(",", 1)[0] for r in GOOD_ROWS), "x2"),
    "non-numeric": (
        "t,x1,x2\n" + "\n".join(GOOD_ROWS[:5] + ["0.05,abc,0"] + GOOD_ROWS[6:]),
        "non-numeric value 'abc' in column x1 at line 7",
    ),
    "non-increasing": (
        "t,x1,x2\n" + "\n".join(GOOD_ROWS[:9] + [GOOD_ROWS[3]] + GOOD_ROWS[10:]),
        "not increasing at line 11",
    ),
    "too few": ("# a comment\nt,x1,x2\n" + "\n".join(GOOD_ROWS[:5]), "too few samples (5)"),
    "non-finite": (
        "t,x1,x2\n" + "\n".join(GOOD_ROWS[:5] + ["0.05,nan,0"] + GOOD_ROWS[6:]),
        "non-finite value 'nan'",
    ),
    "empty": ("# only comments\n", "no header line"),
    "bad direction": ("Omega,amp1,amp2,direction\n30,0.01,0.01,sideways\n", "up or down"),
}


@pytest.mark.parametrize("kind", sorted(MALFORMED))
def test_malformed_data_exit_2(kind, tmp_path, capsys):
    text, phrase = MALFORMED[kind]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    out = tmp_path / "out"
    code = identify_cli.main(
        ["--data", str(path), "--case", "B", "--beam-speed", "33.3", "--out", str(out), "--json"]
    )
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and phrase in lines[0] and "Traceback" not in captured.err
    assert not out.exists() or not any(out.iterdir())


def test_unreadable_file_exit_2(tmp_path, capsys):
    code = identify_cli.main(["--data", str(tmp_path / "missing.csv"), "--beam-speed", "33"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot read data file" in err[0]


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["--fit", "k13,q"], "cannot fit 'q'"),
        (["--set", "mu=0.5"], "--set-physical"),
        (["--start", "k13=-1"], "start value of k13 must be positive"),
        (["--no-friction"], "cannot fit T with --no-friction"),
    ],
)
def test_bad_options_exit_2(argv, phrase, tmp_path, capsys):
    path = tmp_path / "ok.csv"
    path.write_text("t,x1,x2\n" + "\n".join(GOOD_ROWS))
    code = identify_cli.main(
        ["--data", str(path), "--beam-speed", "33.3", "--out", str(tmp_path / "o"), *argv]
    )
    err = capsys.readouterr().err
    assert code == 2 and phrase in err and "Traceback" not in err


# --------------------------------------------------------------------------------------------
# The model: engine + Hermite sampling against diffrax, and its derivatives.


def test_shooting_model_matches_adaptive_reference():
    """RK4 at 100 steps per period, sampled by quintic Hermite interpolation, against Dopri8
    at rtol 1e-10 saved exactly at the sample times: far below 1 % measurement noise."""
    phys = physical_case("B")
    wn = float(phys.omega_n)
    t = np.arange(300) / 150.0
    ref = trajectory_at(to_nondimensional(phys, OMEGA_B / wn), wn, IC_B, t)
    layout = make_layout(t, OMEGA_B, segments=1, steps_per_period=100)
    u, _, ok = jax.jit(lambda p: predict(p, jnp.asarray([IC_B]), layout, omega_ref=wn))(phys)
    assert bool(ok)
    err = np.max(np.abs(np.asarray(u) - ref)) / np.max(np.abs(ref))
    assert err < 5e-4


def test_gradients_match_finite_differences():
    """Forward-mode derivatives through the integrator (log parameters and segment states)
    against central differences of the same residual."""
    phys = physical_case("B")
    wn = float(phys.omega_n)
    data, clean = _record(phys, OMEGA_B, duration=1.0, rate=50.0, noise=0.0)
    layout = make_layout(data.t, OMEGA_B, segments=2, steps_per_period=100)
    states0 = states_from_data(data.t, clean, np.asarray(layout.segment_starts), wn, 0.02)
    names, start = ("k13", "k15", "T"), jnp.asarray([7.12e6, 6.7e10, 1.512])

    def f(v):
        p = apply_unknowns(phys, names, start, v[:3])
        u, ends, _ = predict(p, v[3:].reshape(2, 4), layout, omega_ref=wn)
        return jnp.concatenate([u.ravel(), ends.ravel()])

    v0 = jnp.concatenate([jnp.asarray([0.1, -0.05, 0.2]), jnp.asarray(states0).ravel()])
    jac = np.asarray(jax.jit(jax.jacfwd(f))(v0))
    fj = jax.jit(f)
    eps = 1e-6
    fd = np.stack(
        [
            (np.asarray(fj(v0.at[i].add(eps))) - np.asarray(fj(v0.at[i].add(-eps)))) / (2 * eps)
            for i in range(v0.size)
        ],
        axis=1,
    )
    scale = np.max(np.abs(jac), axis=0)
    assert np.all(scale > 0)
    np.testing.assert_allclose(jac / scale, fd / scale, atol=2e-6)


# --------------------------------------------------------------------------------------------
# Recovery from noisy data.


CASES = {
    "B table 1": ("B", OMEGA_B, IC_B, {}),
    "B stiffer k13, softer k15, less friction": (
        "B",
        OMEGA_B,
        IC_B,
        {"k13": 1.4 * 7.12e6, "k15": 0.75 * 6.7e10, "T": 0.7 * 1.512},
    ),
    "A table 1": ("A", 49.1, IC_A, {}),
}


@pytest.mark.parametrize(
    "label",
    [pytest.param(k, marks=pytest.mark.slow) if k != "B table 1" else k for k in sorted(CASES)],
)
def test_recovers_k13_k15_T_from_factor_two_off(label):
    case, beam_speed, ic, changes = CASES[label]
    phys_true = physical_case(case).set_tied(**changes) if changes else physical_case(case)
    truth = {n: float(np.asarray(getattr(phys_true, {"T": "T1"}.get(n, n)))) for n in TRUE}
    data, _ = _record(phys_true, beam_speed, ic=ic, seed=3)
    fit = fit_time_series(data, physical_case(case), beam_speed, start=_far_start(truth))
    assert fit.converged, fit.message
    z = _z_scores(fit, truth)
    assert all(abs(v) < 4.0 for v in z.values()), z
    assert all(0 < fit.errors[n] / fit.estimates[n] < 0.05 for n in fit.names)
    ratio = fit.noise_std / np.asarray(data.meta["noise_std"])
    assert np.all((ratio > 0.8) & (ratio < 1.25)), ratio
    assert fit.warnings == ()
    assert fit.segments > 1 and -1 <= fit.correlation_of("k13", "k15") <= 1


def test_recovers_parameters_from_data_of_the_independent_numpy_equations():
    """The record is made by scipy DOP853 (rtol 1e-12) of Eqs. (2a, 2b) written out again in
    NumPy (`paper_rhs`), not by jaxosc's vector field, so an error in the model would show."""
    phys = physical_case("B")
    wn, delta1 = float(phys.omega_n), float(phys.delta1)
    params = to_nondimensional(phys, OMEGA_B / wn)
    t = np.arange(200) / 100.0
    sol = scipy_reference(paper_rhs(params), IC_B, wn * t[-1], t_eval=wn * t)
    clean = delta1 * sol.y[0::2].T
    x, std = add_noise(clean, 0.01, 21)
    data = TimeSeries(t, x, {"noise": 0.01, "noise_std": std})
    fit = fit_time_series(data, phys, OMEGA_B, start=_far_start(TRUE))
    assert fit.converged, fit.message
    z = _z_scores(fit, TRUE)
    assert all(abs(v) < 4.0 for v in z.values()), z
    ratio = fit.noise_std / std
    assert np.all((ratio > 0.8) & (ratio < 1.25)), ratio


@pytest.mark.slow
def test_fits_damping_and_linear_stiffness_small():
    """All five Table 1 symbols at once on a shorter record, from 20 % off."""
    phys = physical_case("B")
    truth = dict(TRUE, c=16.48, k11=6000.0)
    data, _ = _record(phys, OMEGA_B, duration=2.0, rate=100.0, seed=12)
    start = {
        "k13": 1.2 * 7.12e6,
        "k15": 6.7e10 / 1.2,
        "T": 1.2 * 1.512,
        "c": 1.2 * 16.48,
        "k11": 0.95 * 6000.0,
    }
    fit = fit_time_series(data, phys, OMEGA_B, fit=tuple(truth), start=start)
    assert fit.converged and fit.warnings == ()
    assert all(abs(v) < 4.0 for v in _z_scores(fit, truth).values())


@pytest.mark.slow
def test_fits_damping_and_linear_stiffness_too():
    """All five Table 1 symbols at once (k11 moves omega_n, hence the time scale)."""
    phys = physical_case("B")
    truth = dict(TRUE, c=16.48, k11=6000.0)
    data, _ = _record(phys, OMEGA_B, duration=3.0, rate=200.0, seed=11)
    start = {
        "k13": 1.5 * 7.12e6,
        "k15": 6.7e10 / 1.5,
        "T": 1.5 * 1.512,
        "c": 1.3 * 16.48,
        "k11": 0.9 * 6000.0,
    }
    fit = fit_time_series(data, phys, OMEGA_B, fit=tuple(truth), start=start)
    assert fit.converged and fit.warnings == ()
    assert all(abs(v) < 4.0 for v in _z_scores(fit, truth).values())


def test_checkpointed_fit_resumes_identically(tmp_path):
    phys = physical_case("B")
    data, _ = _record(phys, OMEGA_B, seed=4)
    opts = dict(start=_far_start(TRUE))
    ck = Checkpoint(tmp_path, "identify", {"test": 1})
    first = fit_time_series(data, phys, OMEGA_B, checkpoint=ck, **opts)
    again = Checkpoint(tmp_path, "identify", {"test": 1})
    second = fit_time_series(data, phys, OMEGA_B, checkpoint=again, **opts)
    assert again.resumed >= 2
    np.testing.assert_array_equal(first.values, second.values)
    assert first.iterations == second.iterations


def _shooting_comparison(duration, rate, single_steps):
    phys = physical_case("B")
    data, _ = _record(phys, 34.5, duration=duration, rate=rate, seed=2)
    noise = np.asarray(data.meta["noise_std"])
    single = fit_time_series(
        data, phys, 34.5, start=_far_start(TRUE), segments=1, max_steps=single_steps
    )
    multi = fit_time_series(data, phys, 34.5, start=_far_start(TRUE))
    assert np.all(single.noise_std > 5 * noise), single.noise_std / noise
    assert not single.converged or max(abs(v) for v in _z_scores(single, TRUE).values()) > 10
    assert multi.converged and multi.segments >= 10
    assert np.all(multi.noise_std < 1.2 * noise)
    assert all(abs(v) < 4.0 for v in _z_scores(multi, TRUE).values())


@pytest.mark.slow
def test_multiple_shooting_converges_where_single_shooting_fails():
    """A 6 s record in case B's irregular regime (Omega = 34.5 rad/s, omega = 1.118), started
    from k13, k15, T off by a factor of two: one trajectory from the wrong parameters drifts
    out of phase with the data and the single-shooting fit stalls far from the noise floor;
    segments of two periods started from the measured states converge to the truth."""
    _shooting_comparison(6.0, 50.0, single_steps=60)


@pytest.mark.slow
def test_multiple_shooting_against_single_shooting_long_budget():
    """A 5 s record at 100 Hz, single shooting allowed 200 steps: it still stalls."""
    _shooting_comparison(5.0, 100.0, single_steps=200)


def test_warns_when_data_cannot_identify_k15():
    """At small amplitude ($|u| \\le 0.15$) the quintic term $\\kappa_{15}u^5$ is below the noise:
    the standard error of k15 explodes and the fit says so."""
    phys = physical_case("B")
    data, _ = _record(phys, OMEGA_B, ic=(0.15, 0.0, 0.12, 0.0), seed=5)
    fit = fit_time_series(data, phys, OMEGA_B, start={"k15": 0.5 * 6.7e10})
    assert any(w.startswith("k15 is not identified") for w in fit.warnings), fit.warnings
    assert fit.errors["k15"] / fit.estimates["k15"] > 0.5


# --------------------------------------------------------------------------------------------
# Sweep curves, joint fits.

SWEEP_A = dict(transient=25, periods=8, steps_per_period=100, y0=IC_A)


def _sweep_data(seed=0, speeds=6, transient=25, periods=8):
    phys = physical_case("A")
    speeds = np.linspace(49.0, 63.0, speeds)
    return simulate_sweep_measurements(
        to_nondimensional(phys, 1.0),
        phys,
        speeds,
        directions="up",
        y0=IC_A,
        transient=transient,
        periods=periods,
        noise=0.01,
        seed=seed,
    )


# The sweep and joint fits at a small size (4 frequency steps, a 1 s record); the slow tests
# repeat them with 6 steps and a 2 s record.


@pytest.mark.slow
def test_sweep_fit_recovers_parameters_small():
    curves, _ = _sweep_data(speeds=4)
    fit = fit_sweep(curves, physical_case("A"), start=_far_start(TRUE, 1.1), sweep_options=SWEEP_A)
    assert fit.converged, fit.message
    z = _z_scores(fit, TRUE)
    assert all(abs(v) < 4.0 for v in z.values()), z
    assert fit.correlation_of("k13", "k15") < -0.8


@pytest.mark.slow
def test_joint_fit_of_record_and_sweep_small():
    phys = physical_case("A")
    curves, _ = _sweep_data(seed=1, speeds=4)
    data, _ = _record(phys, 49.1, ic=IC_A, duration=1.0, seed=6)
    fit = fit_joint(
        data, curves, phys, 49.1, weights=(1.0, 20.0), start=_far_start(TRUE), sweep_options=SWEEP_A
    )
    assert fit.converged and set(fit.sweep) == {"sweep0"}
    assert all(abs(v) < 4.0 for v in _z_scores(fit, TRUE).values())


def test_sweep_model_reproduces_finer_sweep():
    """The sweep model (RK4, 100 steps per period) at the true parameters against noise-free
    curves swept at 400 steps per period: the residual is tiny against 1 % noise."""
    from jaxosc.inverse._sweep_fit import SweepBlock

    phys = physical_case("A")
    speeds = np.linspace(49.0, 63.0, 6)
    _, clean = simulate_sweep_measurements(
        to_nondimensional(phys, 1.0),
        phys,
        speeds,
        directions="up",
        y0=IC_A,
        transient=25,
        periods=8,
        noise=0.0,
    )
    curves = SweepCurves(speeds, clean, np.array(["up"] * 6))
    block = SweepBlock.build(curves, phys, **SWEEP_A)
    r = np.asarray(eqx.filter_jit(lambda b, p: b(p))(block, phys))
    assert np.all(clean[:, 0] > 0.01)  # on the large branch, not at rest
    assert np.max(np.abs(r)) < 1e-3


@pytest.mark.slow
def test_sweep_fit_recovers_parameters_near_the_branch():
    curves, _ = _sweep_data()
    fit = fit_sweep(curves, physical_case("A"), start=_far_start(TRUE, 1.1), sweep_options=SWEEP_A)
    assert fit.converged, fit.message
    z = _z_scores(fit, TRUE)
    assert all(abs(v) < 4.0 for v in z.values()), z
    # An amplitude curve constrains mostly one combination of k13 and k15.
    assert fit.correlation_of("k13", "k15") < -0.8


@pytest.mark.slow
def test_joint_fit_of_record_and_sweep():
    phys = physical_case("A")
    curves, _ = _sweep_data(seed=1)
    data, _ = _record(phys, 49.1, ic=IC_A, seed=6)
    fit = fit_joint(
        data, curves, phys, 49.1, weights=(1.0, 20.0), start=_far_start(TRUE), sweep_options=SWEEP_A
    )
    assert fit.converged and set(fit.sweep) == {"sweep0"}
    assert all(abs(v) < 4.0 for v in _z_scores(fit, TRUE).values())


def test_standard_errors_match_the_spread_over_noise_realisations_small():
    """16 noise realisations on one clean record (2 s at 100 Hz): the errors of the estimates,
    in units of the reported standard errors, must have unit spread (0.5-1.6 per parameter,
    0.75-1.33 pooled). Errors reported twice too large or too small fail."""
    phys = physical_case("B")
    data0, clean = _record(phys, OMEGA_B, seed=200)
    z = []
    for seed in range(16):
        x, std = add_noise(clean, 0.01, 200 + seed)
        data = TimeSeries(data0.t, x, {**data0.meta, "noise_std": std, "seed": 200 + seed})
        fit = fit_time_series(data, phys, OMEGA_B)
        assert fit.converged, fit.message
        z.append(list(_z_scores(fit, TRUE).values()))
    z = np.asarray(z)
    spread = np.std(z, axis=0)
    assert np.all((spread > 0.5) & (spread < 1.6)), spread
    assert 0.75 < np.std(z) < 1.33, np.std(z)


@pytest.mark.slow
def test_standard_errors_match_the_spread_over_noise_realisations():
    phys = physical_case("B")
    z = []
    for seed in range(12):
        data, _ = _record(phys, OMEGA_B, seed=100 + seed)
        fit = fit_time_series(data, phys, OMEGA_B)
        z.append(list(_z_scores(fit, TRUE).values()))
    spread = np.std(np.asarray(z), axis=0)
    assert np.all((spread > 0.5) & (spread < 1.6)), spread


# --------------------------------------------------------------------------------------------
# Commands.


def test_simulate_then_identify_commands(tmp_path, capsys):
    csv = tmp_path / "measured.csv"
    code = simulate_cli.main(
        [
            "--case",
            "B",
            "--beam-speed",
            str(OMEGA_B),
            "--duration",
            "2",
            "--rate",
            "100",
            "--noise",
            "0.01",
            "--seed",
            "7",
            "--set-physical",
            "k13=8e6",
            "--out",
            str(csv),
            "--json",
        ]
    )
    assert code == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["samples"] == 200 and sim["true"]["k13"] == 8e6
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("#") and "t,x1,x2" in lines
    out = tmp_path / "fig"
    code = identify_cli.main(
        [
            "--data",
            str(csv),
            "--case",
            "B",
            "--beam-speed",
            str(OMEGA_B),
            "--fit",
            "k13,k15,T",
            "--start",
            "k13=16e6,k15=3.35e10,T=3.0",
            "--out",
            str(out),
            "--json",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    res = json.loads(captured.out)
    for key in ("estimates", "std_errors", "cost", "iterations", "converged"):
        assert key in res
    assert set(res["estimates"]) == {"k13", "k15", "T"} and res["converged"]
    truth = dict(TRUE, k13=8e6)
    for n in truth:
        assert abs(res["estimates"][n] - truth[n]) < 4 * res["std_errors"][n]
    for name in ("identify_fit.png", "identify_residuals.png", "identify.npz"):
        assert (out / name).exists()
    assert not (out / ".checkpoints").exists() or not any((out / ".checkpoints").iterdir())


def test_simulate_bad_input_exit_2(tmp_path, capsys):
    for argv, phrase in (
        (["--beam-speed", "-3"], "--beam-speed must be positive"),
        (["--beam-speed", "33", "--set-physical", "k99=1"], "unknown parameter name 'k99'"),
        (["--beam-speed", "33", "--sweep", "40:30:5"], "LO < HI"),
    ):
        code = simulate_cli.main([*argv, "--out", str(tmp_path / "m.csv")])
        err = capsys.readouterr().err
        assert code == 2 and phrase in err and "Traceback" not in err
    assert not (tmp_path / "m.csv").exists()


def test_sweep_reader_checks_order(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("Omega,amp1,amp2,direction\n30,1,1,up\n32,1,1,up\n31,1,1,up\n")
    with pytest.raises(InputError, match="increasing"):
        read_sweep(path)
    assert Path(path).exists()

"""Jump frequencies: the jump CSV, identification through the differentiable CxA folds, the
simulate/identify round trip, and design by gradient steps on located folds.

Independent references: the single-DOF limit (μ = 0, no friction) of the averaged equations,
whose fold lies at ω = q/(4ζ) and whose tongue edges solve
(1 − ω²)² + 4ζ²ω² = q²/4 (the classical damped-Mathieu averaging); gradients against central
differences of points re-located from scratch by the continuation's own root search.
"""

import json

import jax
import numpy as np
import pytest

from jaxosc import identify as identify_cli
from jaxosc.inverse._design import design_jumps, magnet_coefficients
from jaxosc.inverse._identify import fit_jumps
from jaxosc.inverse._jumps import _nondim, jump_point_values, locate_jumps
from jaxosc.inverse._measurements import JumpMeasurements, read_jumps, write_jumps
from jaxosc.model import fit_magnet
from jaxosc.model._params import physical_case, to_nondimensional

HEADER = "beam_speed,omega_jump_down,omega_jump_up"

BAD = {
    "missing column": ("beam_speed,omega_jump_down\n50,66\n", "missing column(s) omega_jump_up"),
    "nan": (HEADER + "\n50,nan,42\n", "non-finite value 'nan'"),
    "text": (HEADER + "\n50,66,abc\n", "non-numeric value 'abc'"),
    "unknown column": (HEADER + ",colour\n50,66,42,1\n", "unknown column 'colour'"),
    "sd without column": (HEADER + ",sd_amp_before_up\n50,66,42,1\n", "no column"),
    "band": (HEADER + "\n50,40,42\n", "omega_jump_up < omega_jump_down"),
    "launch": (HEADER + "\n70,66,42\n", "beam_speed < omega_jump_down"),
    "negative sd": (HEADER + ",sd_omega_jump_up\n50,66,42,-1\n", "must be positive"),
    "empty": ("# nothing\n", "no header line"),
    "no rows": (HEADER + "\n", "has no rows"),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_jump_file_exit_2(kind, tmp_path, capsys):
    text, phrase = BAD[kind]
    path = tmp_path / "jumps.csv"
    path.write_text(text)
    out = tmp_path / "out"
    code = identify_cli.main(["--jumps", str(path), "--case", "A", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and captured.out == ""
    assert len(lines) == 1 and phrase in lines[0] and "Traceback" not in captured.err
    assert not out.exists() or not any(out.iterdir())


def test_jump_file_unreadable_and_no_data_exit_2(tmp_path, capsys):
    code = identify_cli.main(["--jumps", str(tmp_path / "missing.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot read data file" in err[0]
    code = identify_cli.main(["--case", "A"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--jumps" in err[0]


def test_jump_file_round_trip_with_bom(tmp_path):
    data = JumpMeasurements(
        np.array([50.0, 48.0]),
        {"omega_jump_down": np.array([66.1, 66.7]), "omega_jump_up": np.array([42.2, 38.4])},
        {"omega_jump_down": np.array([0.1, 0.2])},
        {"m1": np.array([4.55, 5.5])},
        {"sweep_step": 0.25, "case": "A"},
    )
    path = write_jumps(tmp_path / "j.csv", data)
    text = path.read_text()
    assert text.splitlines()[2].startswith(HEADER)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    back = read_jumps(bom)
    np.testing.assert_array_equal(back.beam_speed, data.beam_speed)
    for key in data.values:
        np.testing.assert_array_equal(back.values[key], data.values[key])
    np.testing.assert_array_equal(back.sd["omega_jump_down"], [0.1, 0.2])
    np.testing.assert_array_equal(back.config["m1"], [4.55, 5.5])
    assert back.meta["sweep_step"] == 0.25 and back.row_config(1) == {"m1": 5.5}


def test_magnet_coefficients_match_fit_magnet():
    # the JAX quintic fit of Eq. (3.2b) is the NumPy one of model.fit_magnet, for two gaps
    jax.config.update("jax_enable_x64", True)
    for delta in (0.02, 0.017):
        ref = fit_magnet(5, delta=delta)
        k1, k3, k5 = (float(c) for c in magnet_coefficients(delta, 401.0, 46.63))
        assert k1 == pytest.approx(ref.k1, rel=1e-10)
        assert k3 == pytest.approx(ref.k3, rel=1e-9)
        assert k5 == pytest.approx(ref.k5, rel=1e-9)


# --------------------------------------------------------------------------------------------
# The model and the fit (compiling the nested Newton solves takes about a minute: slow tests).

LAUNCH = 50.0  # rad/s: on the upper branch of case A and its heavier variants
M1 = (4.55, 5.5, 6.5)
TRUTH = {"k13": 8.0e6, "k15": 6.0e10, "T": 1.3}


def _cxa_jumps(phys, m1s=M1):
    """(Ω_down, Ω_up, x_down, x_up) of each m1, located by continuation (rad/s, m)."""
    out = []
    for m1 in m1s:
        ph = phys.replace(m1=m1)
        pts = locate_jumps(_nondim(ph, "smooth"), seed_omegas=[LAUNCH / float(ph.omega_n)])
        wn, d1 = float(ph.omega_n), float(ph.delta1)
        out.append(
            [
                pts.omega_down * wn,
                pts.omega_up * wn,
                pts.amplitude_down[0] * d1,
                pts.amplitude_up[0] * d1,
            ]
        )
    return np.array(out)


@pytest.mark.slow
def test_jump_gradients_against_relocation():
    jax.config.update("jax_enable_x64", True)
    phys = physical_case("A")
    pts = locate_jumps(_nondim(phys, "smooth"), seed_omegas=[LAUNCH / float(phys.omega_n)])

    def speeds(theta):
        ph = phys.set_tied(**theta)
        return jump_point_values(pts.down, pts.up, False, ph)[0][:2]

    theta = {k: jax.numpy.asarray(v) for k, v in TRUTH.items()}
    jac = jax.jacfwd(speeds)(theta)
    for name, value in TRUTH.items():
        h = 1e-4 * value
        rows = []
        for sign in (1, -1):
            ph = phys.set_tied(
                **{name: value + sign * h, **{k: v for k, v in TRUTH.items() if k != name}}
            )
            p = locate_jumps(_nondim(ph, "smooth"), seed_omegas=[LAUNCH / float(ph.omega_n)])
            rows.append(np.array([p.omega_down, p.omega_up]) * float(ph.omega_n))
        fd = (rows[0] - rows[1]) / (2 * h)
        np.testing.assert_allclose(np.asarray(jac[name]), fd, rtol=1e-5, atol=1e-9 / value)


def test_jump_warnings_name_the_model_error_and_the_correlation():
    from jaxosc.inverse._identify import jump_warnings

    names = ("k13", "T")
    corr = np.array([[1.0, -0.973], [-0.973, 1.0]])
    both = jump_warnings(names, corr, 8.7, 39.8, [None])
    assert len(both) == 2
    assert "reduced chi^2 = 39.8" in both[0] and "--jump-correction sweep" in both[0]
    assert "k13 and T" in both[1] and "-0.973" in both[1] and "8.7" in both[1]
    # corrected, or reproduced within the uncertainty, or well separated: nothing to say
    assert jump_warnings(names, np.eye(2), 1.0, 39.8, [{"steps_per_period": 100}]) == ()
    assert jump_warnings(names, np.eye(2), 1.0, 0.8, [None]) == ()
    assert jump_warnings(names, np.eye(2), 1.0, None, [None]) == ()


@pytest.mark.slow
def test_plain_jump_fit_of_biased_jumps_warns():
    """Jumps made by the averaged model with its fold moved up by 0.069 in omega (what the
    full equations do for case A): the plain fit lands far off (k13 about 6.6x) and says why."""
    jax.config.update("jax_enable_x64", True)
    phys = physical_case("A")
    m1 = (4.55, 5.0)
    clean = _cxa_jumps(phys, m1)
    wn = np.array([float(phys.replace(m1=m).omega_n) for m in m1])
    sd = np.full(2, 0.25 / np.sqrt(12))
    for bias, warned in ((0.0, False), (0.069, True)):
        values = {"omega_jump_down": clean[:, 0] + bias * wn, "omega_jump_up": clean[:, 1]}
        sds = {"omega_jump_down": sd, "omega_jump_up": sd}
        data = JumpMeasurements(np.full(2, LAUNCH), values, sds, {"m1": np.array(m1)})
        fit = fit_jumps(data, phys, fit=("k13", "T"), max_steps=60)
        text = " ".join(fit.warnings)
        assert ("--jump-correction sweep" in text) == warned, fit.warnings
        assert ("barely separate k13 and T" in text) == warned, fit.warnings
        if not warned:
            assert fit.estimates["k13"] == pytest.approx(7.12e6, rel=1e-4)
        else:
            assert fit.estimates["k13"] > 3 * 7.12e6


@pytest.mark.slow
def test_fit_jumps_recovers_parameters():
    jax.config.update("jax_enable_x64", True)
    phys = physical_case("A")
    clean = _cxa_jumps(phys.set_tied(**TRUTH))
    # 0.05 rad/s on the frequencies, 1 % on the amplitudes
    sd = np.broadcast_to([0.05, 0.05, 0.01 * clean[0, 2], 0.01 * clean[0, 3]], clean.shape)
    rng = np.random.default_rng(4)
    noisy = clean + sd * rng.standard_normal(clean.shape)
    names = ("omega_jump_down", "omega_jump_up", "amp_before_down", "amp_before_up")
    rows = np.full(len(M1), LAUNCH)
    config = {"m1": np.array(M1)}
    values = {n: noisy[:, j] for j, n in enumerate(names)}
    sds = {n: sd[:, j] for j, n in enumerate(names)}
    # frequencies alone: the averaged equations are invariant under A -> A/lambda with
    # (k13, k15, T) -> (lambda^2 k13, lambda^4 k15, T/lambda), so only two combinations of
    # the three are determined, and the fit says so
    freq = JumpMeasurements(
        rows, {n: values[n] for n in names[:2]}, {}, config, {"sweep_step": 0.2}
    )
    fit = fit_jumps(freq, phys, max_steps=40)
    assert any("hardly separate" in w or "not identified" in w for w in fit.warnings)
    data = JumpMeasurements(rows, values, sds, config)
    fit = fit_jumps(data, phys)  # from Table 1: k13 -11 %, k15 +12 %, T +16 %
    assert fit.converged, fit.message
    for name, value in TRUTH.items():
        z = (fit.estimates[name] - value) / fit.errors[name]
        assert abs(z) < 4, (name, fit.estimates[name], fit.errors[name])
        assert fit.errors[name] / value < 0.5
    assert not fit.warnings
    table = fit.jumps["jumps0"]
    assert 0 < table["chi2_reduced"] < 10
    np.testing.assert_allclose(table["omega_jump_down"]["measured"], noisy[:, 0])
    np.testing.assert_allclose(table["amp_before_up"]["fitted"], clean[:, 3], rtol=0.05)


@pytest.mark.slow
def test_simulate_jumps_read_back_by_identify(tmp_path, capsys):
    from jaxosc import simulate as simulate_cli

    path = tmp_path / "m.csv"
    code = simulate_cli.main(
        [
            "--case", "A", "--beam-speed", str(LAUNCH), "--duration", "0.2", "--rate", "100",
            "--jumps", "40:72:65", "--jump-vary", "m1=4.55,5.0", "--transient", "25",
            "--periods", "8", "--steps-per-period", "100", "--out", str(path), "--json",
        ]
    )  # fmt: skip
    sim = json.loads(capsys.readouterr().out)
    assert code == 0 and sim["jump_rows"] == 2
    jumps = read_jumps(tmp_path / "m_jumps.csv")
    cxa = _cxa_jumps(physical_case("A"), (4.55, 5.0))
    # the full equations jump down above the CxA fold, jump up near the lower fold
    assert np.all(jumps.values["omega_jump_down"] > cxa[:, 0])
    assert np.all(np.abs(jumps.values["omega_jump_up"] - cxa[:, 1]) < 2.0)
    code = identify_cli.main(
        ["--jumps", str(tmp_path / "m_jumps.csv"), "--case", "A", "--fit", "k13,T",
         "--out", str(tmp_path / "fit"), "--no-checkpoint", "--json"]
    )  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["converged"]
    assert set(out) >= {"estimates", "std_errors", "cost", "iterations", "converged", "jumps"}
    assert out["jumps"]["rows"] == 2 and out["jumps"]["up_kind"] == "fold"


# --------------------------------------------------------------------------------------------
# Design, checked in the single-DOF limit where the fold and the tongue edge are known.


def _single_dof():
    phys = physical_case("A")
    params = to_nondimensional(phys, 1.0)
    return phys, float(params.zeta1), float(phys.omega_n)


def _edge(q, zeta):
    # upper tongue edge of the damped Mathieu averaging: (1 - w^2)^2 + 4 zeta^2 w^2 = q^2/4
    b = 1 - 2 * zeta**2
    return np.sqrt(b + np.sqrt(b * b - 1 + q * q / 4))


def test_single_dof_jump_points_and_gradients_against_the_closed_form():
    """The jump points as the fit and the design follow them (`jump_values`: Newton on their
    bordered systems from an anchor, implicit derivatives) in the single-DOF limit, against
    the closed forms: the fold at q/(4ζ), the tongue edge, and their derivatives in q (a 1 %
    error in a frequency or a gradient fails). The anchors are rounded points of the limit
    (`locate_jumps` finds them; not used here, so that the check compiles only the followed
    points)."""
    import jax.numpy as jnp

    from jaxosc.inverse._jumps import jump_values

    jax.config.update("jax_enable_x64", True)
    _, zeta, _ = _single_dof()
    q = 4 * zeta * 1.40  # the fold at omega = 1.40
    params = to_nondimensional(physical_case("A"), 1.0).without_friction().replace(mu=0.0, q=q)
    down = jnp.array([0.343, 0.343, 0.0, 0.0, 1.40])
    up = jnp.array([0.0, 0.0, 0.0, 0.0, 1.039])

    def omegas(q):
        w_down, w_up, _, _, ok = jump_values(down, up, True, params.replace(q=q))
        return jnp.stack([w_down, w_up]), ok

    (w, ok), (g, _) = jax.jit(lambda q: jax.jvp(omegas, (q,), (jnp.ones_like(q),)))(
        jnp.asarray(np.float64(q))
    )
    assert bool(ok)
    assert float(w[0]) == pytest.approx(1.40, rel=1e-9)
    assert float(w[1]) == pytest.approx(_edge(q, zeta), rel=1e-9)
    assert float(g[0]) == pytest.approx(1 / (4 * zeta), rel=1e-7)
    h = 1e-6
    fd = (_edge(q + h, zeta) - _edge(q - h, zeta)) / (2 * h)
    assert float(g[1]) == pytest.approx(fd, rel=1e-6)


@pytest.mark.slow
def test_design_reaches_target_fold_and_widens_band():
    jax.config.update("jax_enable_x64", True)
    phys, zeta, wn = _single_dof()
    single = {"mu": 0.0}
    target = 1.40 * wn  # rad/s
    d = design_jumps(
        phys, "q", (0.15, 0.35), target=target, friction=False, overrides=single,
        launch=1.2 * wn,
    )  # fmt: skip
    assert d.converged, d.message
    assert abs(d.omega_down - target) < 1e-6 and abs(d.error) < 1e-6
    assert d.value == pytest.approx(4 * zeta * 1.40, rel=1e-9)  # the fold at w = q/(4 zeta)
    assert 0.15 < d.value < 0.35
    assert d.omega_up == pytest.approx(_edge(d.value, zeta) * wn, rel=1e-9)
    # gradients: d Omega_down/dq = wn/(4 zeta); d Omega_up/dq from the edge formula
    assert d.gradient["omega_down"] == pytest.approx(wn / (4 * zeta), rel=1e-7)
    h = 1e-6
    fd = (_edge(d.value + h, zeta) - _edge(d.value - h, zeta)) / (2 * h) * wn
    assert d.gradient["omega_up"] == pytest.approx(fd, rel=1e-6)
    w = design_jumps(
        phys, "q", (0.15, 0.30), widen=True, friction=False, overrides=single, launch=1.2 * wn
    )
    assert w.band > w.start_band + 1.0
    assert 0.15 < w.value < 0.30 and w.value > 0.29  # the band grows with q: at the bound
    assert w.band == pytest.approx((w.value / (4 * zeta) - _edge(w.value, zeta)) * wn, rel=1e-8)


@pytest.mark.slow
def test_design_example_reaches_its_target(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "design_fold.py"
    spec = importlib.util.spec_from_file_location("design_fold", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    placed, widened = module.main(str(tmp_path))
    assert placed.converged and abs(placed.omega_down - 62.0) < 1e-6
    assert 0.15 < placed.value < 0.35
    assert widened.band > widened.start_band and 0.15 < widened.value < 0.35
    saved = json.loads((tmp_path / "design_fold.json").read_text())
    assert saved["target"]["value"] == placed.value

"""Lyapunov exponents against known exponents, Floquet theory, analytic spectra and the paper."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_command, scipy_reference

import jaxosc
from jaxosc import lyapunov as lyapunov_cli
from jaxosc._errors import InputError
from jaxosc.io._checkpoint import Checkpoint

CASE_B = [
    (1.09, (0.20, 0.98, 0.56, 0.045)),
    (1.10, (0.75, 0.25, 0.11, 0.79)),
    (1.11, (0.99, 0.88, 1.1, 0.0)),
    (1.125, (0.99, 0.88, 1.1, 0.0)),
]


# One compiled configuration serves most tests (compilation dominates their cost).
SHARED = dict(exponents=4, transient=0, periods=300, steps_per_period=200, strobe=True)


def lorenz(t, y, args):
    s, r, b = args
    return jnp.array([s * (y[1] - y[0]), y[0] * (r - y[2]) - y[1], y[0] * y[1] - b * y[2]])


def test_lorenz_spectrum():
    # Lorenz (sigma, rho, beta) = (10, 28, 8/3): lambda_1 = 0.9056 (Sprott), sum = -(s + 1 + b).
    lam, running = jaxosc.tangent_lyapunov(
        lorenz,
        jnp.array([1.0, 1.0, 1.0]),
        (10.0, 28.0, 8 / 3),
        dt=0.01,
        steps=100_000,
        renormalise_every=10,
        transient_steps=1000,
    )
    assert abs(float(lam[0]) - 0.9056) < 0.02 * 0.9056
    assert abs(float(lam[1])) < 0.01
    assert float(np.sum(lam)) == pytest.approx(-(10 + 1 + 8 / 3), rel=1e-4)
    assert running.shape == (10_000, 3)
    assert jaxosc.kaplan_yorke_dimension(lam) == pytest.approx(2.06, abs=0.01)


def test_engine_matches_generic_tangent_propagation():
    # The hand-written tangent stages of the engine against jax.linearize of the same RK4 step.
    omega, ic = CASE_B[0]
    params = jaxosc.case_params("B", omega=omega)
    res = jaxosc.lyapunov_exponents(params, ic, **SHARED)
    spp, periods = SHARED["steps_per_period"], SHARED["periods"]
    lam, running = jaxosc.tangent_lyapunov(
        lambda t, y, p: jaxosc.vector_field(t, y, p),
        jnp.asarray(ic),
        params,
        dt=2 * np.pi / omega / spp,
        steps=periods * spp,
        renormalise_every=spp,
    )
    np.testing.assert_allclose(np.asarray(res.exponents), np.asarray(lam), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(res.running), np.asarray(running), rtol=0, atol=1e-9)


def mathieu_params(eps, zeta):
    # Cart 1 alone (mu -> 0, u2 at rest): u1'' + 2 zeta u1' + (1 + eps cos 2 tau) u1 = 0.
    return jaxosc.Params(omega=1.0, mu=1e-12, p=0.3, q=eps, kappa21=1.0, zeta1=zeta, zeta2=0.3)


def floquet_exponent(eps, zeta):
    """Largest Floquet exponent of the damped Mathieu equation from scipy's monodromy matrix."""

    def rhs(t, y):
        return [y[1], -2 * zeta * y[1] - (1 + eps * np.cos(2 * t)) * y[0]]

    monodromy = np.column_stack(
        [scipy_reference(lambda t, y: rhs(t, y), e, np.pi).y[:, -1] for e in np.eye(2)]
    )
    return np.log(np.max(np.abs(np.linalg.eigvals(monodromy)))) / np.pi


def test_mathieu_growth_rate():
    cases = [(0.1, 0.01), (0.04, 0.002), (0.1, 0.04)]  # the last one is stable (zeta > eps/4)
    eps, zeta = (np.array(c) for c in zip(*cases, strict=True))
    res = jaxosc.lyapunov_exponents(mathieu_params(eps, zeta), np.zeros(4), **SHARED)
    run = np.asarray(res.running)[:, :, 0]
    t = 2 * np.pi * np.arange(1, SHARED["periods"] + 1)
    rate = (run[:, -1] * t[-1] - run[:, 99] * t[99]) / (t[-1] - t[99])  # after the alignment
    for i, (e, z) in enumerate(cases):
        assert rate[i] == pytest.approx(floquet_exponent(e, z), abs=2e-6)
        if z < e / 4:  # inside the principal tongue: growth eps/4 - zeta + O(eps^2)
            assert rate[i] == pytest.approx(e / 4 - z, abs=0.05 * e / 4)


def test_linear_damped_spectrum_is_minus_zeta():
    # q = 0, linear springs, no friction: u'' + 2 zeta u' + K u = 0 with K having real positive
    # eigenvalues, so all four exponents equal -zeta (underdamped modes).
    zeta = 0.05
    params = jaxosc.Params(omega=1.0, mu=0.5, p=0.3, q=0.0, kappa21=0.8, zeta1=zeta, zeta2=zeta)
    res = jaxosc.lyapunov_exponents(params, (0.1, 0, 0.2, 0), **SHARED)
    np.testing.assert_allclose(np.asarray(res.exponents), -zeta, atol=2e-3)
    assert float(np.sum(res.exponents)) == pytest.approx(-4 * zeta, rel=1e-6)


def test_neutral_directions_are_not_chaos():
    # Conservative linear system: every exponent is zero; the finite-time ones decay like 1/t.
    params = jaxosc.Params(omega=1.0, mu=0.5, p=0.3, q=0.0, kappa21=0.8)
    res = jaxosc.lyapunov_exponents(params, (0.5, 0, 0.2, 0), **SHARED)
    lam = np.asarray(res.exponents)
    assert np.max(np.abs(lam)) < 3e-3
    motion, _ = jaxosc.classify_motion(np.asarray(res.strobe), float(lam[0]))
    assert motion == "quasi-periodic"  # two incommensurate normal modes


def test_case_b_points_of_the_paper():
    # Paper Figs 6-8, 12 and larg2-larg5: periodic, quasi-periodic, quasi-periodic, chaotic.
    omega = np.array([w for w, _ in CASE_B])
    ic = np.array([y for _, y in CASE_B])
    params = jaxosc.case_params("B").replace(omega=omega)
    res = jaxosc.lyapunov_exponents(
        params, ic, transient=100, periods=1000, steps_per_period=800, strobe=True
    )
    lle = np.asarray(res.lle)
    labels = [jaxosc.classify_motion(s, float(v)) for s, v in zip(res.strobe, lle, strict=True)]
    assert labels == [
        ("periodic", 1),
        ("quasi-periodic", None),
        ("quasi-periodic", None),
        ("chaotic", None),
    ]
    assert lle[0] < -0.02 and abs(lle[1]) < 1e-3 and abs(lle[2]) < 1e-3 and lle[3] > 0.02
    # the quasi-periodic points lie on a closed curve, the chaotic ones on a fractal set
    dims = [jaxosc.strobe_dimension(s) for s in np.asarray(res.strobe)]
    assert 0.8 < dims[1] < 1.3 and 0.8 < dims[2] < 1.3 and dims[3] > 1.8


def test_spectrum_sum_equals_divergence():
    omega, ic = CASE_B[0]
    params = jaxosc.case_params("B", omega=omega)
    # without friction the trace is constant: sum = -2 zeta1 - 2 zeta2
    res = jaxosc.lyapunov_exponents(params.without_friction(), ic, **SHARED)
    expected = -2 * float(params.zeta1) - 2 * float(params.zeta2)
    assert float(np.sum(res.exponents)) == pytest.approx(expected, rel=1e-6)
    assert float(res.divergence) == pytest.approx(expected, rel=1e-12)
    # with friction: the time-averaged divergence, including the friction spikes at u' = 0
    # (at 200 steps per period they are under-resolved; see the slow test below)
    res = jaxosc.lyapunov_exponents(params, ic, **SHARED)
    total = float(np.sum(res.exponents))
    assert total == pytest.approx(float(res.divergence), rel=1e-3)
    assert total < expected - 0.01  # friction removes phase volume


def _friction_contribution(transient, periods, steps_per_period):
    # For alpha -> infinity each reversal of u_i' contributes -2 sigma_i / |u_i''| to the time
    # integral of the divergence (the spike of sigma alpha f'(alpha v) integrates to 2 sigma in v).
    omega, ic = CASE_B[0]
    params = jaxosc.case_params("B", omega=omega)
    kw = dict(transient=transient, periods=periods, steps_per_period=steps_per_period)
    res = jaxosc.lyapunov_exponents(params, ic, exponents=4, **kw)
    sol = jaxosc.integrate(params, ic, save_steps=True, **kw)
    ys, acc, ts = np.asarray(sol.ys), np.asarray(sol.accel), np.asarray(sol.ts)
    spikes = 0.0
    for v, a, sigma in ((ys[:, 1], acc[:, 0], params.sigma1), (ys[:, 3], acc[:, 1], params.sigma2)):
        flips = np.nonzero(np.sign(v[1:]) != np.sign(v[:-1]))[0]
        spikes += float(np.sum(2 * float(sigma) / np.abs(0.5 * (a[flips] + a[flips + 1]))))
    predicted = -2 * float(params.zeta1) - 2 * float(params.zeta2) - spikes / (ts[-1] - ts[0])
    assert spikes > 0
    assert float(np.sum(res.exponents)) == pytest.approx(predicted, rel=5e-3)


def test_friction_contribution_from_velocity_reversals_small():
    _friction_contribution(transient=20, periods=20, steps_per_period=3200)


@pytest.mark.slow
def test_friction_contribution_from_velocity_reversals():
    _friction_contribution(transient=100, periods=200, steps_per_period=3200)


def test_batched_equals_individual_and_units():
    # (regular motion: on a chaotic orbit round-off differences would grow, as they must)
    params = jaxosc.case_params("B").replace(omega=np.array([[1.0, 1.05], [1.09, 1.07]]))
    res = jaxosc.lyapunov_exponents(params, (0.99, 0.88, 1.1, 0.0), **SHARED)
    assert res.exponents.shape == (2, 2, 4) and res.running.shape == (2, 2, 300, 4)
    one = jaxosc.lyapunov_exponents(
        jaxosc.case_params("B", omega=1.09), (0.99, 0.88, 1.1, 0.0), **SHARED
    )
    np.testing.assert_allclose(
        np.asarray(res.exponents[1, 0]), np.asarray(one.exponents), rtol=1e-9, atol=1e-11
    )
    np.testing.assert_allclose(
        np.asarray(res.per_period), np.asarray(res.exponents) * 2 * np.pi / params.omega[..., None]
    )
    np.testing.assert_allclose(np.asarray(res.running[..., -1, :]), np.asarray(res.exponents))


def test_input_errors():
    params = jaxosc.case_params("B", omega=1.1)
    with pytest.raises(InputError, match="exponents"):
        jaxosc.lyapunov_exponents(params, np.zeros(4), exponents=5)
    with pytest.raises(InputError, match="fixed-step"):
        jaxosc.lyapunov_exponents(params, np.zeros(4), method="tsit5", periods=2)
    with pytest.raises(InputError, match="two parameter axes"):
        jaxosc.lyapunov_map(params, np.zeros(4), {"omega": [1.0]})
    with pytest.raises(InputError, match="unknown map parameter"):
        jaxosc.lyapunov_map(params, np.zeros(4), {"omega": [1.0], "zz": [1.0]})


MAP_AXES = "omega=1.08:1.125:3,q=0.2:0.25:2"


def test_map_matches_points_and_resumes(tmp_path):
    params = jaxosc.case_params("B")
    axes = {"omega": np.linspace(1.08, 1.125, 3), "q": np.array([0.2, 0.25])}
    settings = {"test": 1}
    ckpt = Checkpoint(tmp_path, "lyapunov-map", settings)
    kw = dict(transient=5, periods=10, chunk=3)
    first = jaxosc.lyapunov_map(params, (0.99, 0.88, 1.1, 0), axes, checkpoint=ckpt, **kw)
    assert first.lle.shape == (3, 2)
    w, q = (g.ravel()[:3] for g in np.meshgrid(axes["omega"], axes["q"], indexing="ij"))
    direct = jaxosc.lyapunov_exponents(
        params.replace(omega=w, q=q), (0.99, 0.88, 1.1, 0), transient=5, periods=10
    )
    np.testing.assert_allclose(
        first.lle.ravel()[:3], np.asarray(direct.lle), rtol=1e-10, atol=1e-12
    )
    # a killed run keeps its finished chunks: drop one and rerun with the same settings
    chunks = sorted(ckpt.dir.glob("chunk-*.npz"))
    assert len(chunks) == 2
    chunks[1].unlink()
    again = Checkpoint(tmp_path, "lyapunov-map", settings)
    second = jaxosc.lyapunov_map(params, (0.99, 0.88, 1.1, 0), axes, checkpoint=again, **kw)
    assert again.resumed == 1
    np.testing.assert_array_equal(first.lle, second.lle)


def test_cli_single_and_spectrum(capsys, tmp_path):
    argv = [
        "--case",
        "B",
        "--omega",
        "1.09",
        "--ic",
        "0.20,0.98,0.56,0.045",
        "--transient",
        "0",
        "--periods",
        "300",
        "--steps-per-period",
        "200",
        "--spectrum",
        "--json",
        "--out",
        str(tmp_path),
    ]
    code, out, _ = run_command(lyapunov_cli, argv, capsys)
    assert code == 0
    data = json.loads(out)
    assert data["units"] == "1/tau" and len(data["spectrum"]) == 4
    assert data["lle"] == data["spectrum"][0] < 0
    assert data["convergence"]["n"] == list(range(1, 301))
    assert data["convergence"]["lle"][-1] == pytest.approx(data["lle"])
    assert data["spectrum_sum"] == pytest.approx(data["divergence"], rel=1e-3)
    assert data["motion"] == "periodic" and data["period"] == 1
    assert (tmp_path / "lyapunov_B_w1.09.png").exists()
    code, out, _ = run_command(
        lyapunov_cli,
        argv[:-3] + ["--per-period", "--no-plot", "--json", "--out", str(tmp_path)],
        capsys,
    )
    per = json.loads(out)
    assert per["units"] == "1/period"
    assert per["lle"] == pytest.approx(data["lle"] * 2 * np.pi / 1.09, rel=1e-12)


def test_cli_map(capsys, tmp_path):
    argv = [
        "--case",
        "B",
        "--map",
        MAP_AXES,
        "--transient",
        "5",
        "--periods",
        "10",
        "--chunk",
        "3",
        "--ic",
        "0.99,0.88,1.1,0",
        "--json",
        "--out",
        str(tmp_path),
    ]
    code, out, _ = run_command(lyapunov_cli, argv, capsys)
    assert code == 0
    data = json.loads(out)
    assert data["map"]["axes"]["omega"] == pytest.approx([1.08, 1.1025, 1.125])
    assert np.shape(data["map"]["lle"]) == (3, 2) and data["elapsed_s"] > 0
    assert (tmp_path / "lyapunov_map_B_omega_q.png").exists()
    assert not (tmp_path / ".checkpoints").exists() or not any(
        (tmp_path / ".checkpoints").iterdir()
    )


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--map", "omega=1.0:0.9:3,q=0.1:0.2:2"], "LO < HI"),
        (["--map", "omega=1.0:1.1:3"], "exactly two"),
        (["--map", "omega=1.0:1.1:3,zz=0:1:2"], "unknown parameter"),
        (["--map", "omega=1.0:1.1:x,q=0:1:2"], "integer"),
        (["--method", "tsit5"], "rk4 or rk8"),
        (["--periods", "1"], "--periods"),
        (["--chaos-tol", "-1"], "--chaos-tol"),
    ],
)
def test_cli_bad_input(argv, text, capsys, tmp_path):
    code, out, err = run_command(lyapunov_cli, argv + ["--out", str(tmp_path), "--no-plot"], capsys)
    assert code == 2 and out == "" and text in err and "Traceback" not in err

"""Phase-continuous sweeps: semantics against scipy and Floquet theory, batching, checkpoints."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import paper_rhs
from scipy.integrate import solve_ivp

from jaxosc import InputError, Params, Status, case_params
from jaxosc.analyses._sweep import frequency_sweep, scan_sweep, sweep_parameter
from jaxosc.engine._integrate import Config
from jaxosc.engine._poincare import maxima_of_samples
from jaxosc.io._checkpoint import Checkpoint

IC_A = np.array([0.55, 0.22, 1.1, -1.1])
# Two shared settings, so that most tests reuse one compiled sweep.
RK8 = dict(transient=1, periods=2, steps_per_period=200, method="rk8", maxima=4)
RK4 = dict(transient=4, periods=3, steps_per_period=200, method="rk4", maxima=4, lyapunov=True)


def scipy_step(params, omega, y0, transient, periods, spp, t_start=0.0):
    """One sweep step by DOP853: final state and sqrt2*RMS on the engine's sample grid."""
    T = 2 * np.pi / omega
    h = T / spp
    ts = t_start + transient * T + h * np.arange(1, periods * spp + 1)
    sol = solve_ivp(
        paper_rhs(params, omega),
        (t_start, ts[-1]),
        y0,
        method="DOP853",
        t_eval=ts,
        rtol=1e-12,
        atol=1e-13,
    )
    amp = np.sqrt(2 * np.mean(sol.y[[0, 2]] ** 2, axis=1))
    return sol.y[:, -1], amp


LINEAR = Params(mu=0.6, p=0.3, q=0.25, kappa21=0.8, zeta1=0.01, zeta2=0.02)  # sigma = 0


def test_linear_sweep_is_a_product_of_monodromy_matrices():
    # For a linear time-periodic system a sweep step of n whole periods from tau = 0 maps the
    # state by M(omega)^n, M the monodromy matrix over one period starting at tau = 0.
    omegas = np.array([0.9, 1.3, 1.75, 2.2, 1.1])
    transient, periods, spp = RK8["transient"], RK8["periods"], RK8["steps_per_period"]
    res = frequency_sweep(LINEAR, IC_A, omegas, **RK8)
    y, y_naive, t_naive = IC_A, IC_A, 0.0
    for i, w in enumerate(omegas):
        T = 2 * np.pi / w
        M = np.stack(
            [
                solve_ivp(
                    paper_rhs(LINEAR, w), (0, T), e, method="DOP853", rtol=1e-13, atol=1e-14
                ).y[:, -1]
                for e in np.eye(4)
            ],
            axis=1,
        )
        y = np.linalg.matrix_power(M, transient + periods) @ y
        np.testing.assert_allclose(res.final[i], y, rtol=0, atol=1e-10)
        # A sweep that kept the clock running would land elsewhere: the test can tell.
        y_naive, _ = scipy_step(LINEAR, w, y_naive, transient, periods, 4, t_start=t_naive)
        t_naive += (transient + periods) * T
        if i > 0:
            assert np.max(np.abs(y_naive - y)) > 1e-4
        _, amp = scipy_step(LINEAR, w, res.final[i - 1] if i else IC_A, transient, periods, spp)
        np.testing.assert_allclose(res.amplitude[i], amp, rtol=1e-9)


@pytest.mark.parametrize(
    ("friction", "settings", "tol"),
    # The smoothed dry friction (alpha = 1e3) turns over within |v| ~ 1e-3, which a fixed step
    # of T/200 does not resolve: ~5e-5 error whatever the order (rk8 is no better). Without
    # friction rk8 agrees to round-off.
    [(False, RK8, 1e-10), (True, RK4, 3e-4)],
)
def test_case_A_sweep_follows_scipy(friction, settings, tol):
    params = case_params("A", friction=friction)
    omegas = np.array([1.15, 1.2, 1.25, 1.3, 1.35])
    res = frequency_sweep(params, IC_A, omegas, **settings)
    y = IC_A
    for i, w in enumerate(omegas):
        y, amp = scipy_step(params, w, y, settings["transient"], settings["periods"], 200)
        np.testing.assert_allclose(res.final[i], y, atol=tol)
        np.testing.assert_allclose(res.amplitude[i], amp, atol=tol)
    assert np.all(res.status == Status.OK)


def test_maxima_of_coarsely_sampled_cosine_independent_of_phase():
    omega, n = 1.3, 12  # twelve samples per period
    h = 2 * np.pi / omega / n
    t = h * np.arange(10 * n + 1)
    for phi in np.linspace(0, 2 * np.pi, 25):
        u, v, a = (
            np.cos(omega * t + phi),
            -omega * np.sin(omega * t + phi),
            -(omega**2) * np.cos(omega * t + phi),
        )
        _, _, values = maxima_of_samples(u, v, a, h)
        assert len(values) in (9, 10)
        np.testing.assert_allclose(values, 1.0, atol=1e-6)


def test_sweep_maxima_of_free_oscillators():
    # Uncoupled undamped carts (p = q = 0): u1 = cos(tau + a), u2 = cos(tau + b), the phase
    # running on across the steps. Every maximum of u1 is 1, u2 there is cos(b - a), every
    # maximum of u2 is 1, and the sqrt2*RMS is that of the exact samples.
    free = Params(kappa21=1.0)
    a, b = 0.4, 2.0
    omegas = np.array([0.45, 1.0, 1.7, 2.5, 0.8])
    y0 = [np.cos(a), -np.sin(a), np.cos(b), -np.sin(b)]
    res = frequency_sweep(free, y0, omegas, **RK8)
    for kind, expected in (("u1", 1.0), ("u2_at_u1", np.cos(b - a)), ("u2", 1.0)):
        _, values = res.points(kind)
        assert len(values) >= RK8["periods"] * np.sum(1 / omegas) - len(omegas)
        np.testing.assert_allclose(values, expected, atol=1e-6)
    n_rec = RK8["periods"] * RK8["steps_per_period"]
    elapsed = 0.0
    for i, w in enumerate(omegas):
        T = 2 * np.pi / w
        t = elapsed + RK8["transient"] * T + T / RK8["steps_per_period"] * np.arange(1, n_rec + 1)
        exact = [np.sqrt(2 * np.mean(np.cos(t + c) ** 2)) for c in (a, b)]
        np.testing.assert_allclose(res.amplitude[i], exact, atol=1e-9)
        np.testing.assert_allclose(
            res.final[i],
            [np.cos(t[-1] + a), -np.sin(t[-1] + a), np.cos(t[-1] + b), -np.sin(t[-1] + b)],
            atol=1e-9,
        )
        elapsed = t[-1]


def test_overflowing_maxima_buffer_is_flagged():
    free = Params(kappa21=1.0)
    # at omega = 0.3 one excitation period holds 3.3 oscillations: four slots are enough, but
    # at 0.2 (five oscillations) they are not
    omegas = np.array([1.0, 0.3, 0.2, 1.0, 1.0])
    res = frequency_sweep(free, [1, 0, 1, 0], omegas, **RK8)
    assert res.status.tolist() == [Status.OK, Status.OK, Status.OVERFLOW, Status.OK, Status.OK]
    assert res.maxima.overflow.tolist() == [False, False, True, False, False]


@pytest.mark.slow
def test_batch_of_sweeps_equals_sweeps_one_by_one():
    # Three sweeps with their own states, frequencies and parameters in one batch; the third
    # (a softening quintic spring) escapes at once: it is flagged and stops, the others are
    # untouched by it.
    params = case_params("A").replace(
        q=jnp.array([0.2448, 0.22, 0.2448]), kappa15=jnp.array([0.0, 0.0, -40.0])
    )
    y0 = np.array([IC_A, [0.3, 0.0, 0.2, 0.1], IC_A])
    omegas = np.array(
        [[1.15, 1.2, 1.25, 1.3, 1.35], [1.15, 1.1, 1.05, 1.0, 0.95], [1.15, 1.2, 1.25, 1.3, 1.35]]
    )
    batch = frequency_sweep(params, y0, omegas, **RK4)
    assert batch.amplitude.shape == (3, 5, 2) and batch.lle.shape == (3, 5)
    for b in range(3):
        one = frequency_sweep(
            params.replace(q=params.q[b], kappa15=params.kappa15[b]), y0[b], omegas[b], **RK4
        )
        for got, want in zip(
            jax.tree_util.tree_leaves(batch.select(b)), jax.tree_util.tree_leaves(one), strict=True
        ):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    bad = batch.select(2)
    assert bad.status[0] in (Status.DIVERGED, Status.NONFINITE)
    assert np.all(bad.status == bad.status[0])
    assert np.all(np.isnan(bad.amplitude)) and np.all(np.isnan(bad.lle))
    assert np.all(batch.status[:2] == Status.OK) and np.all(np.isfinite(batch.lle[:2]))


@pytest.mark.slow
def test_vmap_of_scan_sweep_equals_sweeps_one_by_one():
    config = Config(
        transient=RK4["transient"],
        periods=RK4["periods"],
        rms=True,
        maxima=4,
        strobe=True,
        tangents=1,
    )
    params = case_params("A")
    y0 = jnp.array([IC_A, [0.3, 0.0, 0.2, 0.1]])
    omegas = jnp.array([[1.15, 1.2, 1.25, 1.3, 1.35], [1.0, 1.05, 1.1, 1.15, 1.2]])
    vmapped = jax.jit(jax.vmap(lambda y, w: scan_sweep(params, y[None], w[None], config)[0]))(
        y0, omegas
    )
    for b in range(2):
        one = frequency_sweep(params, y0[b], omegas[b], **RK4)
        np.testing.assert_allclose(vmapped["final"][b, 0], one.final, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(vmapped["amplitude"][b, 0], one.amplitude, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(vmapped["lle"][b, 0], one.lle, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(vmapped["u1"][b, 0], one.maxima.u1, rtol=1e-9, atol=1e-12)


def test_sweep_of_another_parameter_with_where():
    params = case_params("A", omega=1.2)
    qs = np.array([0.2, 0.25, 0.3, 0.22, 0.24])
    res = sweep_parameter(params, IC_A, qs, where=lambda p: p.q, **RK4)
    np.testing.assert_allclose(res.value, qs)
    np.testing.assert_allclose(res.omega, 1.2)
    y = IC_A
    for i, q in enumerate(qs):
        y, amp = scipy_step(params.replace(q=q), 1.2, y, RK4["transient"], RK4["periods"], 200)
        np.testing.assert_allclose(res.amplitude[i], amp, atol=3e-4)


def test_interrupted_sweep_resumes_to_the_identical_result(tmp_path):
    params = case_params("A")
    omegas = np.linspace(1.15, 1.3, 7)
    kw = dict(RK4, chunk=2)
    full = frequency_sweep(params, IC_A, omegas, **kw)
    settings = {"omegas": omegas, **kw}

    class Stop(Exception):
        pass

    done = []

    def interrupt(n, total):  # progress(done, total), after each chunk
        done.append(n)
        if len(done) == 2:
            raise Stop

    with pytest.raises(Stop):
        frequency_sweep(
            params,
            IC_A,
            omegas,
            progress=interrupt,
            **kw,
            checkpoint=Checkpoint(tmp_path, "sweep", settings),
        )
    ckpt = Checkpoint(tmp_path, "sweep", settings)
    resumed = frequency_sweep(params, IC_A, omegas, checkpoint=ckpt, **kw)
    assert ckpt.resumed == 2
    for got, want in zip(
        jax.tree_util.tree_leaves(resumed), jax.tree_util.tree_leaves(full), strict=True
    ):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(method="tsit5"), "fixed-step"),
        (dict(omegas=np.array([1.0, -1.0])), "positive"),
        (dict(omegas=np.array([1.0, np.nan])), "finite"),
        (dict(transient=-1), "transient"),
        (dict(chunk=0), "chunk"),
        (dict(y0=[1.0, 2.0]), "4 components"),
    ],
)
def test_bad_input_is_rejected(kwargs, match):
    args = dict(params=case_params("A"), y0=IC_A, omegas=np.array([1.0, 1.1]))
    for key in ("omegas", "y0"):
        if key in kwargs:
            args[key] = kwargs.pop(key)
    with pytest.raises(InputError, match=match):
        frequency_sweep(args["params"], args["y0"], args["omegas"], **{"periods": 2, **kwargs})

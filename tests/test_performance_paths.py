"""Every fast path of the engine gives the answer of the plain one.

Sharded over devices == one device; blocked == unblocked; scalar parameters == broadcast ones;
the per-segment maxima tables == locating every maximum on the saved steps; float32 against
float64 (and no clock drift); two `jax.distributed` processes on localhost == one process.
"""

import os
import socket
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxosc import Config, InputError, case_params, integrate, maxima_of_samples, run
from jaxosc.cli._common import add_devices_flag, cli_main, make_parser, setup_devices
from jaxosc.engine._integrate import block_size, broadcast_params
from jaxosc.engine._shard import join_processes, map_batch

Y0B = [0.99, 0.88, 1.1, 0.0]
Y0A = [0.55, 0.22, 1.1, -1.1]
ROOT = Path(__file__).resolve().parents[1]


def leaves_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def brute_batch(n=7):
    p = case_params("B").replace(omega=jnp.linspace(1.0, 1.15, n))
    y0 = jnp.broadcast_to(jnp.asarray(Y0B), (n, 4)) + 0.01 * jnp.arange(n)[:, None]
    return p, y0


def test_sharded_equals_single_device_with_every_observer():
    # 26: 13 per device, each padded to 16, on one device to 32: every trajectory in the
    # vectorised loop body in both runs (without the padding, the remainder loops rounded
    # differently: 6e-14 here).
    assert jax.local_device_count() >= 2
    p, y0 = brute_batch(26)
    kw = dict(transient=2, periods=20, steps_per_period=200, maxima=4, rms=True, lyapunov=2)
    one = integrate(p, y0, devices=1, **kw)
    two = integrate(p, y0, devices=2, **kw)
    leaves_equal(one, two)
    assert np.isfinite(np.asarray(one.lyapunov)).all()


@pytest.mark.slow
def test_batch_compiler_options_change_no_result(monkeypatch):
    # The batch programs compile with LLVM -O1 and XLA's classic emitters on CPU
    # (`BATCH_COMPILER_OPTIONS`): the same bits as XLA's default options, with every observer,
    # on one device and on two.
    p, y0 = brute_batch(26)
    kw = dict(transient=2, periods=6, steps_per_period=100, maxima=4, rms=True, lyapunov=1)
    runs = {}
    for choice in ("batch", "default"):  # the compiled functions are cached per options
        monkeypatch.setenv("JAXOSC_XLA_OPTIONS", choice)
        runs[choice] = [integrate(p, y0, devices=d, **kw) for d in (1, 2)]
    for ours, xla in zip(runs["batch"], runs["default"], strict=True):
        leaves_equal(ours, xla)
    monkeypatch.setenv("JAXOSC_XLA_OPTIONS", "fast")
    with pytest.raises(InputError, match="JAXOSC_XLA_OPTIONS"):
        integrate(p, y0, **kw)


@pytest.mark.slow
def test_blocked_equals_unblocked_and_scalar_equals_broadcast_parameters():
    p, y0 = brute_batch(7)
    cfg = dict(
        steps_per_period=50, transient=1, periods=3, maxima=4, rms=True, strobe=True, tangents=1
    )
    whole = run(p, y0, Config(block=0, **cfg))
    blocked = run(p, y0, Config(block=3, **cfg))  # 3 blocks, the last padded
    leaves_equal(whole, blocked)
    assert block_size(Config(block=3), 7) == 3 and block_size(Config(block=0), 7) == 7
    broadcast = run(
        jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (7,)), p), y0, Config(block=0, **cfg)
    )
    for a, b in zip(
        jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(broadcast), strict=True
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)
    # broadcast_params keeps shared scalars scalar, map_batch hands them to every device.
    bp = broadcast_params(case_params("B"), 7)
    assert all(jnp.ndim(x) == 0 for x in jax.tree_util.tree_leaves(bp))
    out = map_batch(lambda a, x: a * x, (jnp.asarray(3.0), jnp.arange(5.0)), devices=2)
    np.testing.assert_array_equal(out, 3.0 * np.arange(5.0))
    with pytest.raises(InputError):
        map_batch(lambda a: a, (jnp.asarray(1.0),))


def test_segment_maxima_match_every_step_located_on_saved_steps():
    # A stiff second cart oscillates ~18 times per excitation period: several maxima fall in
    # one table segment (several rounds), and 5 slots overflow, keeping the first five.
    p = case_params("B", omega=1.1, friction=False).replace(kappa21=400.0)
    sol = integrate(
        p, [0.3, 0.0, 0.2, 0.0], periods=3, steps_per_period=200, maxima=5, save_steps=True
    )
    h = float(sol.ts[1] - sol.ts[0])
    index, _, values = maxima_of_samples(sol.ys[:, 2], sol.ys[:, 3], sol.accel[:, 1], h)
    period = index // 200
    assert np.bincount(period).min() > 5  # more maxima per period than slots
    for k in range(3):
        expected = values[period == k][:5]
        np.testing.assert_allclose(np.asarray(sol.maxima.u2)[k], expected, rtol=1e-13)
    assert list(np.asarray(sol.maxima.n2)) == [5, 5, 5]
    assert bool(sol.maxima.overflow) and int(sol.status) == 3  # Status.OVERFLOW
    # u1 moves slowly: a few maxima, all of them kept, u2 at them on the quintic interpolant.
    i1, th1, v1 = maxima_of_samples(sol.ys[:, 0], sol.ys[:, 1], sol.accel[:, 0], h)
    got = np.asarray(sol.maxima.u1).ravel()
    np.testing.assert_allclose(got[np.isfinite(got)], v1, rtol=1e-13)


@pytest.mark.slow
def test_float32_error_against_float64_and_no_clock_drift():
    # Case A's large periodic orbit at omega = 1.15 (paper Fig. 121): float32 follows float64
    # to its own round-off, and the error does not grow with time, as it would with a float32
    # clock t += h (about 2e-4 in tau after 300 periods).
    p = case_params("A", omega=1.15)
    kw = dict(periods=300, steps_per_period=200, rms=True, maxima=4, lyapunov=1)
    s64 = integrate(p, Y0A, **kw)
    s32 = integrate(p, Y0A, dtype="float32", **kw)
    assert s32.final.dtype == jnp.float32 and s64.final.dtype == jnp.float64
    err = np.max(np.abs(np.asarray(s32.strobe, float) - np.asarray(s64.strobe)), axis=1)
    assert err[:50].max() < 1e-5
    assert err[-100:].max() < 1e-6  # settled on the orbit: a few float32 ulps
    assert err[-50:].max() <= 2 * err[100:150].max() + 1e-7  # no drift
    np.testing.assert_allclose(s32.amplitude, s64.amplitude, rtol=5e-6)
    np.testing.assert_allclose(s32.lyapunov, s64.lyapunov, rtol=1e-4)
    with pytest.raises(InputError):
        integrate(p, Y0A, dtype="float16")
    with pytest.raises(InputError):
        integrate(p, Y0A, dtype="float32", method="tsit5")


def test_devices_flag_errors():
    parser = make_parser("bench", "test parser")
    add_devices_flag(parser)

    @cli_main
    def main(argv):
        args = parser.parse_args(argv)
        return 0 if setup_devices(args) in (None, 1, 2) else 1

    assert main([]) == 0 and main(["--devices", "2"]) == 0
    assert main(["--devices", "99"]) == 2
    assert main(["--devices", "0"]) == 2
    assert main(["--coordinator", "localhost:1234"]) == 2  # needs all three flags
    with pytest.raises(InputError):
        join_processes("no-port", 2, 0)
    with pytest.raises(InputError):
        join_processes("localhost:1234", 2, 2)


# XLA reads XLA_FLAGS once, when the backend starts; commands run in-process by other tests
# may change the variable later.
_START_FLAGS = os.environ.get("XLA_FLAGS", "")

WORKER = textwrap.dedent(
    """
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)
    from jaxosc.engine._shard import expose_cpu_devices, join_processes
    expose_cpu_devices(int(sys.argv[3]), small_loops=False)  # see the test
    join_processes(f"localhost:{sys.argv[2]}", 2, int(sys.argv[1]))
    import numpy as np
    import jaxosc
    from test_performance_paths import brute_batch
    p, y0 = brute_batch(7)
    sol = jaxosc.integrate(p, y0, transient=2, periods=3, steps_per_period=60, maxima=4,
                           rms=True, lyapunov=1)
    np.savez(sys.argv[4], **{k: np.asarray(v) for k, v in
             (("final", sol.final), ("lle", sol.lyapunov), ("u1", sol.maxima.u1),
              ("amplitude", sol.amplitude), ("status", sol.status))})
    print("devices", jax.device_count(), "processes", jax.process_count())
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # the default suite runs two processes in test_long_runs (basins, stdout)
def test_two_distributed_processes_equal_one_process(tmp_path):
    port = _free_port()
    # The workers compile as this process does: the same backend options (the small-loop
    # compilation of `use_cpu_devices` moves round-off), nothing else from XLA_FLAGS.
    same = [f for f in _START_FLAGS.split() if "backend_extra_options" in f]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")]),
        "XLA_FLAGS": " ".join(same),
    }
    env.pop("JAXOSC_COORDINATOR", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WORKER, str(i), str(port), "1", str(tmp_path / f"out{i}.npz")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    outs = [proc.communicate(timeout=240) for proc in procs]
    for proc, (out, err) in zip(procs, outs, strict=True):
        assert proc.returncode == 0, err[-2000:]
        assert "devices 2 processes 2" in out
    p, y0 = brute_batch(7)
    ref = integrate(
        p,
        y0,
        transient=2,
        periods=3,
        steps_per_period=60,
        maxima=4,
        rms=True,
        lyapunov=1,
        devices=1,
    )
    expected = {
        "final": ref.final,
        "lle": ref.lyapunov,
        "u1": ref.maxima.u1,
        "amplitude": ref.amplitude,
        "status": ref.status,
    }
    for i in range(2):
        got = np.load(tmp_path / f"out{i}.npz")
        for key, value in expected.items():
            np.testing.assert_array_equal(got[key], np.asarray(value), err_msg=key)


@pytest.mark.parametrize("module", ["sweep", "lyapunov"])
def test_commands_take_devices(module, tmp_path, capsys):
    """The batch commands shard over `--devices N`; one device gives the all-device answer."""
    import importlib
    import json

    main = importlib.import_module(f"jaxosc.{module}").main
    if module == "sweep":
        argv = ["--case", "B", "--points", "4", "--transient", "3", "--periods", "3"]
        key = lambda d: d["up"]["amplitude_u1"]
    else:
        argv = [
            "--case",
            "B",
            "--map",
            "omega=1.0:1.1:3,q=0.5:0.6:2",
            "--transient",
            "3",
            "--periods",
            "4",
        ]
        key = lambda d: d["map"]["lle"]
    outs = []
    for extra in ([], ["--devices", "1"]):
        assert (
            main([*argv, *extra, "--json", "--no-checkpoint", "--no-plot", "--out", str(tmp_path)])
            == 0
        )
        outs.append(key(json.loads(capsys.readouterr().out)))
    np.testing.assert_array_equal(np.asarray(outs[0], float), np.asarray(outs[1], float))
    assert main([*argv, "--devices", "0", "--out", str(tmp_path)]) == 2


def test_float32_without_64_bit_types_runs_quietly_and_equals_float32_with_them():
    # With jax_enable_x64 off the maxima events are packed in 32-bit words (and nothing asks
    # JAX for a 64-bit type it would truncate with a warning).
    p = case_params("B", omega=1.1)
    kw = dict(periods=4, steps_per_period=200, rms=True, maxima=4, dtype="float32")
    with_x64 = integrate(p, Y0B, **kw)
    with jax.enable_x64(False), warnings.catch_warnings():
        warnings.simplefilter("error")
        without = integrate(p, Y0B, **kw)
        leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(without)]
    assert without.final.dtype == jnp.float32
    for a, b in zip(jax.tree_util.tree_leaves(with_x64), leaves, strict=True):
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6)
    assert int(np.asarray(without.maxima.n1).sum()) > 0


def test_cache_blocks_are_balanced_and_follow_the_loop_compilation():
    from jaxosc.engine._integrate import DEFAULT_BLOCK, DISPATCHED_BLOCK
    from jaxosc.engine._shard import small_loops_active

    # The tests run with the commands' XLA options, so loops are compiled as single functions.
    assert small_loops_active()
    for cfg, cap in ((Config(), DEFAULT_BLOCK), (Config(maxima=2), DEFAULT_BLOCK // 2)):
        for n in (7, 130, 257, 1000, 4096, 100_000):
            b = block_size(cfg, n)
            nb = -(-n // b)
            assert b <= cap
            assert nb * b - n < 8 * nb  # padding: under 8 idle lanes per block
    os.environ["XLA_FLAGS"], saved = "", os.environ.get("XLA_FLAGS", "")
    try:  # no such option: each fusion is dispatched, larger blocks amortise it
        assert not small_loops_active()
        assert block_size(Config(), 100_000) == DISPATCHED_BLOCK
    finally:
        os.environ["XLA_FLAGS"] = saved

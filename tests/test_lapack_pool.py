"""Batched LAPACK calls and XLA's CPU thread pool: the programs that deadlocked now finish; the
stall watchdog of the commands."""

import os
import subprocess
import sys
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_module

import jaxosc
from jaxosc._lapack import batched_lapack_calls, map_lapack, pool_threads
from jaxosc.cli._watchdog import Watchdog, stall_seconds
from jaxosc.harmonic._branch import EXPONENT_BATCH, _exponents_batch, where_omega
from jaxosc.harmonic._problem import make_problem
from jaxosc.harmonic._response import _trivial_at

# The program of `harmonic_balance --case A` that never returned (the Hill exponents and the
# determinant of the trivial state, over a grid of ω), run four times on two devices with
# the pool at its old size (NPROC = 2 threads, one a device): each run must finish.
_REPEAT = """
import sys, time
import jax
from jaxosc.engine._shard import use_cpu_devices
use_cpu_devices(2)
jax.config.update("jax_enable_x64", True)
import jaxosc
from jaxosc.harmonic._problem import make_problem
from jaxosc.harmonic._response import trivial_points
from jaxosc.harmonic._branch import exponents_along
import numpy as np
problem, params = make_problem(5, friction=True), jaxosc.case_params("A")
for i in range(int(sys.argv[1])):
    lam, stable, points = trivial_points(problem, params, (0.8, 1.8 + 1e-3 * i))
    exps = exponents_along(problem, np.zeros((70, problem.size)), lam[:70], params)
    print(i, len(lam), stable.sum(), exps.shape, flush=True)
print("done")
"""


def test_the_deadlocked_program_finishes_repeatedly_on_two_devices():
    env = dict(os.environ, NPROC="2", JAXOSC_CACHE_DIR="")
    env.pop("XLA_FLAGS", None)
    out = subprocess.run(
        [sys.executable, "-c", _REPEAT, "4"],
        capture_output=True,
        text=True,
        timeout=150,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("done")
    assert len(out.stdout.splitlines()) == 5


def _compiled(fn, *args, **static):
    return jax.jit(fn, static_argnames=tuple(static)).lower(*args, **static).compile().as_text()


def test_audit_sees_a_batched_call_and_the_hb_programs_have_none():
    A = jnp.asarray(np.random.default_rng(0).normal(size=(3, 5, 5)))
    both = lambda a: (jnp.linalg.slogdet(a)[0], jnp.linalg.eigvals(a))
    vmapped = jax.jit(jax.vmap(both)).lower(A).compile().as_text()
    assert sorted(batched_lapack_calls(vmapped)) == ["lapack_dgeev_ffi", "lapack_dgetrf_ffi"]
    mapped = jax.jit(lambda A: map_lapack(both, A)).lower(A).compile().as_text()
    assert batched_lapack_calls(mapped) == [] and "lapack_dgeev_ffi" in mapped

    problem, params = make_problem(3, friction=True), jaxosc.case_params("A")
    lam = jnp.linspace(0.8, 1.8, 5)
    text = _trivial_at.lower(problem, lam, params, where_omega).compile().as_text()
    assert "lapack_dgeev_ffi" in text and batched_lapack_calls(text) == []
    Z = jnp.zeros((EXPONENT_BATCH, problem.size))
    lam = jnp.full((EXPONENT_BATCH,), 1.2)
    text = _exponents_batch.lower(problem, Z, lam, params, where_omega).compile().as_text()
    assert "lapack_dgeev_ffi" in text and batched_lapack_calls(text) == []


def test_one_matrix_at_a_time_gives_the_batched_bits():
    # a batch far below the size at which LAPACK splits it over the pool
    A = jnp.asarray(np.random.default_rng(1).normal(size=(4, 6, 6)))
    fn = lambda a: (jnp.linalg.slogdet(a)[1], jnp.linalg.eigvals(a), jnp.linalg.solve(a, a[0]))
    for got, want in zip(map_lapack(fn, A), jax.vmap(fn)(A), strict=True):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


@pytest.mark.slow
def test_the_pool_keeps_a_thread_for_every_device_and_more():
    cores = os.cpu_count() or 1
    assert pool_threads(1) == max(cores, 4)
    assert pool_threads(2) >= 6 and pool_threads(8) >= 18
    # the commands' setup asks for it before the backend starts, unless NPROC is set
    code = (
        "import os; from jaxosc.engine._shard import expose_cpu_devices; "
        "expose_cpu_devices(3); print(os.environ['NPROC'])"
    )
    env = {k: v for k, v in os.environ.items() if k != "NPROC"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == str(max(cores, 8))
    env["NPROC"] = "5"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "5"


def test_watchdog_warns_then_ends_an_idle_process_and_spares_a_busy_one():
    lines, ended = [], threading.Event()
    dog = Watchdog(0.4, 1.2, interval=0.05, write=lines.append, end=ended.set).start()
    assert ended.wait(10)
    dog.stop()
    assert len(lines) == 2
    assert lines[0].startswith("jaxosc: no progress for") and "Ctrl-C" in lines[0]
    assert lines[1].startswith("error: no progress for") and "kept" in lines[1]

    lines, ended = [], threading.Event()
    dog = Watchdog(0.4, 1.0, interval=0.05, write=lines.append, end=ended.set).start()
    stop = time.monotonic() + 1.6
    while time.monotonic() < stop:  # busy: the CPU clock moves
        sum(i * i for i in range(2000))
    dog.stop()
    assert lines == [] and not ended.is_set()


@pytest.mark.parametrize("value", ["abc", "-1", "nan", "inf"])
def test_stall_variables_are_checked(value, monkeypatch):
    monkeypatch.setenv("JAXOSC_STALL_WARN", value)
    with pytest.raises(ValueError, match="JAXOSC_STALL_WARN"):
        stall_seconds("JAXOSC_STALL_WARN")
    monkeypatch.setenv("JAXOSC_STALL_WARN", "0")
    assert stall_seconds("JAXOSC_STALL_WARN") == 0.0


def test_a_bad_stall_variable_is_one_line_and_status_2():
    out = run_module(["jaxosc.params", "--case", "A"], env={"JAXOSC_STALL_EXIT": "soon"})
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "error: JAXOSC_STALL_EXIT must be a number of seconds >= 0 (0: off), got 'soon'"
    ]

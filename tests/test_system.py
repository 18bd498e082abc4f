"""A second `System` through the whole engine: the forced Duffing oscillator of examples/.

References nobody here wrote: scipy `solve_ivp(DOP853, rtol=1e-12)` trajectories; Ueda's
chaotic attractor (x'' + 0.05x' + x^3 = 7.5 cos t; Ueda, J. Stat. Phys. 20, 181 (1979)) with
the Lyapunov exponents 0.0999 and -0.1499 per unit time tabulated in Sprott, Chaos and
Time-Series Analysis (OUP 2001, p. 429); Liouville's formula, by which the exponents of a flow
with constant divergence -delta sum to -delta and the Floquet multipliers of a T-periodic orbit
multiply to exp(-delta T).
"""

import importlib.util
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import run_command, scipy_reference

from jaxosc import (
    OSCILLATOR,
    Oscillator,
    basins,
    bifurcation,
    case_params,
    floquet,
    integrate,
    load_system,
    lyapunov,
    lyapunov_exponents,
    orbit,
    sweep,
)
from jaxosc.orbits._floquet import find_periodic_orbit

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "duffing.py"
SPEC = f"{EXAMPLE}:Duffing"


def _module():
    spec = importlib.util.spec_from_file_location("duffing_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


DUFFING_MODULE = _module()
DUFFING = DUFFING_MODULE.Duffing()
Params = DUFFING_MODULE.DuffingParams
# A damped, softly forced regime with an attracting period-1 orbit (hardening spring).
PERIODIC = Params(delta=0.2, alpha=1.0, beta=1.0, gamma=0.3, omega=1.0)


def duffing_rhs(p):
    def rhs(t, y):
        x, v = y
        return [v, p.gamma * np.cos(p.omega * t) - p.delta * v - p.alpha * x - p.beta * x**3]

    return rhs


@pytest.mark.parametrize("method, spp, tol", [("rk8", 200, 1e-9), ("dopri8", 100, 1e-8)])
def test_duffing_against_scipy(method, spp, tol):
    p = Params(delta=0.2, alpha=-1.0, beta=1.0, gamma=0.3, omega=1.2)
    y0 = np.array([0.5, -0.2])
    periods = 4
    sol = integrate(p, y0, periods=periods, steps_per_period=spp, method=method, system=DUFFING)
    T = 2 * np.pi / 1.2
    ref = scipy_reference(duffing_rhs(p), y0, periods * T, t_eval=T * np.arange(1, periods + 1))
    np.testing.assert_allclose(np.asarray(sol.strobe), ref.y.T, rtol=0, atol=tol)
    assert int(sol.status) == 0


@pytest.mark.slow
def test_duffing_maxima_and_period():
    # The maxima of x located by the kernel are those of the scipy trajectory, and the
    # recorded periods are the system's own 2 pi / omega.
    p = PERIODIC.replace(omega=jnp.asarray(1.3))
    sol = integrate(
        p,
        (0.4, 0.0),
        transient=30,
        periods=2,
        steps_per_period=400,
        method="rk8",
        maxima=3,
        rms=True,
        system=DUFFING,
    )
    T = 2 * np.pi / 1.3
    np.testing.assert_allclose(float(sol.period), T, rtol=1e-15)
    ts = np.linspace(30 * T, 32 * T, 20001)
    ref = scipy_reference(duffing_rhs(p), (0.4, 0.0), 32 * T, t_eval=ts)
    peak = np.max(ref.y[0])
    found = np.asarray(sol.maxima.u1)
    assert np.isfinite(found).sum() == 2  # one maximum per period on a period-1 orbit
    np.testing.assert_allclose(np.nanmax(found), peak, atol=1e-7)
    assert np.all(np.isnan(np.asarray(sol.maxima.u2)))  # Duffing records one component
    rms = np.sqrt(2 * np.mean(ref.y[0][1:] ** 2))
    np.testing.assert_allclose(float(sol.amplitude[0]), rms, rtol=1e-3)


def test_ueda_lyapunov_spectrum():
    # Published: 0.0999 and -0.1499 per unit time (Sprott 2001, after Ueda 1979). A finite
    # record of 1000 forcing periods (6283 time units) scatters by a few per cent; their sum is
    # -delta = -0.05 by Liouville's formula up to the integrator's error.
    res = lyapunov_exponents(
        DUFFING.default_params(),
        (3.0, 0.0),
        exponents=2,
        transient=50,
        periods=1000,
        steps_per_period=200,
        system=DUFFING,
    )
    lam = np.asarray(res.exponents)
    assert 0.09 < lam[0] < 0.11, lam
    assert -0.16 < lam[1] < -0.14, lam
    np.testing.assert_allclose(lam.sum(), -0.05, atol=1e-5)
    np.testing.assert_allclose(float(res.divergence), -0.05, rtol=1e-10)


@pytest.mark.parametrize("method", ["rk4", "tsit5"])
def test_floquet_liouville(method):
    # det M = exp(int_0^T tr J dt) = exp(-delta T) on any orbit; the orbit is also stable.
    orb = find_periodic_orbit(
        PERIODIC, (0.3, 0.0), settle=30, steps_per_period=400, method=method, system=DUFFING
    )
    assert bool(orb.converged)
    T = 2 * np.pi
    product = np.prod(orb.multipliers).real
    np.testing.assert_allclose(product, math.exp(-0.2 * T), rtol=1e-7)
    assert bool(orb.stable)
    # the orbit really is periodic: one forcing period of scipy from it returns to it
    ref = scipy_reference(duffing_rhs(PERIODIC), orb.state, T)
    np.testing.assert_allclose(ref.y[:, -1], orb.state, atol=1e-8)


def test_default_tangent_matches_hand_written():
    # The oscillator through the System's default tangent (jax.linearize of the vector field)
    # gives the Lyapunov spectrum of its hand-written sparse Jacobian to round-off.
    class Generic(Oscillator):
        def tangent(self, params, y, forcing, tangents):
            dy, lin = jax.linearize(lambda z: self.vector_field(params, z, forcing), tuple(y))
            return dy, [lin(tuple(t)) for t in tangents], self.trace(params, y, forcing)

    p = case_params("B", omega=1.125)
    kw = dict(exponents=4, transient=5, periods=20, steps_per_period=200)
    fast = lyapunov_exponents(p, (0.99, 0.88, 1.1, 0.0), system=OSCILLATOR, **kw)
    slow = lyapunov_exponents(p, (0.99, 0.88, 1.1, 0.0), system=Generic(), **kw)
    np.testing.assert_allclose(np.asarray(slow.exponents), np.asarray(fast.exponents), atol=1e-9)


def test_load_system_and_checks():
    system = load_system(SPEC)
    assert system.names == ("x", "v") and system.dim == 2
    with pytest.raises(ValueError, match="2 components"):
        integrate(system.default_params(), (1.0, 0.0, 0.0, 0.0), system=system)


# --------------------------------------------------------------------------------------------
# The commands with --system.


CLI_CASES = [
    (
        orbit,
        [
            "--ic",
            "0.3,0",
            "--periods",
            "4",
            "--transient",
            "2",
            "--lle-periods",
            "0",
            "--steps-per-period",
            "50",
        ],
        "motion",
    ),
    (
        sweep,
        [
            "--omega-min",
            "0.9",
            "--omega-max",
            "1.1",
            "--points",
            "2",
            "--transient",
            "2",
            "--periods",
            "2",
            "--steps-per-period",
            "50",
            "--no-checkpoint",
        ],
        "up",
    ),
    (
        bifurcation,
        [
            "--omega-start",
            "1",
            "--omega-up",
            "1.1",
            "--omega-down",
            "0.9",
            "--points",
            "2",
            "--transient",
            "2",
            "--periods",
            "4",
            "--steps-per-period",
            "50",
            "--no-checkpoint",
        ],
        "forward",
    ),
    (
        lyapunov,
        ["--spectrum", "--transient", "2", "--periods", "10", "--steps-per-period", "50"],
        "spectrum",
    ),
    (
        basins,
        [
            "--grid",
            "2",
            "--range=-1,1",
            "--transient",
            "2",
            "--periods",
            "6",
            "--lle-periods",
            "0",
            "--steps-per-period",
            "50",
            "--no-checkpoint",
        ],
        "attractors",
    ),
    (
        floquet,
        [
            "--set",
            "gamma=0.3",
            "--set",
            "delta=0.2",
            "--set",
            "alpha=1",
            "--ic",
            "0.3,0",
            "--settle",
            "10",
            "--steps-per-period",
            "100",
        ],
        "multipliers",
    ),
]


@pytest.mark.parametrize("module, argv, key", CLI_CASES, ids=[c[0].__name__ for c in CLI_CASES])
def test_cli_with_system(module, argv, key, capsys, tmp_path):
    argv = argv + ["--system", SPEC, "--json", "--out", str(tmp_path)]
    code, out, err = run_command(module, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert key in payload
    # figures for the System (labels from its names): written beside the data
    assert any(f.endswith(".png") for f in payload["files"]), payload["files"]


def test_cli_lyapunov_sum_with_system(capsys, tmp_path):
    argv = [
        "--spectrum",
        "--transient",
        "2",
        "--periods",
        "20",
        "--steps-per-period",
        "100",
        "--set",
        "delta=0.3",
        "--system",
        SPEC,
        "--json",
        "--no-plot",
        "--out",
        str(tmp_path),
    ]
    code, out, err = run_command(lyapunov, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert len(payload["spectrum"]) == 2
    np.testing.assert_allclose(payload["spectrum_sum"], -0.3, atol=1e-4)


BAD_FILES = {
    "syntax.py": "def f(:\n",
    "noname.py": "X = 1\n",
    "nan.py": (
        f"import sys\nsys.path.insert(0, {str(EXAMPLE.parent)!r})\n"
        "import jax.numpy as jnp\nfrom duffing import Duffing\n"
        "class Bad(Duffing):\n    def vector_field(self, params, y, forcing):\n"
        "        return (y[1], jnp.log(-1.0 - y[0] * y[0]))\n"
    ),
    "shape.py": (
        f"import sys\nsys.path.insert(0, {str(EXAMPLE.parent)!r})\n"
        "import jax.numpy as jnp\nfrom duffing import Duffing\n"
        "class Bad(Duffing):\n    def vector_field(self, params, y, forcing):\n"
        "        return (y[1], y[0], y[1])\n"
    ),
}


@pytest.mark.parametrize(
    "spec, fragment",
    [
        ("missing.py:Duffing", "no such file"),
        ("syntax.py:X", "syntax error"),
        ("noname.py:Duffing", "defines no 'Duffing'"),
        ("noname.py:X", "not a jaxosc System"),
        ("nan.py:Bad", "not finite"),
        ("shape.py:Bad", "tuple of 2 arrays"),
        ("no_such_package.module:X", "cannot load"),
    ],
)
def test_bad_system_exit_2_one_line(spec, fragment, capsys, tmp_path):
    for name, text in BAD_FILES.items():
        (tmp_path / name).write_text(text)
    argv = [
        "--system",
        f"{tmp_path / spec}" if ".py:" in spec else spec,
        "--json",
        "--no-plot",
        "--out",
        str(tmp_path),
    ]
    code, out, err = run_command(orbit, argv, capsys)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and fragment in err, err


@pytest.mark.parametrize("flags", [["--case", "B"], ["--no-friction"], ["--set", "mu=0.5"]])
def test_oscillator_flags_refused_for_a_system(flags, capsys, tmp_path):
    argv = flags + ["--system", SPEC, "--json", "--no-plot", "--out", str(tmp_path)]
    code, _, err = run_command(orbit, argv, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err


def test_the_checkpoint_key_covers_the_code_a_system_imports(tmp_path, monkeypatch):
    from jaxosc.cli._common import Run
    from jaxosc.model._system import system_source_digest

    source = (Path(__file__).parents[1] / "examples" / "duffing.py").read_text()
    helper = tmp_path / "duffing_helper.py"
    helper.write_text("DAMPING = 0.05\n")
    system_file = tmp_path / "mysys.py"
    system_file.write_text(
        "import os, sys\nsys.path.insert(0, os.path.dirname(__file__))\n"
        "import duffing_helper\n" + source
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    package = tmp_path / "usersys_pkg.py"
    package.write_text(source)

    def key(spec):
        import argparse

        args = argparse.Namespace(system=spec, case="A")
        return Run().checkpoint(tmp_path / "out", "sweep", {}, args=args).run_key

    specs = (f"{system_file}:Duffing", "usersys_pkg:Duffing")
    before = {spec: (system_source_digest(spec), key(spec)) for spec in specs}
    helper.write_text("DAMPING = 0.06\n")  # a module the system file imports
    package.write_text(source + "\n# edited\n")  # the module behind package.module:NAME
    for spec in specs:
        digest, run_key = system_source_digest(spec), key(spec)
        assert digest != before[spec][0] and run_key != before[spec][1], spec
    assert system_source_digest(specs[0]) == system_source_digest(specs[0])  # stable

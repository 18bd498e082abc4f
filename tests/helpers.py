"""Tolerance helpers, independent reference solutions and a command launcher shared by the tests."""

import os
import subprocess
import sys

import numpy as np
from scipy.integrate import solve_ivp

# The command line prefix that starts `python ...` as from a terminal, Ctrl-C at its default:
# the test runner's process may be ignoring SIGINT when it starts a command (seen under
# pytest-xdist: SigIgn with SIGINT and SIGQUIT set), and a command started so keeps ignoring
# it, as under nohup. A Python puts SIGINT's default back and execs the command (no fork-time
# Python code in the multithreaded runner). Use: `[*AT_A_TERMINAL, "-m", module, ...]`.
AT_A_TERMINAL = [
    sys.executable,
    "-c",
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "os.execv(sys.executable, sys.argv[1:])",
    sys.executable,
]


def run_module(argv, env=None, timeout=120):
    """`python -m ARGV...` in a fresh process with `env` added to this one's environment:
    the `CompletedProcess`, stdout and stderr as text."""
    return subprocess.run(
        [sys.executable, "-m", *argv],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )


def scipy_reference(vector_field, y0, t1, t0=0.0, rtol=1e-12, atol=1e-12, t_eval=None):
    """DOP853 solution at tight tolerance (the independent reference for integrators)."""
    sol = solve_ivp(
        lambda t, y: np.asarray(vector_field(t, y)),
        (t0, t1),
        np.asarray(y0, dtype=float),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        t_eval=t_eval,
    )
    assert sol.success, sol.message
    return sol


def convergence_order(steps, errors):
    """Least-squares slope of log(error) against log(step size)."""
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def assert_close(actual, expected, rtol=0.0, atol=0.0, what=""):
    actual, expected = np.asarray(actual), np.asarray(expected)
    err = np.max(np.abs(actual - expected))
    bound = atol + rtol * np.max(np.abs(expected))
    assert err <= bound, f"{what}: max error {err:.3e} > {bound:.3e}"


def paper_rhs(params):
    """Eqs. (2a, 2b) written out again in NumPy from the paper (independent of
    jaxosc.model._oscillator).

    Smoothed friction f0r(alpha v) = alpha v / sqrt((alpha v)^2 + 1), polynomial springs.
    """
    P = {k: float(np.asarray(v)) for k, v in params.to_dict().items() if not isinstance(v, str)}
    law = params.friction

    def f0(x):
        if law == "none":
            return 0.0
        if law == "tanh":
            return np.tanh(x)
        return x / np.sqrt(x * x + 1.0)

    def rhs(tau, y):
        u1, v1, u2, v2 = y
        k = P["p"] + P["q"] * np.cos(2 * P["omega"] * tau)
        a1 = -(
            2 * P["zeta1"] * v1
            + P["sigma1"] * f0(P["alpha"] * v1)
            + k * (u1 - u2)
            + (1 - P["p"]) * u1
            + P["kappa13"] * u1**3
            + P["kappa15"] * u1**5
        )
        a2 = -(
            2 * P["zeta2"] * v2
            + P["sigma2"] * f0(P["alpha"] * v2)
            + P["mu"] * k * (u2 - u1)
            + P["kappa21"] * u2
            + P["kappa23"] * u2**3
            + P["kappa25"] * u2**5
        )
        return np.array([v1, a1, v2, a2])

    return rhs

"""Tolerance helpers, independent reference solutions and command runners shared by the tests."""

import contextlib
import io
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


def run_command(command, argv, capsys=None):
    """A command's `main(argv)` run in-process, as the tests run every command: `(status,
    stdout, stderr)`. `command` is a command module (`jaxosc.cli.sweep`, `jaxosc.sweep`) or
    its `main`; the output is read from pytest's `capsys` when given, else captured by
    redirecting `sys.stdout` and `sys.stderr`."""
    main = getattr(command, "main", command)
    if capsys is not None:
        code = main(argv)
        out, err = capsys.readouterr()
        return code, out, err
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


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


def _paper_coefficients(params, omega=None):
    P = {k: float(np.asarray(v)) for k, v in params.to_dict().items() if not isinstance(v, str)}
    if omega is not None:
        P["omega"] = float(omega)
    return P


def _friction_law(law):
    """The friction law f0 and its derivative, written out from the paper (Eq. 3)."""
    if law == "none":
        return (lambda x: 0.0), (lambda x: 0.0)
    if law == "tanh":
        return np.tanh, (lambda x: 1.0 - np.tanh(x) ** 2)
    return (lambda x: x / np.sqrt(x * x + 1.0)), (lambda x: (x * x + 1.0) ** -1.5)


def paper_rhs(params, omega=None):
    """Eqs. (2a, 2b) written out again in NumPy from the paper (independent of
    jaxosc.model._oscillator): `rhs(tau, y)` at `params` (its `omega` replaced by `omega` if
    given), the one reference right-hand side of the tests.

    Smoothed friction f0r(alpha v) = alpha v / sqrt((alpha v)^2 + 1) (or `params.friction`'s
    law), polynomial springs.
    """
    P = _paper_coefficients(params, omega)
    f0, _ = _friction_law(params.friction)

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


def paper_jacobian(params, omega=None):
    """The Jacobian `jac(tau, y)` (4 x 4) of `paper_rhs(params, omega)`, differentiated by
    hand from Eqs. (2a, 2b)."""
    P = _paper_coefficients(params, omega)
    _, df0 = _friction_law(params.friction)
    mu, al = P["mu"], P["alpha"]

    def jac(tau, y):
        u1, v1, u2, v2 = y
        k = P["p"] + P["q"] * np.cos(2 * P["omega"] * tau)
        J = np.zeros((4, 4))
        J[0, 1] = J[2, 3] = 1.0
        J[1, 0] = -(k + 1 - P["p"] + 3 * P["kappa13"] * u1**2 + 5 * P["kappa15"] * u1**4)
        J[1, 1] = -(2 * P["zeta1"] + P["sigma1"] * al * df0(al * v1))
        J[1, 2] = k
        J[3, 0] = mu * k
        J[3, 2] = -(mu * k + P["kappa21"] + 3 * P["kappa23"] * u2**2 + 5 * P["kappa25"] * u2**4)
        J[3, 3] = -(2 * P["zeta2"] + P["sigma2"] * al * df0(al * v2))
        return J

    return jac

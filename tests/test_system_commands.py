"""Every generic command with a second worked System (the two coupled Duffing oscillators of
examples/), its figures, its defaults, and the identification of its parameters.

References nobody here wrote: scipy's DOP853 at rtol 1e-11 (the record `simulate` writes, and
the record `identify` fits), the parameters that generated a record (recovered within a few
standard errors), and the System's own declarations (its names on the axes, its frequency
range and initial state as the defaults).
"""

import json
from pathlib import Path

import jax
import numpy as np
import pytest
from helpers import run_command
from scipy.integrate import solve_ivp

from jaxosc import (
    basins,
    bifurcation,
    floquet,
    frequency_response,
    identify,
    lyapunov,
    orbit,
    simulate,
    sweep,
)

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parents[1]
SPEC = f"{ROOT / 'examples' / 'coupled_duffing.py'}:CoupledDuffing"
DUFFING = f"{ROOT / 'examples' / 'duffing.py'}:Duffing"
TRUE = dict(delta=0.1, alpha=1.0, beta=1.0, kappa=0.05, gamma=0.3, omega=1.2)


def scipy_record(y0, times, p=TRUE):
    d, a, b, k, g, w = (p[n] for n in ("delta", "alpha", "beta", "kappa", "gamma", "omega"))

    def rhs(t, y):
        x1, v1, x2, v2 = y
        f = g * np.cos(w * t)
        return [v1, f - d * v1 - a * x1 - b * x1**3 - k * (x1 - x2),
                v2, f - d * v2 - a * x2 - b * x2**3 + k * (x1 - x2)]  # fmt: skip

    sol = solve_ivp(rhs, (0.0, times[-1]), y0, method="DOP853", t_eval=times, rtol=1e-11,
                    atol=1e-11)  # fmt: skip
    return sol.y.T


# orbit runs by default; the others repeat for this System what tests/test_system.py runs
# for Duffing (with figures), so they are slow
SLOW = pytest.mark.slow
COMMANDS = [
    pytest.param(orbit, ["--periods", "3", "--transient", "2", "--lle-periods", "0"], "motion",
                 id="orbit"),
    pytest.param(sweep, ["--points", "2", "--transient", "1", "--periods", "2",
                         "--no-checkpoint"], "up", id="sweep", marks=SLOW),
    pytest.param(bifurcation, ["--points", "2", "--transient", "1", "--periods", "3",
                               "--no-checkpoint"], "forward", id="bifurcation", marks=SLOW),
    pytest.param(lyapunov, ["--transient", "1", "--periods", "6"], "lle", id="lyapunov",
                 marks=SLOW),
    pytest.param(basins, ["--grid", "2", "--transient", "2", "--periods", "6",
                          "--no-checkpoint"], "attractors", id="basins", marks=SLOW),
    pytest.param(floquet, ["--settle", "10"], "multipliers", id="floquet", marks=SLOW),
]  # fmt: skip


@pytest.mark.parametrize("module, argv, key", COMMANDS)
def test_every_generic_command_with_the_coupled_oscillators(module, argv, key, capsys, tmp_path):
    argv = argv + ["--system", SPEC, "--steps-per-period", "40", "--json", "--out", str(tmp_path)]
    code, out, err = run_command(module, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert key in payload
    assert any(f.endswith(".png") for f in payload["files"]), payload["files"]
    assert "case A" not in err and "oscillator only" not in err


def test_figures_take_their_labels_from_the_system():
    """Axis labels are the System's names and parameter names, the title its label; nothing
    of the paper's u1, v1, u2, v2 or tau."""
    import matplotlib

    matplotlib.use("Agg")
    from jaxosc import analyse_orbit
    from jaxosc.model._system import load_system
    from jaxosc.plots import plot_system_orbit

    system = load_system(SPEC)
    p = system.default_params()
    orb = analyse_orbit(p, system.initial_state, transient=2, periods=3, steps_per_period=40,
                        lle_periods=0, system=system)  # fmt: skip
    fig = plot_system_orbit(orb, system)
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"$x_{1}$", "$x_{2}$", "$v_{1}$", "$v_{2}$", "$t$"} <= labels, labels
    text = " ".join(labels) + fig._suptitle.get_text()
    assert "u_" not in text and "tau" not in text
    assert system.label in fig._suptitle.get_text()


def test_defaults_from_the_system(capsys, tmp_path):
    """The coupled oscillators' frequency_range is the sweeps' default range; Duffing gives
    none, and a command that needs one says so (one line, exit 2)."""
    base = ["--points", "2", "--transient", "1", "--periods", "1", "--steps-per-period", "20",
            "--no-plot", "--json", "--out", str(tmp_path)]  # fmt: skip
    code, out, err = run_command(sweep, base + ["--system", SPEC], capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert payload["up"]["omega"][-1] == 2.0 and payload["down"]["omega"][-1] == 0.6
    for module, argv in ((sweep, []), (bifurcation, []), (floquet, ["--continue"])):
        code, out, err = run_command(module, base[-4:] + argv + ["--system", DUFFING], capsys)
        assert code == 2 and out == "" and "frequency_range" in err, err
        assert len(err.strip().splitlines()) == 1


def test_simulate_writes_the_record_scipy_integrates(capsys, tmp_path):
    """`simulate --system` without noise: the components asked for, at the rate asked for,
    as scipy's DOP853 integrates them from the System's initial state."""
    path = tmp_path / "rec.csv"
    argv = ["--system", SPEC, "--measure", "x1,v2", "--duration", "10", "--rate", "4",
            "--noise", "0", "--out", str(path), "--json"]  # fmt: skip
    code, out, err = run_command(simulate, argv, capsys)
    assert code == 0, err
    assert json.loads(out)["measured"] == ["x1", "v2"]
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    assert lines[0] == "t,x1,v2"
    data = np.array([[float(c) for c in line.split(",")] for line in lines[1:]])
    ref = scipy_record([0.3, 0.0, 0.3, 0.0], data[:, 0])  # initial_state of the example
    np.testing.assert_allclose(data[:, 1:], ref[:, [0, 3]], atol=1e-9)


@pytest.fixture(scope="module")
def scipy_csv(tmp_path_factory):
    """A record of x1 only (x2 unmeasured), from an asymmetric start so that the coupling
    shows, by scipy, with 0.2 % noise."""
    times = np.arange(0.0, 6 * 2 * np.pi / TRUE["omega"], 0.25)
    ys = scipy_record([0.6, 0.0, -0.4, 0.2], times)
    rng = np.random.default_rng(3)
    x1 = ys[:, 0] + 0.002 * np.sqrt(np.mean(ys[:, 0] ** 2)) * rng.normal(size=len(times))
    path = tmp_path_factory.mktemp("rec") / "x1.csv"
    rows = "\n".join(f"{t:.12g},{x:.12e}" for t, x in zip(times, x1, strict=True))
    path.write_text("# made by scipy\nt,x1\n" + rows + "\n")
    return path


def test_identify_a_system_from_a_partial_record(scipy_csv, capsys, tmp_path):
    """gamma and kappa from x1 alone (x2, v1, v2 estimated as segment states), started 10-40 %
    off: within 4 standard errors of the values that made the record."""
    argv = ["--system", SPEC, "--data", str(scipy_csv), "--fit", "gamma,kappa",
            "--start", "gamma=0.27", "--start", "kappa=0.07", "--segments", "2",
            "--steps-per-period", "60", "--no-plot", "--json", "--out", str(tmp_path)]  # fmt: skip
    code, out, err = run_command(identify, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert payload["converged"] and payload["measured"] == ["x1"]
    for name in ("gamma", "kappa"):
        est, sd = payload["estimates"][name], payload["std_errors"][name]
        assert 0 < sd < 0.05 * TRUE[name], (name, est, sd)
        assert abs(est - TRUE[name]) < 4 * sd + 1e-4 * TRUE[name], (name, est, sd)
    assert set(payload["initial_state"]) == {"x1", "v1", "x2", "v2"}
    # the initial state held at the record's true start: gamma alone, one segment
    argv += ["--fix-ic", "--ic", "0.6,0,-0.4,0.2"]
    argv[argv.index("gamma,kappa")] = "gamma"
    i = argv.index("kappa=0.07")
    del argv[i - 1 : i + 1]  # its --start
    code, out, err = run_command(identify, argv, capsys)
    assert code == 0, err
    payload = json.loads(out)
    est, sd = payload["estimates"]["gamma"], payload["std_errors"]["gamma"]
    assert payload["segments"] == 1 and payload["initial_state"]["x2"] == -0.4
    assert payload["converged"] and abs(est - TRUE["gamma"]) < 4 * sd, (est, sd)


def test_the_papers_commands_refuse_a_system(scipy_csv, capsys, tmp_path):
    """What is the paper's by nature (the averaged equations, their overlays, the apparatus'
    physical units) refuses --system with one line and exit 2; so does identify without
    --fit, or with a column that is not a state component."""
    bad = tmp_path / "bad.csv"
    bad.write_text("t,u1\n" + "\n".join(f"{i},{i}" for i in range(30)) + "\n")
    sys_ = ["--system", SPEC, "--no-plot", "--out", str(tmp_path)]
    cases = [
        (frequency_response, sys_, "averaged"),
        (bifurcation, sys_ + ["--cxa"], "averaged"),
        (identify, sys_ + ["--data", str(scipy_csv)], "--fit"),
        (
            identify,
            sys_ + ["--data", str(scipy_csv), "--fit", "gamma", "--set-physical", "k13=1"],
            "apparatus",
        ),  # fmt: skip
        (identify, sys_ + ["--data", str(bad), "--fit", "gamma"], "not a state component"),
        (identify, sys_ + ["--data", str(scipy_csv), "--fit", "nope"], "unknown parameter"),
        (simulate, ["--system", SPEC, "--beam-speed", "30", "--out", str(tmp_path)], "apparatus"),
    ]
    for module, argv, fragment in cases:
        code, out, err = run_command(module, argv, capsys)
        assert code == 2 and out == "", (argv, err)
        assert fragment in err and len(err.strip().splitlines()) == 1, (argv, err)

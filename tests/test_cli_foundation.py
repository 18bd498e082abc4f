"""The params, magnet and orbit commands, run in-process as a user would run them."""

import json
import os

import numpy as np
import pytest
from helpers import run_command, run_module

from jaxosc import magnet, orbit, params


def test_params_json_keys(capsys):
    code, out, _ = run_command(params, ["--case", "B", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    keys = {
        "case",
        "omega_n",
        "mu",
        "p",
        "q",
        "kappa11",
        "kappa13",
        "kappa15",
        "kappa21",
        "kappa23",
        "kappa25",
        "zeta1",
        "zeta2",
        "sigma1",
        "sigma2",
        "alpha",
    }
    assert set(data) == keys
    assert data["case"] == "B" and data["mu"] == 1.0
    assert data["omega_n"] == pytest.approx(30.86, abs=5e-3)


def test_magnet_json(capsys, tmp_path):
    code, out, _ = run_command(magnet, ["--degree", "3", "--json", "--out", str(tmp_path)], capsys)
    assert code == 0
    data = json.loads(out)
    assert {"degree", "k1", "k3", "rms_error", "max_error"} <= set(data) and "k5" not in data
    assert (tmp_path / "magnet_fit.png").exists()


def test_orbit_case_b_periodic_point(capsys, tmp_path):
    # Paper Fig. 6: omega = 1.09 from (0.20, 0.98, 0.56, 0.045) is periodic.
    argv = [
        "--case",
        "B",
        "--omega",
        "1.09",
        "--ic",
        "0.20,0.98,0.56,0.045",
        "--json",
        "--out",
        str(tmp_path),
        "--no-plot",
    ]
    code, out, _ = run_command(orbit, argv, capsys)
    assert code == 0
    data = json.loads(out)
    for key in (
        "omega",
        "amplitude",
        "maxima_u1",
        "maxima_u2",
        "strobe",
        "motion",
        "period",
        "final_state",
    ):
        assert key in data
    assert data["motion"] == "periodic" and data["period"] == 1
    maxima = np.array(data["maxima_u1"])
    assert len(maxima) >= 45  # one per period over 50 periods
    assert np.ptp(maxima) < 1e-6  # one distinct local maximum
    assert len(data["strobe"]) == 50
    assert (tmp_path / "orbit_B_w1.09.npz").exists()


BAD = [
    (params, ["--case", "C"], "unknown case"),
    (params, ["--set", "mu=-1"], "mu"),
    (params, ["--set", "kappa99=1"], "unknown parameter"),
    (params, ["--set", "q=nan"], "finite"),
    (params, ["--bogus"], "unrecognized"),
    (magnet, ["--degree", "4"], "degree"),
    (magnet, ["--d", "-3"], "--d"),
    (orbit, ["--ic", "1,2,3"], "--ic"),
    (orbit, ["--ic", "1,2,x,4"], "--ic"),
    (orbit, ["--omega", "-1"], "--omega"),
    (orbit, ["--omega", "inf"], "--omega"),
    (orbit, ["--periods", "0"], "--periods"),
    (orbit, ["--steps-per-period", "1"], "--steps-per-period"),
    (orbit, ["--method", "euler"], "method"),
]


@pytest.mark.parametrize("module, argv, fragment", BAD)
def test_bad_input_exit_2_one_line(module, argv, fragment, capsys, tmp_path):
    code, out, err = run_command(module, argv + ["--out", str(tmp_path), "--no-plot"], capsys)
    assert code == 2
    assert out == ""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err
    assert fragment in lines[0]


def test_python_dash_m_jaxosc_dispatches_to_the_commands():

    run = lambda *argv: run_module(list(argv))  # noqa: E731

    front = run("jaxosc", "params", "--case", "B", "--json")
    direct = run("jaxosc.params", "--case", "B", "--json")
    assert front.returncode == 0 and json.loads(front.stdout) == json.loads(direct.stdout)
    bad = run("jaxosc", "bogus")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "unknown command 'bogus'" in bad.stderr


def test_package_names_are_the_declared_ones_and_resolve():
    """`jaxosc/__init__.py` lists each public name twice (the lazy table and the imports for
    type checkers): the two lists agree, and every name loads from its module."""
    import ast
    from pathlib import Path

    import jaxosc

    tree = ast.parse(Path(jaxosc.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If))  # `if TYPE_CHECKING:`
    declared = {a.asname or a.name for n in block.body for a in n.names}
    assert declared == set(jaxosc._LAZY)
    for name in sorted(declared):
        assert getattr(jaxosc, name) is not None
    assert "integrate" in dir(jaxosc) and jaxosc.model.case_params is jaxosc.case_params


def test_help_into_a_closed_pipe_is_quiet():
    """`jaxosc --help | head -0`: the reader is gone before the usage text is written; the
    command ends without a traceback (status 141, as every command on a closed stdout)."""
    import subprocess
    import sys

    reader, writer = os.pipe()
    os.close(reader)  # nobody reads
    try:
        done = subprocess.run(
            [sys.executable, "-m", "jaxosc", "--help"],
            stdout=writer,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(writer)
    assert "Traceback" not in done.stderr and done.stderr.strip() == "", done.stderr
    assert done.returncode == 141

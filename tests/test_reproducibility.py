"""Reproducibility: data files record what made them, and the same command gives the same bits.

Every data file a command writes must carry the parameters, the settings, the jaxosc and JAX
versions and the device; running the same command twice on the same machine must give
bit-identical arrays (and, for the synthetic measurements, the identical CSV file).
"""

import json

import jax
import numpy as np
import pytest
from helpers import run_command

import jaxosc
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
from jaxosc.inverse._measurements import read_time_series
from jaxosc.io._results import load_data
from jaxosc.model._params import PARAM_NAMES

TINY = ["--transient", "0", "--periods", "2", "--steps-per-period", "8", "--no-plot"]
RUNS = {
    "orbit": (orbit, ["--case", "B", "--no-lyapunov", "--lle-periods", "0", *TINY]),
    "sweep": (sweep, ["--points", "3", "--chunk", "2", *TINY]),
    "bifurcation": (bifurcation, ["--points", "3", *TINY]),
    "bifurcation-brute": (bifurcation, ["--mode", "brute", "--points", "3", *TINY]),
    "lyapunov": (lyapunov, ["--spectrum", *TINY]),
    "lyapunov-map": (lyapunov, ["--map", "omega=1:1.1:2,q=0.1:0.2:2", *TINY]),
    "basins": (
        basins,
        [
            "--grid",
            "3",
            "--lle-periods",
            "0",
            "--transient",
            "0",
            "--periods",
            "6",
            "--steps-per-period",
            "8",
            "--no-plot",
        ],
    ),
    "frequency_response": (
        frequency_response,
        ["--omega-min", "1.0", "--omega-max", "1.05", "--max-step", "0.2", "--no-plot"],
    ),
    "floquet": (floquet, ["--steps-per-period", "16", "--no-plot"]),
}
# Run-to-run bookkeeping that is allowed to differ: wall-clock times and where files went.
VOLATILE = {"elapsed_s", "files", "argv"}


def run(module, argv, out):
    code, stdout, stderr = run_command(module, [*argv, "--out", str(out), "--json"])
    assert code == 0, stderr
    return json.loads(stdout)


def strip(obj):
    """`obj` without the volatile keys, at any depth (and `--out` paths in the settings)."""
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if k not in VOLATILE and k != "out"}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def check_metadata(meta: dict) -> None:
    env = meta["environment"]
    assert env["jaxosc"] == jaxosc.__version__ and env["jax"] == jax.__version__
    assert env["devices"] == [str(d) for d in jax.local_devices()] and env["platform"]
    assert env["x64"] is True
    params = meta.get("params") or meta.get("physical")
    assert isinstance(params, dict)
    if "params" in meta:
        assert set(PARAM_NAMES) <= set(params) and {"friction", "spring"} <= set(params)
    assert isinstance(meta["settings"], dict) and meta["settings"]
    assert meta["command"]


SLOW_RUNS = {"floquet", "frequency_response"}  # the same property as the other commands'


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_RUNS else n for n in sorted(RUNS)],
)
def test_data_files_record_their_making_and_repeat_bit_for_bit(name, tmp_path):
    module, argv = RUNS[name]
    first = run(module, argv, tmp_path / "a")
    second = run(module, argv, tmp_path / "b")
    data = [f for f in first["files"] if f.endswith(".npz")]
    assert len(data) == 1
    arrays_a, meta_a = load_data(data[0])
    arrays_b, meta_b = load_data(data[0].replace(str(tmp_path / "a"), str(tmp_path / "b")))
    check_metadata(meta_a)
    assert sorted(arrays_a) == sorted(arrays_b)
    for key in arrays_a:
        a, b = arrays_a[key], arrays_b[key]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), key
    assert any(
        np.issubdtype(a.dtype, np.floating) and a.dtype.itemsize == 8 for a in arrays_a.values()
    )  # float64 results
    assert strip(meta_a) == strip(meta_b)
    assert strip(first) == strip(second)


def test_synthetic_measurements_repeat_and_record_their_making(tmp_path):
    argv = [
        "--case",
        "B",
        "--beam-speed",
        "33.3",
        "--duration",
        "0.3",
        "--rate",
        "100",
        "--noise",
        "0.02",
        "--seed",
        "5",
        "--method",
        "rk4",
        "--steps-per-period",
        "16",
    ]
    first = run(simulate, argv, tmp_path / "a.csv")
    run(simulate, argv, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    meta = read_time_series(first["files"][0]).meta
    assert meta["environment"]["jaxosc"] == jaxosc.__version__
    assert meta["environment"]["jax"] == jax.__version__ and meta["environment"]["devices"]
    assert meta["case"] == "B" and meta["true"]["k13"] > 0
    # A different seed is a different record: the seed is really what fixes the noise.
    run(simulate, [*argv[:-5], "6", *argv[-4:]], tmp_path / "c.csv")
    assert (tmp_path / "a.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()


@pytest.mark.slow
def test_identification_repeats_bit_for_bit(tmp_path):
    data = tmp_path / "m.csv"
    run(
        simulate,
        [
            "--case",
            "B",
            "--beam-speed",
            "33.3",
            "--duration",
            "1.0",
            "--rate",
            "100",
            "--seed",
            "1",
        ],
        data,
    )
    argv = ["--data", str(data), "--case", "B", "--fit", "k13,T", "--max-steps", "5", "--no-plot"]
    first = run(identify, argv, tmp_path / "a")
    second = run(identify, argv, tmp_path / "b")
    a, meta = load_data(tmp_path / "a" / "identify.npz")
    b, _ = load_data(tmp_path / "b" / "identify.npz")
    check_metadata(meta)
    assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert first["estimates"] == second["estimates"]

"""Hostile input to every command: exit 0 or 2, never a traceback, never a partial output file.

Each command runs in-process (`module.main(argv)`) from a tiny valid command line (a few steps
per period, two grid points) with random and hostile values swapped in for some of its flags:
NaN, infinities, overflowing numbers, negative and zero sizes, malformed lists, unknown names,
junk tokens, unwritable output directories, malformed data files. The promises checked are the
command-line contract's (docs/cli.md): exit status 0 or 2; status 2 prints exactly one line
(`error: ...`) on stderr, nothing on stdout, and leaves no file behind in `--out`; status 0
leaves only complete result files (no temporaries, no checkpoint directory) and, with
`--json`, exactly one JSON object on stdout. Size flags take either their tiny valid value or
an invalid one, so every valid example stays fast. The `slow` variant runs more examples and
also draws the other spring and friction laws and the adaptive solvers.
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import run_command, run_module
from hypothesis import HealthCheck, event, given, settings, strategies as st

from jaxosc import (
    attractors,
    basins,
    bifurcation,
    floquet,
    frequency_response,
    harmonic_balance,
    identify,
    lyapunov,
    magnet,
    orbit,
    params,
    simulate,
    stability_chart,
    sweep,
)
from jaxosc.cli._common import COMMANDS
from jaxosc.io._results import load_data
from jaxosc.model._params import PARAM_NAMES

MODULES = {
    m.__name__.rsplit(".", 1)[-1]: m
    for m in (
        params,
        magnet,
        orbit,
        sweep,
        bifurcation,
        lyapunov,
        basins,
        attractors,
        frequency_response,
        harmonic_balance,
        floquet,
        simulate,
        identify,
        stability_chart,
    )
}

# -- value strategies ------------------------------------------------------------------------

HOSTILE = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "+inf",
    "1e400",
    "-1e400",
    "0",
    "-0",
    "-1",
    "1e-320",
    "1e300",
    "-1e300",
    "x",
    "",
    " ",
    "1,2",
    "0x10",
    "1e",
    "--",
    "∞",
    "1.0.0",
    "None",
    "\x00",
]
BAD_INTS = ["-1", "0", "x", "1.5", "nan", "", "1e3", "-0", "2,2", " "]


def numbers():
    """Any number-like text: hostile spellings, every float (repr), short random text."""
    return st.one_of(
        st.sampled_from(HOSTILE),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.text(max_size=5),
    )


def bounded(lo, hi):
    """Hostile text or a valid float in [lo, hi] (keeps the work of valid examples small)."""
    return st.one_of(st.sampled_from(HOSTILE), st.floats(lo, hi).map(repr))


def size(valid: str):
    """A size flag: its tiny valid value or an invalid one (negative, zero, not an integer)."""
    return st.sampled_from(BAD_INTS + [valid, valid])


def states():
    """`--ic` text: malformed lists, and 4 finite values from tiny to enormous."""
    big = st.one_of(st.floats(-10.0, 10.0), st.sampled_from([1e300, -1e300, 1e-300, 1e10]))
    return st.one_of(
        st.lists(numbers(), min_size=0, max_size=5).map(",".join),
        st.lists(big, min_size=4, max_size=4).map(lambda v: ",".join(map(repr, v))),
    )


def assignments():
    """`--set NAME=VALUE` text with real, misspelt and empty names."""
    names = st.sampled_from(PARAM_NAMES + ("kappa11", "zeta9", "", "MU", " mu", "omega=1"))
    values = st.one_of(numbers(), st.floats(-1e3, 1e3).map(repr))
    return st.one_of(st.tuples(names, values).map(lambda t: f"{t[0]}={t[1]}"), st.text(max_size=6))


def choices(*valid):
    return st.sampled_from(list(valid) + ["bogus", "", "RK4", "none "])


CASES = st.sampled_from(["A", "B", "b", " a", "C", "", "AB", "1"])
JUNK = st.sampled_from(
    ["--bogus", "-x", "--", "--json=1", "--ic", "--set", "--case", "---", "extra", "--out"]
)


def common(*, time_domain=True, slow=False):
    """Strategies for the flags every analysis command takes (docs/cli.md)."""
    flags = {
        "--case": CASES,
        "--set": assignments(),
        "--spring": choices("poly", *(["rational"] if slow else [])),
        "--friction-law": choices("smooth", *(["tanh", "none"] if slow else [])),
    }
    if time_domain:
        flags["--ic"] = states()
        flags["--method"] = choices("rk4", *(["rk8", "tsit5"] if slow else []))
    return flags


# -- the commands: a tiny valid command line and the flags to perturb -------------------------


def spec(name: str, slow: bool = False):
    """`(base argv, {flag: strategy})` of one command."""
    c = common(slow=slow)
    if name == "params":
        return [], common(time_domain=False, slow=slow)
    if name == "magnet":
        return ["--samples", "5"], {
            "--degree": st.sampled_from(["3", "5", "4", "x", ""]),
            "--F-MO": numbers(),
            "--d": numbers(),
            "--delta": numbers(),
            "--samples": size("5"),
        }
    if name == "orbit":
        return (
            [
                "--transient",
                "0",
                "--periods",
                "2",
                "--steps-per-period",
                "8",
                "--no-lyapunov",
                "--lle-periods",
                "0",
            ],
            {
                **c,
                "--omega": numbers(),
                "--transient": size("0"),
                "--periods": size("2"),
                "--steps-per-period": size("8"),
                "--lle-periods": size("0"),
                "--lle-steps-per-period": size("4"),
            },
        )
    if name == "sweep":
        return (
            ["--points", "2", "--transient", "0", "--periods", "1", "--steps-per-period", "8"],
            {
                **c,
                "--omega-min": numbers(),
                "--omega-max": numbers(),
                "--points": size("2"),
                "--transient": size("0"),
                "--periods": size("1"),
                "--steps-per-period": size("8"),
                "--chunk": size("1"),
                "--direction": choices("up", "both"),
            },
        )
    if name == "bifurcation":
        return (
            [
                "--points",
                "2",
                "--transient",
                "0",
                "--periods",
                "2",
                "--steps-per-period",
                "8",
                "--no-lyapunov",
            ],
            {
                **c,
                "--mode": choices("sweep", "brute"),
                "--omega-start": numbers(),
                "--omega-up": numbers(),
                "--omega-down": numbers(),
                "--omega-min": numbers(),
                "--omega-max": numbers(),
                "--points": size("2"),
                "--transient": size("0"),
                "--periods": size("2"),
                "--steps-per-period": size("8"),
                "--maxima": size("8"),
                "--chunk": size("1"),
            },
        )
    if name == "lyapunov":
        count = st.sampled_from(["2", "2", "0", "-1", "x", ""])
        pname = st.sampled_from(("omega", "q", "mu", "zeta1", "alpha", "kappa99", ""))
        axis = st.tuples(pname, numbers(), numbers(), count).map(
            lambda t: f"{t[0]}={t[1]}:{t[2]}:{t[3]}"
        )
        maps = st.one_of(
            st.lists(axis, min_size=0, max_size=3).map(",".join),
            st.tuples(st.floats(0.5, 2.0), st.floats(0.0, 1e3)).map(
                lambda t: f"omega={t[0]!r}:{t[0] + 0.1!r}:2,q=0.1:{t[1]!r}:2"
            ),
            st.text(max_size=8),
        )
        return (
            ["--transient", "0", "--periods", "2", "--steps-per-period", "8"],
            {
                **c,
                "--omega": numbers(),
                "--transient": size("0"),
                "--periods": size("2"),
                "--steps-per-period": size("8"),
                "--map": maps,
                "--chunk": size("2000"),
                "--rest-tol": numbers(),
                "--chaos-tol": numbers(),
                "--max-period": size("3"),
            },
        )
    if name == "basins":
        grids = st.sampled_from(["2", "2", "0", "1", "-3", "2,x", "2,2,2", "", "x", "1e3", "2.5"])
        ranges = st.one_of(
            st.sampled_from(
                [
                    "0,1e6",
                    "-1e300,1e300",
                    "1,1",
                    "2,1",
                    "nan,1",
                    "-inf,1",
                    "1,2,3",
                    "a,b",
                    "0,1,2,3",
                    "",
                ]
            ),
            st.lists(numbers(), max_size=4).map(",".join),
        )
        planes = st.sampled_from(["u1,u2", "v1,v2", "u1,u1", "u1", "x,y", "", "u1,u2,v1"])
        return (
            [
                "--grid",
                "2",
                "--transient",
                "0",
                "--periods",
                "6",
                "--lle-periods",
                "0",
                "--steps-per-period",
                "8",
            ],
            {
                **c,
                "--omega": numbers(),
                "--grid": grids,
                "--range": ranges,
                "--plane": planes,
                "--transient": size("0"),
                "--periods": size("6"),
                "--lle-periods": size("0"),
                "--steps-per-period": size("8"),
                "--chunk-rows": size("1"),
                "--cluster-tol": numbers(),
                "--periodic-tol": numbers(),
                "--neutral-tol": numbers(),
            },
        )
    if name == "attractors":
        swept = st.sampled_from(["omega", "q", "omega,q", "omega,omega", "x", "", "a,b,c"])
        ranges = st.one_of(
            st.sampled_from(["1.0,1.1", "1.1,1.0", "nan,1", "1", "1,2,3", "0,1e6", ""]),
            st.lists(numbers(), max_size=4).map(",".join),
        )
        return (
            [
                "--range",
                "1.0,1.1",
                "--steps",
                "2",
                "--grid",
                "2",
                "--transient",
                "0",
                "--periods",
                "6",
                "--lle-periods",
                "0",
                "--steps-per-period",
                "8",
                "--seed-rounds",
                "0",
            ],
            {
                **c,
                "--param": swept,
                "--range": ranges,
                "--steps": st.sampled_from(["2", "0", "-1", "x", "2,2", "1e3", ""]),
                "--grid": st.sampled_from(["2", "1", "0", "2,x", "2,2,2", ""]),
                "--region": ranges,
                "--reference": ranges,
                "--transient": size("0"),
                "--periods": size("6"),
                "--match-tol": numbers(),
                "--cluster-tol": numbers(),
                "--seed-rounds": size("0"),
            },
        )
    if name == "frequency_response":
        return (
            ["--omega-min", "1.0", "--omega-max", "1.05", "--max-step", "0.2"],
            {
                **c,
                "--omega-min": bounded(0.9, 1.05),
                "--omega-max": bounded(1.0, 1.2),
                "--max-step": bounded(0.05, 0.2),
                "--zoom": st.lists(numbers(), max_size=3).map(",".join),
                "--sweep-range": st.lists(numbers(), max_size=3).map(",".join),
                "--ic-omega": numbers(),
                "--points": size("2"),
                "--transient": size("0"),
                "--steps-per-period": size("8"),
                "--check-samples": size("1"),
                "--friction-average": choices("sign"),
            },
        )
    if name == "stability_chart":
        planes = st.sampled_from(["omega,q", "q,omega", "omega,omega", "omega", "x,q", ""])
        ranges = st.one_of(
            st.sampled_from(["1.25,1.3,0.45,0.5", "1.3,1.25,0,1", "nan,1,0,1", "1,2,3", ""]),
            st.lists(numbers(), max_size=5).map(",".join),
        )
        return (
            ["--no-orbits", "--no-cxa", "--no-plot", "--range", "1.25,1.3,0.45,0.5"],
            {
                **c,
                "--plane": planes,
                "--range": ranges,
                "--periods": size("2"),
                "--max-points": size("2"),
            },
        )
    if name == "harmonic_balance":
        return (
            [
                "--harmonics",
                "1",
                "--samples",
                "16",
                "--omega-min",
                "1.25",
                "--omega-max",
                "1.3",
                "--max-step",
                "0.2",
                "--multiplier-tol",
                "0",
            ],
            {
                **common(time_domain=False),
                "--multiplier-tol": numbers(),
                "--harmonics": size("1"),
                "--samples": size("16"),
                "--omega-min": bounded(1.2, 1.3),
                "--omega-max": bounded(1.25, 1.4),
            },
        )
    if name == "floquet":
        return (
            ["--steps-per-period", "16", "--multiplier-tol", "0"],
            {
                **c,
                "--multiplier-tol": numbers(),
                "--omega": numbers(),
                "--period": size("1"),
                "--phase": numbers(),
                "--settle": size("0"),
                "--steps-per-period": size("16"),
                "--max-points": size("2"),
                "--max-step": numbers(),
                "--switch-depth": size("0"),
                "--cxa-points": size("2"),
            },
        )
    if name == "simulate":
        return (
            [
                "--beam-speed",
                "33",
                "--duration",
                "0.05",
                "--rate",
                "100",
                "--method",
                "rk4",
                "--steps-per-period",
                "8",
            ],
            {
                **c,
                "--beam-speed": bounded(1.0, 1e4),
                "--duration": bounded(0.02, 0.2),
                "--rate": bounded(20.0, 400.0),
                "--noise": numbers(),
                "--seed": st.sampled_from(["-1", "x", "1.5", "", "0", "7"]),
                "--set-physical": assignments().map(lambda s: s.replace("mu", "m1")),
                "--steps-per-period": size("8"),
                "--sweep": st.lists(numbers(), max_size=4).map(":".join),
            },
        )
    if name == "identify":
        return (
            [
                "--beam-speed",
                "33",
                "--max-steps",
                "1",
                "--steps-per-period",
                "8",
                "--segments",
                "1",
            ],
            {
                **c,
                "--beam-speed": numbers(),
                "--fit": st.sampled_from(["k13", "k13,k13", "k99", "", "T,c,k11", "x,,y"]),
                "--start": assignments(),
                "--segments": size("1"),
                "--weights": st.lists(numbers(), max_size=3).map(",".join),
                "--max-steps": size("1"),
                "--steps-per-period": size("8"),
            },
        )
    raise AssertionError(name)


def data_files():
    """Contents of a malformed measurement file: random bytes, wrong headers, bad cells."""
    rows = st.lists(st.lists(numbers(), max_size=4).map(",".join), max_size=25)
    header = st.sampled_from(["t,x1,x2", "Omega,amp1,amp2,direction", "t,x1", "a,b,c", "", "#"])
    return st.one_of(
        st.binary(max_size=120),
        st.tuples(header, rows).map(lambda t: ("\n".join([t[0], *t[1]]) + "\n").encode()),
    )


# -- running and checking ---------------------------------------------------------------------


def run(name: str, argv: list[str]):
    """`main(argv)` of a command in-process: `(status, stdout, stderr, warnings)`."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, out, err = run_command(MODULES[name], argv)
    return code, out, err, caught


def check(name, argv, code, out, err, caught, outdir: Path, json_flag: bool):
    """The promises of docs/cli.md for one run (see the module docstring)."""
    why = f"{name} {argv!r} -> {code}\nstderr: {err[-2000:]}"
    assert code in (0, 2), why
    assert "Traceback" not in err, why
    files = [p for p in outdir.rglob("*") if p.is_file()] if outdir.exists() else []
    hidden = [p for p in outdir.rglob(".*")] if outdir.exists() else []
    assert not hidden, f"temporary or checkpoint files left behind: {hidden}\n{why}"
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), why
        assert out == "", why
        assert not files, f"status 2 left files behind: {files}\n{why}"
        shown = [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
        assert not shown, f"warnings printed before the error line: {shown}\n{why}"
        return
    if json_flag:
        assert out.count("\n") == 1, why
        payload = json.loads(out)
        assert isinstance(payload, dict), why
        for path in payload.get("files", []):  # written, or written through (a device, a pipe)
            assert Path(path).is_file() or Path(path).is_char_device() or Path(path).is_fifo(), why
    for path in files:
        if path.suffix == ".npz":
            arrays, meta = load_data(path)
            assert "environment" in meta and arrays, why
        else:
            assert path.stat().st_size > 0, why


def build(draw, name: str, slow: bool, tmp: Path):
    """Draw one hostile command line for `name`; returns `(argv, outdir, json_flag)`."""
    base, flags = spec(name, slow)
    argv = list(base)
    chosen = draw(st.lists(st.sampled_from(sorted(flags)), min_size=0, max_size=3, unique=True))
    for flag in chosen:
        argv.append(f"{flag}={draw(flags[flag])}")  # `=`: values like "-inf" stay values
    if draw(st.booleans()) and name not in ("params", "magnet"):
        argv.append("--no-friction")
    argv += draw(st.lists(JUNK, max_size=1)) if draw(st.integers(0, 9)) == 0 else []
    outdir = tmp / "out"
    target = draw(st.sampled_from(["good"] * 6 + ["file", "under-file", "devnull"]))
    (tmp / "plain").write_text("not a directory\n")
    where = {
        "good": outdir,
        "file": tmp / "plain",
        "under-file": tmp / "plain" / "sub",
        "devnull": Path("/dev/null"),
    }[target]
    if name == "simulate":
        where = where / "m.csv" if target == "good" else where
    if name == "identify":
        kind = draw(st.sampled_from(["file", "file", "missing", "directory"]))
        data = {"file": tmp / "data.csv", "missing": tmp / "none.csv", "directory": tmp}[kind]
        if kind == "file":
            data.write_bytes(draw(data_files()))
        argv += ["--data", str(data)]
    argv += ["--out", str(where)]
    json_flag = draw(st.booleans())
    if json_flag:
        argv.append("--json")
    if name != "params" and (not slow or draw(st.booleans())):
        argv.append("--no-plot")
    return argv, outdir, json_flag


FAST = settings(
    max_examples=4,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
SLOW = settings(
    max_examples=120,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _exercise(name, data, slow, tmp_root):
    import tempfile

    with tempfile.TemporaryDirectory(dir=tmp_root) as tmp:
        argv, outdir, json_flag = build(data.draw, name, slow, Path(tmp))
        code, out, err, caught = run(name, argv)
        event(f"exit status {code}")
        check(name, argv, code, out, err, caught, outdir, json_flag)


def test_every_command_is_covered():
    assert sorted(MODULES) == sorted(COMMANDS)


@pytest.mark.parametrize("name", sorted(MODULES))
@FAST
@given(data=st.data())
def test_hostile_arguments(name, data, tmp_path_factory):
    _exercise(name, data, False, tmp_path_factory.getbasetemp())


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MODULES))
@SLOW
@given(data=st.data())
def test_hostile_arguments_many(name, data, tmp_path_factory):
    _exercise(name, data, True, tmp_path_factory.getbasetemp())


# -- fixed hostile cases that once failed, and the health of batches ---------------------------


@pytest.mark.parametrize(
    ("name", "argv", "words"),
    [
        ("magnet", ["--delta", "1e308", "--no-plot"], "overflows"),
        ("magnet", ["--samples", "1000000000000", "--no-plot"], "fewer --samples"),
        ("simulate", ["--beam-speed", "33", "--seed", "-1"], "--seed"),
        ("simulate", ["--beam-speed", "33", "--duration", "1e300"], "samples"),
        (
            "simulate",
            ["--beam-speed", "1e300", "--duration", "0.05", "--method", "rk4"],
            "integration steps",
        ),
        ("frequency_response", ["--sweep-range", "1,0.5", "--compare-rk"], "--sweep-range"),
        ("orbit", ["--out", "/dev/null/x"], "not writable"),
        ("simulate", ["--beam-speed", "33", "--out", "/dev/null/m.csv"], "cannot"),
        ("bifurcation", ["--omega-start", "1.2", "--omega-up", "1.1"], "--omega-down <"),
        (
            "bifurcation",
            ["--omega-start", "1.2", "--omega-up", "1.2", "--omega-down", "1.2"],
            "--omega-down <",
        ),
        ("orbit", ["--omega", "1.1", "--set", "omega=2"], "conflicts"),
        ("magnet", ["--delta", "1e-300", "--no-plot"], "not finite"),
        ("orbit", ["--steps-per-period", "1000000000000"], "--max-work"),
        ("bifurcation", ["--mode", "brute", "--points", "100000000"], "--max-work"),
        ("identify", ["--data", "/dev/zero", "--fit", "k13"], "larger than the limit"),
    ],
)
def test_regressions_exit_2_before_any_work(name, argv, words, tmp_path):
    if "--out" not in argv:
        argv = argv + ["--out", str(tmp_path / ("m.csv" if name == "simulate" else "o"))]
    code, out, err, _ = run(name, argv)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and words in lines[0], err
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_unreadable_data_file_is_an_input_error(tmp_path):
    from jaxosc._errors import InputError

    for content in (b"", b"PK\x03\x04 truncated zip", b"\x93NUMPY garbage", b"plain text"):
        path = tmp_path / "bad.npz"
        path.write_bytes(content)
        with pytest.raises(InputError, match="cannot read data file"):
            load_data(path)
    with pytest.raises(InputError, match="cannot read data file"):
        load_data(tmp_path / "missing.npz")


def test_failed_command_leaves_no_half_set_of_outputs(tmp_path, monkeypatch):
    # The data file is written, then the figure fails: the data file must go too.
    import jaxosc.plots

    def broken(*args, **kwargs):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(jaxosc.plots, "plot_orbit", broken)
    argv = [
        "--transient",
        "0",
        "--periods",
        "2",
        "--steps-per-period",
        "8",
        "--no-lyapunov",
        "--lle-periods",
        "0",
        "--out",
        str(tmp_path),
    ]
    code, out, err, _ = run("orbit", argv)
    assert code == 1 and "figure failed" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


def _json(name, argv, tmp_path):
    code, out, err, _ = run(name, argv + ["--out", str(tmp_path), "--json"])
    assert code == 0, err
    return json.loads(out)


def test_sweep_counts_and_excludes_failed_steps(tmp_path):
    # From u1 = 1e3 the state leaves the bound |u| < 100 at once: every step of both sweeps is
    # flagged, counted, its amplitude null, and the figure still drawn.
    argv = [
        "--points",
        "3",
        "--transient",
        "0",
        "--periods",
        "1",
        "--steps-per-period",
        "8",
        "--ic",
        "1e3,0,0,0",
    ]
    payload = _json("sweep", argv, tmp_path)
    for d in ("up", "down"):
        assert (
            payload[d]["status_counts"]["diverged"] + payload[d]["status_counts"]["nonfinite"] == 3
        )
        assert payload[d]["amplitude_u1"] == [None] * 3
    assert any(f.endswith(".png") for f in payload["files"])


def test_one_diverging_point_does_not_poison_a_map(tmp_path):
    # q = 1e3 makes the parametric stiffness explode; q = 0.1 is the paper's regime.
    payload = _json(
        "lyapunov",
        [
            "--transient",
            "0",
            "--periods",
            "4",
            "--steps-per-period",
            "16",
            "--map",
            "omega=1.1:1.2:2,q=0.1:1e3:2",
        ],
        tmp_path,
    )
    lle = np.array(payload["map"]["lle"], dtype=float)
    assert payload["diverged"] == 2
    assert np.all(np.isfinite(lle[:, 0])) and np.all(np.isnan(lle[:, 1]))


def test_one_diverging_initial_state_does_not_poison_basins(tmp_path):
    # Grid 0 and 1e6 on each axis: the states with a component at 1e6 diverge, the origin rests.
    payload = _json(
        "basins",
        [
            "--grid",
            "2",
            "--range",
            "0,1e6",
            "--transient",
            "2",
            "--periods",
            "6",
            "--lle-periods",
            "0",
            "--steps-per-period",
            "8",
        ],
        tmp_path,
    )
    by_motion = {a["motion"]: a for a in payload["attractors"]}
    assert by_motion["diverged"]["count"] == 3
    assert by_motion["rest"]["count"] == 1 and by_motion["rest"]["fraction"] == 0.25


def test_brute_force_diagram_flags_the_bad_frequency(tmp_path):
    # omega = 1e-3 gives a step of 2 pi / (1e-3 * 8) in tau: the RK4 step is unstable and the
    # trajectory is flagged; the other frequency is unaffected.
    payload = _json(
        "bifurcation",
        [
            "--mode",
            "brute",
            "--omega-min",
            "1e-3",
            "--omega-max",
            "1.15",
            "--points",
            "2",
            "--transient",
            "0",
            "--periods",
            "2",
            "--steps-per-period",
            "8",
            "--no-lyapunov",
        ],
        tmp_path,
    )
    status = payload["brute"]["status"]
    assert status[0] in ("diverged", "nonfinite") and status[1] == "ok"
    assert payload["brute"]["summary"]["status"]["ok"] == 1
    assert all(np.isfinite(payload["brute"]["u1_max"][1]))


def test_lyapunov_figure_of_a_diverged_trajectory(tmp_path):
    payload = _json(
        "lyapunov",
        ["--transient", "0", "--periods", "2", "--steps-per-period", "8", "--ic", "1e10,0,0,0"],
        tmp_path,
    )
    assert payload["status"] in ("diverged", "nonfinite") and payload["lle"] is None
    assert any(f.endswith(".png") for f in payload["files"])


def test_a_real_process_prints_one_line_and_no_warnings(tmp_path):
    # In a terminal, numerical warnings would be printed before the error line: there are none.
    import subprocess
    import sys

    for argv in (
        ["magnet", "--delta", "1e308", "--no-plot"],
        ["sweep", "--ic", "1,2,nan,4", "--out", str(tmp_path)],
        ["lyapunov", "--map=omega=-inf:1:2,q=0:1:2", "--out", str(tmp_path)],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", f"jaxosc.{argv[0]}", *argv[1:]],
            capture_output=True,
            text=True,
            cwd=tmp_path,
        )
        assert proc.returncode == 2 and proc.stdout == "", proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not list(tmp_path.iterdir())


def test_csv_with_a_byte_order_mark_and_plain_numbers_in_messages(tmp_path):
    from jaxosc import read_time_series
    from jaxosc._errors import InputError

    rows = "".join(f"{0.01 * i:.2f},{1e-3 * i:.3e},0\n" for i in range(30))
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + ("t,x1,x2\n" + rows).encode())
    data = read_time_series(path)  # the header is read without the invisible mark
    assert data.t.size == 30 and data.t[1] == 0.01
    path.write_text("t,x1,x2\n" + rows.replace("0.20,", "0.18,"))
    with pytest.raises(InputError) as err:
        read_time_series(path)
    assert "t = 0.18 after 0.19" in str(err.value) and "np." not in str(err.value)


@pytest.mark.parametrize(
    "call",
    [
        lambda j: j.integrate("notparams", np.zeros(4), transient=1, periods=2),
        lambda j: j.case_params("A", omega="abc"),
        lambda j: j.case_params("A").replace(omega=1 + 1j),
        lambda j: j.integrate(
            j.case_params("A").replace(omega=np.array([1.0, 1.1, 1.2])),
            np.zeros((2, 4)),
            transient=1,
            periods=2,
        ),
    ],
)
def test_library_misuse_raises_input_error(call):
    import jaxosc
    from jaxosc._errors import InputError

    with pytest.raises(InputError) as err:
        call(jaxosc)
    assert len(str(err.value).splitlines()) == 1 and "np." not in str(err.value)


@pytest.mark.parametrize(
    "name, value",
    [
        ("JAXOSC_DEBUG", "yes"),
        ("JAXOSC_DEBUG", "2"),
        ("JAXOSC_PROGRESS", "true"),
        ("JAXOSC_TIMINGS", "maybe"),
        ("JAXOSC_STALL_WARN", "-5"),
    ],
)
def test_a_bad_jaxosc_variable_is_one_line_and_status_2(name, value):
    proc = run_module(["jaxosc.params", "--case", "A"], env={name: value}, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"error: {name} must be") and repr(value) in line


def test_debug_0_is_off():
    proc = run_module(["jaxosc.params", "--case", "Q"], env={"JAXOSC_DEBUG": "0"}, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_bad_xla_flags_value_is_one_line_and_status_2(tmp_path):
    def info(flags):  # `info` starts JAX's backend and compiles nothing
        env = {"XLA_FLAGS": flags, "JAXOSC_CACHE_DIR": str(tmp_path / "cache")}
        return run_module(["jaxosc", "info"], env=env, timeout=180)

    for flags, words in (
        ("--xla_force_host_platform_device_count=abc", "Couldn't interpret value abc"),
        ("--xla_no_such_flag=1", "Unknown flag"),
    ):
        proc = info(flags)
        assert proc.returncode == 2 and proc.stdout == "", proc.stderr
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("error: XLA_FLAGS=") and words in line
    assert info("--xla_cpu_enable_fast_min_max=false").returncode == 0
    assert len(list((tmp_path / "cache" / "xla-flags-ok").iterdir())) == 1


def _library_calls():
    import jax.numpy as jnp

    import jaxosc

    p = jaxosc.case_params("B")
    return [
        ("frequency_sweep", lambda: jaxosc.frequency_sweep(p, jnp.zeros((3, 4)), jnp.ones((2, 5)))),
        ("steady_state", lambda: jaxosc.steady_state(p, "x")),
        ("to_nondimensional", lambda: jaxosc.to_nondimensional("x")),
        ("grid -1", lambda: jaxosc.basins_of_attraction(p, grid=-1)),
        ("grid ab", lambda: jaxosc.basins_of_attraction(p, grid="ab")),
        ("grid 2.5", lambda: jaxosc.basins_of_attraction(p, grid=(2.5, 3))),
        ("classify x", lambda: jaxosc.classify_motion("x")),
        ("classify ones(3)", lambda: jaxosc.classify_motion(np.ones(3))),
        ("classify_motions", lambda: jaxosc.classify_motions(np.ones((2, 3)))),
        ("attractors param", lambda: jaxosc.continue_attractors(p, "bogus", [1.0])),
        ("attractors values", lambda: jaxosc.continue_attractors(p, "omega", [np.nan])),
        ("attractors tol", lambda: jaxosc.continue_attractors(p, "omega", [1], match_tol=-1)),
        ("attractors grid", lambda: jaxosc.continue_attractors(p, "omega", [1.0], grid=-1)),
        ("integrity shape", lambda: jaxosc.integrity_factor(np.ones((2, 3)), ([0, 1],) * 2, 1)),
    ]


@pytest.mark.parametrize("index", range(14))
def test_public_functions_refuse_bad_arguments_with_one_line(index):
    from jaxosc._errors import InputError

    name, call = _library_calls()[index]
    with pytest.raises(InputError) as err:
        call()
    assert len(str(err.value).splitlines()) == 1, name


def test_the_package_lists_its_public_names():
    import jaxosc

    assert "frequency_sweep" in jaxosc.__all__ and "__version__" in jaxosc.__all__
    for name in jaxosc.__all__:
        assert getattr(jaxosc, name) is not None, name


@pytest.mark.parametrize("name", ["frequency_response", "harmonic_balance"])
def test_an_overflowing_frequency_range_finds_nothing_instead_of_failing(name, tmp_path):
    # the determinant of the trivial state overflows to inf/NaN at ω ~ 1e300: no sign change
    argv = ["--case", "A", "--no-friction", "--omega-min", "1.25", "--omega-max", "1e300"]
    argv += ["--no-plot", "--json", "--out", str(tmp_path)]
    if name == "harmonic_balance":
        argv += ["--harmonics", "1", "--samples", "16"]
    code, out, err, _ = run(name, argv)
    assert code == 0, err
    assert json.loads(out)["branches"] == []

"""Checkpoint and resume: an interrupted long run continues to the identical result.

A real sweep runs as `python -m jaxosc.sweep` in a subprocess; it is stopped with SIGINT (Ctrl-C:
a clean exit 130 naming the kept checkpoint), rerun, killed with SIGKILL (`kill -9`) after more
chunks are on disk, and rerun to the end. Its data file must equal, bit for bit, that of the
same command run uninterrupted. In-process, every long command (sweep, bifurcation in both
modes, basins, the LLE map) is interrupted after its first chunk and resumed, and a changed
command line must not pick up the stale chunks of another.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import AT_A_TERMINAL, run_command

import jaxosc.io._checkpoint as checkpoint_module
from jaxosc import attractors, basins, bifurcation, identify, lyapunov, simulate, sweep
from jaxosc.io._results import load_data

# One chunk per frequency step; each step is 400 periods x 200 RK4 steps for 2 trajectories
# (~0.1 s on one core), long enough to interrupt between chunks, short enough to rerun. The up
# sweep from the paper's state rides the large-amplitude branch of case A (a1 from 0.74 to 1.04).
LONG_SWEEP = [
    "--case",
    "A",
    "--omega-min",
    "1.15",
    "--omega-max",
    "1.6",
    "--points",
    "40",
    "--chunk",
    "1",
    "--transient",
    "300",
    "--periods",
    "100",
    "--steps-per-period",
    "200",
    "--no-plot",
    "--json",
]


def assert_identical(path_a: Path, path_b: Path) -> None:
    """Every array of two data files equal bit for bit (NaN patterns included)."""
    a, _ = load_data(path_a)
    b, _ = load_data(path_b)
    assert sorted(a) == sorted(b)
    for key in a:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert a[key].tobytes() == b[key].tobytes(), f"{key} differs"


def _chunks(out: Path) -> list[Path]:
    return sorted(out.glob(".checkpoints/*/chunk-*.npz"))


def _start(out: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "JAXOSC_PROGRESS": ""}
    return subprocess.Popen(
        [*AT_A_TERMINAL, "-m", "jaxosc.sweep", *LONG_SWEEP, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=Path(__file__).parents[1],
    )


def _stop_after(proc: subprocess.Popen, out: Path, chunks: int, sig: int, timeout: float = 300):
    """Send `sig` once `chunks` chunks are checkpointed; returns `(rc, stdout, stderr)`."""
    deadline = time.monotonic() + timeout
    while len(_chunks(out)) < chunks:
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended before {chunks} chunks were checkpointed:\n{err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("no checkpoint appeared in time")
        time.sleep(0.005)
    proc.send_signal(sig)
    out_text, err_text = proc.communicate(timeout=timeout)
    return proc.returncode, out_text, err_text


def test_killed_sweep_resumes_to_the_identical_result(tmp_path):
    run_dir, ref_dir = tmp_path / "run", tmp_path / "ref"
    # Ctrl-C: a clean exit that says how to resume, the finished chunks kept.
    rc, out, err = _stop_after(_start(run_dir), run_dir, 3, signal.SIGINT)
    assert rc == 130 and out == "" and "Traceback" not in err
    assert "rerun the same command to resume" in err.strip().splitlines()[-1]
    after_sigint = len(_chunks(run_dir))
    assert 3 <= after_sigint < 40
    # kill -9 later in the rerun: nothing can be cleaned up, the finished chunks must survive.
    rc, _, _ = _stop_after(_start(run_dir), run_dir, after_sigint + 4, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    killed = _chunks(run_dir)
    assert after_sigint + 4 <= len(killed) < 40
    for path in killed:  # atomic writes: every chunk on disk is complete
        with np.load(path) as data:
            assert "carry_y" in data.files
    # Rerun to the end, and the same command uninterrupted.
    resumed = subprocess.run(
        [sys.executable, "-m", "jaxosc.sweep", *LONG_SWEEP, "--out", str(run_dir)],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parents[1],
    )
    reference = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxosc.sweep",
            *LONG_SWEEP,
            "--out",
            str(ref_dir),
            "--no-checkpoint",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parents[1],
    )
    payload = json.loads(resumed.stdout)
    assert payload["resumed_chunks"] == len(killed)
    assert json.loads(reference.stdout)["resumed_chunks"] == 0
    assert_identical(run_dir / "sweep_A.npz", ref_dir / "sweep_A.npz")
    assert np.all(np.array(payload["up"]["amplitude_u1"]) > 0.5)  # a motion worth comparing
    assert not (run_dir / ".checkpoints").exists()  # removed once the result is written
    assert not (ref_dir / ".checkpoints").exists()  # --no-checkpoint writes none


# -- in-process: every long command, interrupted after its first chunk -------------------------


@contextlib.contextmanager
def ctrl_c_after(saves: int):
    """Raise KeyboardInterrupt (as Ctrl-C would) right after the `saves`-th chunk is saved."""
    original = checkpoint_module.Checkpoint.save
    count = [0]

    def save(self, index, arrays):
        original(self, index, arrays)
        count[0] += self.enabled
        if count[0] == saves:
            raise KeyboardInterrupt

    checkpoint_module.Checkpoint.save = save
    try:
        yield count
    finally:
        checkpoint_module.Checkpoint.save = original


SMALL = ["--transient", "2", "--periods", "6", "--steps-per-period", "16", "--no-plot"]
COMMANDS = {
    "sweep": (sweep, ["--points", "5", "--chunk", "2", *SMALL], "sweep_A.npz"),
    "bifurcation": (bifurcation, ["--points", "5", "--chunk", "2", *SMALL], "bifurcation_A.npz"),
    "bifurcation-brute": (
        bifurcation,
        ["--mode", "brute", "--points", "6", "--chunk", "2", *SMALL],
        "bifurcation_brute_A.npz",
    ),
    "basins": (
        basins,
        ["--case", "B", "--grid", "4", "--chunk-rows", "1", "--lle-periods", "4", *SMALL],
        "basins_B_w1.09.npz",
    ),
    "attractors": (
        attractors,
        ["--case", "B", "--range", "1.05,1.1", "--steps", "3", "--grid", "4", "--batch", "8"]
        + ["--lle-periods", "4", *SMALL],
        "attractors_B_omega.npz",
    ),
    "lyapunov-map": (
        lyapunov,
        ["--map", "omega=1.0:1.2:3,q=0.1:0.3:2", "--chunk", "2", *SMALL],
        "lyapunov_map_A_omega_q.npz",
    ),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_interrupted_command_resumes_identically(name, tmp_path):
    module, argv, stem = COMMANDS[name]
    out = tmp_path / "run"
    with ctrl_c_after(1):
        code, stdout, err = run_command(module, argv + ["--out", str(out)])
    lines = err.strip().splitlines()
    assert code == 130 and stdout == "" and len(lines) == 1, err
    assert "rerun the same command to resume" in lines[0] and ".checkpoints" in lines[0]
    assert len(_chunks(out)) == 1 and not (out / stem).exists()
    code, stdout, err = run_command(module, argv + ["--out", str(out), "--json"])
    assert code == 0, err
    assert json.loads(stdout)["resumed_chunks"] == 1
    code, stdout, err = run_command(
        module, argv + ["--out", str(tmp_path / "ref"), "--no-checkpoint"]
    )
    assert code == 0, err
    assert_identical(out / stem, tmp_path / "ref" / stem)
    assert not (out / ".checkpoints").exists()


def test_changed_command_line_does_not_reuse_stale_chunks(tmp_path):
    module, argv, stem = COMMANDS["sweep"]
    out = tmp_path / "run"
    with ctrl_c_after(2):
        assert run_command(module, argv + ["--out", str(out)])[0] == 130
    stale = _chunks(out)
    assert len(stale) == 2
    for changed in (
        ["--set", "q=0.25"],
        ["--steps-per-period", "20"],
        ["--ic", "0.5,0,1,0"],
        ["--friction-law", "tanh"],
        ["--omega-max", "1.7"],
    ):
        code, stdout, err = run_command(module, argv + changed + ["--out", str(out), "--json"])
        assert code == 0, err
        assert json.loads(stdout)["resumed_chunks"] == 0, changed
        ref = tmp_path / ("ref" + "".join(changed).replace(",", "_"))
        assert run_command(module, argv + changed + ["--out", str(ref), "--no-checkpoint"])[0] == 0
        assert_identical(out / stem, ref / stem)
        assert _chunks(out) == stale  # the other run's chunks are left alone
    # The original command line still finds its own chunks.
    code, stdout, _ = run_command(module, argv + ["--out", str(out), "--json"])
    assert code == 0 and json.loads(stdout)["resumed_chunks"] == 2
    assert not (out / ".checkpoints").exists()


def test_no_checkpoint_keeps_nothing_to_resume(tmp_path):
    module, argv, stem = COMMANDS["sweep"]
    with ctrl_c_after(1) as count:
        code, _, err = run_command(module, argv + ["--out", str(tmp_path), "--no-checkpoint"])
    # Disabled checkpoints never save, so the run is not interrupted and leaves no chunks.
    assert code == 0 and count[0] == 0 and not (tmp_path / ".checkpoints").exists(), err
    assert (tmp_path / stem).exists()


def _series(tmp_path):
    """A short case-B record written by `simulate` (1.5 s at 100 Hz, 1 % noise)."""
    data = tmp_path / "m.csv"
    assert (
        run_command(
            simulate,
            [
                "--case",
                "B",
                "--beam-speed",
                "33.3",
                "--duration",
                "1.5",
                "--rate",
                "100",
                "--noise",
                "0.01",
                "--seed",
                "3",
                "--out",
                str(data),
            ],
        )[0]
        == 0
    )
    return data


@pytest.mark.slow
def test_interrupted_identification_resumes_identically(tmp_path):
    data = _series(tmp_path)
    argv = [
        "--data",
        str(data),
        "--case",
        "B",
        "--fit",
        "k13,T",
        "--start",
        "k13=1e7,T=2",
        "--max-steps",
        "20",
        "--no-plot",
    ]
    with ctrl_c_after(1):
        assert run_command(identify, argv + ["--out", str(tmp_path / "run")])[0] == 130
    assert run_command(identify, argv + ["--out", str(tmp_path / "run")])[0] == 0
    assert run_command(identify, argv + ["--out", str(tmp_path / "ref"), "--no-checkpoint"])[0] == 0
    assert_identical(tmp_path / "run" / "identify.npz", tmp_path / "ref" / "identify.npz")

"""Finished work is never lost or corrupted: damaged, foreign and stale chunks, closed pipes,
failed reruns, Ctrl-C at any moment, impossible sizes (docs/long-runs.md)."""

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import AT_A_TERMINAL, run_command, run_module
from test_resume import COMMANDS, _chunks, _series, assert_identical, ctrl_c_after

from jaxosc import basins, floquet, frequency_response, identify, orbit, sweep
from jaxosc.io._checkpoint import Checkpoint, run_chunks

ROOT = Path(__file__).parents[1]


def _interrupted(tmp_path, name, saves=2):
    """Run command `name` of test_resume.COMMANDS, stopped by Ctrl-C after `saves` chunks."""
    module, argv, stem = COMMANDS[name]
    out = tmp_path / "run"
    with ctrl_c_after(saves):
        assert run_command(module, argv + ["--out", str(out)])[0] == 130
    chunks = _chunks(out)
    assert len(chunks) == saves
    return module, argv, stem, out, chunks


def _reference(tmp_path, module, argv, stem):
    ref = tmp_path / "ref"
    assert run_command(module, argv + ["--out", str(ref), "--no-checkpoint"])[0] == 0
    return ref / stem


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _empty(path):
    path.write_bytes(b"")


def _foreign(path):  # a valid .npz with other keys
    np.savez(path, something=np.arange(3))


def _garbage(path):
    path.write_bytes(os.urandom(500))


def _resave(path, edit):
    """Rewrite a chunk with its manifest kept but its arrays changed by `edit(name, array)`."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays = {k: (v if k == "__chunk__" else edit(k, v)) for k, v in arrays.items()}
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _fewer_rows(path):
    _resave(path, lambda k, v: v if k.startswith("carry_") or v.ndim == 0 else v[:1])


def _edited_values(path):
    _resave(path, lambda k, v: v + 1e-9 if v.dtype.kind == "f" else v)


def _directory(path):
    path.unlink()
    path.mkdir()
    (path / "inside").write_bytes(b"x")


def _fifo(path):  # opened for reading, it would block the run for ever
    path.unlink()
    os.mkfifo(path)


def _symlink(path):  # even to a sound chunk: only regular files are chunks
    target = path.with_name("elsewhere.npz")
    path.rename(target)
    path.symlink_to(target)


@pytest.mark.parametrize(
    "damage",
    [
        _truncate,
        _empty,
        _foreign,
        _garbage,
        _fewer_rows,
        _edited_values,
        _directory,
        _fifo,
        _symlink,
    ],
)
@pytest.mark.parametrize("name", ["sweep", "basins"])
def test_damaged_chunk_is_recomputed_with_a_warning(name, damage, tmp_path):
    module, argv, stem, out, chunks = _interrupted(tmp_path, name)
    damage(chunks[0])
    code, stdout, err = run_command(module, argv + ["--out", str(out), "--json"])
    assert code == 0, err
    assert json.loads(stdout)["resumed_chunks"] == 1  # the intact second chunk
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and str(chunks[0]) in warnings[0], err
    assert "recomputing" in warnings[0] and "Traceback" not in err
    assert_identical(out / stem, _reference(tmp_path, module, argv, stem))


def test_chunk_of_another_run_or_index_is_not_loaded(tmp_path):
    a = Checkpoint(tmp_path, "x", {"n": 1})
    b = Checkpoint(tmp_path, "x", {"n": 2})
    a.save(0, {"v": np.arange(4.0)})
    b.dir.mkdir(parents=True)
    os.replace(a._path(0), b._path(0))  # another run's chunk under this run's name
    with pytest.warns(UserWarning, match="another run"):
        assert b.load(0) is None
    b.save(0, {"v": np.arange(4.0)})
    os.replace(b._path(0), b._path(1))  # chunk 0 stored as chunk 1
    with pytest.warns(UserWarning, match="is chunk 0, not 1"):
        assert b.load(1) is None
    b.save(2, {"v": np.arange(4.0)})
    assert np.array_equal(b.load(2, rows=4)["v"], np.arange(4.0))
    with pytest.warns(UserWarning, match="expected 5"):
        assert b.load(2, rows=5) is None


def test_chunk_files_are_complete_zip_archives_with_a_manifest(tmp_path):
    ckpt = Checkpoint(tmp_path, "x", {"n": 1})
    parts = run_chunks(
        lambda i, c: ({"v": np.full(3, i)}, {"s": c["s"] + 1}),
        4,
        checkpoint=ckpt,
        carry={"s": np.zeros(1)},
    )
    assert [int(p["v"][0]) for p in parts] == [0, 1, 2, 3]
    files = sorted(ckpt.dir.glob("chunk-*.npz"))
    assert len(files) == 4 and not list(ckpt.dir.glob(".*"))  # no temporaries left
    for path in files:
        with zipfile.ZipFile(path) as z:
            assert z.testzip() is None
            assert "__chunk__.npy" in z.namelist()
    # Resumed: nothing recomputed, the carried state continues.
    calls = []
    again = run_chunks(
        lambda i, c: (calls.append(i), ({"v": np.full(3, i)}, c))[1],
        5,
        checkpoint=ckpt,
        carry={"s": np.zeros(1)},
    )
    assert calls == [4] and ckpt.resumed == 4 and len(again) == 5


@pytest.mark.slow
def test_identify_does_not_resume_after_the_data_file_changed(tmp_path):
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
        "--out",
        str(tmp_path / "run"),
    ]
    with ctrl_c_after(1):
        assert run_command(identify, argv)[0] == 130
    text = data.read_text()
    assert "# beam_speed = 33.3" in text
    data.write_text(text.replace("# beam_speed = 33.3", "# beam_speed = 30.0"))
    code, stdout, err = run_command(identify, argv + ["--json"])
    assert code == 0, err
    assert json.loads(stdout)["beam_speed"] == 30.0
    ref = tmp_path / "ref"
    assert run_command(identify, argv[:-1] + [str(ref), "--no-checkpoint"])[0] == 0
    assert_identical(tmp_path / "run" / "identify.npz", ref / "identify.npz")


@pytest.mark.slow
def test_identify_counts_its_steps_within_the_budget(tmp_path):
    data = _series(tmp_path)
    code, stdout, err = run_command(
        identify,
        [
            "--data",
            str(data),
            "--case",
            "B",
            "--fit",
            "k13",
            "--start",
            "k13=3e7",
            "--max-steps",
            "3",
            "--segments",
            "2",
            "--no-plot",
            "--no-checkpoint",
            "--json",
            "--out",
            str(tmp_path),
        ],
    )
    assert code == 0, err
    payload = json.loads(stdout)
    assert payload["iterations"] <= 3
    if not payload["converged"]:
        assert payload["message"] == f"no convergence in {payload['iterations']} steps"


# -- results: replaced together, never removed by a closed pipe ----------------------------------


def _files(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


def test_failed_rerun_keeps_the_previous_results(tmp_path, monkeypatch):
    module, argv, stem = COMMANDS["sweep"]
    argv = [a for a in argv if a != "--no-plot"]
    out = tmp_path / "out"
    assert run_command(module, argv + ["--out", str(out)])[0] == 0
    before = _files(out)
    assert {"sweep_A.npz", "sweep_A.png", "sweep_A.pdf"} <= set(before)
    import matplotlib.figure

    def broken(self, *a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    code, _, err = run_command(module, argv + ["--out", str(out), "--set", "q=0.3"])
    assert code == 1 and "disk full" in err
    assert _files(out) == before  # the new data file was not put in place without its figures


def _command(module: str, *argv: str, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAXOSC_PROGRESS": ""}
    return subprocess.run(
        [sys.executable, "-m", f"jaxosc.{module}", *argv],
        env=env,
        cwd=ROOT,
        capture_output=True,
        **kw,
    )


def test_closed_stdout_keeps_every_result(tmp_path):
    out = tmp_path / "out"
    argv = [
        "--case",
        "B",
        "--grid",
        "4",
        "--chunk-rows",
        "1",
        "--transient",
        "2",
        "--periods",
        "6",
        "--steps-per-period",
        "16",
        "--lle-periods",
        "4",
        "--json",
        "--out",
        str(out),
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the command prints (as `cmd | true` can be)
    proc = subprocess.run(
        [sys.executable, "-m", "jaxosc.basins", *argv],
        stdout=write,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    os.close(write)
    assert proc.returncode == 141 and proc.stderr == b"", proc.stderr.decode()
    names = set(_files(out))
    assert {"basins_B_w1.09.npz", "basins_B_w1.09.png", "basins_B_w1.09.pdf"} <= names
    assert not (out / ".checkpoints").exists() and not [n for n in names if n.startswith(".")]
    shell = subprocess.run(
        f"{sys.executable} -m jaxosc.basins {' '.join(argv)} | true",
        shell=True,
        env=env,
        cwd=ROOT,
        capture_output=True,
        timeout=300,
    )
    assert b"Traceback" not in shell.stderr and b"BrokenPipe" not in shell.stderr
    assert (out / "basins_B_w1.09.npz").exists()


# -- Ctrl-C at any moment ----------------------------------------------------------------------


def _interrupted_after(delay, module, argv, out_dir, **env_extra):
    """Run `python -m MODULE ARGV --out OUT_DIR`, send SIGINT after `delay` s; check the promise
    of an interrupt: status 130, nothing on stdout, one line on stderr, no result file."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAXOSC_PROGRESS": "", **env_extra}
    proc = subprocess.Popen(
        [*AT_A_TERMINAL, "-m", module, *argv, "--out", str(out_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    lines = err.decode().strip().splitlines()
    assert proc.returncode == 130 and out == b"", err.decode()
    assert len(lines) == 1 and lines[0].startswith("interrupted"), err.decode()
    # no result, no temporary
    assert not out_dir.exists() or not [p for p in out_dir.iterdir() if p.is_file()]


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.15, 0.4, 0.8, 1.2, 1.6, 2.0, 2.5, 3.0])
def test_ctrl_c_at_any_moment_exits_130_with_one_line(delay, tmp_path):
    argv = ["--points", "40", "--chunk", "1", "--transient", "200", "--steps-per-period", "200"]
    _interrupted_after(delay, "jaxosc.sweep", [*argv, "--no-plot"], tmp_path)


@pytest.mark.parametrize(
    "delay, overlay",
    [
        (3.0, "thread"),
        pytest.param(3.0, "process", marks=pytest.mark.slow),
        pytest.param(1.5, "thread", marks=pytest.mark.slow),
        pytest.param(5.0, "thread", marks=pytest.mark.slow),
        pytest.param(1.5, "process", marks=pytest.mark.slow),
        pytest.param(5.0, "process", marks=pytest.mark.slow),
    ],
)
def test_ctrl_c_while_the_overlay_computes_beside_the_diagram(delay, overlay, tmp_path):
    # The CxA overlay is traced and compiled beside the brute-force run, in a thread or in its
    # worker process: an interrupt then must still end the command at once, 130, one line, no
    # files.
    argv = ["--case", "B", "--mode", "brute", "--cxa", "--points", "512", "--transient", "400"]
    argv += ["--periods", "50", "--no-plot"]
    cache = str(tmp_path / "cache")  # cold: the overlay compiles for seconds
    env = {"JAXOSC_CACHE_DIR": cache, "JAXOSC_OVERLAY": overlay}
    _interrupted_after(delay, "jaxosc.bifurcation", argv, tmp_path / "out", **env)


# -- impossible sizes and small breaks ---------------------------------------------------------


@pytest.mark.parametrize(
    "module, argv",
    [
        (orbit, ["--steps-per-period", "1000000000000"]),
        (orbit, ["--transient", "1000000000000"]),
        (sweep, ["--steps-per-period", "1000000000000"]),
        (basins, ["--steps-per-period", "1000000000000"]),
        (floquet, ["--period", "1000000000"]),
        (floquet, ["--period", "1000000000", "--max-work", "1e30"]),  # the memory estimate
        (frequency_response, ["--compare-rk", "--points", "100000", "--max-work", "10"]),
        (frequency_response, ["--compare-rk", "--points", "1000000000", "--max-work", "1e30"]),
    ],
)
def test_impossible_sizes_are_refused_before_any_work(module, argv, tmp_path):
    t0 = time.perf_counter()
    code, stdout, err = run_command(module, argv + ["--no-plot", "--out", str(tmp_path)])
    lines = err.strip().splitlines()
    assert code == 2 and stdout == "" and len(lines) == 1, err
    assert "--max-work" in lines[0] or "memory" in lines[0]
    assert time.perf_counter() - t0 < 60
    assert not list(tmp_path.iterdir())


# -- multi-host: stdout is the JSON and nothing else -------------------------------------------


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_process_basins_print_only_json_on_stdout(tmp_path):
    argv = [
        "--case",
        "B",
        "--grid",
        "6",
        "--transient",
        "10",
        "--periods",
        "8",
        "--steps-per-period",
        "32",
        "--lle-periods",
        "4",
        "--no-plot",
        "--json",
        "--no-checkpoint",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAXOSC_PROGRESS": ""}
    for name in ("JAXOSC_COORDINATOR", "JAXOSC_NUM_PROCESSES", "JAXOSC_PROCESS_ID"):
        env.pop(name, None)
    hosts = ["--coordinator", f"127.0.0.1:{_free_port()}", "--num-processes", "2"]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "jaxosc.basins",
                *argv,
                *hosts,
                "--process-id",
                str(i),
                "--out",
                str(tmp_path / f"p{i}"),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
            cwd=ROOT,
        )
        for i in range(2)
    ]
    try:
        outs = [proc.communicate(timeout=240) for proc in procs]
    finally:
        for proc in procs:
            proc.kill()
    single = _command("basins", *argv, "--out", str(tmp_path / "single"), timeout=240)
    assert single.returncode == 0, single.stderr.decode()[-2000:]
    expected = json.loads(single.stdout)
    for proc, (out, err) in zip(procs, outs, strict=True):
        assert proc.returncode == 0, err.decode()[-2000:]
        payload = json.loads(out)  # the whole of stdout is one JSON object
        assert out.decode().count("\n") == 1
        # The same attractors with the same basins; amplitudes to round-off (the two processes
        # compile their shares for one device each, the single process for all of its devices).
        assert len(payload["attractors"]) == len(expected["attractors"])
        for got, want in zip(payload["attractors"], expected["attractors"], strict=True):
            for key in ("label", "motion", "period", "count", "fraction", "mirror"):
                assert got[key] == want[key], key
            np.testing.assert_allclose(got["amplitude"], want["amplitude"], rtol=1e-9, atol=1e-12)
        assert (tmp_path / f"p{procs.index(proc)}" / "basins_B_w1.09.npz").exists()


def test_memory_estimate_is_checked_with_the_work_limit_raised(tmp_path):
    from jaxosc import bifurcation

    code, _, err = run_command(
        bifurcation,
        [
            "--mode",
            "brute",
            "--points",
            "100000000",
            "--max-work",
            "1e30",
            "--no-plot",
            "--out",
            str(tmp_path),
        ],
    )
    assert code == 2 and len(err.strip().splitlines()) == 1 and "of memory" in err, err


def test_reading_a_data_file_stops_at_the_size_limit(tmp_path):
    code, _, err = run_command(
        identify,
        ["--data", "/dev/zero", "--case", "B", "--fit", "k13", "--no-plot", "--out", str(tmp_path)],
    )
    assert code == 2 and "larger than the limit" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_identify_refuses_a_record_too_long_for_the_machine(tmp_path):
    t = np.arange(10**6) / 100.0
    path = tmp_path / "long.csv"
    with open(path, "w") as fh:
        fh.write("# beam_speed = 33.3\nt,x1,x2\n")
        np.savetxt(fh, np.c_[t, 1e-3 * np.sin(t), 1e-3 * np.cos(t)], delimiter=",", fmt="%.6g")
    for extra in ([], ["--max-work", "1e30"]):
        code, _, err = run_command(
            identify,
            [
                "--data",
                str(path),
                "--case",
                "B",
                "--fit",
                "k13,T",
                "--no-plot",
                "--out",
                str(tmp_path / "o"),
                *extra,
            ],
        )
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert ("--max-work" in err) if not extra else ("of memory" in err)


@pytest.mark.slow
def test_interrupted_floquet_comparison_resumes_identically(tmp_path):
    from jaxosc import floquet

    argv = [
        "--case",
        "A",
        "--no-friction",
        "--compare-cxa",
        "--omega",
        "1.3",
        "--ic",
        "0.8,0,0.1,0",
        "--omega-min",
        "1.0",
        "--omega-max",
        "1.3",
        "--cxa-points",
        "12",
        "--max-points",
        "25",
        "--no-plot",
    ]
    stem = "floquet_vs_cxa_A_nofr.npz"
    for saves in (1, 2):  # after the shooting batch, after the first continued branch
        out = tmp_path / f"run{saves}"
        with ctrl_c_after(saves):
            assert run_command(floquet, argv + ["--out", str(out)])[0] == 130
        assert len(_chunks(out)) == saves
        code, _, err = run_command(floquet, argv + ["--out", str(out)])
        assert code == 0, err
    ref = tmp_path / "ref"
    assert run_command(floquet, argv + ["--out", str(ref), "--no-checkpoint"])[0] == 0
    for saves in (1, 2):
        assert_identical(tmp_path / f"run{saves}" / stem, ref / stem)


def test_a_killed_writers_temporaries_are_removed_by_the_next_writer(tmp_path):
    from jaxosc.io._results import _host, atomic_path

    target = tmp_path / "bifurcation_A.npz"
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    stale = tmp_path / f".{target.name}.{_host()}.{dead}-abc123.partial"
    live = tmp_path / f".{target.name}.{_host()}.{os.getpid()}-def456.partial"
    foreign = tmp_path / f".{target.name}.otherhost.{dead}-ghi789.partial"
    other = tmp_path / f".sweep_A.npz.{_host()}.{dead}-jkl012.partial"
    for f in (stale, live, foreign, other):
        f.write_bytes(b"half")
    with atomic_path(target) as tmp:
        assert tmp.name.startswith(f".{target.name}.{_host()}.{os.getpid()}-")
        tmp.write_bytes(b"whole")
    assert target.read_bytes() == b"whole"
    assert not stale.exists()
    assert live.exists() and foreign.exists() and other.exists()


@pytest.mark.slow
def test_a_command_started_with_stdout_closed_keeps_its_results(tmp_path):
    # `>&-`: Python starts with sys.stdout None; the command runs, writes its files and ends as
    # with a closed pipe (141), or with 2 and one line for bad input.
    def closed(argv):  # the shell closes fd 1 before it starts Python
        return subprocess.run(
            ["bash", "-c", 'exec "$@" >&-', "bash", sys.executable, "-m", *argv],
            stderr=subprocess.PIPE,
            text=True,
            timeout=300,
        )

    proc = closed(["jaxosc.params", "--case", "C"])
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "error: unknown case 'C'; choose A or B"
    ]
    assert closed(["jaxosc.params", "--case", "A"]).returncode == 141
    argv = ["jaxosc.bifurcation", "--case", "A", "--points", "8", "--transient", "10",
            "--periods", "5", "--chunk", "1", "--no-cxa", "--no-plot", "--json",
            "--out", str(tmp_path)]  # fmt: skip
    proc = closed(argv)
    assert proc.returncode == 141 and "Traceback" not in proc.stderr, proc.stderr
    assert (tmp_path / "bifurcation_A.npz").is_file()
    assert not list(tmp_path.glob(".*partial")) and not (tmp_path / ".checkpoints").exists()


def test_an_impossible_or_absent_coordinator_is_one_line_and_status_2(tmp_path):
    def orbit(coordinator, pid, **extra):
        env = {"JAXOSC_COORDINATOR": coordinator, "JAXOSC_NUM_PROCESSES": "2",
               "JAXOSC_PROCESS_ID": str(pid), **extra}  # fmt: skip
        return run_module(["jaxosc.orbit", "--case", "A", "--no-plot", "--out", str(tmp_path)], env)

    proc = orbit("127.0.0.1:99999", 0)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "error: coordinator port must be 1..65535, got 99999 in '127.0.0.1:99999'"
    ]
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    t = time.monotonic()
    proc = orbit(f"127.0.0.1:{free}", 1, JAXOSC_JOIN_TIMEOUT="2")
    assert proc.returncode == 2 and time.monotonic() - t < 60
    waiting, error = proc.stderr.strip().splitlines()
    assert waiting.startswith("jaxosc: process 1 of 2 joining the run at 127.0.0.1:")
    assert error.startswith(f"error: no coordinator at 127.0.0.1:{free} after 2 s")
    # process 0 whose peer never comes: the same, from its side
    proc = orbit(f"127.0.0.1:{free}", 0, JAXOSC_JOIN_TIMEOUT="2")
    assert proc.returncode == 2
    waiting, error = proc.stderr.strip().splitlines()
    assert waiting.startswith("jaxosc: process 0 of 2 joining the run")
    assert error == (
        f"error: only 0 of the 1 other processes joined at 127.0.0.1:{free} within 2 s "
        "(raise JAXOSC_JOIN_TIMEOUT)"
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_device_or_pipe_as_the_output_is_written_through_not_replaced(tmp_path):
    # `--out /dev/null` (or a pipe) must not be renamed over: as root that would replace the
    # device by a regular file. The bytes go through it; the node stays what it was.
    import stat
    import threading

    from jaxosc.io._results import Outputs, atomic_path

    with atomic_path(Path(os.devnull)) as tmp:
        tmp.write_text("discarded\n")
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()))
    reader.start()
    outputs = Outputs()
    with outputs.stage(fifo) as tmp:
        tmp.write_text("through the pipe\n")
    outputs.commit()
    reader.join(timeout=30)
    assert received == ["through the pipe\n"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert list(tmp_path.iterdir()) == [fifo]  # no temporary left beside it

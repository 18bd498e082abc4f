"""The low-priority worker process of a command's side computation (the CxA overlay).

It returns its value, reports the computation's error by type and message, ends when it gets no
task, runs at the lowest priority, dies with its parent (Linux), and the bifurcation command
reports a failed overlay as one warning and still writes its diagram.
"""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from jaxosc import case_params
from jaxosc.cli._worker import NICE, Worker, WorkerError
from jaxosc.cli.bifurcation import _CxaOverlay

LINUX = sys.platform.startswith("linux")


def _nice(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[16])  # field 19 of stat: the nice value


def _gone(pid: int, within: float) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        try:
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                return True  # a zombie: ended, not yet reaped
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def test_worker_returns_the_value_reports_errors_and_stays_out_of_a_multi_process_run(
    monkeypatch,
):
    # The command's process may be one of a `jax.distributed` run (joined through these
    # variables); the worker must not try to join it as one more process.
    monkeypatch.setenv("JAXOSC_COORDINATOR", "127.0.0.1:1")
    monkeypatch.setenv("JAXOSC_NUM_PROCESSES", "2")
    monkeypatch.setenv("JAXOSC_PROCESS_ID", "1")
    value = Worker().submit("os:getenv", "JAXOSC_COORDINATOR", "unset")
    failing = Worker().submit("math:sqrt", -1.0)  # both start before either is waited for
    assert value.result() == "unset"
    with pytest.raises(WorkerError, match="math domain error") as err:
        failing.result()
    assert err.value.kind == "ValueError"


@pytest.mark.skipif(not LINUX, reason="per-process nice values read from /proc")
def test_worker_runs_at_the_lowest_priority_and_ends_without_a_task():
    worker = Worker()
    pid = worker._proc.pid
    end = time.monotonic() + 20
    while _nice(pid) != NICE and time.monotonic() < end:
        time.sleep(0.05)
    assert _nice(pid) == NICE
    worker.stop()
    assert worker._proc.poll() is not None
    killed = Worker()
    killed.stop()  # killed while it imports: a result says so
    with pytest.raises(WorkerError) as err:
        killed.result()
    assert err.value.kind == "WorkerExit"


@pytest.mark.skipif(not LINUX, reason="PR_SET_PDEATHSIG is Linux's")
def test_worker_dies_with_its_parent():
    script = textwrap.dedent(
        """
        import os, time
        from jaxosc.cli._worker import Worker
        w = Worker()
        print(w._proc.pid, flush=True)
        time.sleep(0.5)
        os._exit(0)  # no atexit, no stop: the kernel ends the worker
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    pid = int(done.stdout.split()[0])
    assert _gone(pid, within=10)


def test_overlay_choice_is_checked(monkeypatch, capsys):
    from jaxosc.cli.bifurcation import main

    monkeypatch.setenv("JAXOSC_OVERLAY", "fork")
    assert main(["--case", "A", "--no-plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "JAXOSC_OVERLAY" in err[0] and "thread, process" in err[0]


def test_failed_overlay_is_one_warning(capsys):
    overlay = _CxaOverlay(case_params("B"), 1.2, 1.0, worker=Worker())
    assert overlay.result() is None
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "warning: CxA overlay skipped: InputError: need 0 < omega_min < omega_max, got 1.2, 1.0"
    ]


def test_no_worker_unless_asked(monkeypatch, capsys, tmp_path):
    # The overlay's thread is the default: no process is started, not even for a refused line.
    import jaxosc.cli.bifurcation as bifurcation

    monkeypatch.delenv("JAXOSC_OVERLAY", raising=False)
    started = []
    monkeypatch.setattr(bifurcation, "Worker", lambda **kw: started.append(kw))
    for argv in (
        ["--case", "B", "--mode", "brute", "--points", "0"],
        ["--case", "B", "--mode", "brute", "--omega-min", "nan"],
        ["--case", "A", "--ic", "1,2"],
    ):
        assert bifurcation.main([*argv, "--no-plot", "--out", str(tmp_path)]) == 2, argv
    assert started == []
    assert len(capsys.readouterr().err.strip().splitlines()) == 3
    monkeypatch.setenv("JAXOSC_OVERLAY", "process")
    assert bifurcation.main(["--case", "B", "--points", "0", "--out", str(tmp_path)]) == 2
    assert started == [{"preload": "jaxosc.averaging._response"}]  # asked for: started
    assert bifurcation.main(["--case", "B", "--points", "0", "--no-cxa"]) == 2
    assert len(started) == 1  # no overlay, no worker


def _workers_of(pid: int) -> list[int]:
    """The worker processes started by process `pid` that still run."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                env = (entry / "environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if f"JAXOSC_WORKER_PARENT={pid}".encode() in env:
                found.append(int(entry.name))
    return found


@pytest.mark.skipif(not LINUX, reason="processes listed from /proc")
def test_refused_command_stops_its_worker(tmp_path):
    # With the worker asked for, the command starts it as soon as its flags are parsed; a value
    # its checks refuse ends the command at once, with one line, and its worker with it.
    argv = ["--case", "B", "--mode", "brute", "--cxa", "--points", "0", "--out", str(tmp_path)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "jaxosc.bifurcation", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "JAXOSC_OVERLAY": "process"},
    )
    end = time.monotonic() + 20
    while not _workers_of(proc.pid) and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.01)
    seen = _workers_of(proc.pid)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and out == b""
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1 and "--points" in lines[0], lines
    assert seen, "the brute-force command started no worker"
    assert all(_gone(pid, within=10) for pid in seen)


@pytest.mark.slow  # the worker is an option; its overlay compiles cold (7 s)
def test_worker_overlay_is_the_threads_to_the_bit():
    from jaxosc.averaging._response import summarize_response
    from jaxosc.cli.bifurcation import _cxa_overlay
    from jaxosc.io._results import jsonable

    params = case_params("B")
    in_worker = _CxaOverlay(params, 1.02, 1.08, worker=Worker()).result()
    here = _cxa_overlay(params, 1.02, 1.08)
    assert in_worker is not None and len(in_worker.branches) > 0
    assert jsonable(summarize_response(in_worker)) == jsonable(summarize_response(here))

"""Stored programs (`jaxosc._stored`): a fresh process loads instead of tracing, gets the bits
of a plain `jax.jit`, and never uses a damaged, foreign or stale entry."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import jaxosc
from jaxosc._stored import _describe, _Undescribable

# One process: the averaged equations' multistart Newton solve through the continuation's
# `jit_with_options` (a stored program), and the same function under a plain `jax.jit`.
_SCRIPT = """
import json, sys, warnings
import jax, numpy as np
jax.config.update("jax_enable_x64", True)
from jaxosc.engine._shard import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
from jaxosc._timings import TIMINGS
TIMINGS.start()
import jaxosc
from jaxosc.averaging._steady import _solve_batch
from jaxosc.continuation._problem import jit_with_options
p = jaxosc.case_params("A").replace(omega=float(sys.argv[2]))
z0 = np.random.default_rng(0).normal(size=(16, 4))
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    stored = jit_with_options(_solve_batch, (), static_argnums=(2, 3, 4, 5))(
        p, z0, "sign", 1e-12, 1e-12, 40)
# the plain jit's bits: computed by the first process at this omega, read by the later ones
import os
ref = sys.argv[3]
if os.path.exists(ref):
    plain = list(np.load(ref).values())
else:
    out = jax.jit(_solve_batch, static_argnums=(2, 3, 4, 5))(p, z0, "sign", 1e-12, 1e-12, 40)
    plain = [np.asarray(a) for a in jax.tree.leaves(out)]
    np.savez(ref, *plain)
same = all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
           for a, b in zip(jax.tree.leaves(stored), plain, strict=True))
rows = TIMINGS.summary()["programs"]
traces = {r["name"]: r["traces"] for r in rows}
hits = {r["name"]: r["cache_hits"] for r in rows}
print(json.dumps({"same": same, "type": type(stored).__name__, "traces": traces, "hits": hits,
                  "warnings": [str(w.message) for w in caught]}))
"""


def _run(cache, omega=1.2, **env):
    full = {k: v for k, v in os.environ.items() if k != "JAXOSC_STORED"}
    full.update(env)
    reference = Path(cache) / f"plain-{omega}.npz"  # beside the cache's own folders
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(cache), str(omega), str(reference)],
        capture_output=True,
        text=True,
        timeout=240,
        env=full,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _entries(cache, suffix=".jaxprog"):
    """The stored programs (`.jaxprog`) or their executables (`.jaxexe`)."""
    folder = cache / "programs"
    return sorted(p for p in folder.iterdir() if p.suffix == suffix) if folder.is_dir() else []


def test_a_second_process_loads_the_program_and_gets_the_same_bits(tmp_path):
    import hashlib
    import pickle

    first = _run(tmp_path)
    assert first["same"] and first["type"] == "SteadyState" and first["warnings"] == []
    (entry,) = _entries(tmp_path)
    (executable,) = _entries(tmp_path, ".jaxexe")
    assert entry.name.startswith("_solve_one-") and executable.name.startswith(entry.stem)
    second = _run(tmp_path)
    assert second["same"] and second["type"] == "SteadyState" and second["warnings"] == []
    # `_solve_one` is traced by the plain jit, and in the first process for the export, whose
    # one-call wrapper is then lowered and compiled; the second process loads the program and
    # its executable: nothing of it is traced or lowered, and the executable counts as a hit
    # (the later processes take the plain jit's bits from the first one's file)
    assert first["traces"]["_solve_one"] == 2 and second["traces"].get("_solve_one", 0) == 0
    assert first["traces"]["_solve_one (stored)"] == 1
    assert second["traces"]["_solve_one (stored)"] == 0
    assert second["hits"]["_solve_one (stored)"] == 1

    # a damaged executable: compiled again with one warning, the same bits
    blob = bytearray(executable.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    executable.write_bytes(bytes(blob))
    again = _run(tmp_path)
    assert again["same"] and len(again["warnings"]) == 1
    assert "stored executable" in again["warnings"][0]
    assert "fails its checksum" in again["warnings"][0]
    assert again["traces"]["_solve_one (stored)"] == 1
    # that compile came from the compilation cache, whose executables cannot be serialized
    # again: the bad entry is gone, and later runs compile through the cache without a word
    assert _entries(tmp_path, ".jaxexe") == []
    later = _run(tmp_path)
    assert later["same"] and later["warnings"] == []

    # damaged (one byte flipped; a truncated file fails the same checksum): rebuilt with one
    # warning and the right result; another parameter value is the same program (the
    # parameters are arrays, not static)
    blob = bytearray(entry.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    entry.write_bytes(bytes(blob))
    third = _run(tmp_path, omega=1.3)
    assert third["same"] and len(third["warnings"]) == 1 and len(_entries(tmp_path)) == 1
    assert "fails its checksum" in third["warnings"][0]
    assert third["traces"]["_solve_one"] == 2  # traced again for the rebuilt entry

    # a sound entry of another program under this one's name (checksum and all): refused
    body = pickle.loads(entry.read_bytes()[64:])
    body["key"] = "0" * 64
    body = pickle.dumps(body)
    entry.write_bytes(hashlib.sha256(body).hexdigest().encode() + body)
    run = _run(tmp_path)
    assert run["same"] and len(run["warnings"]) == 1
    assert "another program or version" in run["warnings"][0]


def test_the_store_is_off_with_the_cache_or_by_its_variable(tmp_path):
    assert _run(tmp_path, JAXOSC_STORED="0")["same"]
    assert _entries(tmp_path) == []


def test_static_arguments_are_described_or_refused():
    params = jaxosc.case_params("B")
    assert _describe(params) == _describe(jaxosc.case_params("B"))
    assert _describe(params) != _describe(jaxosc.case_params("A"))
    assert _describe((1, 2.0, "x")) != _describe((1, 2.0000000000000004, "x"))
    assert _describe(np.arange(3)) != _describe(np.arange(3) + 1)
    assert _describe(jaxosc.case_params) == ("named", "jaxosc.model._params", "case_params")
    for bad in (lambda x: x, object(), type("Local", (), {})()):
        with pytest.raises(_Undescribable):
            _describe(bad)


def test_a_users_function_is_never_stored(tmp_path, monkeypatch):
    import jaxosc._stored as stored
    from jaxosc._stored import stored_jit

    monkeypatch.setattr(stored, "store_dir", lambda: tmp_path / "programs")
    f = stored_jit(lambda x: jnp.sin(x) * 2.0)
    assert float(f(jnp.asarray(1.0))) == pytest.approx(2 * np.sin(1.0))
    assert _entries(tmp_path) == []


def _orbit(cache, out):
    env = {k: v for k, v in os.environ.items() if k != "JAXOSC_STORED"}
    env["JAXOSC_CACHE_DIR"] = str(cache)
    argv = ["--case", "B", "--periods", "5", "--transient", "5", "--no-lyapunov", "--no-plot"]
    done = subprocess.run(
        [sys.executable, "-m", "jaxosc.orbit", *argv, "--json", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads(done.stdout)
    data.pop("files")
    return data, [line for line in done.stderr.splitlines() if line.strip()]


def test_a_command_reads_the_executables_of_its_last_run_ahead(tmp_path):
    """A finished command lists the executables it used (`recent-<command>[-<line>].txt`); the
    next run of it reads them on background threads and gets the same numbers; a listed entry
    that was damaged in between is refused with one warning, as one read when it is called."""
    cache = tmp_path / "cache"
    first, _ = _orbit(cache, tmp_path / "a")
    folder = cache / "programs"
    lists = sorted(p.name for p in folder.glob("recent-orbit*.txt"))
    assert len(lists) == 2 and "recent-orbit.txt" in lists  # the command line's and the command's
    listed = (folder / "recent-orbit.txt").read_text().split()
    assert listed and all((folder / n).is_file() and n.endswith(".jaxexe") for n in listed)
    assert listed == [p.name for p in _entries(cache, ".jaxexe")]
    second, warnings = _orbit(cache, tmp_path / "b")
    assert second == first and not [w for w in warnings if "warning" in w]
    target = folder / listed[0]
    blob = bytearray(target.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    target.write_bytes(bytes(blob))
    third, warnings = _orbit(cache, tmp_path / "c")
    assert third == first
    (line,) = [w for w in warnings if "warning" in w]
    assert "stored executable" in line and "fails its checksum" in line


def test_a_system_file_s_programs_are_stored_and_an_edit_is_never_run_stale(tmp_path):
    """A `--system` file's programs are stored under the digest of its code: after the file is
    edited, the same cache gives the edited system's numbers (those of a run without any
    cache), not the stored programs of the old code."""
    from pathlib import Path

    source = (Path(__file__).resolve().parents[1] / "examples" / "duffing.py").read_text()
    model = tmp_path / "model.py"
    model.write_text(source)
    edit = "a = params.gamma * cos_wt - params.delta * v"
    assert edit in source

    def orbit(cache):
        env = {k: v for k, v in os.environ.items() if k != "JAXOSC_STORED"}
        env["JAXOSC_CACHE_DIR"] = str(cache)
        argv = ["--system", f"{model}:Duffing", "--periods", "5", "--transient", "5"]
        done = subprocess.run(
            [sys.executable, "-m", "jaxosc.orbit", *argv, "--no-plot", "--json", "--out",
             str(tmp_path / "out")],
            capture_output=True, text=True, timeout=240, env=env,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        data = json.loads(done.stdout)
        data.pop("files")
        return data

    cache = tmp_path / "cache"
    first = orbit(cache)
    stored = set(_entries(cache))
    assert stored  # the system's programs were stored
    model.write_text(source.replace(edit, "a = 1.5 * params.gamma * cos_wt - params.delta * v"))
    edited = orbit(cache)
    assert edited != first
    assert set(_entries(cache)) > stored  # new programs beside the old code's
    assert edited == orbit("")  # and the numbers of no cache at all

"""Checkpoints for long runs, and the one chunk-and-resume driver every chunked computation uses.

A long computation splits its work into chunks (frequency steps of a sweep, rows of a basin
grid, rounds of a least-squares solver, ...) and runs them through `run_chunks`: each finished
chunk is saved to a `Checkpoint`, and on a rerun with identical settings the stored chunk is
loaded instead of computed, so an interrupted run (Ctrl-C, `kill -9`, a power cut) resumes where
it stopped and gives the identical result.

What a chunk on disk guarantees (docs/long-runs.md):

- it is written durably: temporary file, fsync, rename, fsync of the directory;
- it records the run key (a hash of every setting), its own index, the dtype and shape of each
  array and a SHA-256 checksum of them all;
- on loading, all of that is checked (and the number of rows, where the caller knows it); a chunk
  that is unreadable, truncated, foreign, from another run or altered is recomputed, with a
  `CheckpointWarning` naming the file, and never stops the run.

Progress: every chunked computation reports through one convention, a callable
`progress(done, total)` called after each chunk with the work units finished so far and the
total (steps, trajectories, grid points, solver steps: whatever the computation counts).
"""

import hashlib
import json
import os
import shutil
import stat
import warnings
from pathlib import Path

import numpy as np

from ._results import atomic_path, jsonable

_MANIFEST = "__chunk__"
_CARRY = "carry_"


class CheckpointWarning(UserWarning):
    """A stored chunk could not be used and is being recomputed."""


def file_digest(path) -> str:
    """SHA-256 of the whole content of the file at `path` (for checkpoint keys)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _checksum(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(json.dumps([name, a.dtype.str, list(a.shape)]).encode())
        h.update(a.tobytes())
    return h.hexdigest()


class Checkpoint:
    """Chunk store under `out/.checkpoints/<command>-<key>/`.

    **Arguments:**

    - `out`: the command's output directory.
    - `command`: the command name.
    - `settings`: everything that determines the result (parameters, ranges, resolution,
      method, options, digests of input files); hashed, with the jaxosc version, into the key.
    - `enabled`: `False` makes every call a no-op (nothing written, nothing resumed).

    `resumed` counts the chunks loaded. `finish()` removes the directory; with `defer = True`
    (set by the command runner, which first puts the result files in place) it only marks the
    store as finished and the runner calls `remove()`.
    """

    def __init__(self, out, command: str, settings: dict, enabled: bool = True):
        from .._version import __version__

        text = json.dumps(jsonable({**settings, "_version": __version__}), sort_keys=True)
        self.run_key = hashlib.sha256(text.encode()).hexdigest()
        self.key = self.run_key[:16]
        self.enabled = bool(enabled)
        self.dir = Path(out) / ".checkpoints" / f"{command}-{self.key}"
        self.resumed = 0
        self.finished = False
        self.defer = False
        self._text = text

    def _path(self, index: int) -> Path:
        return self.dir / f"chunk-{index:06d}.npz"

    def _reject(self, path: Path, reason: str) -> None:
        warnings.warn(
            f"checkpoint chunk {str(path)!r} {reason}; recomputing it",
            CheckpointWarning,
            stacklevel=3,
        )

    def load(self, index: int, rows: int | None = None) -> dict | None:
        """The arrays saved for chunk `index`, or `None` if there is no usable one.

        `rows`: the length every array other than the carried state (`carry_*`) must have along
        its first axis. A chunk that fails any check is reported and treated as missing.
        """
        path = self._path(index)
        if not self.enabled:
            return None
        try:
            mode = os.lstat(path).st_mode
        except OSError:
            return None  # no chunk (or none that can be looked at)
        if not stat.S_ISREG(mode):  # a directory, FIFO, socket, device or link: never opened
            self._set_aside(path, _kind(mode))
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                files = list(data.files)
                if _MANIFEST not in files:
                    self._reject(path, "is not a jaxosc chunk (no manifest)")
                    return None
                manifest = json.loads(str(data[_MANIFEST]))
                arrays = {k: data[k] for k in files if k != _MANIFEST}
        except Exception as err:  # noqa: BLE001 - any unreadable file is only a missing chunk
            reason = f"{type(err).__name__}: {err}".splitlines()[0][:120]
            self._reject(path, f"is unreadable ({reason})")
            return None
        problem = self._check(manifest, arrays, index, rows)
        if problem:
            self._reject(path, problem)
            return None
        self.resumed += 1
        return arrays

    def _set_aside(self, path: Path, kind: str) -> None:
        """Move a non-file out of the chunk's way (so the recomputed chunk can take its name),
        with one warning; the run's directory, set-aside entries included, goes when it ends."""
        aside = path.with_name(f".{path.name}.{kind.replace(' ', '-')}-{os.getpid()}")
        try:
            os.replace(path, aside)
            where = f"set aside as {aside.name!r}"
        except OSError:
            where = "left in place"
        self._reject(path, f"is a {kind}, not a file ({where})")

    def _check(self, manifest, arrays, index, rows) -> str | None:
        if not isinstance(manifest, dict):
            return "has a malformed manifest"
        if manifest.get("key") != self.run_key:
            return "belongs to another run"
        if manifest.get("index") != index:
            return f"is chunk {manifest.get('index')!r}, not {index}"
        layout = manifest.get("arrays")
        if not isinstance(layout, dict) or set(layout) != set(arrays):
            return "does not hold the arrays its manifest lists"
        for name, a in arrays.items():
            if [a.dtype.str, list(a.shape)] != layout[name]:
                return f"has array {name!r} of another dtype or shape than recorded"
        if manifest.get("sha256") != _checksum(arrays):
            return "fails its checksum (altered or damaged)"
        if rows is not None:
            for name, a in arrays.items():
                if not name.startswith(_CARRY) and (a.ndim == 0 or a.shape[0] != rows):
                    return f"has {a.shape[0] if a.ndim else 0} rows in {name!r}, expected {rows}"
        return None

    def save(self, index: int, arrays: dict) -> None:
        """Store chunk `index` durably, with its manifest (run key, index, layout, checksum)."""
        if not self.enabled:
            return
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        manifest = {
            "key": self.run_key,
            "index": int(index),
            "arrays": {k: [a.dtype.str, list(a.shape)] for k, a in arrays.items()},
            "sha256": _checksum(arrays),
        }
        if not self.dir.exists():  # created lazily: a run rejected early leaves nothing behind
            self.dir.mkdir(parents=True, exist_ok=True)
            with atomic_path(self.dir / "settings.json") as tmp:
                tmp.write_text(self._text)
        with atomic_path(self._path(index)) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays, **{_MANIFEST: np.asarray(json.dumps(manifest))})

    def exists(self) -> bool:
        """Whether finished chunks of this run are on disk."""
        return self.enabled and self.dir.exists()

    def finish(self) -> None:
        """The run is complete: remove its chunks (or, with `defer`, mark them for removal)."""
        self.finished = True
        if not self.defer:
            self.remove()

    def remove(self) -> None:
        """Delete the chunk directory (and `.checkpoints/` if no other run's chunks are left)."""
        if self.enabled:
            shutil.rmtree(self.dir, ignore_errors=True)
            try:
                os.rmdir(self.dir.parent)
            except OSError:
                pass


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "directory"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISSOCK, "socket"),
        (stat.S_ISLNK, "symbolic link"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
    ):
        if test(mode):
            return name
    return "special file"


def run_chunks(
    compute,
    count: int,
    *,
    checkpoint: Checkpoint | None = None,
    progress=None,
    units=None,
    rows=None,
    carry: dict | None = None,
    done=None,
    offset: int = 0,
) -> list[dict]:
    """Run `count` chunks in order, each loaded from `checkpoint` if stored there, else computed.

    **Arguments:**

    - `compute`: `(i, carry) -> (arrays, carry)`; `arrays` a dict of arrays (the chunk's
      results), `carry` the state handed to the next chunk (a dict of arrays, or `None`).
    - `count`: number of chunks.
    - `checkpoint`: a `Checkpoint`, or `None` to keep nothing.
    - `progress`: `progress(done, total)` after every chunk, in the units of `units`.
    - `units`: `i -> work units of chunk i` (default 1 each).
    - `rows`: `i -> expected first-axis length of chunk i's arrays` (validates stored chunks).
    - `carry`: the state before the first chunk; stored with each chunk (as `carry_*`), so a
      resumed run continues from exactly the state the interrupted one had reached.
    - `done`: optional `(arrays, carry) -> bool`; `True` ends the run after that chunk.
    - `offset`: added to the chunk index in the store (several loops sharing one store).

    **Returns:** the list of the chunks' `arrays`, in order.
    """
    sizes = [1 if units is None else int(units(i)) for i in range(count)]
    total, finished, parts = sum(sizes), 0, []
    for i in range(count):
        expected = None if rows is None else int(rows(i))
        stored = None if checkpoint is None else checkpoint.load(offset + i, rows=expected)
        if stored is None:
            arrays, carry = compute(i, carry)
            arrays = {k: np.asarray(v) for k, v in arrays.items()}
            if checkpoint is not None:
                kept = {} if carry is None else {_CARRY + k: v for k, v in carry.items()}
                checkpoint.save(offset + i, {**arrays, **kept})
        else:
            arrays = {k: v for k, v in stored.items() if not k.startswith(_CARRY)}
            kept = {k[len(_CARRY) :]: v for k, v in stored.items() if k.startswith(_CARRY)}
            carry = kept if kept else carry
        parts.append(arrays)
        finished += sizes[i]
        if progress is not None:
            progress(finished, total)
        if done is not None and done(arrays, carry):
            break
    return parts


def run_ranges(n: int, chunk: int, compute, *, checkpoint=None, progress=None) -> dict:
    """`run_chunks` over the items `range(n)` in slices of `chunk`: `compute(start, stop) ->
    dict of arrays` with `stop - start` rows; progress counts items. Returns the concatenated
    arrays."""
    count = -(-n // chunk) if n else 0
    parts = run_chunks(
        lambda i, _: (compute(i * chunk, min(n, (i + 1) * chunk)), None),
        count,
        checkpoint=checkpoint,
        progress=progress,
        units=lambda i: min(n, (i + 1) * chunk) - i * chunk,
        rows=lambda i: min(n, (i + 1) * chunk) - i * chunk,
    )
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}

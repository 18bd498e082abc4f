"""Result files: atomic writes, JSON-safe conversion, and data files with full metadata."""

import contextlib
import json
import math
import os
import re
import shutil
import socket
import stat
import tempfile
import zipfile
from pathlib import Path

import numpy as np


def jsonable(obj):
    """Convert arrays, NumPy scalars and non-finite floats (→ `null`) to plain JSON values."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if all(type(v) is float for v in obj):  # a plain row of numbers, e.g. maxima
            return [v if math.isfinite(v) else None for v in obj]
        return [jsonable(v) for v in obj]
    if hasattr(obj, "__array__") and not isinstance(obj, (str, bytes)):
        arr = np.asarray(obj)
        if arr.ndim == 0:
            return jsonable(arr.item())
        if arr.dtype.kind in "biu":
            return arr.tolist()
        if arr.dtype.kind == "f":  # whole arrays at once: large results convert in C
            finite = np.isfinite(arr)
            if finite.all():
                return arr.astype(float).tolist()
            out = arr.astype(object)
            out[~finite] = None
            return out.tolist()
        return [jsonable(v) for v in arr.tolist()]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname() or "host")[:64]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def clean_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporaries of `path` that a killed writer left (`kill -9`, a power cut):
    those named by a process of this host that no longer runs. A live writer's, another
    host's (a shared directory) and any other file are left alone. Returns the removed."""
    path = Path(path)
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.{re.escape(_host())}\.(\d+)-\w+\.partial$")
    removed = []
    try:
        names = os.listdir(path.parent)
    except OSError:
        return removed
    for name in names:
        m = pattern.match(name)
        if m and not _alive(int(m.group(1))):
            with contextlib.suppress(OSError):
                os.unlink(path.parent / name)
                removed.append(path.parent / name)
    return removed


def _special(path: Path) -> bool:
    """Whether `path` is a device, a pipe or a socket (`/dev/null`, `/dev/stdout`): written
    through, never renamed over, which would replace the device by a file."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _temp_beside(path: Path) -> Path:
    """A new temporary file beside `path`, named `.NAME.HOST.PID-RANDOM.partial` (so a later
    writer can tell a dead writer's leftovers from a live one's), after removing the stale
    temporaries of `path` (`clean_stale_temporaries`); for a device or a pipe, in the system's
    temporary directory."""
    prefix = f".{path.name}.{_host()}.{os.getpid()}-"
    if _special(path):
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".partial")
        os.close(fd)
        return Path(tmp)
    clean_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=".partial")
    os.close(fd)
    return Path(tmp)


def _replace(tmp: Path, path: Path) -> None:
    """`os.replace(tmp, path)`, or for a device or a pipe, `tmp`'s bytes written into it."""
    if _special(path):
        with open(tmp, "rb") as src, open(path, "wb") as dst:
            shutil.copyfileobj(src, dst)
        os.unlink(tmp)
    else:
        os.replace(tmp, path)


def _make_durable(tmp: Path) -> None:
    """Flush `tmp` to stable storage and give it the permissions a plain `open()` would."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    umask = os.umask(0)  # mkstemp creates 0600 files
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def fsync_dir(path: Path) -> None:
    """Make a rename in directory `path` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yield a temporary path beside `path`; if the block succeeds, fsync it, rename it over
    `path` and fsync the directory, so `path` is always either the old or the complete new file,
    even after a crash or power cut."""
    path = Path(path)
    tmp = _temp_beside(path)
    try:
        yield tmp
        _make_durable(tmp)
        _replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class Outputs:
    """A set of result files replaced together.

    `stage(path)` yields a temporary path beside `path` to write; nothing visible changes until
    `commit()` renames every staged file over its target (so a run that fails half way leaves the
    previous results untouched); `discard()` removes the temporaries instead, those still being
    written included.
    """

    def __init__(self):
        self._staged: dict[Path, Path] = {}
        self._writing: set[Path] = set()

    @contextlib.contextmanager
    def stage(self, path):
        path = Path(path)
        tmp = _temp_beside(path)
        self._writing.add(tmp)
        try:
            yield tmp
            _make_durable(tmp)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        finally:
            self._writing.discard(tmp)
        previous = self._staged.pop(path, None)
        if previous is not None:
            with contextlib.suppress(OSError):
                previous.unlink()
        self._staged[path] = tmp

    @property
    def pending(self) -> list[Path]:
        """The targets staged and not yet committed."""
        return list(self._staged)

    def commit(self) -> list[Path]:
        """Rename every staged file over its target (then fsync the directories)."""
        done = []
        for path, tmp in list(self._staged.items()):
            _replace(tmp, path)
            del self._staged[path]
            done.append(path)
        for folder in {p.parent for p in done}:
            fsync_dir(folder)
        return done

    def discard(self) -> None:
        """Remove the staged temporaries (and those still being written); the targets keep
        their previous contents."""
        for tmp in [*self._staged.values(), *self._writing]:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._staged.clear()


def writing(path, outputs: "Outputs | None" = None):
    """`outputs.stage(path)` when writing as part of a set, else `atomic_path(path)`."""
    return atomic_path(path) if outputs is None else outputs.stage(path)


def environment() -> dict:
    """Versions and device, stored in every data file for reproducibility."""
    import jax

    from .._version import __version__

    return {
        "jaxosc": __version__,
        "jax": jax.__version__,
        "numpy": np.__version__,
        "devices": [str(d) for d in jax.local_devices()],
        "platform": jax.default_backend(),
        "x64": bool(jax.config.jax_enable_x64),
    }


def write_data(path: Path, arrays: dict, meta: dict, *, outputs: Outputs | None = None) -> Path:
    """Write an `.npz` with `arrays` plus `meta` (params, settings, versions) as JSON text.

    Written atomically and durably; with `outputs` (an `Outputs`) only staged, to appear when
    the set is committed. Read back with `jaxosc.load_data(path)`.
    """
    with DataWriter(path, outputs=outputs) as data:
        data.add(arrays)
        data.close(meta)
    return Path(path)


class DataWriter:
    """The data file of `write_data`, written in pieces: `add(arrays)` deflates arrays as soon
    as they are ready (while a further result is still being computed), `close(meta)` adds the
    metadata and puts the file in place (staged in `outputs` if given). The file is the one
    `write_data` writes with all the arrays at once.

    A writer that is not closed leaves nothing behind: `abort()` (or leaving its `with` block
    without `close`, or with an error) removes the partial file, and so does `outputs.discard()`.
    `add` and `close` are called one at a time (the caller orders them, e.g. through
    `Background.result()`).
    """

    def __init__(self, path, *, outputs: Outputs | None = None, level: int = 1):
        self.path = Path(path)
        with contextlib.ExitStack() as stack:
            tmp = stack.enter_context(writing(self.path, outputs))
            fh = stack.enter_context(open(tmp, "wb"))
            self._zip = stack.enter_context(
                zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=level)
            )
            self._stack = stack.pop_all()

    def add(self, arrays: dict) -> None:
        """Deflate `arrays` (name → array) into the file."""
        if self._stack is None:
            raise ValueError(f"data file {str(self.path)!r} is already closed")
        written = set(self._zip.namelist())
        twice = sorted(name for name in arrays if f"{name}.npy" in written)
        if twice:
            raise ValueError(f"data file {str(self.path)!r} already holds {', '.join(twice)}")
        try:
            for name, value in arrays.items():
                with self._zip.open(f"{name}.npy", "w", force_zip64=True) as out:
                    np.lib.format.write_array(out, np.asanyarray(value), allow_pickle=False)
        except BaseException:
            self.abort()
            raise

    def close(self, meta: dict) -> Path:
        """Add `meta` (with the versions and devices) and put the file in place."""
        text = json.dumps(jsonable({**meta, "environment": environment()}))
        self.add({"metadata": np.asarray(text)})
        stack, self._stack = self._stack, None
        stack.close()
        return self.path

    def abort(self) -> None:
        """Give the file up: the partial file is removed, the target keeps what it had."""
        stack, self._stack = self._stack, None
        if stack is not None:
            err = RuntimeError(f"data file {str(self.path)!r} not completed")
            stack.__exit__(RuntimeError, err, None)

    def __enter__(self) -> "DataWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.abort()


def load_data(path) -> tuple[dict, dict]:
    """Read a jaxosc data file: returns `(arrays, metadata)`.

    Raises `InputError` (a `ValueError`) naming the file if it is missing, unreadable, not an
    `.npz` archive, or its metadata is not JSON.
    """
    from .._errors import InputError

    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files if k != "metadata"}
            meta = json.loads(str(data["metadata"])) if "metadata" in data.files else {}
    except (OSError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as err:
        reason = getattr(err, "strerror", None) or f"{type(err).__name__}: {err}".splitlines()[0]
        raise InputError(f"cannot read data file {str(path)!r}: {reason}") from None
    if not isinstance(meta, dict):
        raise InputError(f"data file {str(path)!r} has malformed metadata (not a JSON object)")
    return arrays, meta

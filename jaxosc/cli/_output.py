"""What a command writes: log lines on stderr, the result on stdout (`say`, `emit_json`), result
files staged with the running command (`write_data`, `data_writer`, `save_figure`), progress
bars, and the short texts several commands print."""

import json
import sys
import tempfile
from pathlib import Path

from .. import _settings, _timings
from .._errors import InputError, status_counts
from ..io._results import DataWriter, jsonable, write_data as _write_data
from ._run import current_run, outputs


def output_dir(args) -> Path:
    """The `--out` directory, created if missing; `InputError` if it cannot be written."""
    path = Path(args.out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as err:
        raise InputError(
            f"output directory {str(path)!r} is not writable: {err.strerror}"
        ) from None
    return path


def log(*parts) -> None:
    """A progress, warning or log line on stderr (stdout holds the results)."""
    try:
        print(*parts, file=sys.stderr, flush=True)
    except (BrokenPipeError, ValueError, AttributeError):  # stderr closed: nothing to tell
        pass


def say(*parts) -> None:
    """A line of the human-readable result on stdout (commands print it instead of `--json`).

    Within a command, the result files are put in place first (see `emit_json`)."""
    text = " ".join(str(p) for p in parts) + "\n"
    run = current_run()
    if run is None:
        print(text, end="", file=sys.stdout, flush=True)
        return
    run.commit()
    run.write_stdout(text)


class ProgressBar:
    """A tqdm bar on stderr that is also the progress callback `bar(done, total)` (the one
    convention of the library's chunked computations); `update(n)` advances it by `n`."""

    def __init__(self, total: int, desc: str, disable: bool):
        from tqdm import tqdm

        self._bar = tqdm(total=total, desc=desc, file=sys.stderr, disable=disable, leave=False)

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None and total != self._bar.total:
            self._bar.total = total
        self._bar.update(max(0, int(done) - self._bar.n))

    def update(self, n: int = 1) -> None:
        self._bar.update(n)

    @property
    def n(self) -> int:
        return self._bar.n

    def close(self) -> None:
        self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(total: int, desc: str, *, disable: bool | None = None) -> ProgressBar:
    """A progress bar on stderr (disabled when stderr is not a terminal, unless forced)."""
    if disable is None:
        disable = not sys.stderr.isatty() and not _settings.flag("JAXOSC_PROGRESS", strict=False)
    return ProgressBar(total, desc, disable)


def write_data(path, arrays: dict, meta: dict) -> Path:
    """`io.write_data`, staged as one of the running command's result files."""
    return _write_data(path, arrays, meta, outputs=outputs())


def data_writer(path) -> DataWriter:
    """`io.DataWriter` (a data file written in pieces), staged as one of the running command's
    result files; a command that ends before closing it leaves no file."""
    return DataWriter(path, outputs=outputs())


def emit_json(payload: dict, wait=()) -> None:
    """Put the result files in place, then print exactly one JSON object on stdout.

    `wait`: `Background` writes of result files to finish first (the JSON text is made while
    they run)."""
    for job in wait:
        job.result()
    if _timings.TIMINGS.active:
        payload = {**payload, "timings": _timings.TIMINGS.summary()}
    text = json.dumps(jsonable(payload)) + "\n"
    run = current_run()
    if run is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    run.commit()
    run.write_stdout(text)


def save_figure(fig, out: Path, stem: str, formats=("png", "pdf")) -> list[str]:
    """Save `fig` as `out/stem.png` (and `.pdf`), staged with the command's results; returns
    the paths."""
    import matplotlib.pyplot as plt

    from ..io._results import writing

    paths = []
    try:
        # the tight frame measured once for every format (`bbox_inches="tight"` lays the
        # figure out again for each)
        frame = fig.get_tightbbox().padded(plt.rcParams["savefig.pad_inches"])
        for fmt in formats:
            path = Path(out) / f"{stem}.{fmt}"
            with writing(path, outputs()) as tmp:
                fig.savefig(tmp, format=fmt, dpi=130, bbox_inches=frame)
            paths.append(str(path))
    finally:
        plt.close(fig)
    return paths


def failed_note(results) -> str:
    """Title suffix counting the diverged / non-finite steps, which the figures leave out."""
    counts = [status_counts(r.status) for r in results.values()]
    bad = sum(c["diverged"] + c["nonfinite"] for c in counts)
    return f"\n{bad} steps diverged or went non-finite (not drawn)" if bad else ""


def gradient_text(point: dict) -> str:
    """One summary line of a special point's `"gradients"`: `d omega/d q = 0.123, ...` (the
    point's continuation parameter in place of omega where it has one), and why a gradient is
    missing where one is."""
    grads = point.get("gradients") or {}
    of = point.get("param") or "omega"
    parts = [
        f"d {of}/d {name} = {value:.6g}" if value is not None else f"d {of}/d {name}: none"
        for name, value in grads.items()
    ]
    reason = point.get("gradients_reason")
    return ", ".join(parts) + (f" ({reason})" if reason else "")

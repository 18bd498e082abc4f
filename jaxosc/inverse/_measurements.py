"""Measured data in SI units: time-series and sweep-curve CSV files, and synthetic measurements.

Time-series CSV: header `t,x1,x2` (s, m, m). Sweep CSV: header `Omega,amp1,amp2,direction`
(rad/s, m, m, `up`|`down`; amplitudes are √2·RMS). Lines starting with `#` are comments;
`# key = value` comment lines carry metadata (values in JSON where possible). Anything that
cannot be used is rejected with an `InputError` naming the file, line and problem.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from .._errors import InputError
from ..io._results import jsonable, writing

TIME_SERIES_COLUMNS = ("t", "x1", "x2")
SWEEP_COLUMNS = ("Omega", "amp1", "amp2", "direction")
MIN_SAMPLES = 20
MIN_SWEEP_POINTS = 3
# Reading a data file stops here: a larger file (or a device such as /dev/zero) is refused
# before it can fill the memory. 64 MiB holds about two million rows of `t,x1,x2`.
MAX_DATA_BYTES = 64 * 2**20


@dataclasses.dataclass(frozen=True)
class TimeSeries:
    """Displacements of both carts at increasing times.

    **Fields:** `t` `(M,)` (s), `x` `(M, 2)` ($x_1, x_2$ in m), `meta` (dict from `#` lines).
    """

    t: np.ndarray
    x: np.ndarray
    meta: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class SweepCurves:
    """Steady-state amplitudes against beam speed, per sweep direction (rows in sweep order).

    **Fields:** `omega` (rad/s), `amplitude` `(S, 2)` (√2·RMS of $x_1, x_2$ in m) and
    `direction` `(S,)` (`"up"`/`"down"`), `meta`.
    """

    omega: np.ndarray
    amplitude: np.ndarray
    direction: np.ndarray
    meta: dict = dataclasses.field(default_factory=dict)

    def part(self, direction: str):
        """`(omega, amplitude)` of one direction, in sweep order."""
        sel = self.direction == direction
        return self.omega[sel], self.amplitude[sel]


def _parse_meta(line: str, meta: dict) -> None:
    body = line.lstrip("#").strip()
    if "=" not in body:
        return
    key, _, value = body.partition("=")
    try:
        meta[key.strip()] = json.loads(value.strip())
    except ValueError:
        meta[key.strip()] = value.strip()


def _read_rows(path):
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_DATA_BYTES + 1)
        if len(raw) > MAX_DATA_BYTES:
            raise InputError(
                f"data file {str(path)!r} is larger than the limit of {MAX_DATA_BYTES // 2**20} MiB"
            )
        text = raw.decode("utf-8-sig")  # a byte-order mark before the header is dropped
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or type(err).__name__
        raise InputError(f"cannot read data file {str(path)!r}: {reason}") from None
    meta, header, rows = {}, None, []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            _parse_meta(line, meta)
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = cells
        else:
            rows.append((number, cells))
    if header is None:
        raise InputError(f"data file {str(path)!r} has no header line")
    return path, header, rows, meta


def _column_index(path, header, wanted):
    missing = [c for c in wanted if c not in header]
    if missing:
        raise InputError(
            f"data file {str(path)!r} is missing column(s) {', '.join(missing)} "
            f"(header: {','.join(header)}; expected {','.join(wanted)})"
        )
    return [header.index(c) for c in wanted]


def _number(path, number, column, cell):
    try:
        value = float(cell)
    except ValueError:
        raise InputError(
            f"non-numeric value {cell!r} in column {column} at line {number} of {str(path)!r}"
        ) from None
    if not math.isfinite(value):
        raise InputError(
            f"non-finite value {cell!r} in column {column} at line {number} of {str(path)!r}"
        )
    return value


def _cells(path, rows, index, columns):
    out = []
    for number, cells in rows:
        if len(cells) <= max(index):
            raise InputError(
                f"line {number} of {str(path)!r} has {len(cells)} values; the "
                f"header has {max(index) + 1} or more"
            )
        out.append((number, [cells[i] for i in index]))
    return out


def read_time_series(path) -> TimeSeries:
    """Read and validate a time-series CSV (`t,x1,x2`); raises `InputError` naming the problem."""
    path, header, rows, meta = _read_rows(path)
    index = _column_index(path, header, TIME_SERIES_COLUMNS)
    lines = _cells(path, rows, index, TIME_SERIES_COLUMNS)
    data = np.array(
        [
            [_number(path, n, c, v) for c, v in zip(TIME_SERIES_COLUMNS, vals, strict=True)]
            for n, vals in lines
        ]
    ).reshape(-1, 3)
    if len(data) < MIN_SAMPLES:
        raise InputError(
            f"data file {str(path)!r} has too few samples ({len(data)}); need at "
            f"least {MIN_SAMPLES}"
        )
    step = np.diff(data[:, 0])
    if np.any(step <= 0):
        bad = int(np.argmax(step <= 0)) + 1
        raise InputError(
            f"time column t is not increasing at line {lines[bad][0]} of "
            f"{str(path)!r} (t = {float(data[bad, 0]):g} after {float(data[bad - 1, 0]):g})"
        )
    return TimeSeries(t=data[:, 0], x=data[:, 1:], meta=meta)


def read_sweep(path) -> SweepCurves:
    """Read and validate a sweep CSV (`Omega,amp1,amp2,direction`)."""
    path, header, rows, meta = _read_rows(path)
    index = _column_index(path, header, SWEEP_COLUMNS)
    omega, amp, direction = [], [], []
    for number, (w, a1, a2, d) in _cells(path, rows, index, SWEEP_COLUMNS):
        omega.append(_number(path, number, "Omega", w))
        amp.append([_number(path, number, "amp1", a1), _number(path, number, "amp2", a2)])
        if d not in ("up", "down"):
            raise InputError(
                f"direction must be up or down, got {d!r} at line {number} of {str(path)!r}"
            )
        if omega[-1] <= 0 or min(amp[-1]) < 0:
            raise InputError(
                f"beam speed must be positive and amplitudes non-negative at line "
                f"{number} of {str(path)!r}"
            )
        direction.append(d)
    curves = SweepCurves(np.array(omega), np.array(amp).reshape(-1, 2), np.array(direction), meta)
    for d, sign in (("up", 1), ("down", -1)):
        w, _ = curves.part(d)
        if 0 < len(w) < MIN_SWEEP_POINTS:
            raise InputError(
                f"data file {str(path)!r} has too few {d} points ({len(w)}); need "
                f"at least {MIN_SWEEP_POINTS}"
            )
        if np.any(sign * np.diff(w) <= 0):
            raise InputError(
                f"Omega of the {d} sweep in {str(path)!r} must be "
                f"{'increasing' if sign > 0 else 'decreasing'} in file order"
            )
    if len(curves.omega) == 0:
        raise InputError(f"data file {str(path)!r} has no sweep points")
    return curves


def read_measurements(path) -> TimeSeries | SweepCurves:
    """Read a time-series or a sweep CSV, telling them apart by the header."""
    _, header, _, _ = _read_rows(path)
    if "Omega" in header or "direction" in header:
        return read_sweep(path)
    return read_time_series(path)


def _write(path, header, rows, meta, outputs=None):
    path = Path(path)
    lines = [f"# {k} = {json.dumps(jsonable(v))}" for k, v in meta.items()]
    lines.append(",".join(header))
    lines += [",".join(row) for row in rows]
    with writing(path, outputs) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


def write_time_series(path, data: TimeSeries, *, outputs=None) -> Path:
    """Write `data` as a time-series CSV (metadata in `#` lines), atomically (with `outputs`, an
    `io.Outputs`: staged until the set is committed)."""
    rows = [(f"{t:.9g}", f"{a:.9e}", f"{b:.9e}") for t, (a, b) in zip(data.t, data.x, strict=True)]
    return _write(path, TIME_SERIES_COLUMNS, rows, data.meta, outputs)


def write_sweep(path, data: SweepCurves, *, outputs=None) -> Path:
    """Write `data` as a sweep CSV, atomically (`outputs` as in `write_time_series`)."""
    rows = [
        (f"{w:.9g}", f"{a:.9e}", f"{b:.9e}", str(d))
        for w, (a, b), d in zip(data.omega, data.amplitude, data.direction, strict=True)
    ]
    return _write(path, SWEEP_COLUMNS, rows, data.meta, outputs)


JUMP_COLUMNS = ("beam_speed", "omega_jump_down", "omega_jump_up")
JUMP_AMPLITUDES = ("amp_before_down", "amp_before_up")
JUMP_MEASURED = ("omega_jump_down", "omega_jump_up", *JUMP_AMPLITUDES)


def _config_names():
    from ..model._params import PhysicalParams

    return tuple(dict.fromkeys((*PhysicalParams.__dataclass_fields__, *PhysicalParams.TIED)))


@dataclasses.dataclass(frozen=True)
class JumpMeasurements:
    """Jump frequencies of up/down beam-speed sweeps, one row per experiment.

    **Fields:** `beam_speed` `(R,)`: the beam speed Ω (rad/s) at which the row's experiment
    set the carts moving on the upper branch and from which both of its sweeps start (up to
    the jump down, down to the jump up); it tells the model which branch was measured.
    `values`: `{column: (R,)}` of the
    measured `omega_jump_down`, `omega_jump_up` (rad/s) and, where given, `amp_before_down`,
    `amp_before_up` (m, √2·RMS of cart 1 on the upper branch next to the jump); `sd`:
    `{column: (R,)}` of the given `sd_<column>` uncertainties; `config`: `{name: (R,)}` of the
    per-row Table 1 quantities (SI) in which the experiments differ; `meta` (a `sweep_step`
    entry, ΔΩ in rad/s, gives frequencies without `sd_` columns the uncertainty ΔΩ/√12).
    """

    beam_speed: np.ndarray
    values: dict
    sd: dict = dataclasses.field(default_factory=dict)
    config: dict = dataclasses.field(default_factory=dict)
    meta: dict = dataclasses.field(default_factory=dict)

    @property
    def rows(self) -> int:
        return int(self.beam_speed.size)

    def row_config(self, i: int) -> dict:
        """`{name: value}` of row `i`'s configuration columns."""
        return {k: float(v[i]) for k, v in self.config.items()}


def read_jumps(path) -> JumpMeasurements:
    """Read and validate a jump CSV (`beam_speed,omega_jump_down,omega_jump_up`, optional
    `amp_before_down`, `amp_before_up`, `sd_<column>` and configuration columns named as
    Table 1 quantities, e.g. `m1` or `T`); raises `InputError` naming the problem."""
    path, header, rows, meta = _read_rows(path)
    _column_index(path, header, JUMP_COLUMNS)
    config_names = _config_names()
    known = set(JUMP_COLUMNS) | set(JUMP_AMPLITUDES) | {"sd_" + c for c in JUMP_MEASURED}
    for name in header:
        if name not in known and name not in config_names:
            raise InputError(
                f"data file {str(path)!r} has an unknown column {name!r} (jump columns: "
                f"{', '.join(JUMP_COLUMNS + JUMP_AMPLITUDES)}, sd_<column>, or a Table 1 "
                "quantity that differs between rows)"
            )
    if len(set(header)) != len(header):
        raise InputError(f"data file {str(path)!r} names a column twice")
    if not rows:
        raise InputError(f"data file {str(path)!r} has no rows")
    index = list(range(len(header)))
    table = {name: [] for name in header}
    for number, cells in _cells(path, rows, index, header):
        for name, cell in zip(header, cells, strict=True):
            value = _number(path, number, name, cell)
            if name in config_names:
                ok = value >= 0
            else:
                ok = value > 0 if not name.startswith(("amp_", "sd_amp_")) else value >= 0
                ok = ok and not (name.startswith("sd_") and value == 0)
            if not ok:
                sign = "non-negative" if name in config_names else "positive"
                raise InputError(
                    f"column {name} must be {sign}, got {cell!r} at line {number} of {str(path)!r}"
                )
            table[name].append(value)
    table = {k: np.asarray(v, float) for k, v in table.items()}
    values = {k: table[k] for k in JUMP_MEASURED if k in table}
    sd = {k[3:]: table[k] for k in table if k.startswith("sd_")}
    for k in sd:
        if k not in values:
            raise InputError(f"data file {str(path)!r} has sd_{k} but no column {k}")
    up, down, launch = values["omega_jump_up"], values["omega_jump_down"], table["beam_speed"]
    bad = np.flatnonzero((up >= down) | (launch >= down))
    if bad.size:
        raise InputError(
            "need omega_jump_up < omega_jump_down and beam_speed < omega_jump_down (the up "
            f"sweep starts below its jump) at line {rows[int(bad[0])][0]} of {str(path)!r}"
        )
    step = meta.get("sweep_step")
    if step is not None and not (isinstance(step, (int, float)) and step > 0):
        raise InputError(f"sweep_step in {str(path)!r} must be a positive number, got {step!r}")
    config = {k: table[k] for k in header if k in config_names}
    return JumpMeasurements(table["beam_speed"], values, sd, config, meta)


def write_jumps(path, data: JumpMeasurements, *, outputs=None) -> Path:
    """Write `data` as a jump CSV, atomically (`outputs` as in `write_time_series`)."""
    header = list(JUMP_COLUMNS) + [k for k in JUMP_AMPLITUDES if k in data.values]
    header += [f"sd_{k}" for k in JUMP_MEASURED if k in data.sd] + list(data.config)
    table = {"beam_speed": data.beam_speed, **data.values}
    table.update({f"sd_{k}": v for k, v in data.sd.items()})
    table.update(data.config)
    rows = [tuple(f"{float(table[h][i]):.10g}" for h in header) for i in range(data.rows)]
    return _write(path, header, rows, data.meta, outputs)

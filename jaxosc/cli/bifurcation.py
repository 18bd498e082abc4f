"""`python -m jaxosc.bifurcation`: the paper's bifurcation diagrams (Figs bif4, bif2).

Forward (blue) and backward (red) phase-continuous frequency sweeps from one initial state, run
together as one batch: panels (a) local maxima of u1, (b) u2 at those maxima, (c) local maxima
of u2, (d) the largest Lyapunov exponent. Defaults follow the paper: case A forward
1.15 -> 1.70 and backward 1.15 -> 0.90 from (0.55, 0.22, 1.1, -1.1); case B forward
1.11 -> 1.15 and backward 1.11 -> 1.00 from (0.99, 0.88, 1.1, 0); 100 transient and 50
recorded periods per step. `--mode brute`: independent trajectories over a grid instead.
"""

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from .._errors import InputError
from ..io._results import jsonable
from ._common import (
    Background,
    add_devices_flag,
    check_budget,
    check_positive_int,
    cli_main,
    data_writer,
    emit_json,
    failed_note,
    log,
    make_parser,
    name_suffix,
    needs_range,
    open_checkpoint,
    output_dir,
    params_from_args,
    parse_float,
    parse_ic,
    progress,
    save_figure,
    say,
    setup_devices,
    system_defaults,
    system_from_args,
    wants_plot,
)
from ._worker import Worker, WorkerError
from .harmonic_balance import (
    add_overlay_flag,
    check_overlay,
    overlay as hb_overlay,
    response_arrays as hb_arrays,
)

DEFAULT_POINTS = 100


def build_parser():
    parser = make_parser("bifurcation", __doc__, fixed_step=True)
    parser.add_argument(
        "--mode",
        default="sweep",
        choices=("sweep", "brute"),
        help="sweep: forward/backward continuation (default); brute: "
        "independent trajectories from the same initial state",
    )
    parser.add_argument("--omega-start", default=None, help="start of both sweeps (per case)")
    parser.add_argument("--omega-up", default=None, help="end of the forward sweep (per case)")
    parser.add_argument("--omega-down", default=None, help="end of the backward sweep (per case)")
    parser.add_argument(
        "--omega-min", default=None, help="brute mode: lowest frequency (default: --omega-down)"
    )
    parser.add_argument(
        "--omega-max", default=None, help="brute mode: highest frequency (default: --omega-up)"
    )
    parser.add_argument(
        "--points",
        type=int,
        default=DEFAULT_POINTS,
        help=f"frequency steps per direction, or grid points in brute mode "
        f"(default {DEFAULT_POINTS})",
    )
    parser.add_argument(
        "--transient", type=int, default=100, help="discarded periods per step (100)"
    )
    parser.add_argument("--periods", type=int, default=50, help="recorded periods per step (50)")
    parser.add_argument(
        "--lyapunov",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="largest Lyapunov exponent at every step, panel (d) (default on)",
    )
    parser.add_argument(
        "--cxa",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="overlay the averaged (CxA) steady states, continued over the diagram's frequency "
        "range, on panels (a) and (c), and add them to the JSON (default: on in sweep mode, "
        "off in brute mode, where its continuation would cost more than the diagram)",
    )
    parser.add_argument(
        "--maxima", type=int, default=8, help="buffer slots per period for local maxima (8)"
    )
    parser.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="steps per compiled chunk (sweep, default 10) or trajectories per "
        "batch (brute, default all): progress and checkpoint granularity",
    )
    parser.add_argument(
        "--no-checkpoint", action="store_true", help="do not keep finished chunks for resuming"
    )
    add_overlay_flag(parser)
    add_devices_flag(parser)
    return parser


def _branch(result, summary) -> dict:
    lle = None if result.lle is None else result.lle
    return {
        "omega": result.value,
        "u1_max": result.maxima_lists("u1"),
        "u2_at_u1_max": result.maxima_lists("u2_at_u1"),
        "u2_max": result.maxima_lists("u2"),
        "lle": lle,
        "lle_error": result.lle_error,
        "amplitude_u1": result.amplitude[:, 0],
        "amplitude_u2": result.amplitude[:, 1] if result.amplitude.shape[1] > 1 else None,
        "motion": summary["labels"],
        "status": [["ok", "diverged", "nonfinite", "overflow"][int(s)] for s in result.status],
        "final_state": result.final[-1],
        "summary": {k: v for k, v in summary.items() if k != "labels"},
    }


def _arrays(prefix: str, result) -> dict:
    out = {
        f"{prefix}_omega": result.value,
        f"{prefix}_amplitude": result.amplitude,
        f"{prefix}_final": result.final,
        f"{prefix}_status": result.status,
    }
    if result.strobe is not None:
        out[f"{prefix}_strobe"] = result.strobe
    if result.lle is not None:
        out[f"{prefix}_lle"] = result.lle
    if result.lle_error is not None:
        out[f"{prefix}_lle_error"] = result.lle_error
    mx = result.maxima
    for name in ("u1", "u2_at_u1", "u2", "n1", "n2", "overflow"):
        out[f"{prefix}_maxima_{name}"] = getattr(mx, name)
    return out


def _largest(values) -> float:
    values = np.asarray(values, float) if values is not None else np.array([np.nan])
    return float(np.nanmax(values)) if np.isfinite(values).any() else math.nan


def _describe(name: str, result, summary) -> None:
    omega = np.asarray(result.value)
    motions = ", ".join(f"{k} x{v}" for k, v in summary["motions"].items())
    a1, a2 = (summary["max_amplitude"] + [float("nan")])[:2]
    say(
        f"{name}: {len(omega)} steps {omega[0]:g} -> {omega[-1]:g}: {motions}; "
        f"largest sqrt2*RMS a1 = {a1:.4f}, a2 = {a2:.4f}"
    )
    peaks = [_largest(getattr(result.maxima, n)) for n in ("u1", "u2")]
    if result.maxima is not None and np.isfinite(peaks).any():
        say(
            f"  largest maximum of u1 = {peaks[0]:.4f}, of u2 = {peaks[1]:.4f} "
            "(panels (a) and (c) plot these maxima)"
        )
    shown = summary["transitions"]
    if len(shown) > 8:  # a chaotic window flips between labels at every step
        say(f"  {len(shown)} changes of motion; the first and last three:")
        shown = shown[:3] + shown[-3:]
    for t in shown:
        say(
            f"  {t['from']} -> {t['to']} between omega = {t['omega'][0]:.4f} and "
            f"{t['omega'][1]:.4f} (sqrt2*RMS a1 {t['a1'][0]:.4f} -> {t['a1'][1]:.4f})"
        )
    if summary["overflow_steps"]:
        log(
            f"  warning: the maxima buffer overflowed at {summary['overflow_steps']} steps "
            "(rerun with a larger --maxima)"
        )
    bad = summary["status"]["diverged"] + summary["status"]["nonfinite"]
    if bad:
        log(f"  warning: {bad} steps diverged or went non-finite (status in the output)")


def _cxa_branches(params, omega_min: float, omega_max: float):
    """The CxA branches over the diagram's range (computed in the overlay's worker)."""
    from ..averaging._response import frequency_response_branches

    return frequency_response_branches(params, omega_min, omega_max)


def _cxa_overlay(params, omega_min: float, omega_max: float):
    """CxA branches over the diagram's range, or `None` (with a warning) where they fail.

    The overlay is an addition to the time-domain diagram: a continuation that cannot be
    completed for unusual parameters must not cost the finished sweeps.
    """
    try:
        return _cxa_branches(params, omega_min, omega_max)
    except Exception as err:  # reported; the diagram is still written
        _overlay_skipped(type(err).__name__, err)
        return None


def _overlay_skipped(kind: str, err) -> None:
    log(f"warning: CxA overlay skipped: {kind}: {err}".splitlines()[0])


class _CxaOverlay:
    """The CxA overlay, computed alongside the diagram: in a thread of this process, or in
    `worker`, a process at the lowest priority (`_worker`, `JAXOSC_OVERLAY=process`) that takes
    only the cores the diagram leaves idle. `result()`: the branches, or `None` with a
    warning."""

    def __init__(self, params, omega_min: float, omega_max: float, worker=None):
        self._worker, self._thread = worker, None
        if worker is not None:
            worker.submit("jaxosc.cli.bifurcation:_cxa_branches", params, omega_min, omega_max)
        else:
            self._thread = Background(_cxa_overlay, params, omega_min, omega_max)

    def running(self) -> bool:
        return (self._worker or self._thread).running()

    def result(self):
        if self._thread is not None:
            return self._thread.result()
        try:
            return self._worker.result()
        except WorkerError as err:
            _overlay_skipped(err.kind, err)
            return None


OVERLAY_CHOICES = ("thread", "process")


def _overlay_mode() -> str:
    """Where the overlay is computed, from `JAXOSC_OVERLAY` (checked before any work): `thread`
    (the default: the shortest wall time on a machine of few cores, since the command's own
    import of JAX serves it) or `process` (a worker at nice 19, which yields the cores while
    the diagram's batch runs: a shorter `elapsed_s`, for a second import of JAX)."""
    from .._settings import choice

    return choice("JAXOSC_OVERLAY", "thread", OVERLAY_CHOICES)


def _overlay_worker(args, mode: str):
    """The overlay's worker for `mode` `process` (`_overlay_mode`), started as soon as the flags
    are parsed (before this process imports JAX, so that the worker's imports overlap the
    command's own); `None` for the thread, for `--no-cxa` and for a `--system` of the user's,
    which has no overlay. A command line refused by the later checks stops it at once (the
    command's end stops its workers, `cli_main`)."""
    if mode != "process" or not args.cxa or getattr(args, "system", None) is not None:
        return None
    try:
        return Worker(preload="jaxosc.averaging._response")
    except OSError:  # no process here: the overlay runs in a thread
        return None


@dataclasses.dataclass(frozen=True)
class _Options:
    """The checked flags of one run (`_options`); `case` names the run (a System of the
    user's: its class name), `settings` are the data file's and the checkpoint's."""

    case: str
    system: object
    brute: bool
    start: float
    up: float | None
    down: float | None
    lo: float
    hi: float
    span: tuple
    y0: np.ndarray
    points: int
    transient: int
    periods: int
    spp: int
    slots: int
    chunk: int | None
    hb_harmonics: object
    params: object
    pdict: dict
    vel: object
    out: Path
    settings: dict


def _options(args, cxa_given: bool) -> _Options:
    """Every flag checked, before any work (one line and exit 2 for a bad one)."""
    from ..analyses._bifurcation import PAPER_DEFAULTS
    from ..model._oscillator import OSCILLATOR
    from ..model._params import _check_case
    from ..model._system import velocity_components

    case = _check_case(args.case)
    system = system_from_args(args)
    d = PAPER_DEFAULTS[case] if system == OSCILLATOR else system_defaults(system)

    def freq(text, default, flag, need=True):
        if text is None and default is None:
            if not need:
                return None
            both = {"--omega-min": "--omega-min and --omega-max"}
            raise needs_range(system, both.get(flag, "--omega-down and --omega-up"))
        return default if text is None else parse_float(text, flag, positive=True)

    start = freq(args.omega_start, d["omega_start"], "--omega-start")
    brute = args.mode == "brute"
    # a System without a frequency_range: sweeps need --omega-down/--omega-up, brute force
    # --omega-min/--omega-max
    up = freq(args.omega_up, d["omega_up"], "--omega-up", need=not brute)
    down = freq(args.omega_down, d["omega_down"], "--omega-down", need=not brute)
    y0 = parse_ic(args.ic, default=d["ic"], system=system)
    points = check_positive_int(args.points, "--points", minimum=2)
    transient = check_positive_int(args.transient, "--transient", minimum=0)
    periods = check_positive_int(args.periods, "--periods", minimum=2)
    spp = check_positive_int(args.steps_per_period, "--steps-per-period", minimum=4)
    slots = check_positive_int(args.maxima, "--maxima", minimum=1)
    chunk = None if args.chunk is None else check_positive_int(args.chunk, "--chunk")
    hb_harmonics = check_overlay(args)
    params = params_from_args(args, omega=start)
    pdict = system.params_dict(params)
    vel = None if system == OSCILLATOR else velocity_components(system)
    if system != OSCILLATOR:
        case = type(system).__name__
        if cxa_given:
            raise InputError(
                f"--cxa overlays the paper's averaged (CxA) equations, not --system {args.system}"
            )
        args.cxa = False  # (the default overlay is the oscillator's)
        if hb_harmonics is not None:
            log("note: the HB overlay exists for the paper's oscillator only; skipped")
            hb_harmonics = None
    out = output_dir(args)
    settings = {
        "mode": args.mode,
        "ic": y0,
        "points": points,
        "transient": transient,
        "periods": periods,
        "steps_per_period": spp,
        "method": args.method,
        "maxima": slots,
        "lyapunov": args.lyapunov,
        "chunk": chunk,
    }
    lo = freq(args.omega_min, down, "--omega-min")  # checked in sweep mode too, unused there
    hi = freq(args.omega_max, up, "--omega-max")
    if brute:
        if not lo < hi:
            raise InputError(f"--omega-min ({lo:g}) must be below --omega-max ({hi:g})")
        settings.update(omega_min=lo, omega_max=hi)
    else:
        if not down < start < up:  # forward runs up from the start, backward down from it
            raise InputError(
                f"sweep mode needs --omega-down < --omega-start < --omega-up, got "
                f"{down:g}, {start:g}, {up:g}"
            )
        settings.update(omega_start=start, omega_up=up, omega_down=down)
    lanes = points * (1 if brute else 2) * (2 if args.lyapunov else 1)
    batch = (points if chunk is None else min(chunk, points)) if brute else 2 * (chunk or 10)
    check_budget(
        args,
        steps=lanes * (transient + periods) * spp,
        memory=batch * periods * (4 + 6 * slots) * 8.0 * 3,
    )  # strobe, maxima tables
    span = (lo, hi) if brute else (min(start, up, down), max(start, up, down))
    return _Options(
        case, system, brute, start, up, down, lo, hi, span, y0, points, transient, periods,
        spp, slots, chunk, hb_harmonics, params, pdict, vel, out, settings,
    )  # fmt: skip


def _diagram(args, o: _Options, ckpt, devices):
    """The sweeps (or the brute-force grid): `(diagram, summaries, payload, arrays, stem,
    elapsed)`."""
    from ..analyses._bifurcation import (
        BifurcationDiagram,
        bifurcation_diagram,
        brute_force_diagram,
        brute_force_steps,
        summarize_sweep,
    )

    common = dict(
        transient=o.transient,
        periods=o.periods,
        steps_per_period=o.spp,
        method=args.method,
        maxima=o.slots,
        lyapunov=args.lyapunov,
        checkpoint=ckpt,
        devices=devices,
        system=o.system,
    )
    t0 = time.perf_counter()
    if o.brute:
        grid = np.linspace(o.lo, o.hi, o.points)
        with progress(o.points, "brute force") as bar:
            result = brute_force_diagram(
                o.params, o.y0, grid, chunk=o.chunk, progress=bar, **common
            )
        elapsed = time.perf_counter() - t0
        diagram = BifurcationDiagram(brute=result)
        summaries = {"brute": summarize_sweep(result, velocities=o.vel)}
        payload = {
            "case": o.case,
            "mode": "brute",
            "brute": _branch(result, summaries["brute"]),
            "trajectory_steps": brute_force_steps(result, o.transient, o.periods, o.spp),
            "elapsed_s": elapsed,
        }
        arrays, stem = _arrays("brute", result), f"bifurcation_brute_{o.case}" + name_suffix(args)
        return diagram, summaries, payload, arrays, stem, elapsed
    with progress(o.points, "sweep") as bar:
        diagram = bifurcation_diagram(
            o.params,
            o.y0,
            omega_start=o.start,
            omega_up=o.up,
            omega_down=o.down,
            points=o.points,
            chunk=10 if o.chunk is None else o.chunk,
            progress=bar,
            **common,
        )
    elapsed = time.perf_counter() - t0
    summaries = {
        k: summarize_sweep(getattr(diagram, k), velocities=o.vel) for k in ("forward", "backward")
    }
    payload = {
        "case": o.case,
        "mode": "sweep",
        "forward": _branch(diagram.forward, summaries["forward"]),
        "backward": _branch(diagram.backward, summaries["backward"]),
        "trajectory_steps": 2 * o.points * (o.transient + o.periods) * o.spp,
        "elapsed_s": elapsed,
    }
    arrays = {**_arrays("forward", diagram.forward), **_arrays("backward", diagram.backward)}
    return diagram, summaries, payload, arrays, f"bifurcation_{o.case}" + name_suffix(args), elapsed


def _overlays(args, o: _Options, overlay, payload, summaries):
    """The CxA overlay's result (computed alongside) and the HB overlay, into `payload`:
    `(cxa, hb, their arrays)`."""
    more: dict = {}
    cxa = None
    if overlay is not None:
        from ..averaging._response import response_arrays, summarize_response

        if args.json and overlay.running():  # convert the diagram's JSON while it finishes
            payload.update({k: jsonable(payload[k]) for k in summaries})
        cxa = overlay.result()
        payload["cxa"] = None if cxa is None else summarize_response(cxa)
        if cxa is not None:
            more.update(response_arrays(cxa, prefix="cxa_"))
    hb = None
    if o.hb_harmonics is not None:
        hb, payload["hb"] = hb_overlay(o.params, *o.span, o.hb_harmonics)
        if hb is not None:
            more.update(hb_arrays(hb, prefix="hb_"))
    return cxa, hb, more


def _figure(args, o: _Options, diagram, summaries, stem, cxa, hb) -> list[str]:
    """The figure's files (none with `--no-plot`)."""
    from ..model._oscillator import OSCILLATOR

    if not wants_plot(args, o.system):
        return []
    if o.system != OSCILLATOR:
        from ..plots import plot_system_bifurcation

        return save_figure(plot_system_bifurcation(diagram, o.system), o.out, stem)
    from ..plots import plot_bifurcation

    friction = "no friction" if args.no_friction else "with friction"
    title = f"case {o.case}, {friction}: " + (
        f"brute force from {np.asarray(o.y0).tolist()}"
        if o.brute
        else f"sweeps from omega = {o.start:g}, {np.asarray(o.y0).tolist()}"
    )
    title += failed_note({k: getattr(diagram, k) for k in summaries})
    resolution = f"{args.method} at {o.spp} steps per period over {o.periods} periods"
    fig = plot_bifurcation(diagram, title=title, cxa=cxa, lle_resolution=resolution, hb=hb)
    return save_figure(fig, o.out, stem)


@cli_main
def main(argv):
    overlay_mode = _overlay_mode()  # a bad JAXOSC_OVERLAY is refused before any work
    args = build_parser().parse_args(argv)
    cxa_given = args.cxa is True
    if args.cxa is None:
        args.cxa = args.mode != "brute"
    worker = _overlay_worker(args, overlay_mode)
    devices = setup_devices(args)
    o = _options(args, cxa_given)
    key = {"case": o.case, "params": o.pdict, **o.settings}
    ckpt = open_checkpoint(args, o.out, "bifurcation", key)
    # The CxA overlay is independent of the time-domain run: traced and compiled alongside it.
    overlay = _CxaOverlay(o.params, *o.span, worker=worker) if args.cxa else None
    diagram, summaries, payload, arrays, stem, elapsed = _diagram(args, o, ckpt, devices)
    # The diagram's arrays, the bulk of the data file, are deflated while the overlay finishes
    # (zlib runs without the interpreter lock); the overlay's arrays and the metadata follow.
    data = data_writer(o.out / f"{stem}.npz")
    written = Background(data.add, arrays)
    cxa, hb, more = _overlays(args, o, overlay, payload, summaries)
    summary = {k: payload[k]["summary"] for k in summaries}
    meta = {"command": "bifurcation", "case": o.case, "params": o.pdict}
    meta.update(settings=o.settings, elapsed_s=elapsed, summary=summary)

    def finish_data():
        written.result()
        data.add(more)
        return data.close(meta)

    # Finished in the background while the figure and the JSON text are made; both are in place
    # before anything commits.
    writer = Background(finish_data)
    files = [str(o.out / f"{stem}.npz")] + _figure(args, o, diagram, summaries, stem, cxa, hb)
    ckpt.finish()
    payload["files"] = files
    payload["resumed_chunks"] = ckpt.resumed
    if args.json:
        emit_json(payload, wait=[writer])
    else:
        writer.result()
        for name, summary in summaries.items():
            _describe(name, getattr(diagram, name), summary)
        beside = ", the CxA overlay computed alongside" if overlay is not None else ""
        log(f"computed in {elapsed:.1f} s (compile included{beside})")
        log("wrote " + ", ".join(files))


if __name__ == "__main__":
    sys.exit(main())

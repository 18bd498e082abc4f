r"""Basins of attraction: which attractor each initial state on a plane of states reaches.

Every initial state is integrated in one batch (sharded over the local devices, in checkpointed
chunks); after the transient its stroboscopic points (once per excitation period
$T = 2\pi/\omega$) are examined:

- **rest**: all sampled velocities below `rest_tol`;
- **periodic**: the tail repeats with period $k$ (`jaxosc.detect_period`); the attractor is
  the cycle of $k$ stroboscopic points, compared up to a cyclic shift. Points are told apart by
  these points, not by amplitude: a period-1 orbit with $u(\tau + T/2) = -u(\tau)$ is sampled at
  $x^*$ or at $-x^*$ depending on the phase at which it is entered, two distinct fixed points of
  the stroboscopic map (with mirror-image basins) and the same amplitude; each attractor records
  its `mirror` (the label of the attractor at $-x^*$);
- the rest are integrated further with the largest Lyapunov exponent (`lle_periods`) and
  classified by `classify_motion`: **quasi-periodic** or **chaotic** (one label each), or
  periodic after all.

Labels are numbered in a canonical order (rest, periodic by period and cycle, quasi-periodic,
chaotic, diverged), so they do not depend on the order of the initial states.
"""

import equinox as eqx
import jax
import numpy as np

from .._errors import InputError, Status
from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD, check_state, integrate
from ..engine._shard import bucket
from ..io._checkpoint import run_ranges
from ..model._oscillator import OSCILLATOR
from ..model._params import Params
from ..model._system import System, velocity_components
from ._classify import DEFAULTS as CLASSIFY_DEFAULTS, classify_motions, detect_period
from ._lyapunov import lyapunov_exponents, pad_indices

STATE_NAMES = ("u1", "v1", "u2", "v2")
_REST, _PERIODIC, _OTHER, _DIVERGED, _QUASI, _CHAOTIC, _CONTRACTING = range(7)


class Attractor(eqx.Module):
    """One attractor found in a basin computation.

    **Fields:** `label` (int); `motion` (`"rest"`, `"periodic"`, `"quasi-periodic"`,
    `"chaotic"`, `"diverged"`); `period` (k or `None`); `amplitude` `(2,)` (√2·RMS of
    $u_1$, $u_2$, median over its basin); `fraction` of the initial states; `count`; `cycle`
    `(k, 4)` stroboscopic points of a periodic attractor (empty otherwise); `mirror` (label of
    the attractor at $-$`cycle`, or `None`); `lle` (mean largest exponent where computed).
    """

    label: int
    amplitude: np.ndarray
    fraction: float
    count: int
    cycle: np.ndarray
    lle: float
    motion: str = eqx.field(static=True)
    period: int | None = eqx.field(static=True)
    mirror: int | None = eqx.field(static=True)


class Basins(eqx.Module):
    """A labelled grid of initial states.

    **Fields:** `labels` `(ny, nx)` attractor labels (row $j$ = $j$-th value of the second plane
    component); `axes` (`(nx,)`, `(ny,)` values); `plane` (the two state components);
    `attractors` (tuple of `Attractor`); `omega`.
    """

    labels: np.ndarray
    axes: tuple[np.ndarray, np.ndarray]
    attractors: tuple
    omega: float
    plane: tuple[str, str] = eqx.field(static=True)


def _cyclic_distance(cycles, ref):
    """Max-norm distance of each `(k, 4)` cycle in `cycles (N, k, 4)` to `ref`, best shift."""
    return np.min(
        [
            np.max(np.abs(cycles - np.roll(ref, s, axis=0)), axis=(1, 2))
            for s in range(ref.shape[0])
        ],
        axis=0,
    )


def _canonical(cycle):
    """Rotate a `(k, 4)` cycle so that its lexicographically smallest point comes first."""
    first = np.lexsort(cycle.T[::-1])[0]
    return np.roll(cycle, -first, axis=0)


def identify_attractors(
    params: Params,
    states,
    *,
    transient: int = 250,
    periods: int = 50,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    lle_periods: int = 300,
    cluster_tol: float = 1e-3,
    chunk: int = 4000,
    checkpoint=None,
    progress=None,
    devices: int | None = None,
    system: System = OSCILLATOR,
    **classify_options,
):
    """Label each initial state by the attractor it reaches.

    **Arguments:**

    - `params`: an unbatched `Params`.
    - `states`: `(N, 4)` initial states.
    - `transient`, `periods`: discarded and examined excitation periods.
    - `steps_per_period`, `method`: the fixed-step scheme.
    - `lle_periods`: further periods, with the largest Lyapunov exponent, for the states that
      are neither at rest nor periodic after the first run.
    - `cluster_tol`: max-norm distance (× max(1, |x|)) within which two cycles are the same.
    - `chunk`, `checkpoint`, `progress`, `devices`: batching, resumable chunks, `progress(done,
      total)` (initial states).
    - `classify_options`: thresholds of `classify_motion` (`rest_tol`, `periodic_tol`, ...).
    - `system`: the `System` (default the paper's oscillator; `4` above is its dimension);
      "rest" means its velocities (`velocity_components`) below `rest_tol`.

    **Returns:** `(labels (N,), attractors)`.
    """
    opt = {**CLASSIFY_DEFAULTS, **classify_options}
    unknown = sorted(set(opt) - set(CLASSIFY_DEFAULTS))
    if unknown:
        raise InputError(f"unknown classification option {unknown[0]!r}")
    states = check_state(states, system=system).reshape(-1, system.dim)
    n = states.shape[0]
    chunk = min(int(chunk), n)
    tail = max(2, int(round(opt["tail"] * periods)))
    kmax = max(1, tail // 3) if opt["max_period"] is None else int(opt["max_period"])

    def compute(start, stop):
        idx = pad_indices(start, stop, chunk)
        data = classify_states(
            params,
            states[idx],
            stop - start,
            opt,
            kmax,
            transient=transient,
            periods=periods,
            steps_per_period=steps_per_period,
            method=method,
            lle_periods=lle_periods,
            devices=devices,
            system=system,
        )
        del data["final"]
        return data

    data = run_ranges(n, chunk, compute, checkpoint=checkpoint, progress=progress)
    return _cluster(data, n, cluster_tol)


def classify_states(
    params,
    states,
    m,
    opt,
    kmax,
    *,
    transient,
    periods,
    steps_per_period,
    method,
    lle_periods,
    devices,
    system,
):
    """One batch of `identify_attractors`: integrate `states` `(M, d)` (padded; the first `m`
    are kept) and label each by kind, period, cycle, amplitude and $\\lambda_1$.

    `params` may carry a batch axis of length `M` on any leaf (one parameter point per state),
    or be unbatched. `opt` are the classification thresholds, `kmax` the longest period.
    Returns the per-state arrays `kind`, `period`, `cycle`, `amplitude`, `lle` and the state
    `final` at the end of the record (after the further $\\lambda_1$ run where there was one,
    NaN where the trajectory diverged).
    """
    sol = integrate(
        params,
        states,
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        method=method,
        strobe=True,
        rms=True,
        devices=devices,
        system=system,
    )
    data = _examine(_fields(sol, m), opt, kmax, system)
    final = data.pop("final")
    data = _resolve_others(
        params,
        data,
        final,
        opt,
        kmax,
        lle_periods,
        steps_per_period,
        method,
        devices,
        system,
    )
    data["final"] = final
    return data


# Trajectories per integration of the settling blocks and the further lambda_1 run: one
# compiled program serves every full piece, the last is padded to a power of two.
PIECE = 4096


def _fields(sol, m):
    """The records `_examine` reads, the first `m` of `sol`, as NumPy arrays."""
    return {
        "strobe": np.asarray(sol.strobe)[:m],
        "status": np.asarray(sol.status)[:m],
        "amplitude": np.asarray(sol.amplitude)[:m],
        "final": np.array(sol.final)[:m],
    }


def _in_pieces(call, idx, piece=PIECE, smallest=1):
    """`call(padded)` on the indices `idx` in pieces of `piece` (the last padded to `bucket` of
    its size, at least `smallest`, with its last index), each returning a dict of arrays of its
    padded size: the dict of the first `len(idx)` rows, concatenated (all pieces are
    dispatched first)."""
    parts = []
    for start in range(0, idx.size, piece):
        sub = idx[start : start + piece]
        size = piece if sub.size == piece else max(bucket(sub.size), smallest)
        padded = np.concatenate([sub, np.full(size - sub.size, sub[-1])])
        parts.append((sub.size, call(padded)))
    out = {}
    for count, part in parts:
        for key, v in part.items():
            out.setdefault(key, []).append(np.asarray(v)[:count])
    return {key: np.concatenate(v) for key, v in out.items()}


def _examine(records, opt, kmax, system):
    """The first classification of `records` (`_fields`): diverged, rest, periodic with its
    cycle, or other (`_OTHER`, for `_resolve_others`)."""
    d = system.dim
    vel = list(velocity_components(system))
    strobe, status = records["strobe"], records["status"]
    m = strobe.shape[0]
    bad = (status == Status.DIVERGED) | (status == Status.NONFINITE)
    k = detect_period(strobe, periodic_tol=opt["periodic_tol"], max_period=kmax, tail=opt["tail"])
    if vel:
        rest = np.max(np.abs(strobe[:, :, vel]), axis=(1, 2)) < opt["rest_tol"]
    else:
        rest = np.zeros(m, bool)
    kind = np.where(bad, _DIVERGED, np.where(rest, _REST, np.where(k > 0, _PERIODIC, _OTHER)))
    cycle = np.full((m, kmax, d), np.nan)
    for kk in np.unique(k[kind == _PERIODIC]):
        sel = (kind == _PERIODIC) & (k == kk)
        cycle[sel, :kk] = strobe[sel, -kk:]
    return {
        "kind": kind,
        "period": np.where(kind == _PERIODIC, k, 0),
        "cycle": cycle,
        "amplitude": records["amplitude"],
        "lle": np.full(m, np.nan),
        "final": records["final"],
    }


# A record counts as settled (`classify_states_settling`) when its cycle repeats to this
# fraction of `periodic_tol` and the repetition error is not growing.
SETTLED_TOL = 1e-3
SETTLED_FLOOR = 1e-12
# Periods of the stability test of a settled cycle's representative (`_stable`).
STABLE_PERIODS = 20
STABLE_PIECE = 256


def _settled(strobe, status, kind, period, opt):
    """Which records of one block have settled on the rest state or the cycle `period`:
    rest or periodic by `_examine`, the last `tail` of the record repeating with that period
    (1 at rest) to `SETTLED_TOL` x `periodic_tol` (relative, as `detect_period`), and the
    repetition error of its second half no larger than that of its first half (or at
    round-off, `SETTLED_FLOOR`): a trajectory still leaving an unstable cycle, or the unstable
    rest state, does not pass."""
    n_tail = max(2, int(round(opt["tail"] * strobe.shape[1])))
    x = strobe[:, -n_tail:]
    scale = np.maximum(1.0, np.max(np.abs(x), axis=(1, 2)))
    k = np.where(kind == _REST, 1, period)
    out = np.zeros(kind.shape, bool)
    for kk in np.unique(k[(kind == _REST) | (kind == _PERIODIC)]):
        sel = np.nonzero(((kind == _REST) | (kind == _PERIODIC)) & (k == kk))[0]
        if n_tail - kk < 2:
            continue
        err = np.max(np.abs(x[sel, kk:] - x[sel, :-kk]), axis=2)  # (n, n_tail - kk)
        half = err.shape[1] // 2
        early, late = np.max(err[:, :half], axis=1), np.max(err[:, half:], axis=1)
        s = scale[sel]
        out[sel] = (late <= SETTLED_TOL * opt["periodic_tol"] * s) & (
            late <= np.maximum(early, SETTLED_FLOOR * s)
        )
    return out & (status == Status.OK)


def _stable(params, alive, strobe, part, settled, opt, run):
    """`settled`, less the records whose cycle is unstable: a trajectory can settle for a
    while on a saddle cycle (on an invariant subspace, e.g. of the symmetric motions, where
    only round-off takes it away) and leave it later. The settled records of one parameter
    point on one cycle (its canonical first point to `periodic_tol`; the rest state as a cycle
    of one) share a representative, whose largest Lyapunov exponent over `STABLE_PERIODS`
    periods (all `d` tangent vectors) must be negative."""
    sel = np.nonzero(settled)[0]
    if sel.size == 0:
        return settled
    d = strobe.shape[2]
    k = np.where(part["kind"][sel] == _PERIODIC, part["period"][sel], 1)
    points = strobe[sel, -1].copy()
    for i in np.nonzero(k > 1)[0]:
        points[i] = _canonical(strobe[sel[i], -k[i] :])[0]
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(params) if np.ndim(x)]
    scale = np.maximum(1.0, np.max(np.abs(points), axis=1, keepdims=True))
    keys = np.column_stack(
        [x[alive[sel]].reshape(sel.size, -1) for x in leaves]
        + [k, np.round(points / scale / opt["periodic_tol"])]
    )
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    start = np.zeros((int(alive.max()) + 1, d))
    start[alive[sel[first]]] = points[first]

    def call(idx):
        res = lyapunov_exponents(
            take_params(params, idx),
            start[idx],
            exponents=d,
            transient=0,
            periods=STABLE_PERIODS,
            **run,
        )
        return {"lle": res.lle}

    # one compiled size for the few representatives of a block
    lle = _in_pieces(call, alive[sel[first]], piece=STABLE_PIECE, smallest=STABLE_PIECE)["lle"]
    out = settled.copy()
    out[sel] = (lle < 0.0)[inverse.ravel()]
    return out


def _settle_at_rest(part, strobe, settled, system, opt):
    """A record settled on a cycle whose velocities are all below `rest_tol` is at rest: the
    examined record at the end, which would be that cycle, would be rest."""
    vel = list(velocity_components(system))
    if not vel:
        return
    for kk in np.unique(part["period"][settled & (part["kind"] == _PERIODIC)]):
        sel = np.nonzero(settled & (part["kind"] == _PERIODIC) & (part["period"] == kk))[0]
        still = np.max(np.abs(strobe[sel, -kk:][:, :, vel]), axis=(1, 2)) < opt["rest_tol"]
        sel = sel[still]
        part["kind"][sel], part["period"][sel] = _REST, 0
        part["cycle"][sel] = np.nan


def classify_states_settling(
    params,
    states,
    m,
    opt,
    kmax,
    *,
    transient,
    periods,
    steps_per_period,
    method,
    lle_periods,
    devices,
    system,
    block=None,
):
    """`classify_states`, with the transient integrated in blocks of `periods` periods and
    every trajectory that has settled leaving the batch.

    After each block the records are examined as at the end (`_examine`); one that has
    settled on the rest state or a cycle (`_settled`: repeating to a thousandth of
    `periodic_tol`, not moving away; `_stable`: the cycle's representative has a negative
    largest exponent) keeps that block's kind, period, cycle, amplitude (its √2·RMS over the
    block) and end state, and one that diverged stops; the others go on, gathered afresh in
    pieces of `PIECE` (the last padded to a power of two, so a few compiled programs serve
    every block). The last block is the examined record of `classify_states` and its
    survivors go on to `_resolve_others`. A block starts at a whole forcing period, where the
    engine re-seeds the excitation, so a trajectory integrated block after block is the one
    integrated in one go to within round-off (the derivative carried across a period boundary
    is re-evaluated).

    **Arguments and returns:** as `classify_states`; `block`: periods per block of the
    transient (default `periods`).
    """
    d = system.dim
    states = np.asarray(states)[:m]
    run = dict(steps_per_period=steps_per_period, method=method, devices=devices, system=system)
    # (unrecorded, recorded) periods of every block: the transient in blocks of `block`
    # periods, then the examined record
    length = int(periods if block is None else block)
    n_blocks, first = divmod(int(transient), length)
    blocks = [(first, length)] + [(0, length)] * (n_blocks - 1) if n_blocks else []
    blocks.append((0, periods) if n_blocks else (first, periods))
    data = {
        "kind": np.full(m, _OTHER),
        "period": np.zeros(m, int),
        "cycle": np.full((m, kmax, d), np.nan),
        "amplitude": None,
        "lle": np.full(m, np.nan),
        "final": np.full((m, d), np.nan),
    }
    alive = np.arange(m)
    y = states.astype(float, copy=True)  # the state of every trajectory at its block's start
    for b, (unrecorded, recorded) in enumerate(blocks):
        if alive.size == 0:
            break

        def call(idx, unrecorded=unrecorded, recorded=recorded):
            sol = integrate(
                take_params(params, idx),
                y[idx],
                transient=unrecorded,
                periods=recorded,
                steps_per_period=steps_per_period,
                method=method,
                strobe=True,
                rms=True,
                devices=devices,
                system=system,
            )
            return _fields(sol, idx.size)

        records = _in_pieces(call, alive)
        part = _examine(records, opt, kmax, system)
        if data["amplitude"] is None:
            data["amplitude"] = np.full((m,) + part["amplitude"].shape[1:], np.nan)
        if b == len(blocks) - 1:
            stop = np.ones(alive.size, bool)
        else:
            strobe, status = records["strobe"], records["status"]
            settled = _settled(strobe, status, part["kind"], part["period"], opt)
            settled = _stable(params, alive, strobe, part, settled, opt, run)
            _settle_at_rest(part, strobe, settled, system, opt)
            stop = (part["kind"] == _DIVERGED) | settled
        done = alive[stop]
        for key, v in part.items():
            data[key][done] = v[stop]
        y[alive[~stop]] = part["final"][~stop]
        alive = alive[~stop]
    final = data.pop("final")
    data = _resolve_others(
        params, data, final, opt, kmax, lle_periods, steps_per_period, method, devices, system
    )
    data["final"] = final
    return data


def take_params(params, idx):
    """`params` at the batch indices `idx`: leaves with a batch axis are indexed, scalars
    (shared by the whole batch) kept."""
    return jax.tree_util.tree_map(lambda x: x if np.ndim(x) == 0 else x[idx], params)


def _resolve_others(params, data, final, opt, kmax, lle_periods, spp, method, devices, system):
    """Continue the states that are neither at rest nor periodic, now with $\\lambda_1$."""
    others = np.nonzero(data["kind"] == _OTHER)[0]
    if others.size == 0 or lle_periods < 2:
        return data

    def call(idx):
        res = lyapunov_exponents(
            take_params(params, idx),
            final[idx],
            periods=lle_periods,
            transient=0,
            steps_per_period=spp,
            method=method,
            strobe=True,
            devices=devices,
            system=system,
        )
        return {"lle": res.lle, "strobe": res.strobe, "status": res.status, "final": res.final}

    # in pieces of PIECE, the last padded to a power of two: a few compiled sizes serve all
    res = _in_pieces(call, others)
    lle, strobe, status = res["lle"], res["strobe"], res["status"]
    final[others] = res["final"]
    options = {**opt, "max_period": kmax}
    n = others.size
    bad = np.isin(status[:n], (Status.DIVERGED, Status.NONFINITE))
    data["kind"][others[bad]] = _DIVERGED
    good = np.nonzero(~bad)[0]
    if good.size == 0:
        return data
    # every record in one vectorised pass: what classify_motion says of each
    motions = classify_motions(
        strobe[good], lle[good], velocities=velocity_components(system), **options
    )
    for i, (motion, k) in zip(good.tolist(), motions, strict=True):
        j = others[i]
        data["lle"][j] = lle[i]
        if motion == "rest":
            data["kind"][j] = _REST
        elif motion == "periodic" and k:
            data["kind"][j], data["period"][j] = _PERIODIC, k
            data["cycle"][j, :k] = strobe[i, -k:]
        else:
            data["kind"][j] = {"chaotic": _CHAOTIC, "quasi-periodic": _QUASI}.get(
                motion, _CONTRACTING
            )
    return data


def _cluster(data, n, cluster_tol):
    kind, period, cycle = data["kind"], data["period"], data["cycle"]
    amplitude, lle = data["amplitude"], data["lle"]
    labels = np.full(n, -1)
    d = cycle.shape[-1]
    groups = []  # (motion, period, member indices, cycle)
    if np.any(kind == _REST):
        groups.append(("rest", None, np.nonzero(kind == _REST)[0], np.zeros((0, d))))
    for k in np.unique(period[kind == _PERIODIC]):
        members = np.nonzero((kind == _PERIODIC) & (period == k))[0]
        canon = np.stack([_canonical(cycle[i, :k]) for i in members])
        order = np.lexsort(canon.reshape(len(members), -1).T[::-1])
        members, canon = members[order], canon[order]
        free = np.ones(len(members), dtype=bool)
        while free.any():
            first = np.nonzero(free)[0][0]
            ref = canon[first]
            tol = cluster_tol * max(1.0, float(np.max(np.abs(ref))))
            same = free & (_cyclic_distance(canon, ref) <= tol)
            groups.append(("periodic", int(k), members[same], ref))
            free &= ~same
    tail_groups = (
        (_CONTRACTING, "periodic"),
        (_QUASI, "quasi-periodic"),
        (_CHAOTIC, "chaotic"),
        (_DIVERGED, "diverged"),
    )
    for code, motion in tail_groups:
        if np.any(kind == code):
            groups.append((motion, None, np.nonzero(kind == code)[0], np.zeros((0, d))))
    attractors = []
    for label, (motion, k, members, ref) in enumerate(groups):
        labels[members] = label
        amp = amplitude[members]
        # the median: points near a basin boundary may still be converging
        mean_amp = (
            np.median(amp, axis=0) if np.all(np.isfinite(amp)) else np.full(amp.shape[1:], np.nan)
        )
        finite = lle[members][np.isfinite(lle[members])]
        attractors.append(
            dict(
                label=label,
                motion=motion,
                period=k,
                amplitude=mean_amp,
                count=int(members.size),
                fraction=members.size / n,
                cycle=ref,
                lle=float(np.mean(finite)) if finite.size else float("nan"),
            )
        )
    for a in attractors:  # the image under u -> -u of each periodic cycle
        a["mirror"] = None
        if a["motion"] == "periodic" and a["cycle"].size:
            for b in attractors:
                if b["motion"] == "periodic" and b["period"] == a["period"] and b["cycle"].size:
                    tol = cluster_tol * max(1.0, float(np.max(np.abs(b["cycle"]))))
                    if _cyclic_distance(-a["cycle"][None], b["cycle"])[0] <= tol:
                        a["mirror"] = b["label"]
    return labels, tuple(Attractor(**a) for a in attractors)


def basins_of_attraction(
    params: Params,
    *,
    plane: tuple[str, str] | None = None,
    ranges=((-1.5, 1.5), (-1.5, 1.5)),
    grid=(200, 200),
    base_state=None,
    system: System = OSCILLATOR,
    **options,
) -> Basins:
    """Basins of attraction on a plane of initial states (the other components fixed).

    **Arguments:**

    - `params`: an unbatched `Params` (its `omega` is the forcing frequency).
    - `plane`: two of `"u1", "v1", "u2", "v2"` (default $u_1$–$u_2$); for another `system`
      two of `system.names` (default its first two components).
    - `ranges`: `((lo, hi), (lo, hi))` for the two components.
    - `grid`: `(nx, ny)` points along the first and second component.
    - `base_state`: the other components (default zero velocities and displacements).
    - `system`: the `System` (default the paper's oscillator), passed on to
      `identify_attractors`; `omega` of the result is its `frequency` parameter.
    - `options`: as in `identify_attractors` (`transient`, `periods`, `lle_periods`, `chunk`,
      `checkpoint`, `progress`, thresholds, ...).

    **Returns:** a `Basins`.
    """
    plane, axes, states = plane_grid(plane, ranges, grid, base_state, system)
    nx, ny = (a.size for a in axes)
    labels, attractors = identify_attractors(params, states, system=system, **options)
    return Basins(
        labels=labels.reshape(ny, nx),
        axes=tuple(axes),
        attractors=attractors,
        omega=float(np.asarray(system.frequency_of(params))),
        plane=plane,
    )


def plane_grid(plane, ranges, grid, base_state, system: System = OSCILLATOR):
    """The initial states of a basin grid: `(plane, axes, states (ny·nx, d))`, row-major with
    the second plane component along the rows; arguments as in `basins_of_attraction`."""
    names = system.names
    if plane is None:
        plane = ("u1", "u2") if system is OSCILLATOR else names[:2]
    plane = tuple(plane)
    if len(plane) != 2 or plane[0] == plane[1] or not set(plane) <= set(names):
        raise InputError(f"plane must be two different components of {names}, got {plane}")
    if base_state is None:
        base_state = np.zeros(system.dim)
    if isinstance(grid, (int, np.integer)) and not isinstance(grid, bool):
        grid = (grid, grid)  # n: an n x n grid
    try:
        nx, ny = (int(g) for g in grid)
        whole = all(float(g) == int(g) for g in grid)
    except (TypeError, ValueError):
        raise InputError(f"grid must be n or (nx, ny), positive integers, got {grid!r}") from None
    if nx < 1 or ny < 1 or not whole:
        raise InputError(f"grid must be n or (nx, ny), positive integers, got {grid!r}")
    axes = []
    for name, (lo, hi), count in zip(plane, ranges, (nx, ny), strict=True):
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise InputError(f"range of {name} must be finite with LO < HI, got {lo}, {hi}")
        # (2i - (n-1))/(n-1) is exactly antisymmetric, so a symmetric range gives a grid that
        # is exactly symmetric under u -> -u (np.linspace is not, to the last bit)
        t = (2.0 * np.arange(count) - (count - 1)) / max(count - 1, 1)
        axes.append(0.5 * (lo + hi) + 0.5 * (hi - lo) * t)
    gx, gy = np.meshgrid(*axes, indexing="xy")  # (ny, nx)
    d = system.dim
    states = np.broadcast_to(check_state(base_state, "base state", system), gx.shape + (d,)).copy()
    states[..., names.index(plane[0])] = gx
    states[..., names.index(plane[1])] = gy
    return plane, tuple(axes), states.reshape(-1, d)

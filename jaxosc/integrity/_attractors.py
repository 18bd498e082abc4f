r"""Attractors over a parameter: found from a grid of initial states, continued, matched.

At every value of the parameter (or every point of a coarse grid of two parameters) a grid of
initial states on a plane of two state components is integrated and labelled by the attractor
it reaches, as in `basins_of_attraction` (the same integration, the same classification, the
same clustering); all initial states of several values go into one batch, the parameter
carried per trajectory. Seeds follow: one trajectory from a point of every attractor found at a
neighbouring value, integrated at this value, so an attractor whose basin the grid misses is
still found (fraction 0). Then:

- **matching**: the attractors at a value are matched to those at the previous value (two
  parameters: at the previous point along either axis) by the distance of their stroboscopic
  cycles (max-norm over the best cyclic shift, relative to $\max(1, \|x\|_\infty)$), of their
  √2·RMS amplitudes for quasi-periodic and chaotic motion; only the same kind (and period)
  matches, nearest pairs first, up to `match_tol`. An attractor unmatched is new (born there);
  one not continued dies.
- **twins**: $u \to -u$ maps solutions to solutions (the oscillator's equations are odd in $u$,
  Duffing's with a half-period shift, $x(t) \to -x(t + T/2)$): a periodic attractor whose
  cycle is the image of another's, $-x^*$ or $-\varphi_{T/2}(x^*)$, is its twin — the same
  motion, sampled at the other half of the forcing period. Twins stay apart (their basins are
  mirror images) and the later is marked `twin_of` the earlier.
- per attractor and value: the **basin fraction** $f = n/N$ of the $N$ grid points (with the
  binomial standard error $\sqrt{f(1-f)/N}$); the **integrity factor** (Soliman & Thompson
  1989: the radius of the largest disc inside the basin, on the grid); the **local integrity**
  (Lenci & Rega's local integrity measure: the radius of the largest disc centred at the
  attractor's point on the plane inside its basin); the **global integrity measure** (Lenci &
  Rega: the basin's share of a reference region of the plane).
"""

import dataclasses

import equinox as eqx
import numpy as np

from .._errors import InputError
from ..analyses._basins import (
    _CHAOTIC,
    _CONTRACTING,
    _DIVERGED,
    _PERIODIC,
    _QUASI,
    _REST,
    _canonical,
    _cluster,
    _cyclic_distance,
    classify_states,
    classify_states_settling,
    plane_grid,
)
from ..analyses._classify import DEFAULTS as CLASSIFY_DEFAULTS
from ..engine._adaptive import DEFAULT_STEPS_PER_PERIOD, integrate
from ..engine._shard import bucket
from ..io._checkpoint import run_chunks
from ..model._oscillator import OSCILLATOR
from ..model._system import System
from ._special_near import NearPoint, known_points, nearest

KINDS = ("rest", "periodic", "quasi-periodic", "chaotic", "divergent")
_UNCLASSIFIED = len(KINDS)  # a contracting motion whose period the record did not resolve
_MOTION_CODE = {"rest": 0, "periodic": 1, "quasi-periodic": 2, "chaotic": 3, "diverged": 4}


class ContinuedAttractor(eqx.Module):
    """One attractor followed over the parameter values.

    **Fields** (`P` parameter points, in the order of `AttractorContinuation.values`):

    - `id`: its number; `kind`: one of `KINDS`; `period`: k (periodic) or `None`;
    - `twin_of`: the id of the attractor it is the mirror image of (or `None`);
    - `present` `(P,)`: where it was found (on the grid or from a seed);
    - `fractions`, `errors` `(P,)`: basin fraction of the grid and its binomial standard error
      (NaN where absent; 0 where only a seed found it);
    - `integrity_factor`, `local_integrity`, `global_integrity` `(P,)`: as in the module
      docstring (NaN where absent; the local integrity is NaN for divergent motion and where
      the attractor's point lies outside the plane's window);
    - `amplitude` `(P, a)`: √2·RMS amplitudes (median over the basin);
    - `state` `(P, d)`: a point of the attractor (a stroboscopic point of a cycle, else the end
      of one trajectory on it);
    - `born`, `dies`: the first and the last value where it was found; `None` at the ends of
      the range (and for two parameters).
    - `born_near`, `dies_near`: the known special point of a continuation nearest to `born`
      and `dies` (a `NearPoint`: `kind`, `value`, `distance`, `source`; `None` where there is
      no event or no known point, and without `special_points`).
    """

    id: int
    present: np.ndarray
    fractions: np.ndarray
    errors: np.ndarray
    integrity_factor: np.ndarray
    local_integrity: np.ndarray
    global_integrity: np.ndarray
    amplitude: np.ndarray
    state: np.ndarray
    kind: str = eqx.field(static=True)
    period: int | None = eqx.field(static=True)
    twin_of: int | None = eqx.field(static=True)
    born: float | None = eqx.field(static=True)
    dies: float | None = eqx.field(static=True)
    born_near: NearPoint | None = eqx.field(static=True, default=None)
    dies_near: NearPoint | None = eqx.field(static=True, default=None)


class AttractorContinuation(eqx.Module):
    """Attractors and their basins over one or two parameters.

    **Fields:**

    - `names`: the parameter names (one or two); `axes`: their values (`(n1,)`, `(n2,)`);
      `values` `(P, len(names))`: the parameter points, the first parameter slowest
      (`P = n1·n2`);
    - `attractors`: tuple of `ContinuedAttractor`;
    - `labels` `(P, ny, nx)`: the attractor id of every grid point (-1: unclassified);
    - `unclassified` `(P,)`: the share of the grid whose motion contracts onto an orbit of a
      period the record did not resolve;
    - `plane`, `region` (`((lo, hi), (lo, hi))`), `grid_axes` (`(nx,)`, `(ny,)`),
      `resolution` (the grid spacings), `reference` (the region of the global integrity
      measure).
    """

    axes: tuple
    values: np.ndarray
    attractors: tuple
    labels: np.ndarray
    unclassified: np.ndarray
    grid_axes: tuple
    resolution: tuple
    region: tuple
    reference: tuple
    names: tuple = eqx.field(static=True)
    plane: tuple = eqx.field(static=True)

    @property
    def shape(self) -> tuple:
        """`(n1,)` or `(n1, n2)`: the parameter grid."""
        return tuple(a.size for a in self.axes)


def _grid(labels, axes):
    labels = np.asarray(labels)
    x, y = (np.asarray(a, dtype=float) for a in axes)
    if labels.shape != (y.size, x.size):
        raise InputError(
            f"labels must have shape (ny, nx) = {(y.size, x.size)}, got {labels.shape}"
        )
    return labels, x, y


def integrity_factor(labels, axes, label) -> float:
    """Radius of the largest disc inside the basin `label` (Soliman & Thompson's integrity
    factor), on the grid.

    **Arguments:** `labels` `(ny, nx)`; `axes` the grid's `(nx,)`, `(ny,)` values; `label` the
    basin's.

    **Returns:** the largest over the basin's grid points of the distance to the nearest grid
    point outside the basin, capped by the distance to the window's edge (0 for an empty
    basin). Exact on the grid (a Euclidean distance transform), so within one grid spacing of
    the disc's radius in the plane.
    """
    labels, x, y = _grid(labels, axes)
    inside = labels == label
    if not inside.any():
        return 0.0
    hx = x[1] - x[0] if x.size > 1 else np.inf
    hy = y[1] - y[0] if y.size > 1 else 0.0
    # separable exact transform: the nearest foreign point along each row, then over rows
    cols = np.arange(x.size)
    row = np.full(labels.shape, np.inf)
    for j in range(y.size):
        where = np.nonzero(~inside[j])[0]
        if where.size:
            k = np.searchsorted(where, cols).clip(1, where.size) - 1
            left = np.abs(cols - where[k])
            right = np.abs(where[np.minimum(k + 1, where.size - 1)] - cols)
            row[j] = np.minimum(left, right) * hx
    dy2 = ((np.arange(y.size)[:, None] - np.arange(y.size)[None, :]) * hy) ** 2
    dist = np.empty(labels.shape)
    step = max(1, (1 << 22) // (y.size * y.size))  # columns at a time: bounded memory
    for i in range(0, x.size, step):
        part = row[None, :, i : i + step] ** 2
        dist[:, i : i + step] = np.sqrt(np.min(dy2[:, :, None] + part, axis=1))
    gx, gy = np.meshgrid(x, y, indexing="xy")
    edge = np.minimum.reduce([gx - x[0], x[-1] - gx, gy - y[0], y[-1] - gy])
    return float(np.max(np.minimum(dist, edge)[inside]))


def local_integrity(labels, axes, label, points) -> float:
    """Radius of the largest disc centred at one of `points` that lies inside the basin
    `label` (Lenci & Rega's local integrity measure, not normalised), on the grid.

    **Arguments:** `labels` `(ny, nx)`; `axes` the grid's `(nx,)`, `(ny,)` values; `label` the
    basin's; `points` `(k, 2)` the attractor's points on the plane.

    **Returns:** the largest over `points` of the distance from the point to the nearest grid
    point outside the basin, capped by the distance to the window's edge; 0 where the grid point
    nearest to it is not in the basin, NaN when every point lies outside the window. Accurate to
    about one grid spacing.
    """
    labels, x, y = _grid(labels, axes)
    gx, gy = np.meshgrid(x, y, indexing="xy")
    foreign = labels != label
    best = np.nan
    for cx, cy in np.asarray(points, dtype=float).reshape(-1, 2):
        if not (np.isfinite(cx) and np.isfinite(cy)):
            continue
        edge = min(cx - x[0], x[-1] - cx, cy - y[0], y[-1] - cy)
        if edge < 0:
            continue
        i, j = np.argmin(np.abs(x - cx)), np.argmin(np.abs(y - cy))
        if foreign[j, i]:
            r = 0.0
        else:
            d = np.hypot(gx[foreign] - cx, gy[foreign] - cy)
            r = min(edge, float(d.min()) if d.size else np.inf)
        best = r if not np.isfinite(best) else max(best, r)
    return float(best)


def _entry(att, final, members, kmax, d):
    """A per-value attractor as a dict (from `_cluster`'s `Attractor`)."""
    code = _MOTION_CODE[att.motion]
    if att.motion == "periodic" and att.period is None:
        code = _UNCLASSIFIED
    cycle = np.full((kmax, d), np.nan)
    if att.cycle.size:
        cycle[: att.cycle.shape[0]] = att.cycle
        state = att.cycle[0]
    else:
        ends = final[members]
        ends = ends[np.all(np.isfinite(ends), axis=1)]
        if ends.size:  # the end nearest to the median: a point on the attractor
            mid = np.median(ends, axis=0)
            state = ends[np.argmin(np.max(np.abs(ends - mid), axis=1))]
        else:
            state = np.full(d, np.nan)
    return dict(
        kind=code,
        period=att.period or 0,
        cycle=cycle,
        amplitude=np.asarray(att.amplitude, dtype=float),
        count=att.count,
        state=np.asarray(state, dtype=float),
    )


def _stack(entries, labels, kmax, d, a):
    m = len(entries)
    out = {"labels": labels.astype(np.int64)}
    out["kind"] = np.array([e["kind"] for e in entries], dtype=np.int64).reshape(m)
    out["period"] = np.array([e["period"] for e in entries], dtype=np.int64).reshape(m)
    out["count"] = np.array([e["count"] for e in entries], dtype=np.int64).reshape(m)
    out["cycle"] = np.array([e["cycle"] for e in entries], dtype=float).reshape(m, kmax, d)
    out["amplitude"] = np.array([e["amplitude"] for e in entries], dtype=float).reshape(m, a)
    out["state"] = np.array([e["state"] for e in entries], dtype=float).reshape(m, d)
    return out


def _unstack(arrays):
    keys = ("kind", "period", "count", "cycle", "amplitude", "state")
    return [{k: arrays[k][i] for k in keys} for i in range(arrays["kind"].size)]


def _scale(x):
    finite = x[np.isfinite(x)]
    return max(1.0, float(np.max(np.abs(finite)))) if finite.size else 1.0


def _distance(a, b):
    """How far apart two per-value attractors are (`inf` when they cannot be the same)."""
    if a["kind"] != b["kind"] or a["kind"] == _UNCLASSIFIED:
        return np.inf
    if a["kind"] == 1:
        k = int(a["period"])
        if k != int(b["period"]):
            return np.inf
        ca, cb = a["cycle"][:k], b["cycle"][:k]
        return float(_cyclic_distance(ca[None], cb)[0]) / max(_scale(ca), _scale(cb))
    if a["kind"] in (2, 3):
        da = np.abs(a["amplitude"] - b["amplitude"])
        da = da[np.isfinite(da)]
        return float(np.max(da)) / max(_scale(a["amplitude"]), 1.0) if da.size else 0.0
    return 0.0  # rest, divergent: one each


def _same(a, b, cluster_tol):
    """Whether two attractors at one value are one: the same cycle within `cluster_tol`
    (relative, as `_cluster` tells cycles apart), or the same non-periodic kind."""
    if a["kind"] != b["kind"]:
        return False
    if a["kind"] != 1:
        return True
    k = int(a["period"])
    if k != int(b["period"]):
        return False
    ref = a["cycle"][:k]
    return bool(_cyclic_distance(b["cycle"][:k][None], ref)[0] <= cluster_tol * _scale(ref))


def _points_and_neighbours(shape):
    """Earlier neighbours of each parameter point (raster order, last axis fastest)."""
    if len(shape) == 1:
        return [[p - 1] if p else [] for p in range(shape[0])]
    n1, n2 = shape
    out = []
    for i in range(n1):
        for j in range(n2):
            out.append(([i * n2 + j - 1] if j else []) + ([(i - 1) * n2 + j] if i else []))
    return out


def continue_attractors(
    params,
    param,
    values,
    *,
    plane: tuple[str, str] | None = None,
    region=((-1.5, 1.5), (-1.5, 1.5)),
    grid=(100, 100),
    base_state=None,
    reference=None,
    transient: int = 200,
    periods: int = 40,
    lle_periods: int = 150,
    steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
    method: str = "rk4",
    cluster_tol: float = 1e-3,
    match_tol: float = 0.25,
    seed_rounds: int = 2,
    symmetric: bool | None = None,
    batch: int = 65536,
    settle: bool = True,
    special_points: bool = True,
    checkpoint=None,
    progress=None,
    devices: int | None = None,
    system: System = OSCILLATOR,
    **classify_options,
) -> AttractorContinuation:
    r"""Attractors, their basin fractions and integrity over one or two parameters.

    **Arguments:**

    - `params`: the other parameters (unbatched).
    - `param`: the parameter's name (any of `system.param_names`, e.g. `"omega"`), or two.
    - `values`: its values `(n1,)`, or with two names a pair of arrays (a grid of `n1·n2`
      points, the first parameter slowest).
    - `plane`, `region`, `grid`, `base_state`: the grid of initial states, as `plane`,
      `ranges`, `grid`, `base_state` of `basins_of_attraction` (default `grid` 100 × 100).
    - `reference`: `((lo, hi), (lo, hi))`, the region of the plane of the global integrity
      measure (default the whole `region`).
    - `transient`, `periods`, `lle_periods`, `steps_per_period`, `method`, `cluster_tol` and
      the thresholds `classify_options`: the classification, as in `identify_attractors`.
    - `match_tol`: the largest relative distance of two attractors at neighbouring values that
      are matched as one.
    - `seed_rounds`: rounds of seeds from the attractors at the neighbouring values (0: none).
    - `symmetric`: integrate only half of a grid symmetric under $y \to -y$ and take the
      other half's trajectories as the mirror images (exact for a field odd in the state).
      `None` (default): for the paper's oscillator when the grid is symmetric (a range
      $(-a, a)$ on both axes, the other components zero).
    - `batch`: initial states per batched integration (whole parameter values at a time).
    - `settle`: integrate the grid's transient in blocks of `periods` periods and take out
      every trajectory that has settled on the rest state or a cycle (repeating to a
      thousandth of `periodic_tol` and not moving away), so most of the grid costs a short
      transient (`classify_states_settling`); `False`: every trajectory the whole transient.
    - `special_points`: with one parameter, find the known special points of a continuation
      (`_special_near`: the rest state's tongue edges; for the oscillator in `omega` the CxA
      response's folds, branch points and tongue edges; for another `System` the folds of
      the periodic orbits born or dying in the range) and give each birth and death the
      nearest (`born_near`, `dies_near`).
    - `checkpoint`: a `Checkpoint`: one chunk per parameter point, so an interrupted run
      resumes with every finished value; `progress(done, total)` counts parameter points;
      `devices`: as in `integrate`.
    - `system`: the `System` (default the paper's oscillator).

    **Returns:** an `AttractorContinuation`.
    """
    names = (param,) if isinstance(param, str) else tuple(param)
    if len(names) not in (1, 2) or len(set(names)) != len(names):
        raise InputError(f"param must be one name or two different names, got {param!r}")
    for name in names:
        if name not in system.param_names:
            raise InputError(f"unknown parameter {name!r}; known: " + ", ".join(system.param_names))
    axes = (values,) if len(names) == 1 else tuple(values)
    if len(axes) != len(names):
        raise InputError(f"values must give one array per parameter ({len(names)})")
    axes = tuple(np.atleast_1d(np.asarray(v, dtype=float)).ravel() for v in axes)
    for name, v in zip(names, axes, strict=True):
        if v.size < 1 or not np.all(np.isfinite(v)):
            raise InputError(f"values of {name} must be finite numbers, got {v[:4]}")
    shape = tuple(v.size for v in axes)
    points = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=-1)
    n_points = points.shape[0]
    for name, x in (("match_tol", match_tol), ("cluster_tol", cluster_tol)):
        if not (isinstance(x, (int, float)) and np.isfinite(x) and x > 0):
            raise InputError(f"{name} must be a positive number, got {x!r}")
    for name, x, low in (("seed_rounds", seed_rounds, 0), ("batch", batch, 1)):
        if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < low:
            raise InputError(f"{name} must be an integer >= {low}, got {x!r}")
    opt = {**CLASSIFY_DEFAULTS, **classify_options}
    unknown = sorted(set(opt) - set(CLASSIFY_DEFAULTS))
    if unknown:
        raise InputError(f"unknown classification option {unknown[0]!r}")
    plane, gaxes, states = plane_grid(plane, region, grid, base_state, system)
    region = tuple((float(a[0]), float(a[-1])) for a in gaxes)
    reference = region if reference is None else tuple(tuple(map(float, r)) for r in reference)
    if len(reference) != 2 or any(len(r) != 2 or not r[1] > r[0] for r in reference):
        raise InputError(f"reference must be ((lo, hi), (lo, hi)) with lo < hi, got {reference}")
    nx, ny = (a.size for a in gaxes)
    n_grid, d = states.shape
    every = _with(params, names, [points[:, i] for i in range(len(names))])
    system.check(every)
    tail = max(2, int(round(opt["tail"] * periods)))
    kmax = max(1, tail // 3) if opt["max_period"] is None else int(opt["max_period"])
    n_amp = len(system.maxima)
    run = dict(
        transient=transient,
        periods=periods,
        steps_per_period=steps_per_period,
        method=method,
        lle_periods=lle_periods,
        devices=devices,
        system=system,
    )

    # -- the grid: whole parameter points per batch, one checkpoint chunk per point ---------
    if symmetric is None:  # the oscillator is odd in its state: f(t, -y) = -f(t, y)
        others = [i for i in range(d) if system.names[i] not in plane]
        symmetric = (
            system == OSCILLATOR
            and np.all(states[:, others] == 0.0)
            and all(lo == -hi for lo, hi in region)
        )
    # On a symmetric grid (the state at flat index n-1-i is minus that at i) the trajectory
    # from -y is minus that from y, to the last bit (negation is exact and the field odd): only
    # the first half is integrated.
    symmetric = bool(symmetric) and np.array_equal(states, -states[::-1])
    half = (n_grid + 1) // 2 if symmetric else n_grid
    mirror = np.where(np.arange(n_grid) < half, np.arange(n_grid), n_grid - 1 - np.arange(n_grid))
    odd = ("cycle", "final")
    group = max(1, min(n_points, int(batch) // half))
    if settle:  # groups of equal size (the blocks are padded to bucket sizes anyway)
        group = -(-n_points // -(-n_points // group))
    done: dict = {}

    def compute(i, carry):
        if i not in done:
            if settle:
                idx = np.arange(i, min(i + group, n_points))
                classify = classify_states_settling
            else:
                idx = np.minimum(np.arange(i, i + group), n_points - 1)  # a full group
                classify = classify_states
            batch_params = _with(
                params, names, [np.repeat(points[idx, c], half) for c in range(len(names))]
            )
            data = classify(
                batch_params,
                np.tile(states[:half], (idx.size, 1)),
                idx.size * half,
                opt,
                kmax,
                **run,
            )
            for g, p in enumerate(idx[: min(group, n_points - i)]):
                part = {}
                for key, v in data.items():
                    v = v[g * half : (g + 1) * half][mirror]
                    if key in odd:
                        v[half:] = -v[half:]
                    part[key] = v
                final = part.pop("final")
                labels, atts = _cluster(part, n_grid, cluster_tol)
                entries = [
                    _entry(a, final, np.nonzero(labels == a.label)[0], kmax, d) for a in atts
                ]
                done[int(p)] = _stack(entries, labels, kmax, d, n_amp)
        return done.pop(i), None

    parts = run_chunks(compute, n_points, checkpoint=checkpoint, progress=progress)
    local = [_unstack(part) for part in parts]
    local_labels = [part["labels"] for part in parts]

    # -- seeds from the neighbours' attractors ----------------------------------------------
    earlier = _points_and_neighbours(shape)
    neighbours = [set(e) for e in earlier]
    for p, e in enumerate(earlier):
        for q in e:
            neighbours[q].add(p)
    fresh = [list(range(len(entries))) for entries in local]
    size = 0
    for _ in range(int(seed_rounds)):
        seeds = [
            (p, local[q][j]["state"])
            for p in range(n_points)
            for q in sorted(neighbours[p])
            for j in fresh[q]
            if local[q][j]["kind"] in (0, 1, 2, 3) and np.all(np.isfinite(local[q][j]["state"]))
        ]
        fresh = [[] for _ in range(n_points)]
        if not seeds:
            break
        at = np.array([s[0] for s in seeds])
        size = max(size, bucket(at.size))  # later rounds: the first round's program
        pad = np.concatenate([np.arange(at.size), np.full(size - at.size, at.size - 1)])
        seed_params = _with(params, names, [points[at[pad], c] for c in range(len(names))])
        data = classify_states(
            seed_params, np.stack([s[1] for s in seeds])[pad], at.size, opt, kmax, **run
        )
        for s, p in enumerate(at):
            entry = _seed_entry(data, s, kmax, d)
            if entry is None:
                continue
            # one trajectory against a cluster's representative: as loose as the twin test
            if not any(_same(e, entry, 10 * cluster_tol) for e in local[p]):
                local[p].append(entry)
                fresh[p].append(len(local[p]) - 1)
        if not any(fresh):
            break

    # -- twins at every point ---------------------------------------------------------------
    twins = _twins(params, names, points, local, cluster_tol, kmax, run)

    # -- matching across the points ---------------------------------------------------------
    # Nearest pairs first; the mirror image of a match is matched with it (a twin pair goes on
    # as a twin pair: at a symmetric pitchfork the two branches are equally near the parent,
    # and round-off alone would otherwise decide which continues which).
    mate = {}
    for (p, i), j in twins.items():
        mate.setdefault((p, i), j)
        mate.setdefault((p, j), i)
    ids = [[-1] * len(entries) for entries in local]
    count = 0
    for p in range(n_points):
        pairs = []
        for q in earlier[p]:
            for j, b in enumerate(local[q]):
                for i, a in enumerate(local[p]):
                    dist = _distance(a, b)
                    if ids[q][j] >= 0 and dist <= match_tol:
                        pairs.append((dist, i, ids[q][j], q, j))
        taken_local, taken_global = set(), set()
        for _dist, i, g, q, j in sorted(pairs):
            if i in taken_local or g in taken_global:
                continue
            chosen = [(i, g)]
            mi, mj = mate.get((p, i)), mate.get((q, j))
            g2 = -1 if mj is None else ids[q][mj]
            if (
                mi is not None
                and g2 >= 0
                and mi not in taken_local
                and g2 not in taken_global
                and mi != i
                and g2 != g
                and _distance(local[p][mi], local[q][mj]) <= match_tol
            ):
                chosen.append((mi, g2))
            for ii, gg in chosen:
                ids[p][ii] = gg
                taken_local.add(ii)
                taken_global.add(gg)
        for i, a in enumerate(local[p]):
            if ids[p][i] < 0 and a["kind"] != _UNCLASSIFIED:
                ids[p][i] = count
                count += 1
    result = _assemble(
        names,
        axes,
        points,
        shape,
        local,
        local_labels,
        ids,
        count,
        twins,
        plane,
        gaxes,
        region,
        reference,
        n_grid,
        n_amp,
        d,
        (nx, ny),
        [system.names.index(c) for c in plane],
    )
    if not special_points or len(names) != 1:
        return result
    events = [
        dict(kind=a.kind, period=a.period, born=a.born, dies=a.dies, states=a.state)
        for a in result.attractors
        if a.born is not None or a.dies is not None
    ]
    if not events:
        return result
    known = known_points(system, params, names[0], axes[0], events, steps_per_period)
    v = axes[0]

    def between(value, side):  # the values where it is found and, beside them, is not
        if value is None:
            return (np.nan, np.nan)
        p = int(np.argmin(np.abs(v - value)))
        return (v[p], v[min(max(p + side, 0), v.size - 1)])

    attractors = tuple(
        dataclasses.replace(
            a,
            born_near=nearest(known, a.born, between(a.born, -1)),
            dies_near=nearest(known, a.dies, between(a.dies, 1)),
        )
        for a in result.attractors
    )
    return dataclasses.replace(result, attractors=attractors)


def _with(params, names, arrays):
    changes = dict(zip(names, arrays, strict=True))
    if hasattr(params, "replace"):
        return params.replace(**changes)
    return dataclasses.replace(params, **changes)


def _seed_entry(data, s, kmax, d):
    """The per-value attractor a seed trajectory `s` reached (`None`: unclassified)."""
    code = {_REST: 0, _PERIODIC: 1, _QUASI: 2, _CHAOTIC: 3, _DIVERGED: 4}.get(
        int(data["kind"][s]), _UNCLASSIFIED
    )
    if int(data["kind"][s]) == _CONTRACTING or code in (_UNCLASSIFIED, 4):
        return None
    k = int(data["period"][s])
    cycle = np.full((kmax, d), np.nan)
    state = np.asarray(data["final"][s], dtype=float)
    if code == 1:
        cycle[:k] = _canonical(data["cycle"][s, :k])
        state = cycle[0]
    return dict(
        kind=code,
        period=k if code == 1 else 0,
        cycle=cycle,
        amplitude=np.asarray(data["amplitude"][s], dtype=float),
        count=0,
        state=state,
    )


def _twins(params, names, points, local, cluster_tol, kmax, run):
    """`{(p, i): j}`: at point `p` the periodic attractor `i` is the mirror image of `j`,
    $-x^*$, or else (for the cycles without such a twin) $-\\varphi_{T/2}(x^*)$."""
    system, spp = run["system"], run["steps_per_period"]
    cycles = [(p, i) for p, entries in enumerate(local) for i, e in enumerate(entries)]
    cycles = [(p, i) for p, i in cycles if local[p][i]["kind"] == 1]

    def match(p, i, image):  # the nearest other cycle, within 10 cluster_tol
        k = int(local[p][i]["period"])
        best, found = np.inf, None
        for j, b in enumerate(local[p]):
            if j != i and b["kind"] == 1 and int(b["period"]) == k:
                ref = b["cycle"][:k]
                dist = _cyclic_distance(image[None], ref)[0] / _scale(ref)
                if dist <= 10 * cluster_tol and dist < best:
                    best, found = dist, j
        return found

    out = {}
    for p, i in cycles:
        j = match(p, i, -local[p][i]["cycle"][: int(local[p][i]["period"])])
        if j is not None:
            out[(p, i)] = j
    rest = [(p, i) for p, i in cycles if (p, i) not in out]
    if not rest or spp % 2:
        return out
    # the images after half a forcing period: -phi_{T/2}(x), in one batch
    rows = [(p, i, r) for p, i in rest for r in range(int(local[p][i]["period"]))]
    at = np.array([p for p, _, _ in rows])
    pad = np.concatenate([np.arange(at.size), np.full(bucket(at.size) - at.size, at.size - 1)])
    sol = integrate(
        _with(params, names, [points[at[pad], c] for c in range(len(names))]),
        np.stack([local[p][i]["cycle"][r] for p, i, r in rows])[pad],
        periods=1,
        steps_per_period=spp,
        method=run["method"],
        strobe=False,
        save_steps=True,
        devices=run["devices"],
        system=system,
    )
    half = np.asarray(sol.ys)[: at.size, spp // 2]
    start = 0
    for p, i in rest:
        k = int(local[p][i]["period"])
        j = match(p, i, -half[start : start + k])
        start += k
        if j is not None:
            out[(p, i)] = j
    return out


def _assemble(
    names,
    axes,
    points,
    shape,
    local,
    local_labels,
    ids,
    count,
    twins,
    plane,
    gaxes,
    region,
    reference,
    n_grid,
    n_amp,
    d,
    grid,
    cols,
):
    n_points = points.shape[0]
    nx, ny = grid
    labels = np.full((n_points, ny, nx), -1, dtype=np.int64)
    unclassified = np.zeros(n_points)
    gx, gy = np.meshgrid(*gaxes, indexing="xy")
    in_ref = (
        (gx >= reference[0][0])
        & (gx <= reference[0][1])
        & (gy >= reference[1][0])
        & (gy <= reference[1][1])
    )
    n_ref = max(int(in_ref.sum()), 1)
    nan = np.full(n_points, np.nan)
    table = [
        dict(
            present=np.zeros(n_points, bool),
            fractions=nan.copy(),
            errors=nan.copy(),
            integrity_factor=nan.copy(),
            local_integrity=nan.copy(),
            global_integrity=nan.copy(),
            amplitude=np.full((n_points, n_amp), np.nan),
            state=np.full((n_points, d), np.nan),
            kind=None,
            period=None,
            twins={},
        )
        for _ in range(count)
    ]
    for p in range(n_points):
        flat = local_labels[p]
        mapped = np.full(flat.shape, -1, dtype=np.int64)
        for i, e in enumerate(local[p]):
            if e["count"] > 0:
                mapped[flat == i] = ids[p][i]
        grid_p = mapped.reshape(ny, nx)
        labels[p] = grid_p
        unclassified[p] = float(np.mean(mapped < 0))
        for i, e in enumerate(local[p]):
            g = ids[p][i]
            if g < 0:
                continue
            t = table[g]
            t["kind"] = KINDS[e["kind"]]
            t["period"] = int(e["period"]) if e["kind"] == 1 else None
            f = e["count"] / n_grid
            t["present"][p] = True
            t["fractions"][p] = f
            t["errors"][p] = np.sqrt(f * (1.0 - f) / n_grid)
            t["global_integrity"][p] = float(np.sum((grid_p == g) & in_ref)) / n_ref
            t["amplitude"][p] = e["amplitude"]
            t["state"][p] = e["state"]
            t["integrity_factor"][p] = integrity_factor(grid_p, gaxes, g)
            if e["kind"] != 4:
                k = int(e["period"]) if e["kind"] == 1 else 1
                pts = e["cycle"][:k] if e["kind"] == 1 else e["state"][None]
                t["local_integrity"][p] = local_integrity(grid_p, gaxes, g, pts[:, cols])
            if (p, i) in twins:
                other = ids[p][twins[(p, i)]]
                if other >= 0:
                    t["twins"][other] = t["twins"].get(other, 0) + 1
    attractors = []
    for g, t in enumerate(table):
        earlier = [o for o in t.pop("twins") if o < g]
        twin_of = min(earlier) if earlier else None
        where = np.nonzero(t["present"])[0]
        born = dies = None
        if len(shape) == 1 and where.size:
            born = None if where[0] == 0 else float(points[where[0], 0])
            dies = None if where[-1] == n_points - 1 else float(points[where[-1], 0])
        attractors.append(ContinuedAttractor(id=g, twin_of=twin_of, born=born, dies=dies, **t))
    spacing = tuple(float(a[1] - a[0]) if a.size > 1 else 0.0 for a in gaxes)
    return AttractorContinuation(
        names=names,
        axes=axes,
        values=points,
        attractors=tuple(attractors),
        labels=labels,
        unclassified=unclassified,
        plane=plane,
        grid_axes=tuple(gaxes),
        resolution=spacing,
        region=region,
        reference=reference,
    )

r"""Motion classification from stroboscopic (once-per-period) points and the largest exponent.

For a system forced with period $T = 2\pi/\omega$ the state is sampled once per period (the
stroboscopic map). Its attractor is a finite set of points for periodic motion, a closed curve
turned by the map like a rotation for quasi-periodic motion (an invariant 2-torus of the flow)
and a fractal set for chaos; the largest Lyapunov exponent $\lambda_1$ is negative, zero and
positive in the three cases (the convention of the paper's summary; docs/paper-notes.md).
The label follows what the points show; $\lambda_1$ is used only where it is **converged**:
where its standard error `lle_error` (from batch means of its running estimate,
`lle_batch_error`) is at most `lle_rtol` $\cdot|\lambda_1|$ or at most `neutral_tol`/2. An
exponent passed without `lle_error` is taken as converged (its caller ran it long enough).
Rules, in order (thresholds are keyword arguments, defaults in brackets; $\lambda_1$ per
unit $\tau$):

1. **diverged**: a non-finite stroboscopic point;
2. **rest**: every recorded velocity is below `rest_tol` [1e-3] in magnitude;
3. **periodic, period k**: the points form a finite set: the smallest $k \le$ `max_period`
   with $\max_j \|x_{j+k} - x_j\|_\infty \le$ `periodic_tol` [1e-4] $\cdot \max(1, \|x\|_\infty)$
   over the last `tail` [0.5] of the record (`max_period` [None] defaults to a third of the
   tail, so at least three repetitions are seen). Rules 2 and 3 hold whatever $\lambda_1$
   says: a record that repeats sits on a periodic orbit (or the rest state), unstable where
   $\lambda_1 > 0$;
4. **quasi-periodic**: the points lie on a closed curve that the map turns like a rotation
   (`on_closed_curve`), whatever $\lambda_1$ says (a finite-time exponent of a
   quasi-periodic orbit can sit outside the neutral band for hundreds of periods, and its
   batches can agree where a batch spans a whole turn of the curve);
5. **chaotic**: a converged $\lambda_1 >$ `chaos_tol` [5e-3];
6. a converged $\lambda_1 < -$`neutral_tol` [2e-3]: **periodic, period unresolved**
   (`None`), the motion contracts onto a periodic orbit that the record has not resolved; a
   converged $|\lambda_1| \le$ `neutral_tol`: **quasi-periodic** (e.g. a torus of higher
   dimension, whose section is not a curve);
7. **undetermined**: none of these — neither a finite set nor a closed curve, and no converged
   exponent that decides (a longer record usually does).

`lle_rtol` is [0.5]: a converged positive exponent is at least twice its standard error. A
quasi-periodic orbit's finite-time exponent decays only like $1/n$ (about $0.5/n$ per unit
$\tau$ after $n$ periods at the paper's case B) and changes sign from batch to batch, so over
tens of periods it is not converged and the points decide.
"""

import functools

import numpy as np

from .._errors import InputError, as_float_array

MOTIONS = ("rest", "periodic", "quasi-periodic", "chaotic", "undetermined")

DEFAULTS = dict(
    rest_tol=1e-3,
    periodic_tol=1e-4,
    max_period=None,
    tail=0.5,
    chaos_tol=5e-3,
    neutral_tol=2e-3,
    lle_rtol=0.5,
)

# A closed curve turned like a rotation (`on_closed_curve`): in the order of the rotation, at
# most a tenth of the points stand off the chord of their two neighbours by more than this
# fraction of its length; judged on at least the first and at most the second number of points.
CURVE_SAGITTA = 0.25
CURVE_MIN_POINTS = 12
CURVE_MAX_POINTS = 100
LLE_BATCHES = 5


def lle_batch_error(running):
    r"""Standard error of $\lambda_1$ from batch means of its running estimate.

    The record of $P$ periods is cut into `LLE_BATCHES` (5; fewer for $P < 10$) equal batches;
    the exponent of each batch follows from the running estimate $\lambda(n)$ after $n$
    periods, $\lambda_b = [n_1\lambda(n_1) - n_0\lambda(n_0)]/(n_1 - n_0)$, and the error is the
    standard deviation of the batch exponents over $\sqrt{\text{batches}}$. Works on NumPy and
    JAX arrays alike (used inside compiled sweeps).

    **Arguments:**

    - `running`: `(..., P)` running estimates per unit τ after each period (`lyapunov_running`).

    **Returns:** `(...)` standard errors per unit τ (NaN for $P < 4$).
    """
    p = running.shape[-1]
    if p < 4:
        return running[..., -1] * np.nan
    nb = LLE_BATCHES if p >= 2 * LLE_BATCHES else p // 2
    m = p // nb
    ends = [p - (nb - b - 1) * m for b in range(nb)]  # period counts ending each batch
    cum = [running[..., e - 1] * e for e in ends]
    start = p - nb * m
    first = running[..., start - 1] * start if start else running[..., 0] * 0.0
    lams = [(cum[0] - first) / m] + [(cum[b] - cum[b - 1]) / m for b in range(1, nb)]
    mean = sum(lams) / nb
    var = sum((lam - mean) ** 2 for lam in lams) / (nb - 1)
    return (var / nb) ** 0.5


def detect_period(strobe, *, periodic_tol=1e-4, max_period=None, tail=0.5):
    """Smallest period of the tail of stroboscopic sequences, vectorised over a batch.

    **Arguments:**

    - `strobe`: `(P, 4)` or `(N, P, 4)` states once per excitation period.
    - `periodic_tol`, `max_period`, `tail`: as rule 4 of the module docstring.

    **Returns:** integer period(s) `k` (0 where none up to `max_period` repeats), shape `()` or
    `(N,)`.
    """
    x = as_float_array(strobe, "strobe")
    single = x.ndim == 2
    if single:
        x = x[None]
    n_tail = max(2, int(round(tail * x.shape[1])))
    x = x[:, -n_tail:]
    kmax = max(1, n_tail // 3) if max_period is None else min(int(max_period), n_tail - 1)
    scale = np.maximum(1.0, np.max(np.abs(x), axis=(1, 2)))
    period = np.zeros(x.shape[0], dtype=int)
    todo = np.ones(x.shape[0], dtype=bool)
    for k in range(1, kmax + 1):
        if not todo.any():
            break
        err = np.max(np.abs(x[todo, k:] - x[todo, :-k]), axis=(1, 2))
        hit = np.zeros_like(todo)
        hit[todo] = err <= periodic_tol * scale[todo]
        period[hit] = k
        todo &= ~hit
    return period[0] if single else period


def strobe_dimension(strobe, *, quantiles=(3e-3, 3e-2), max_points=2000) -> float:
    r"""Correlation dimension of a set of stroboscopic points (Grassberger–Procaccia).

    The slope of $\log C(r)$ against $\log r$ between the radii at which the correlation sum
    $C(r)$ (fraction of pairs closer than $r$) reaches the two `quantiles`. About 0 for a
    periodic cycle, 1 for a closed curve (quasi-periodic motion), above 1 for a strange attractor
    (≈ the Kaplan–Yorke dimension). Needs a few hundred points.

    **Arguments:**

    - `strobe`: `(P, 4)` points; the last `max_points` are used, each component scaled alike.
    - `quantiles`: the two pair fractions defining the fitting range.

    **Returns:** the dimension estimate (0.0 for coincident points, NaN if too few points).
    """
    x = as_float_array(strobe, "strobe")
    return float(_strobe_dimensions(x[None], quantiles=quantiles, max_points=max_points)[0])


def _strobe_dimensions(x, *, quantiles=(3e-3, 3e-2), max_points=2000, batch=256):
    """`strobe_dimension` of each record of `x`, `(M, P, d)`, in batches of `batch` records."""
    x = x[:, -max_points:]
    out = np.full(x.shape[0], np.nan)
    if x.shape[1] < 20:
        return out
    i, j = np.triu_indices(x.shape[1], 1)
    ratio = np.log(quantiles[1] / quantiles[0])
    for start in range(0, x.shape[0], batch):
        xb = x[start : start + batch]
        ok = np.isfinite(xb).all(axis=(1, 2))
        with np.errstate(invalid="ignore"):
            xb = xb - xb.mean(axis=1, keepdims=True)
        span = np.max(np.abs(xb), axis=(1, 2))
        live = ok & (span > 0)
        dims = np.where(ok, 0.0, np.nan)
        if live.any():
            xs = xb[live] / span[live][:, None, None]
            d = np.max(np.abs(xs[:, i] - xs[:, j]), axis=2)
            lo, hi = np.quantile(d, quantiles, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                dim = ratio / np.log(hi / lo)
            dims[live] = np.where((lo <= 0) | (hi <= lo * (1 + 1e-9)), 0.0, dim)
        out[start : start + batch] = dims
    return out


@functools.cache
def _orderings(n: int) -> np.ndarray:
    """One $\\rho$ in $(0, 1/2)$ for each ordering of $j\\rho \\bmod 1$, $j < n$: the midpoints
    of consecutive fractions of the Farey sequence of order $n - 1$, where the order changes."""
    a, b, c, d = 0, 1, 1, n - 1
    points = [0.0]
    while 2 * c < d:
        points.append(c / d)
        k = (n - 1 + b) // d
        a, b, c, d = c, d, k * c - a, k * d - b
    points.append(0.5)
    points = np.asarray(points)
    return 0.5 * (points[1:] + points[:-1])


@functools.cache
def _tour_orders(n: int) -> tuple:
    r"""For each $\rho$ of `_orderings(n)`: the order of $j\rho \bmod 1$ (the same for every
    record of `n` points, so sorted once) and the next index in it, both `(R, n)`."""
    rhos, j = _orderings(n), np.arange(n)
    order = np.argsort((rhos[:, None] * j) % 1.0, axis=1)
    return order, np.roll(order, -1, axis=1)


@functools.cache
def _tour_steps(n: int) -> np.ndarray:
    """The steps of every tour of `_tour_orders(n)` as flat indices into an `(n, n)` distance
    matrix, `(R * n,)`: one `np.take` gathers them (three index arrays cost twice as much)."""
    order, following = _tour_orders(n)
    return (order * n + following).ravel()


# Tour steps of one block of records (`_closed_curves`): about 64 MB of lengths.
_TOUR_BLOCK = 8 * 1024 * 1024


def _closed_curves(x) -> np.ndarray:
    """`on_closed_curve` of each record of `x` `(N, P, d)` (finite ones, `P >=
    CURVE_MIN_POINTS`), in blocks of records: `(N,)` booleans."""
    x = x[:, -CURVE_MAX_POINTS:]
    n_rec, n, d = x.shape
    c = x - x.mean(axis=1, keepdims=True)
    span = np.max(np.abs(c), axis=(1, 2))
    c = c / np.where(span == 0, 1.0, span)[:, None, None]
    order, _ = _tour_orders(n)
    steps = _tour_steps(n)
    best = np.empty((n_rec, n), dtype=order.dtype)
    step = max(1, _TOUR_BLOCK // order.size)
    for start in range(0, n_rec, step):
        block = c[start : start + step]
        # the distances between the points once (the Euclidean norm, component by component:
        # the same sum as np.linalg.norm's), then every tour's steps looked up in them
        sq = sum((block[:, :, None, m] - block[:, None, :, m]) ** 2 for m in range(d))
        dist = np.sqrt(sq).reshape(block.shape[0], n * n)
        length = np.take(dist, steps, axis=1).reshape(block.shape[0], *order.shape).sum(axis=2)
        best[start : start + step] = order[np.argmin(length, axis=1)]
    xs = np.take_along_axis(c, best[:, :, None], axis=1)
    a, b = np.roll(xs, 1, axis=1), np.roll(xs, -1, axis=1)
    chord = b - a
    length2 = np.sum(chord**2, axis=2)
    degenerate = np.any(length2 == 0, axis=1) | (span == 0)
    safe = np.where(length2 == 0, 1.0, length2)
    t = np.clip(np.sum((xs - a) * chord, axis=2) / safe, 0.0, 1.0)
    sagitta = np.linalg.norm(xs - a - t[:, :, None] * chord, axis=2) / np.sqrt(safe)
    return ~degenerate & (np.quantile(sagitta, 0.9, axis=1) <= CURVE_SAGITTA)


def on_closed_curve(strobe) -> bool:
    r"""Whether stroboscopic points lie on a closed curve that the map turns like a rotation.

    On an invariant circle the stroboscopic map is conjugate to a rotation by some $\rho$, so
    ordered by $j\rho \bmod 1$ the points $x_j$ follow the curve. The rotation number is
    searched over $\rho \in (0, 1/2)$, one value for each ordering of the record (between
    consecutive fractions of denominator below $P$: about $0.15 P^2$ of them), keeping the one
    whose closed tour through the points is shortest. The points lie on a closed curve when, in
    that order, at least nine in ten of them stand off the chord between their two neighbours by
    at most `CURVE_SAGITTA` (0.25) of its length. This needs no particular shape (the curve may
    fold or cross itself in any projection) and no long record: the invariant curves of the
    paper's case B (ω = 1.110–1.119, 50 points, folded in 4-D) pass with at most 0.12, its
    chaotic attractor (ω ≥ 1.12), the Hénon attractor, the logistic map, a random cloud, a noisy
    period-3 cycle and a slowly contracting spiral fail with 0.38 or more. The last
    `CURVE_MAX_POINTS` (100) points are used.

    **Arguments:**

    - `strobe`: `(P, d)` points; at least `CURVE_MIN_POINTS` (12).

    **Returns:** `True` or `False`.
    """
    x = as_float_array(strobe, "strobe")
    if x.ndim != 2 or x.shape[0] < CURVE_MIN_POINTS or not np.isfinite(x).all():
        return False
    return bool(_closed_curves(x[None])[0])


def classify_motion(strobe, lle=None, *, lle_error=None, velocities=None, **options):
    """Label one trajectory's motion from its stroboscopic points and largest exponent.

    **Arguments:**

    - `strobe`: `(P, 4)` states once per excitation period (after the transient), $P \\ge 2$.
    - `lle`: the largest Lyapunov exponent per unit τ, or `None`.
    - `lle_error`: its standard error (`lle_batch_error` of the running estimate), or `None`
      when `lle` is converged by construction (a long record); NaN marks it unconverged.
    - `velocities`: the components that must vanish at rest (default the oscillator's
      $u_1', u_2'$, and then `strobe` must have its 4 columns); given (a system's
      `model._system.velocity_components`), `strobe` may have any number of columns.
    - `options`: thresholds `rest_tol`, `periodic_tol`, `max_period`, `tail`, `chaos_tol`,
      `neutral_tol`, `lle_rtol` (module docstring; defaults in `DEFAULTS`).

    **Returns:** `(motion, period)`: one of `"rest"`, `"periodic"`, `"quasi-periodic"`,
    `"chaotic"`, `"undetermined"` (or `"diverged"`), and the period `k` in excitation periods
    for periodic motion (`None` when unresolved or not periodic).
    """
    _thresholds(options)
    x = as_float_array(strobe, "strobe")
    n = 4 if velocities is None else (x.shape[-1] if x.ndim == 2 else -1)
    if x.ndim != 2 or x.shape[1] != n or x.shape[0] < 2:
        raise InputError(f"strobe must have shape (P >= 2, {4 if n < 0 else n}), got {x.shape}")
    lam = [np.nan if lle is None else float(lle)]
    err = None if lle_error is None else [float(lle_error)]
    return classify_motions(x[None], lam, lle_error=err, velocities=velocities, **options)[0]


def _thresholds(options: dict) -> dict:
    """The classification thresholds: `DEFAULTS` updated by `options` (unknown names raise)."""
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(
            f"unknown classification option {unknown[0]!r}; known: " + ", ".join(DEFAULTS)
        )
    return {**DEFAULTS, **options}


def lle_converged(lle, lle_error=None, *, lle_rtol=0.5, neutral_tol=2e-3):
    """Where $\\lambda_1$ is converged: finite, with `lle_error` at most
    `lle_rtol`$\\cdot|\\lambda_1|$ or at most `neutral_tol`/2 (module docstring);
    `lle_error=None`: every finite exponent.

    **Returns:** a boolean array of the shape of `lle`.
    """
    lam = np.asarray(lle, dtype=float)
    known = np.isfinite(lam)
    if lle_error is None:
        return known
    err = np.broadcast_to(np.asarray(lle_error, dtype=float), lam.shape)
    with np.errstate(invalid="ignore"):
        small = (err <= lle_rtol * np.abs(lam)) | (err <= 0.5 * neutral_tol)
    return known & np.isfinite(err) & small


def classify_motions(strobe, lle=None, *, lle_error=None, velocities=None, **options):
    """`classify_motion` for a batch of trajectories at once (the same labels, vectorised).

    **Arguments:**

    - `strobe`: `(N, P, 4)` stroboscopic states ($P \\ge 2$; any number of columns with
      `velocities`).
    - `lle`: `(N,)` largest Lyapunov exponents per unit τ (NaN where unknown), or `None`.
    - `lle_error`: `(N,)` their standard errors (NaN where unknown: not converged), or `None`
      (every finite exponent converged).
    - `velocities`, `options`: as for `classify_motion`.

    **Returns:** a list of `N` pairs `(motion, period)`, each what `classify_motion` returns for
    that trajectory (which is this function on a batch of one). Only trajectories that need
    the curve test (no repetition) go through it, all in one vectorised pass.
    """
    opt = _thresholds(options)
    x = as_float_array(strobe, "strobe")
    d = 4 if velocities is None else (x.shape[-1] if x.ndim == 3 else -1)
    if x.ndim != 3 or x.shape[2] != d or x.shape[1] < 2:
        raise InputError(f"strobe must have shape (N, P >= 2, {4 if d < 0 else d}), got {x.shape}")
    n = x.shape[0]
    lam = np.full(n, np.nan) if lle is None else np.asarray(lle, dtype=float).reshape(n)
    err = None if lle_error is None else np.asarray(lle_error, dtype=float).reshape(n)
    known = lle_converged(lam, err, lle_rtol=opt["lle_rtol"], neutral_tol=opt["neutral_tol"])
    with np.errstate(invalid="ignore"):
        chaotic = known & (lam > opt["chaos_tol"])
        contracting = known & (lam < -opt["neutral_tol"])
    neutral = known & ~chaotic & ~contracting
    finite = np.isfinite(x).all(axis=(1, 2))
    vel = x[:, :, 1::2] if velocities is None else x[:, :, list(velocities)]
    if vel.shape[2]:
        at_rest = np.max(np.abs(vel), axis=(1, 2)) < opt["rest_tol"]
    else:
        at_rest = np.zeros(n, dtype=bool)
    out: list = [None] * n
    todo = []
    for i in range(n):
        if not finite[i]:
            out[i] = ("diverged", None)
        elif at_rest[i]:
            out[i] = ("rest", None)
        else:
            todo.append(i)
    if todo:
        periods = detect_period(
            x[todo],
            periodic_tol=opt["periodic_tol"],
            max_period=opt["max_period"],
            tail=opt["tail"],
        )
        # the curve test for every record without a period, in one vectorised pass
        aperiodic = [i for i, k in zip(todo, periods.tolist(), strict=True) if not k]
        closed = np.zeros(n, dtype=bool)
        if aperiodic and x.shape[1] >= CURVE_MIN_POINTS:
            closed[aperiodic] = _closed_curves(x[aperiodic])
        for i, k in zip(todo, periods.tolist(), strict=True):
            if k:
                out[i] = ("periodic", int(k))
            elif closed[i]:
                out[i] = ("quasi-periodic", None)
            elif chaotic[i]:
                out[i] = ("chaotic", None)
            elif contracting[i]:
                out[i] = ("periodic", None)
            elif neutral[i]:
                out[i] = ("quasi-periodic", None)
            else:
                out[i] = ("undetermined", None)
    return out

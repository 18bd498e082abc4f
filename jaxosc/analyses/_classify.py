r"""Motion classification from stroboscopic (once-per-period) points and the largest exponent.

For a system forced with period $T = 2\pi/\omega$ the state is sampled once per period (the
stroboscopic map). Its attractor is a point cycle for periodic motion, a closed curve for
quasi-periodic motion (an invariant 2-torus of the flow) and a fractal set for chaos; the largest
Lyapunov exponent $\lambda_1$ is negative, zero and positive in the three cases (the convention of
the paper's summary; docs/paper-notes.md). Rules, in order (thresholds are keyword arguments,
defaults in brackets; $\lambda_1$ per unit $\tau$):

1. **diverged**: a non-finite stroboscopic point;
2. **rest**: every recorded velocity is below `rest_tol` [1e-3] in magnitude (and
   $\lambda_1 \le$ `chaos_tol` when known);
3. **chaotic**: $\lambda_1 >$ `chaos_tol` [5e-3] (this vetoes rule 4);
4. **periodic, period k**: the smallest $k \le$ `max_period` with
   $\max_j \|x_{j+k} - x_j\|_\infty \le$ `periodic_tol` [1e-4] $\cdot \max(1, \|x\|_\infty)$
   over the last `tail` [0.5] of the record (`max_period` [None] defaults to a third of the
   tail, so at least three repetitions are seen);
5. **periodic, period unresolved** (`None`): no repetition, but $\lambda_1 < -$`neutral_tol`
   [2e-3]: the motion contracts onto a periodic orbit that the record has not resolved;
6. **quasi-periodic**: $|\lambda_1|$ inside the neutral band. Without $\lambda_1$, the points
   must fill a curve: `strobe_dimension` $\le$ `curve_dimension` [1.5], else **chaotic**.

A quasi-periodic orbit's finite-time exponent decays like $1/n$ (about $0.5/n$ per unit $\tau$
after $n$ periods at the paper's case B), so the band needs records of several hundred periods.
"""

import numpy as np

from .._errors import InputError, as_float_array

MOTIONS = ("rest", "periodic", "quasi-periodic", "chaotic")

DEFAULTS = dict(
    rest_tol=1e-3,
    periodic_tol=1e-4,
    max_period=None,
    tail=0.5,
    chaos_tol=5e-3,
    neutral_tol=2e-3,
    curve_dimension=1.5,
)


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


def classify_motion(strobe, lle=None, *, velocities=None, **options):
    """Label one trajectory's motion from its stroboscopic points and largest exponent.

    **Arguments:**

    - `strobe`: `(P, 4)` states once per excitation period (after the transient), $P \\ge 2$.
    - `lle`: the largest Lyapunov exponent per unit τ, or `None`.
    - `velocities`: the components that must vanish at rest (default the oscillator's
      $u_1', u_2'$, and then `strobe` must have its 4 columns); given (a system's
      `model._system.velocity_components`), `strobe` may have any number of columns.
    - `options`: thresholds `rest_tol`, `periodic_tol`, `max_period`, `tail`, `chaos_tol`,
      `neutral_tol`, `curve_dimension` (module docstring; defaults in `DEFAULTS`).

    **Returns:** `(motion, period)`: one of `"rest"`, `"periodic"`, `"quasi-periodic"`,
    `"chaotic"` (or `"diverged"`), and the period `k` in excitation periods for periodic motion
    (`None` when unresolved or not periodic).
    """
    _thresholds(options)
    x = as_float_array(strobe, "strobe")
    n = 4 if velocities is None else (x.shape[-1] if x.ndim == 2 else -1)
    if x.ndim != 2 or x.shape[1] != n or x.shape[0] < 2:
        raise InputError(f"strobe must have shape (P >= 2, {4 if n < 0 else n}), got {x.shape}")
    lam = [np.nan if lle is None else float(lle)]
    return classify_motions(x[None], lam, velocities=velocities, **options)[0]


def _thresholds(options: dict) -> dict:
    """The classification thresholds: `DEFAULTS` updated by `options` (unknown names raise)."""
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(
            f"unknown classification option {unknown[0]!r}; known: " + ", ".join(DEFAULTS)
        )
    return {**DEFAULTS, **options}


def classify_motions(strobe, lle=None, *, velocities=None, **options):
    """`classify_motion` for a batch of trajectories at once (the same labels, vectorised).

    **Arguments:**

    - `strobe`: `(N, P, 4)` stroboscopic states ($P \\ge 2$; any number of columns with
      `velocities`).
    - `lle`: `(N,)` largest Lyapunov exponents per unit τ (NaN where unknown), or `None`.
    - `velocities`, `options`: as for `classify_motion`.

    **Returns:** a list of `N` pairs `(motion, period)`, each what `classify_motion` returns for
    that trajectory (which is this function on a batch of one). Only trajectories that need
    the correlation dimension (no exponent, no repetition) are looked at one by one.
    """
    opt = _thresholds(options)
    x = as_float_array(strobe, "strobe")
    d = 4 if velocities is None else (x.shape[-1] if x.ndim == 3 else -1)
    if x.ndim != 3 or x.shape[2] != d or x.shape[1] < 2:
        raise InputError(f"strobe must have shape (N, P >= 2, {4 if d < 0 else d}), got {x.shape}")
    n = x.shape[0]
    lam = np.full(n, np.nan) if lle is None else np.asarray(lle, dtype=float).reshape(n)
    known = np.isfinite(lam)
    with np.errstate(invalid="ignore"):
        chaotic = known & (lam > opt["chaos_tol"])
        contracting = known & (lam < -opt["neutral_tol"])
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
        elif at_rest[i] and not chaotic[i]:
            out[i] = ("rest", None)
        elif chaotic[i]:
            out[i] = ("chaotic", None)
        else:
            todo.append(i)
    if todo:
        periods = detect_period(
            x[todo],
            periodic_tol=opt["periodic_tol"],
            max_period=opt["max_period"],
            tail=opt["tail"],
        )
        unresolved = []
        for i, k in zip(todo, periods.tolist(), strict=True):
            if k:
                out[i] = ("periodic", int(k))
            elif known[i]:
                out[i] = ("periodic", None) if contracting[i] else ("quasi-periodic", None)
            else:
                unresolved.append(i)
        if unresolved:
            dims = _strobe_dimensions(x[unresolved])
            for i, dim in zip(unresolved, dims.tolist(), strict=True):
                curve = np.isfinite(dim) and dim <= opt["curve_dimension"]
                out[i] = ("quasi-periodic", None) if curve else ("chaotic", None)
    return out

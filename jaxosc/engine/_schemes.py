r"""Explicit Runge–Kutta tableaus at a fixed step, and one step on the SoA state of a batch.

The state is a tuple of arrays of shape `(N,)`, one per component of the `System`; tangent
vectors (for Lyapunov exponents) are integrated with the same stages, their derivatives
$J\,\delta$ from the system's `tangent` (for the paper's oscillator the hand-written sparse
Jacobian of `accelerations_and_jacobian`, sharing the friction and spring slopes).
"""

import dataclasses
import functools

import jax

from .._errors import InputError
from .._fastmath import keeper


@dataclasses.dataclass(frozen=True)
class Scheme:
    """An explicit Runge–Kutta tableau used at a fixed step (Python floats, static)."""

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]


RK4 = Scheme(
    "rk4",
    4,
    a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
    c=(0.0, 0.5, 0.5, 1.0),
)


@functools.cache
def _dopri8() -> Scheme:
    # The 8th-order Dormand–Prince 8(5,3) tableau, taken from diffrax, used at a fixed step.
    import diffrax

    t = diffrax.Dopri8.tableau
    a = ((),) + tuple(tuple(float(x) for x in row) for row in t.a_lower)
    b = tuple(float(x) for x in t.b_sol)
    c = (0.0,) + tuple(float(x) for x in t.c)
    while b[-1] == 0.0:  # trailing stages used only by the error estimate
        a, b, c = a[:-1], b[:-1], c[:-1]
    return Scheme("rk8", 8, a=a, b=b, c=c)


FIXED_METHODS = ("rk4", "rk8")
ADAPTIVE_METHODS = ("tsit5", "dopri5", "dopri8")
METHODS = FIXED_METHODS + ADAPTIVE_METHODS


def get_scheme(method: str) -> Scheme:
    """The fixed-step scheme called `method` (`"rk4"` or `"rk8"`)."""
    if method == "rk4":
        return RK4
    if method == "rk8":
        return _dopri8()
    raise InputError(f"unknown fixed-step method {method!r}; choose one of {FIXED_METHODS}")


def materializer(y0):
    """`x -> x / one` with a 1.0 that XLA cannot see through (CPU only; identity elsewhere).

    XLA treats a division as expensive and stores its result instead of recomputing it in every
    consumer; the quotient by 1.0 is exact, and LLVM folds it away (`_fastmath.keeper`).
    """
    if jax.default_backend() != "cpu" or y0.size == 0:
        return None
    return keeper(y0)


def stage_eval(system, params, y, forcing, tangents, src, mat=None):
    r"""The derivatives the engine stores at `y`, and with tangents their tangents.

    `forcing` = $(\cos, \sin)$ of the forcing angle; `src` = `derivative_sources` (which
    derivatives are state components). Returns `(acc, dks, trace)`: `acc` the evaluated
    derivatives (those not taken from the state), `dks[i]` the same entries of $J\delta_i$, and
    `trace` the trace of the Jacobian (`None` without tangents or where the system gives none).
    `mat`: see `materializer`.
    """
    evaluated = [i for i, (kind, _) in enumerate(src) if kind == "a"]
    if not tangents:
        dy = system.vector_field(params, y, forcing)
        acc = tuple(dy[i] for i in evaluated)
        if mat is not None:
            acc = tuple(mat(a) for a in acc)
        return acc, [], None
    dy, dts, trace = system.tangent(params, y, forcing, tangents)
    acc = tuple(dy[i] for i in evaluated)
    dks = [tuple(dt[i] for i in evaluated) for dt in dts]
    if mat is not None:
        acc = tuple(mat(a) for a in acc)
        dks = [tuple(mat(x) for x in dk) for dk in dks]
    return acc, dks, trace


def full_derivative(src, y, acc):
    """The whole derivative tuple from the state `y` and the evaluated derivatives `acc`."""
    return tuple(y[j] if kind == "y" else acc[j] for kind, j in src)


def combine(base, h, coeffs, ks):
    """`base + h * sum_j coeffs[j] * ks[j]` per component of the tuple `base`, skipping zero
    coefficients at trace time."""
    out = []
    for m in range(len(base)):
        acc = None
        for cj, kj in zip(coeffs, ks, strict=False):
            if cj != 0.0:
                term = cj * kj[m]
                acc = term if acc is None else acc + term
        out.append(base[m] if acc is None else base[m] + h * acc)
    return tuple(out)


def explicit_rk_step(scheme, h, z, stage, first=None):
    """One explicit Runge–Kutta step of `scheme` on a tuple of arrays `z`.

    `stage(i, c_i, z_i) -> (k_i, extra_i)` gives the derivative tuple at stage `i` (node
    $c_i$); `first` is stage 0 when already known (the derivative carried from the previous
    step). Returns `(z_new, [extra_i])`. The kernel, shooting and the generic Lyapunov
    propagation all step with this.
    """
    ks, extras = [], []
    for i, ci in enumerate(scheme.c):
        if i == 0 and first is not None:
            k, extra = first
        else:
            k, extra = stage(i, ci, z if i == 0 else combine(z, h, scheme.a[i], ks))
        ks.append(tuple(k))
        extras.append(extra)
    return combine(z, h, scheme.b, ks), extras


def rk_step(system, scheme, params, h, rot, y, first, cs, tangents, src, mat):
    """Advance the SoA state (and tangents) one step. `first` = `stage_eval` at `y`; `rot[c]` =
    (cos, sin) of the forcing angle advanced by `c h`; `cs` that pair at the step's start."""
    c, s = cs
    n = len(y)
    k = len(tangents)
    last = len(scheme.c) - 1

    def split(z):
        return z[:n], [z[n * (i + 1) : n * (i + 2)] for i in range(k)]

    def derivative(yi, tis, acc, dks):
        out = full_derivative(src, yi, acc)
        for ti, dk in zip(tis, dks, strict=True):
            out = out + full_derivative(src, ti, dk)
        return out

    def stage(i, ci, z):
        yi, tis = split(z)
        cr, sr = rot[ci]
        # Store the stages that later stages reuse; with tangents the last one too (the final
        # tangent update otherwise recomputes it; docs/performance.md).
        use = mat if i < last or tangents else None
        forcing = (c * cr - s * sr, s * cr + c * sr)
        acc, dks, tr = stage_eval(system, params, yi, forcing, tis, src, use)
        return derivative(yi, tis, acc, dks), tr

    z = tuple(y) + tuple(x for t in tangents for x in t)
    acc0, dks0, tr0 = first
    z_new, traces = explicit_rk_step(
        scheme, h, z, stage, first=(derivative(y, tangents, acc0, dks0), tr0)
    )
    y_new, t_new = split(z_new)
    div = None
    if tangents and all(t is not None for t in traces):
        div = sum(bi * d for bi, d in zip(scheme.b, traces, strict=True) if bi != 0.0)
    return y_new, t_new, div

r"""The known special points of a continuation near the births and deaths of attractors.

An attractor continued over a parameter (`continue_attractors`) is born or dies between two of
its values; where a continuation knows a special point there — a fold (the jump of a hysteresis
loop), a branch point, the edge of the rest state's tongue — that point is the event, located
to the continuation's accuracy rather than to the step of the values. Sources:

- **the rest state's tongue edges** (`"floquet"`, any `System` whose rest state is $y = 0$,
  the oscillator's included): the values along the line where a Floquet multiplier of the
  linearisation about $y = 0$ passes through $\mp 1$, $\det(M \pm I) = 0$ (the functions of
  `chart._rest.EdgeFunction`), from sign changes on a fine scan of the line refined by
  `brentq`;
- **the CxA response** (`"cxa"`, the paper's oscillator in $\omega$): the special points of
  `frequency_response_branches` (folds, branch points, Hopf points of the branches; the branch
  points of the trivial state, the CxA's tongue edges, as `"tongue_edge"`);
- **periodic-orbit continuation** (`"orbit"`, any other `System`): every periodic attractor
  born or dying inside the range is continued by shooting (`continue_periodic_orbits`) from
  its cycle at that value towards the event, and the folds and branch points it meets are
  kept.
"""

from typing import NamedTuple

import numpy as np

from ..model._oscillator import OSCILLATOR


class NearPoint(NamedTuple):
    """The known special point nearest to a birth or death: `kind` (`"fold"`,
    `"branch_point"`, `"tongue_edge"`, `"hopf"`, ...), `value` of the parameter, `distance`
    $|$value − born (or dies)$|$, `source` (`"floquet"`, `"cxa"`, `"orbit"`)."""

    kind: str
    value: float
    distance: float
    source: str


def _set(params, name, value):
    import equinox as eqx
    import jax.numpy as jnp

    return eqx.tree_at(lambda p: getattr(p, name), params, jnp.asarray(value, dtype=float))


def rest_tongue_edges(system, params, name, lo, hi, points: int = 161) -> list:
    """`(kind, value, source)` of every tongue edge of the rest state $y = 0$ on `[lo, hi]`
    of the parameter `name` (empty where $y = 0$ is not a solution)."""
    import jax.numpy as jnp
    from scipy.optimize import brentq

    from ..chart._rest import EdgeFunction, _value, _values
    from ..orbits._continuation import zero_is_orbit

    if not zero_is_orbit(system, params):
        return []
    other = next(n for n in system.param_names if n != name)
    fn = EdgeFunction(system=system, names=(name, other))
    b = float(np.asarray(getattr(params, other)))
    grid = np.linspace(lo, hi, points)
    out = []
    for sign in (-1.0, 1.0):
        args = (params, jnp.asarray(sign))
        g = np.asarray(_values(fn, jnp.asarray(grid), jnp.full(points, b), args))

        def f(a, args=args):
            return float(_value(fn, jnp.asarray(a), jnp.asarray(b), args))

        for i in np.nonzero(np.isfinite(g[:-1]) & np.isfinite(g[1:]) & (g[:-1] * g[1:] < 0))[0]:
            value = brentq(f, grid[i], grid[i + 1], xtol=1e-12, rtol=1e-12)
            out.append(("tongue_edge", float(value), "floquet"))
    return out


def cxa_points(params, lo, hi) -> list:
    """`(kind, value, source)` of the special points of the oscillator's CxA response on
    `[lo, hi]` of $\\omega$ (the branch points of the trivial state as `"tongue_edge"`)."""
    from ..averaging._response import frequency_response_branches

    response = frequency_response_branches(params, lo, hi, friction="sign")
    out = []
    for branch, sp in response.special_points():
        kind = "tongue_edge" if branch < 0 else sp.kind
        out.append((kind, float(sp.value), "cxa"))
    return out


def orbit_points(system, params, name, events, lo, hi, steps_per_period: int = 200) -> list:
    """`(kind, value, source)` of the folds and branch points met by continuing each periodic
    orbit of `events` — `(state, period k, value, direction)`: a point of its cycle at that
    value, continued towards decreasing (-1) or increasing (+1) values — within two steps."""
    from .._errors import InputError
    from ..orbits._continuation import OrbitContinuation, continue_periodic_orbits

    out = []
    settings = OrbitContinuation(max_depth=0, max_points=80, step=0.005, max_step=0.02)
    for state, k, value, direction, reach in events:
        bounds = (
            (value, min(hi, value + reach)) if direction > 0 else (max(lo, value - reach), value)
        )
        bounds = (bounds[0] - 1e-9, bounds[1] + 1e-9)
        try:
            branches = continue_periodic_orbits(
                _set(params, name, value),
                np.asarray(state, dtype=float),
                bounds=bounds,
                param=name,
                period=int(k),
                direction=int(direction),
                steps_per_period=steps_per_period,
                settings=settings,
                system=system,
            )
        except (InputError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            continue
        for br in branches[:1]:
            for sp in br.special_points:
                if sp.kind in ("fold", "branch_point"):
                    out.append((sp.kind, float(sp.value), "orbit"))
    return out


def nearest(points, value, interval) -> NearPoint | None:
    """The point of `points` (`(kind, value, source)`) nearest to the `interval` `(lo, hi)`
    between the values where the attractor is and is not found (0 inside it; ties: nearest to
    its middle), or `None`; its `distance` is from `value` (the reported birth or death)."""
    if value is None or not points:
        return None
    lo, hi = sorted(interval)

    def gap(p):
        return (max(lo - p[1], p[1] - hi, 0.0), abs(p[1] - 0.5 * (lo + hi)))

    kind, at, source = min(points, key=gap)
    return NearPoint(kind=kind, value=at, distance=abs(at - value), source=source)


def _quietly(source, *args) -> list:
    """The points of one source, or none where its continuation fails (a birth or death then
    has no known point from it; the attractors themselves are not affected)."""
    from .._errors import InputError

    try:
        return list(source(*args))
    except (InputError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        return []


def known_points(system, params, name, values, attractors, steps_per_period) -> list:
    """Every known special point for the births and deaths of `attractors` (a list of dicts
    with `kind`, `period`, `born`, `dies` and `states` `(P, d)`) over `values` of `name`."""
    values = np.asarray(values, dtype=float)
    step = float(values[1] - values[0]) if values.size > 1 else 0.0
    lo, hi = float(values[0] - step), float(values[-1] + step)
    points = _quietly(rest_tongue_edges, system, params, name, lo, hi)
    if system == OSCILLATOR:
        if name == "omega":
            points += _quietly(cxa_points, params, max(lo, 1e-3), hi)
        return points
    events = []
    for a in attractors:
        if a["kind"] != "periodic" or not a["period"]:
            continue
        for at, direction in ((a["born"], -1), (a["dies"], 1)):
            if at is None:
                continue
            p = int(np.argmin(np.abs(values - at)))
            state = a["states"][p]
            if np.all(np.isfinite(state)):
                events.append((state, a["period"], float(values[p]), direction, 2 * step))
    return points + orbit_points(system, params, name, events, lo, hi, steps_per_period)

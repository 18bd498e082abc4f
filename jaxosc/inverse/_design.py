r"""Design through differentiable folds: choose one parameter, within bounds, to put a jump at a
target beam speed or to widen the hysteresis band.

The jump points are the CxA points of `jaxosc.inverse._jumps` (the fold that ends the upper
branch, and the low end of the band: the other fold with friction, the tongue edge without),
located once at the starting value and then followed as differentiable functions of the
design parameter (Newton on their bordered systems, implicit derivatives).

Design parameters (`DESIGN_PARAMETERS`):

- `q`: the parametric excitation depth $q = (k_\xi - k_\eta)/(2m_1\omega_n^2)$, i.e. the beam's
  stiffness difference, with $p$, $\omega_n$ and everything else held;
- `mu`: the mass ratio $m_1/m_2$ (non-dimensional, the rest held);
- `k13`: the cubic magnet coefficient (N/m³, both carts, through `to_nondimensional`);
- `gap`: the magnet gap $\delta_1$ (m): Eq. (3.2b) is refitted on $[-\delta_1, \delta_1]$ at every
  value (the least-squares quintic of `fit_magnet`, written in JAX so it is differentiable),
  which sets $k_{11}, k_{13}, k_{15}$ of both carts and $\delta_1$ itself, so $\omega_n$ moves too.

Bounds are kept by a smooth reparametrisation, $\theta = lo + (hi - lo)\,s(u)$ with the
logistic $s(u) = 1/(1 + e^{-u})$: every $u$ is feasible, the solver is unconstrained, and the
bound itself is reached only in the limit (a design that wants to sit on a bound ends a hair
inside it, where $d\theta/du \to 0$). Targets are met by optimistix's Levenberg–Marquardt on
$(\Omega(\theta) - \Omega^*)/\Omega^*$, the band is widened by BFGS on $-(\Omega_{down} -
\Omega_{up})/\Omega_{ref}$. The anchors of the Newton solves are moved to the current points
between short rounds, so the followed folds may travel far from where they were located.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._errors import InputError
from ..continuation._sensitivity import refine_anchor
from ..model._params import PhysicalParams, to_nondimensional
from ._jumps import DEFAULT_RANGE, NEWTON_STEPS, PROBLEM, jump_values, locate_jumps
from ._lsq import LevenbergMarquardt

DESIGN_PARAMETERS = ("q", "mu", "k13", "gap")
MAGNET_SAMPLES = 81


def magnet_coefficients(delta, F_MO, d, samples: int = MAGNET_SAMPLES):
    r"""$(k_1, k_3, k_5)$ of the least-squares odd quintic of Eq. (3.2b) on $[-\delta, \delta]$
    (`samples` equally spaced points), traceable and differentiable in all three arguments
    (the same fit as `model.fit_magnet`, solved by QR in scaled variables)."""
    s = jnp.linspace(-1.0, 1.0, samples)
    x = delta * s
    force = F_MO * ((1.0 + d * (delta - x)) ** -4 - (1.0 + d * (delta + x)) ** -4)
    basis = jnp.stack([s, s**3, s**5], axis=1)
    q, r = jnp.linalg.qr(basis)
    coef = jax.scipy.linalg.solve_triangular(r, q.T @ force)
    return coef[0] / delta, coef[1] / delta**3, coef[2] / delta**5


class DesignMap(eqx.Module):
    r"""$\theta \mapsto$ `(PhysicalParams, Params)` for one design parameter."""

    phys: PhysicalParams
    parameter: str = eqx.field(static=True)
    friction_law: str = eqx.field(static=True, default="smooth")
    friction: bool = eqx.field(static=True, default=True)
    overrides: tuple = eqx.field(static=True, default=())

    def __call__(self, theta):
        phys = self.phys
        if self.parameter == "k13":
            phys = phys.set_tied(k13=theta)
        elif self.parameter == "gap":
            k1, k3, k5 = magnet_coefficients(theta, phys.F_MO, phys.d)
            phys = phys.set_tied(delta1=theta, k11=k1, k13=k3, k15=k5)
        params = to_nondimensional(phys, 1.0, friction=self.friction_law)
        if not self.friction:
            params = params.without_friction()
        if self.overrides:
            params = params.replace(**dict(self.overrides))
        if self.parameter in ("q", "mu"):
            params = params.replace(**{self.parameter: theta})
        return phys, params

    def value(self) -> float:
        """The design parameter's value in `phys`."""
        if self.parameter == "k13":
            return float(self.phys.k13)
        if self.parameter == "gap":
            return float(self.phys.delta1)
        params = to_nondimensional(self.phys, 1.0, friction=self.friction_law)
        return float(getattr(params.replace(**dict(self.overrides)), self.parameter))


@dataclasses.dataclass(frozen=True)
class Design:
    """A design result.

    **Fields:** `parameter`, `value` (the design value), `start`, `bounds`; `omega_down`,
    `omega_up` (the jump beam speeds at `value`, rad/s; non-dimensional ones in
    `omega_nondim`), `band` (`omega_down - omega_up`, rad/s), `start_band`; `target`, `which`,
    `error` (`omega - target` for a target design, rad/s; else NaN); `iterations`,
    `converged`, `message`; `gradient` (d omega_down, d omega_up / d parameter at `value`).
    """

    parameter: str
    value: float
    start: float
    bounds: tuple
    omega_down: float
    omega_up: float
    omega_nondim: tuple
    band: float
    start_band: float
    target: float
    which: str
    error: float
    iterations: int
    converged: bool
    message: str
    gradient: dict

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _theta(u, bounds):
    lo, hi = bounds
    return lo + (hi - lo) * jax.nn.sigmoid(u)


def _u_of(theta, bounds):
    lo, hi = bounds
    s = (theta - lo) / (hi - lo)
    return float(np.log(s / (1.0 - s)))


def _speeds(design_map, anchors, up_trivial, theta):
    phys, params = design_map(theta)
    wd, wu, _, _, ok = jump_values(anchors[0], anchors[1], up_trivial, params)
    return jnp.stack([wd, wu]) * phys.omega_n, jnp.stack([wd, wu]), ok


class _Objective(eqx.Module):
    """The target residual and the band loss of a design, in the unconstrained $u$."""

    dmap: DesignMap
    up_trivial: bool = eqx.field(static=True)
    bounds: tuple = eqx.field(static=True)
    target: float | None = eqx.field(static=True)
    scale: float = eqx.field(static=True)
    col: int = eqx.field(static=True)

    def residual(self, u, anchors):
        speeds, _, ok = _speeds(self.dmap, anchors, self.up_trivial, _theta(u, self.bounds))
        r = (speeds[self.col] - self.target) / self.scale
        return jnp.where(ok, r, 1e3)[None]

    def loss(self, u, anchors):
        speeds, _, ok = _speeds(self.dmap, anchors, self.up_trivial, _theta(u, self.bounds))
        return jnp.where(ok, -(speeds[0] - speeds[1]) / self.scale, 1e3)


@eqx.filter_jit
def _round(objective, solver, u, anchors, widen, round_steps):
    """At most `round_steps` solver steps from `u`: the band's BFGS or the target's
    Levenberg–Marquardt."""
    if widen:
        sol = optx.minimise(objective.loss, solver, u, anchors, max_steps=round_steps, throw=False)
    else:
        sol = optx.least_squares(
            objective.residual, solver, u, anchors, max_steps=round_steps, throw=False
        )
    return _Round(sol.value, sol.result == optx.RESULTS.successful, sol.stats["num_steps"])


class _Round(eqx.Module):
    value: jax.Array
    done: jax.Array
    steps: jax.Array


@eqx.filter_jit
def _points(design_map, anchors, up_trivial, theta):
    """Jump speeds (rad/s), the refined anchors (for the next round) and convergence."""
    _, params = design_map(theta)
    Xd, okd = refine_anchor(PROBLEM, "fold", False, anchors[0], params, max_steps=NEWTON_STEPS)
    Xu, oku = refine_anchor(PROBLEM, "fold", up_trivial, anchors[1], params, max_steps=NEWTON_STEPS)
    Xu = jnp.concatenate([jnp.zeros(4), Xu]) if up_trivial else Xu
    speeds, nondim, _ = _speeds(design_map, anchors, up_trivial, theta)
    grad = jax.jacfwd(lambda t: _speeds(design_map, anchors, up_trivial, t)[0])(theta)
    return speeds, nondim, (Xd, Xu), okd & oku, grad


def design_jumps(
    phys: PhysicalParams,
    parameter: str,
    bounds,
    *,
    target: float | None = None,
    which: str = "down",
    widen: bool = False,
    start: float | None = None,
    friction: bool = True,
    friction_law: str = "smooth",
    overrides: dict | None = None,
    omega_range=DEFAULT_RANGE,
    launch: float | None = None,
    rounds: int = 30,
    round_steps: int = 8,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> Design:
    r"""Choose `parameter` within `bounds` to put a jump at `target` or to widen the band.

    **Arguments:**

    - `phys`: the apparatus (SI); `parameter`: one of `q`, `mu`, `k13`, `gap` (see the module
      notes); `bounds` `(lo, hi)`; `start`: the starting value (default: the value in
      `phys`, which must lie strictly inside the bounds).
    - `target` (rad/s) with `which` = `"down"` (the fold that ends the up sweep) or `"up"`
      (the low end of the band); or `widen=True`: maximise `omega_down - omega_up`.
    - `friction`, `friction_law`: as elsewhere; `overrides`: non-dimensional values applied
      after the conversion (as `--set` does, e.g. `{"mu": 0.0}` for the single-DOF limit);
      `omega_range`: where the points are located;
      `launch`: the beam speed (rad/s) at which the upper branch is sought (default: the
      middle of `omega_range` times ω_n).
    - `rounds`, `round_steps`: solver steps between moves of the Newton anchors;
      `rtol`, `atol`: solver tolerances.

    **Returns:** a `Design`. **Raises** `InputError` for a bad parameter, bounds, target.
    """
    if parameter not in DESIGN_PARAMETERS:
        raise InputError(f"cannot design {parameter!r}; choose one of {DESIGN_PARAMETERS}")
    lo, hi = (float(b) for b in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"bounds must satisfy 0 < lo < hi, got {bounds!r}")
    if (target is None) == (not widen):
        raise InputError("give either a target speed or widen=True")
    if which not in ("down", "up"):
        raise InputError(f"which must be 'down' or 'up', got {which!r}")
    if parameter in (overrides or {}):
        raise InputError(f"{parameter} is the design parameter; it cannot also be overridden")
    items = tuple(sorted((k, float(v)) for k, v in (overrides or {}).items()))
    dmap = DesignMap(phys, parameter, friction_law, friction, items)
    theta0 = dmap.value() if start is None else float(start)
    if not lo < theta0 < hi:
        raise InputError(f"the start {theta0:g} must lie strictly inside the bounds ({lo}, {hi})")
    bounds = (lo, hi)
    ph0, params0 = dmap(jnp.asarray(np.float64(theta0)))
    wn0 = float(ph0.omega_n)
    seed = 0.5 * sum(omega_range) if launch is None else float(launch) / wn0
    points = locate_jumps(params0, omega_range, seed_omegas=[seed])
    up_trivial = points.up_kind != "fold"
    anchors = (jnp.asarray(points.down), jnp.asarray(points.up))
    # strongly typed float64 arguments throughout: a weak-typed start would compile `_points`
    # and `_round` a second time for the later rounds
    speeds0, _, _, _, _ = _points(dmap, anchors, up_trivial, jnp.asarray(np.float64(theta0)))
    start_band = float(speeds0[0] - speeds0[1])
    col = 0 if which == "down" else 1
    scale = float(target) if target is not None else float(speeds0[0])

    objective = _Objective(dmap, up_trivial, bounds, target, scale, col)
    if widen:
        solver = optx.BFGS(rtol=rtol, atol=atol)
    else:
        solver = LevenbergMarquardt(rtol=rtol, atol=atol)
    u = jnp.asarray(np.float64(_u_of(theta0, bounds)))
    steps, converged, message = 0, False, "no convergence"
    for _ in range(rounds):
        # one compiled solve serves every round (the anchors are its arguments)
        sol = _round(objective, solver, u, anchors, widen, round_steps)
        steps += int(sol.steps)
        if not bool(jnp.isfinite(sol.value)):
            message = "failed: non-finite iterate"
            break
        u_new = sol.value
        _, _, moved, ok, _ = _points(dmap, anchors, up_trivial, _theta(u_new, bounds))
        if not bool(ok):
            message = "failed: a jump point was lost (Newton did not converge)"
            break
        anchors = (moved[0], moved[1])
        done = bool(sol.done)
        u = u_new
        if done:
            converged, message = True, "converged"
            break
    theta = _theta(u, bounds)
    speeds, nondim, _, ok, grad = _points(dmap, anchors, up_trivial, theta)
    speeds = np.asarray(speeds)
    if widen and not converged and message == "no convergence":
        # a maximum on a bound: the logistic saturates and the steps shrink without end;
        # it is the answer when the band still grows outward there (the KKT condition)
        side = float(jax.nn.sigmoid(u))
        slope = float(grad[0] - grad[1])
        if (side > 1 - 1e-4 and slope > 0) or (side < 1e-4 and slope < 0):
            converged = True
            message = f"at the {'upper' if slope > 0 else 'lower'} bound (the band grows beyond it)"
    return Design(
        parameter=parameter,
        value=float(theta),
        start=theta0,
        bounds=bounds,
        omega_down=float(speeds[0]),
        omega_up=float(speeds[1]),
        omega_nondim=(float(nondim[0]), float(nondim[1])),
        band=float(speeds[0] - speeds[1]),
        start_band=start_band,
        target=float("nan") if target is None else float(target),
        which="band" if widen else which,
        error=float("nan") if target is None else float(speeds[col] - target),
        iterations=steps,
        converged=converged and bool(ok),
        message=message,
        gradient={"omega_down": float(grad[0]), "omega_up": float(grad[1])},
    )

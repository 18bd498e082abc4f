r"""Jump frequencies of beam-speed sweeps as differentiable functions of the parameters.

A slow sweep of the beam speed $\Omega$ shows hysteresis: the up sweep, on the large-amplitude
(upper) branch, falls off it where that branch ends — the fold at its high-frequency end,
$\Omega_{down}$ ("jump down"). The other end of the band $\Omega_{up}$ ("jump up") is where the
down sweep changes branch: without friction the state of rest loses its stability at the
upper edge of the instability tongue and the down sweep, coming from rest, jumps onto the
branch there; with dry friction the rest state sticks at every speed (the trivial state is
not a root of the averaged equations, it is a sticking state), so a down sweep started on the
upper branch follows it to its low-frequency fold and drops to rest there.

The model points are the CxA special points (the averaged slow flow, Eqs. ca55, with the
analytic Coulomb term): folds of the branch with the largest cart-1 fold amplitude, and the
tongue edge. `locate_jumps` finds them once (a multistart steady-state search, continuation
of that branch, the tongue edges of the trivial state); `jump_values` is then the located
points as traceable, differentiable functions of the parameters: Newton on each point's
bordered defining system (`continuation/_sensitivity.refine_anchor`) started at the anchor,
differentiated by the implicit function theorem (a custom JVP of the root).
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..averaging._cxa import amplitudes
from ..averaging._response import cxa_problem, trivial_branch_points
from ..averaging._steady import steady_states
from ..continuation._core import Settings, continue_branch
from ..continuation._sensitivity import refine_anchor

PROBLEM = cxa_problem("sign")
DEFAULT_RANGE = (0.6, 2.2)
# Newton steps on a bordered system per evaluation: from an anchor a few per cent away in ω the
# iteration converges quadratically in well under this.
NEWTON_STEPS = 40


@dataclasses.dataclass(frozen=True)
class JumpPoints:
    """The located jump points of one parameter set (non-dimensional).

    **Fields:** `down` `(5,)`: $(z, \\omega)$ of the fold that ends the upper branch at high
    ω; `up` `(5,)`: the fold at its low-frequency end (`up_kind = "fold"`, with friction) or
    the upper tongue edge ($z = 0$, `up_kind = "tongue_edge"`, without friction);
    `amplitude_down`, `amplitude_up` `(2,)`: $(a_1, a_2)$ there.
    """

    down: np.ndarray
    up: np.ndarray
    up_kind: str
    amplitude_down: np.ndarray
    amplitude_up: np.ndarray

    @property
    def omega_down(self) -> float:
        return float(self.down[-1])

    @property
    def omega_up(self) -> float:
        return float(self.up[-1])


def _sticking(params) -> bool:
    return not (float(params.sigma1) == 0.0 and float(params.sigma2) == 0.0)


def locate_jumps(
    params,
    omega_range=DEFAULT_RANGE,
    *,
    seed_omegas=None,
    guesses: int = 64,
    settings: Settings = Settings(max_step=0.02),
) -> JumpPoints:
    r"""Locate the jump points of `params` (a `Params`; its ω is ignored).

    The upper branch is found by a multistart Newton search of the CxA steady states at
    `seed_omegas` (default 7 across `omega_range`; normally the launch speed): the state of
    largest $a_1$ (stable or not: the averaged stability is not reliable there) is
    continued both ways over `omega_range`; `down` is its fold of largest ω. `up` is its fold
    of smallest ω with friction, else the largest tongue edge of the trivial state below `down`.

    **Raises** `InputError` when there is no upper branch with a fold in the range.
    """
    lo, hi = (float(w) for w in omega_range)
    sticking = _sticking(params)
    seeds = np.linspace(lo, hi, 9)[1:-1] if seed_omegas is None else np.asarray(seed_omegas)
    best = None
    for w in seeds:
        found = steady_states(params.replace(omega=float(w)), n=guesses)
        for z, a, ok, st in zip(
            np.asarray(found.z),
            np.asarray(found.amplitude),
            np.asarray(found.converged),
            np.asarray(found.stable),
            strict=True,
        ):
            # not only stable states: the averaged stability is unreliable on the upper branch
            # (docs/cxa.md: Hopf points the full equations do not have)
            if ok and (best is None or a[0] > best[2]):
                best = (z, float(w), float(a[0]), bool(st))
    if best is None:
        raise InputError(f"no CxA branch found for {lo:g} <= omega <= {hi:g}")
    branch = continue_branch(
        PROBLEM,
        best[0],
        best[1],
        params,
        value_range=(lo, hi),
        settings=settings,
        stop_at_zero=not sticking,
    )
    folds = [sp for sp in branch.special_points if sp.kind == "fold"]
    if not folds:
        raise InputError(
            f"the upper CxA branch has no fold for {lo:g} <= omega <= {hi:g}: no jump down"
        )
    down = max(folds, key=lambda sp: sp.value)
    if sticking:
        lower = [sp for sp in folds if sp.value < down.value]
        if not lower:
            raise InputError("the upper CxA branch has no fold below its jump down: no jump up")
        up_sp = min(lower, key=lambda sp: sp.value)
        up, up_kind, amp_up = (
            np.append(up_sp.state, up_sp.value),
            "fold",
            np.asarray(up_sp.amplitude),
        )
    else:
        edges = [
            sp for sp in trivial_branch_points(params, lo, down.value) if sp.value < down.value
        ]
        if not edges:
            raise InputError("no tongue edge below the jump down: no jump up")
        up = np.append(np.zeros(4), edges[-1].value)
        up_kind, amp_up = "tongue_edge", np.zeros(2)
    return JumpPoints(
        down=np.append(down.state, down.value),
        up=up,
        up_kind=up_kind,
        amplitude_down=np.asarray(down.amplitude),
        amplitude_up=amp_up,
    )


def jump_values(down, up, up_trivial: bool, params, *, max_steps: int = NEWTON_STEPS):
    r"""The jump points of `params` near the anchors `down`, `up` `(5,)` (traceable).

    **Returns:** `(omega_down, omega_up, a1_down, a1_up, ok)`: non-dimensional frequencies, the
    cart-1 amplitudes there (0 at a tongue edge) and whether both Newton solves converged.
    Differentiable in `params` (and in nothing else: the anchors only start Newton).
    """
    Xd, ok_d = refine_anchor(PROBLEM, "fold", False, down, params, max_steps=max_steps)
    Xu, ok_u = refine_anchor(PROBLEM, "fold", up_trivial, up, params, max_steps=max_steps)
    a_down = amplitudes(Xd[:-1])[0]
    a_up = jnp.zeros(()) if up_trivial else amplitudes(Xu[:-1])[0]
    return Xd[-1], Xu[-1], a_down, a_up, ok_d & ok_u


def jump_point_values(down, up, up_trivial: bool, phys, friction_law: str = "smooth"):
    r"""$(\Omega_{down}, \Omega_{up}, x_{down}, x_{up})$ in SI units (rad/s, rad/s, m, m) of
    the configuration `phys` (a `PhysicalParams`, traceable) near the anchors, and the
    convergence flag."""
    params = _nondim(phys, friction_law)
    wd, wu, ad, au, ok = jump_values(down, up, up_trivial, params)
    wn, d1 = phys.omega_n, phys.delta1
    return jnp.stack([wd * wn, wu * wn, ad * d1, au * d1]), ok


COLUMNS = ("omega_jump_down", "omega_jump_up", "amp_before_down", "amp_before_up")


def default_sd(data, column: str):
    r"""The standard deviation of `column` of a `JumpMeasurements` `(R,)`: its `sd_` column,
    else for a frequency the quantisation of a stepped sweep, $\Delta\Omega/\sqrt{12}$, when
    the file records the step (`# sweep_step = ...`); else None (unknown)."""
    if column in data.sd:
        return np.asarray(data.sd[column], float)
    step = data.meta.get("sweep_step")
    if column.startswith("omega") and step is not None:
        return np.full(data.rows, float(step) / np.sqrt(12.0))
    return None


class JumpBlock(eqx.Module):
    """Residuals of measured jump frequencies (and amplitudes) against the CxA jump points:
    (model + offset − measured) / sd, row by row, each row with its own configuration."""

    down: jax.Array
    up: jax.Array
    launch: jax.Array
    config: dict
    data: jax.Array
    sd: jax.Array
    offset: jax.Array
    weight: jax.Array
    columns: tuple = eqx.field(static=True)
    friction_law: str = eqx.field(static=True)
    up_kind: str = eqx.field(static=True)
    known_sd: bool = eqx.field(static=True, default=True)

    @classmethod
    def build(
        cls,
        data,
        phys,
        *,
        weight: float = 1.0,
        fit=(),
        friction: str = "smooth",
        omega_range=DEFAULT_RANGE,
        offset=None,
    ):
        """From `JumpMeasurements` with anchors located at `phys` (the starting values) in
        each row's configuration; `offset` `(R, 4)` is added to the model (SI)."""
        clash = [n for n in data.config if n in fit or n in _tied_fields(fit)]
        if clash:
            raise InputError(f"a configuration column names a fitted quantity: {clash[0]}")
        columns = tuple(i for i, c in enumerate(COLUMNS) if c in data.values)
        anchors = []
        for i in range(data.rows):
            ph = phys.set_tied(**data.row_config(i)).check()
            seed = float(data.beam_speed[i]) / float(ph.omega_n)
            points = locate_jumps(_nondim(ph, friction), omega_range, seed_omegas=[seed])
            if "amp_before_up" in data.values and points.up_kind != "fold":
                raise InputError(
                    "amp_before_up needs friction: without it the jump up is a tongue edge, "
                    "where the amplitude before the jump is zero"
                )
            anchors.append(points)
        kinds = {p.up_kind for p in anchors}
        if len(kinds) > 1:
            raise InputError("rows with and without friction cannot be fitted together")
        table = np.full((data.rows, 4), np.nan)
        sd = np.ones((data.rows, 4))
        known = True
        for j in columns:
            table[:, j] = data.values[COLUMNS[j]]
            given = default_sd(data, COLUMNS[j])
            if given is None:  # unknown: relative to the column's RMS, rescaled by the fit
                known = False
                given = np.full(data.rows, np.sqrt(np.mean(table[:, j] ** 2)))
            sd[:, j] = given
        off = np.zeros((data.rows, 4)) if offset is None else np.asarray(offset, float)
        return cls(
            jnp.asarray(np.stack([p.down for p in anchors])),
            jnp.asarray(np.stack([p.up for p in anchors])),
            jnp.asarray(data.beam_speed, float),
            {k: jnp.asarray(v, float) for k, v in data.config.items()},
            jnp.asarray(table),
            jnp.asarray(sd),
            jnp.asarray(off),
            jnp.asarray(float(weight)),
            columns,
            friction,
            kinds.pop(),
            known,
        )

    def values(self, phys):
        """Model values `(R, 4)` (rad/s, rad/s, m, m) and convergence flags `(R,)`: one
        vmapped solve over the rows."""

        def one(down, up, config):
            return jump_point_values(
                down, up, self.up_kind != "fold", phys.set_tied(**config), self.friction_law
            )

        model, ok = jax.vmap(one)(self.down, self.up, self.config)
        return model + self.offset, ok

    def sweep_offsets(
        self,
        phys,
        *,
        transient: int = 60,
        periods: int = 20,
        steps_per_period: int = 100,
        step: float = 0.25,
        y0=None,
        overrides=None,
    ) -> np.ndarray:
        r"""Full equations minus CxA at `phys`, `(R, 4)` (SI): each row's jumps found by the
        stepped sweeps of `sweep_jumps` (grid step `step` rad/s through the row's `beam_speed`,
        where both start, from 0.9× the lowest measured jump up to 1.08× the highest jump
        down), less the
        model's points there. Added to the model, they take the averaging error out of the
        fit to first order (the offsets are held fixed while the fit moves). `y0`: the launch
        state (default: the averaged state of largest $a_1$ at the launch speed)."""
        from ..model._params import apply_overrides
        from ._synthetic import sweep_jumps

        data = np.asarray(self.data)
        lo = 0.9 * np.nanmin(data[:, 1])
        hi = 1.08 * np.nanmax(data[:, 0])
        cxa, _ = _values(self, phys)
        cxa = np.asarray(cxa) - np.asarray(self.offset)
        out = np.zeros_like(cxa)
        for i in range(cxa.shape[0]):
            ph = phys.set_tied(**{k: v[i] for k, v in self.config.items()})
            params = _nondim(ph, self.friction_law)
            if overrides:
                params = apply_overrides(params, overrides)
            # the grid passes through the launch speed, as the measured sweeps did
            launch = float(self.launch[i])
            grid = launch + step * np.arange(np.floor((lo - launch) / step), (hi - launch) / step)
            full = sweep_jumps(
                params,
                float(ph.omega_n),
                grid,
                launch,
                y0=y0,
                transient=transient,
                periods=periods,
                steps_per_period=steps_per_period,
            )
            d1 = float(ph.delta1)
            row = [
                full["omega_jump_down"],
                full["omega_jump_up"],
                d1 * full["amp_before_down"],
                d1 * full["amp_before_up"],
            ]
            out[i] = np.nan_to_num(np.asarray(row) - cxa[i])
        return out

    def __call__(self, phys):
        model, ok = self.values(phys)
        cols = jnp.asarray(self.columns)
        r = jnp.sqrt(self.weight) * (model[:, cols] - self.data[:, cols]) / self.sd[:, cols]
        r = jnp.where(ok[:, None] & jnp.isfinite(r), r, 1e3)
        return r.reshape(-1)

    def summary(self, phys) -> dict:
        """Measured and fitted values per column (SI), for the JSON and the data file."""
        model, ok = _values(self, phys)
        model, data, sd = np.asarray(model), np.asarray(self.data), np.asarray(self.sd)
        out = {
            "rows": int(data.shape[0]),
            "up_kind": self.up_kind,
            "converged": np.asarray(ok).tolist(),
        }
        for j in self.columns:
            name = COLUMNS[j]
            out[name] = {
                "measured": data[:, j].tolist(),
                "fitted": model[:, j].tolist(),
                "sd": sd[:, j].tolist(),
                "offset": np.asarray(self.offset)[:, j].tolist(),
                "normalised_residual": ((model[:, j] - data[:, j]) / sd[:, j]).tolist(),
            }
        return out


def _tied_fields(names) -> tuple:
    from ..model._params import PhysicalParams

    return tuple(f for n in names for f in PhysicalParams.TIED.get(n, (n,)))


def _nondim(phys, friction_law: str):
    from ..model._params import to_nondimensional

    # the CxA model uses the analytic Coulomb term; the law only matters for `check`
    return to_nondimensional(phys, 1.0, friction=friction_law)


@eqx.filter_jit
def _values(block: JumpBlock, phys):
    return block.values(phys)

r"""The CxA frequency response: every branch of steady states over an ω range (Sec. 4.1–4.2).

`frequency_response_branches` finds the branches automatically and continues each one:

1. without friction the trivial state $A = 0$ is a root; where its slow-flow Jacobian is
   singular (the boundaries of the parametric-instability tongues) a nontrivial branch
   bifurcates, and continuation starts there along the null vector;
2. a batched multistart Newton search at a few frequencies finds the branches not connected
   to the trivial state (with friction all of them: the trivial state is a sticking state);
3. at every branch point located on a branch, both halves of the other branch are traced
   (branch switching), e.g. the asymmetric pairs of case B after the pitchfork.

A new start is dropped when it lies on a branch already traced (or on its image under
$A \to -A$, the same motion shifted by one forcing period).
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..continuation._branch import Branch, SpecialPoint
from ..continuation._core import Settings, _linearise, continue_branch, jacobians
from ..continuation._problem import SMALL_STATE_OPTIONS, EquilibriumProblem, where_omega
from ..continuation._sensitivity import FieldMap, point_sensitivity
from ..continuation._special import branch_switch_starts, illinois, on_branch
from ..model._params import PARAM_NAMES, Params, PhysicalParams, to_nondimensional
from ._cxa import FRICTION_AVERAGES, amplitudes, slow_flow
from ._steady import eigenvalues, steady_state, steady_states


def _flow_sign(z, params):
    return slow_flow(z, params, "sign")


def _flow_law(z, params):
    return slow_flow(z, params, "law")


FLOWS = {"sign": _flow_sign, "law": _flow_law}
TRIVIAL_GRID = 401


def cxa_problem(
    friction: str = "sign", where=where_omega, compiler_options: tuple = ()
) -> EquilibriumProblem:
    """The continuation problem of CxA steady states: equilibria of the slow flow (Eqs. ca55)
    with the friction averaging `friction`, swept parameter `where` (default ω), amplitudes
    $a_j = 2|A_j|$ on its branches and points; `compiler_options` of its compiled steps
    (`SMALL_STATE_OPTIONS`: compiled in a fraction of the time, the same points to
    round-off; default XLA's)."""
    return EquilibriumProblem(
        flow=FLOWS[friction],
        where=where,
        amplitude_map=amplitudes,
        compiler_options=tuple(compiler_options),
    )


class FrequencyResponse(eqx.Module):
    """All CxA branches found over an ω range.

    **Fields:** `branches` (tuple of `Branch`, nontrivial ones; continuation in ω);
    `trivial` (a `Branch` for $A = 0$ on an ω grid: without friction its stability is that of
    the slow flow; with the sign law it is a sticking state, reported stable); `trivial_points`
    (the located branch points of the trivial state, `SpecialPoint`s); `friction` (averaging
    of the friction term); `omega_range`; `sticking` (True when the trivial state is a
    sticking state rather than a root).
    """

    branches: tuple
    trivial: Branch
    trivial_points: tuple
    friction: str
    omega_range: tuple
    sticking: bool

    def special_points(self, unique: bool = True) -> list[tuple[int, SpecialPoint]]:
        """`(branch index, point)` pairs for every special point; -1 marks the trivial state.

        With `unique`, a point located on two branches (a branch point where a branch crosses
        another) is listed once, with the first branch it was found on.
        """
        out = [(-1, sp) for sp in self.trivial_points]
        for i, br in enumerate(self.branches):
            for sp in br.special_points:
                if unique and any(_same_point(sp, other) for _, other in out):
                    continue
                out.append((i, sp))
        if unique:
            # the branch through a pitchfork turns there (dw/ds = 0): that "fold" is the
            # branch point itself
            bps = [sp for _, sp in out if sp.kind == "branch_point"]
            out = [
                (i, sp)
                for i, sp in out
                if sp.kind != "fold"
                or not any(_same_point(sp, bp, tol=1e-6, kinds=False) for bp in bps)
            ]
        return out


def _same_point(a: SpecialPoint, b: SpecialPoint, tol: float = 1e-7, kinds: bool = True) -> bool:
    if (kinds and a.kind != b.kind) or abs(a.value - b.value) > tol:
        return False
    return min(np.max(np.abs(a.state - b.state)), np.max(np.abs(a.state + b.state))) < tol


def _trivial_is_root(params: Params, friction: str) -> bool:
    if friction == "law":
        return True
    return float(params.sigma1) == 0.0 and float(params.sigma2) == 0.0


def _trivial_det(problem, params, omegas):
    X = np.zeros((len(omegas), 5))
    X[:, -1] = omegas
    DH, stable = jacobians(problem, X, params)
    return np.linalg.det(DH[:, :, :4]), stable


def trivial_branch_points(
    params: Params,
    omega_min: float,
    omega_max: float,
    *,
    friction: str = "sign",
    compiler_options: tuple = (),
) -> list[SpecialPoint]:
    r"""Frequencies where the trivial state's slow-flow Jacobian is singular (tongue edges).

    Sign changes of $\det J(0, \omega)$ on a grid of `TRIVIAL_GRID` points are refined by
    the continuation core's root search (`illinois`) to ~1e-15; `compiler_options` as in
    `cxa_problem`.

    **Returns:** a list of `SpecialPoint` (`kind="branch_point"`, $z = 0$), increasing ω.
    """
    problem = cxa_problem(friction, compiler_options=compiler_options)
    omegas = np.linspace(omega_min, omega_max, TRIVIAL_GRID)
    det = np.asarray(_trivial_det(problem, params, omegas)[0])

    def g(w):
        J = np.asarray(_linearise(np.array([0.0, 0.0, 0.0, 0.0, w]), params, problem=problem))
        return float(np.linalg.det(J[:, :4])), None

    points = []
    finite = np.isfinite(det)  # overflowing frequencies (hostile ranges) change no sign
    change = (np.sign(det[:-1]) != np.sign(det[1:])) & finite[:-1] & finite[1:]
    for k in np.flatnonzero(change):
        a, b = omegas[k], omegas[k + 1]
        w, _ = illinois(
            g, a, b, det[k], det[k + 1], tol=1e-15, max_steps=100, best=(0.5 * (a + b), None)
        )
        X = np.zeros(5)
        X[-1] = w
        DH = jacobians(problem, X[None], params)[0][0]
        J = DH[:, :4]
        if not np.all(np.isfinite(J)):
            continue
        sv = np.linalg.svd(J, compute_uv=False)
        t = np.zeros(5)
        t[-1] = 1.0
        points.append(
            SpecialPoint(
                kind="branch_point",
                value=float(w),
                state=np.zeros(4),
                tangent=t,
                eigenvalues=eigenvalues(J),
                check=float(sv[-1] / sv[0]),
                index=-1,
                jacobian=DH,
                amplitude_of=problem.amplitude_map,
            )
        )
    return points


def _trivial_branch(problem, params, omega_min, omega_max, sticking) -> Branch:
    grid = TRIVIAL_GRID
    omegas = np.linspace(omega_min, omega_max, grid)
    _, stable = _trivial_det(problem, params, omegas)
    stable = np.ones(grid, bool) if sticking else np.asarray(stable)
    t = np.zeros((grid, 5))
    t[:, -1] = 1.0
    return Branch(
        value=omegas,
        state=np.zeros((grid, 4)),
        tangent=t,
        stable=stable,
        tests=np.full((grid, 3), np.nan),
        eigenvalues=np.full((grid, 4), np.nan + 0j),
        status=("range", "range"),
        amplitude_of=problem.amplitude_map,
    )


def _attach(branch: Branch, X, at_start: bool, problem, params) -> Branch:
    """Add the exact point `X` (a trivial branch point) at one end of `branch`."""
    J = jacobians(problem, np.asarray(X)[None], params)[0][0, :, :4]
    i = 0 if at_start else -1
    # the branch point is marginal; it takes its neighbour's label so plotted lines join
    parts = dict(
        value=[X[-1]],
        state=[X[:-1]],
        tangent=[branch.tangent[i]],
        stable=[branch.stable[i]],
        tests=[branch.tests[i]],
        eigenvalues=[eigenvalues(J)],
    )
    new = {}
    for name, value in parts.items():
        old = getattr(branch, name)
        value = np.asarray(value, dtype=old.dtype)
        new[name] = np.concatenate([value, old] if at_start else [old, value])
    shift = 1 if at_start else 0
    sps = tuple(dataclasses.replace(sp, index=sp.index + shift) for sp in branch.special_points)
    return dataclasses.replace(branch, **new, special_points=sps)


def frequency_response_branches(
    params: Params,
    omega_min: float = 0.8,
    omega_max: float = 1.8,
    *,
    friction: str = "sign",
    seed_omegas=None,
    guesses: int = 96,
    seeds=(),
    settings: Settings = Settings(),
    max_branches: int = 24,
    log=None,
    compiler_options: tuple = SMALL_STATE_OPTIONS,
) -> FrequencyResponse:
    r"""Every CxA branch over $[\omega_{min}, \omega_{max}]$, continued, with special points.

    **Arguments:**

    - `params`: a `Params` with scalar leaves (its `omega` is ignored).
    - `omega_min`, `omega_max`: the continuation range.
    - `friction`: `"sign"` (analytic Coulomb term, the paper's) or `"law"` (averaged simulated
      law).
    - `seed_omegas`: frequencies of the multistart search (default: 9 across the range).
    - `guesses`: multistart guesses per frequency.
    - `seeds`: extra starting points `(z, omega)`, e.g. from a time-domain state through
      `cxa_from_state` (corrected by Newton at that ω, then continued both ways).
    - `settings`: continuation step control; `max_branches`: safety cap.
    - `log`: optional callable told of each branch traced (progress).
    - `compiler_options`: XLA options of the compiled steps on CPU (default
      `SMALL_STATE_OPTIONS`: a handful of unknowns, compiled in a third of the time; `()`
      for XLA's defaults, the same branches and points to round-off).

    **Returns:** a `FrequencyResponse`.
    """
    if friction not in FRICTION_AVERAGES:
        raise InputError(
            f"unknown friction averaging {friction!r}; choose one of {FRICTION_AVERAGES}"
        )
    if not (0 < omega_min < omega_max):
        raise InputError(f"need 0 < omega_min < omega_max, got {omega_min}, {omega_max}")
    options = tuple(compiler_options)
    problem = cxa_problem(friction, compiler_options=options)
    value_range = (float(omega_min), float(omega_max))
    has_trivial = _trivial_is_root(params, friction)
    # the rational magnet law (Eq. 3.2b) holds inside the gap, |u| < 1 (a_j = 2|A_j| < 1);
    # beyond it the averaged force is meaningless (poles at |u| = 1 + 1/D): ||z|| <= 1/2
    z_bound = 0.5 if params.spring == "rational" else np.inf
    sticking = not has_trivial
    tbps = (
        trivial_branch_points(params, *value_range, friction=friction, compiler_options=options)
        if has_trivial
        else []
    )
    branches: list[Branch] = []
    used_bps: set[int] = set()

    def known(X):
        return any(
            on_branch(X, b, params, problem, symmetric=True, settings=settings) for b in branches
        )

    def nearest_tbp(value):
        if not tbps:
            return None
        k = int(np.argmin([abs(bp.value - value) for bp in tbps]))
        return k if abs(tbps[k].value - value) < 0.05 else None

    def add(branch, start_bp=None):
        if start_bp is not None:
            bp = tbps[start_bp]
            branch = _attach(branch, np.append(bp.state, bp.value), True, problem, params)
        if branch.status[-1] == "trivial":
            k = nearest_tbp(branch.value[-1])
            if k is not None:
                used_bps.add(k)
                bp = tbps[k]
                branch = _attach(branch, np.append(bp.state, bp.value), False, problem, params)
        branches.append(branch)
        if log is not None:
            log(
                f"branch {len(branches)}: {len(branch.value)} points, omega "
                f"{branch.value.min():.4f}..{branch.value.max():.4f}, ends {branch.status}"
            )

    def switch_all(i):
        while i < len(branches) and len(branches) < max_branches:
            for sp in branches[i].special_points:
                if sp.kind != "branch_point" or np.linalg.norm(sp.state) < 1e-6:
                    continue
                for Y, t in branch_switch_starts(problem, sp, params, settings=settings):
                    if len(branches) >= max_branches or known(Y):
                        continue
                    br = continue_branch(
                        problem,
                        Y[:-1],
                        Y[-1],
                        params,
                        value_range=value_range,
                        tangent=t,
                        settings=settings,
                        stop_at_zero=has_trivial,
                        z_bound=z_bound,
                        start_normal=t,
                    )
                    add(_attach(br, np.append(sp.state, sp.value), True, problem, params))
            i += 1
        return i

    # 1. from the trivial state's branch points
    for k, bp in enumerate(tbps):
        if k in used_bps or len(branches) >= max_branches:
            continue
        J = bp.jacobian[:, :4]
        phi = np.linalg.svd(J)[2][-1]
        h = 2e-3
        start = np.concatenate([h * phi, [bp.value]])
        if known(start):
            used_bps.add(k)
            continue
        tangent = np.concatenate([phi, [0.0]])
        br = continue_branch(
            problem,
            start[:-1],
            bp.value,
            params,
            value_range=value_range,
            tangent=tangent,
            settings=settings,
            stop_at_zero=True,
            z_bound=z_bound,
            start_normal=tangent,
        )
        used_bps.add(k)
        add(br, start_bp=k)

    # 2. branch switching at the branch points found so far, then 3. multistart at a few
    # frequencies for branches not connected to those, and switching on what they reveal
    done = switch_all(0)
    for z, w in seeds:
        sol = steady_state(
            params.replace(omega=float(w)),
            np.asarray(z, float),
            friction=friction,
            compiler_options=options,
        )
        X = np.concatenate([np.asarray(sol.z), [w]])
        if bool(sol.converged) and len(branches) < max_branches and not known(X):
            add(
                continue_branch(
                    problem,
                    np.asarray(sol.z),
                    float(w),
                    params,
                    value_range=value_range,
                    settings=settings,
                    stop_at_zero=has_trivial,
                    z_bound=z_bound,
                )
            )
    grid = np.linspace(*value_range, 11)[1:-1] if seed_omegas is None else np.asarray(seed_omegas)
    for w in grid:
        found = steady_states(
            params.replace(omega=float(w)), friction=friction, n=guesses, compiler_options=options
        )
        for z in np.asarray(found.z):
            if np.linalg.norm(z) > z_bound:
                continue
            X = np.concatenate([z, [w]])
            if len(branches) >= max_branches or known(X):
                continue
            add(
                continue_branch(
                    problem,
                    z,
                    float(w),
                    params,
                    value_range=value_range,
                    settings=settings,
                    stop_at_zero=has_trivial,
                    z_bound=z_bound,
                )
            )
    switch_all(done)
    trivial = _trivial_branch(problem, params, *value_range, sticking)
    return FrequencyResponse(
        branches=tuple(branches),
        trivial=trivial,
        trivial_points=tuple(tbps),
        friction=friction,
        omega_range=value_range,
        sticking=sticking,
    )


def branch_amplitudes(branch: Branch) -> np.ndarray:
    """$(a_1, a_2)$ along a branch, `(N, 2)` (NumPy): `branch.amplitude`."""
    return branch.amplitude


GRADIENT_NAMES = tuple(n for n in PARAM_NAMES if n != "omega")
PHYSICAL_NAMES = tuple(
    n
    for n in dict.fromkeys((*PhysicalParams.__dataclass_fields__, *PhysicalParams.TIED))
    if n not in PARAM_NAMES
)
_FRICTION_NAMES = ("sigma1", "sigma2")


class PhysicalMap(eqx.Module):
    r"""$\theta \mapsto$ `Params`: physical fields `theta` (Table 1 names tie carts) through
    `to_nondimensional`, then friction off (`friction=False`) and the non-dimensional
    `overrides` (as `--set` applies them), so the chain rule sees how the params were built."""

    phys: PhysicalParams
    overrides: dict
    friction: bool = eqx.field(static=True, default=True)
    friction_law: str = eqx.field(static=True, default="smooth")
    spring: str = eqx.field(static=True, default="poly")

    def __call__(self, theta):
        p = to_nondimensional(self.phys.set_tied(**theta), 1.0, self.friction_law, self.spring)
        if not self.friction:
            p = p.without_friction()
        return p.replace(**self.overrides)


def check_gradient_names(names, physical: bool = True) -> tuple:
    """`names` checked against the non-dimensional (and physical) parameter names."""
    known = GRADIENT_NAMES + (PHYSICAL_NAMES if physical else ())
    for name in names:
        if name not in known:
            raise InputError(f"unknown gradient name {name!r}; known: {', '.join(known)}")
    return tuple(names)


def special_point_gradients(
    response: FrequencyResponse, params: Params, names, physical: PhysicalMap | None = None
) -> list[dict]:
    r"""d ω / d name and d $(a_1, a_2)$ / d name of every special point (the order of
    `response.special_points()`), by implicit differentiation of its bordered defining system
    (`continuation/_sensitivity.py`): one linear solve per point.

    **Arguments:** `names` (non-dimensional fields of `params`, and with `physical` also
    fields of `PhysicalParams` / its tied names `k11, k13, k15, c, T`, differentiated through
    `physical`, the map that built `params`).

    **Returns:** per point `{"gradients": {name: float | None}, "amplitude_gradients": {name:
    [da1, da2] | None}, "reason": str | None}`; None where there is no gradient: branch
    points off the trivial state (symmetry-breaking, not regular), and friction parameters at
    tongue edges under the sign law (the trivial state is a root only without friction).
    """
    names = check_gradient_names(names, physical is not None)
    problem = cxa_problem(response.friction)
    nondim = tuple(n for n in names if n in GRADIENT_NAMES)
    phys = tuple(n for n in names if n not in GRADIENT_NAMES)
    out = []
    for _, sp in response.special_points():
        value, amp, reasons = {}, {}, []
        parts = []
        if nondim:
            theta = {n: jnp.asarray(getattr(params, n), dtype=float) for n in nondim}
            parts.append(point_sensitivity(problem, sp, FieldMap(params), theta))
        if phys:
            theta = {n: jnp.asarray(_physical_value(physical.phys, n), dtype=float) for n in phys}
            parts.append(point_sensitivity(problem, sp, physical, theta))
        for g in parts:
            if g.value is None:
                reasons.append(g.reason)
                continue
            value.update(g.value)
            amp.update({k: np.asarray(v).tolist() for k, v in g.amplitude.items()})
        edge = sp.kind == "branch_point" and not np.any(np.asarray(sp.state))
        if edge and response.friction == "sign":
            for n in set(names) & set(_FRICTION_NAMES):
                value[n] = amp[n] = None
                reasons.append(f"{n}: the trivial state is a root only without friction")
        out.append(
            {
                "gradients": {n: value.get(n) for n in names},
                "amplitude_gradients": {n: amp.get(n) for n in names},
                "reason": "; ".join(dict.fromkeys(reasons)) or None,
            }
        )
    return out


def _physical_value(phys: PhysicalParams, name: str):
    return getattr(phys, PhysicalParams.TIED.get(name, (name,))[0])


def summarize_response(response: FrequencyResponse, gradients: list[dict] | None = None) -> dict:
    """Plain-Python view of a `FrequencyResponse` (the `frequency_response` JSON, docs/cli.md).

    `{"branches": [{"omega", "a1", "a2", "stable", "ends"}], "special_points": [{"type",
    "omega", "a1", "a2", "branch", "check", "beta"}], "trivial": {"omega", "stable",
    "sticking"}}`; `branch` is the index into `branches` (-1: the trivial state), `check` the
    residual of the point's defining condition, `beta` the Hopf frequency (else null).
    With `gradients` (`special_point_gradients`), each point also has `"gradients"`,
    `"amplitude_gradients"` and `"gradients_reason"`.
    """
    branches = []
    for br in response.branches:
        amp = br.amplitude
        branches.append(
            {
                "omega": br.value.tolist(),
                "a1": amp[:, 0].tolist(),
                "a2": amp[:, 1].tolist(),
                "stable": br.stable.tolist(),
                "ends": list(br.status),
            }
        )
    points = []
    listed = response.special_points()
    grads = gradients if gradients is not None else [None] * len(listed)
    for (i, sp), g in sorted(zip(listed, grads, strict=True), key=lambda item: item[0][1].value):
        a = sp.amplitude
        extra = {}
        if g is not None:
            extra = {
                "gradients": g["gradients"],
                "amplitude_gradients": g["amplitude_gradients"],
                "gradients_reason": g["reason"],
            }
        points.append(
            {
                "type": sp.kind,
                "omega": sp.value,
                "a1": float(a[0]),
                "a2": float(a[1]),
                "branch": i,
                "check": sp.check,
                "beta": None if np.isnan(sp.beta) else sp.beta,
                **extra,
            }
        )
    tr = response.trivial
    return {
        "branches": branches,
        "special_points": points,
        "trivial": {
            "omega": tr.value.tolist(),
            "stable": tr.stable.tolist(),
            "sticking": response.sticking,
        },
    }


def response_arrays(response: FrequencyResponse, prefix: str = "") -> dict:
    """Flat arrays of a `FrequencyResponse` for a data file (`write_data`)."""
    out = {}
    for i, br in enumerate(response.branches):
        key = f"{prefix}branch{i}_"
        out.update(
            {
                key + "omega": br.value,
                key + "z": br.state,
                key + "stable": br.stable,
                key + "eigenvalues": br.eigenvalues,
            }
        )
    sps = [sp for _, sp in response.special_points()]
    out[prefix + "special_type"] = np.array([sp.kind for sp in sps], dtype="U12")
    out[prefix + "special_omega"] = np.array([sp.value for sp in sps], dtype=float)
    out[prefix + "special_z"] = np.array([sp.state for sp in sps], dtype=float).reshape(-1, 4)
    out[prefix + "trivial_omega"] = response.trivial.value
    out[prefix + "trivial_stable"] = response.trivial.stable
    return out

r"""Gradients of every special point of continued periodic orbits (what `floquet --continue
--gradients` prints), by implicit differentiation of their defining systems (`_defining`)."""

import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..averaging._response import (
    GRADIENT_NAMES,
    PhysicalMap,
    _physical_value,
    check_gradient_names,
)
from ..continuation._sensitivity import FieldMap
from ._defining import orbit_point_sensitivity, parameter_map
from ._shooting import Shooting


def orbit_special_point_gradients(
    branches,
    params,
    names,
    *,
    config: Shooting | None = None,
    physical: PhysicalMap | None = None,
    system=None,
    param: str | None = None,
) -> list[dict]:
    r"""d ω / d name and d $(a_1, a_2)$ / d name of every special point of `branches` (branch
    by branch, in the order of `Branch.special_points`): one forward pass and one linear
    solve per point (`orbit_point_sensitivity`).

    **Arguments:** `branches` (from `continue_periodic_orbits`), `params` (the `Params` they
    were continued at), `names` (non-dimensional fields, and with `physical` also the
    physical ones `k11, k13, k15, c, T, m1, ...`, differentiated through `physical`, the map
    that built `params`), `config` (the `Shooting` of the continuation).

    **Returns:** per point `{"gradients": {name: float | None}, "amplitude_gradients": {name:
    [da1, da2] | None}, "reason": str | None}` ($a_j$ the harmonic amplitudes of
    `orbit_amplitudes`); None where there is no gradient (branch points of symmetry breaking
    that no symmetry of the system explains, adaptive methods).

    With a `system` other than the paper's oscillator (and `param`, the continued parameter,
    default its frequency): `names` are its `param_names` (no `physical`); a branch point of
    symmetry breaking gets the gradient of its symmetric problem where `system.symmetry`
    explains it. The amplitudes are those of `system.maxima`'s components.
    """
    from ..model._oscillator import OSCILLATOR

    if system is not None and system != OSCILLATOR:
        return _system_gradients(branches, params, names, config, system, param)
    names = check_gradient_names(names, physical is not None)
    # continued in another parameter than omega: that parameter's lens (and the symmetric
    # problems of branch points, as for any System)
    own = {} if param in (None, "omega") else {"system": OSCILLATOR, "param": param}
    nondim = tuple(n for n in names if n in GRADIENT_NAMES)
    phys = tuple(n for n in names if n not in GRADIENT_NAMES)
    out = []
    for br in branches:
        for sp in br.special_points:
            parts = []
            if nondim:
                theta = {n: jnp.asarray(getattr(params, n), dtype=float) for n in nondim}
                build = FieldMap(params)
                parts.append((build, theta))
            if phys:
                theta = {
                    n: jnp.asarray(_physical_value(physical.phys, n), dtype=float) for n in phys
                }
                parts.append((physical, theta))
            value, amp, reasons = {}, {}, []
            for build, theta in parts:
                g = orbit_point_sensitivity(sp, build, theta, config=config, phase=br.phase, **own)
                if g.value is None:
                    reasons.append(g.reason)
                    continue
                value.update(g.value)
                amp.update({k: np.asarray(v).tolist() for k, v in g.amplitude.items()})
            out.append(
                {
                    "gradients": {n: value.get(n) for n in names},
                    "amplitude_gradients": {n: amp.get(n) for n in names},
                    "reason": "; ".join(dict.fromkeys(reasons)) or None,
                }
            )
    return out


def check_system_gradient_names(names, system) -> tuple:
    """`names` checked against `system.param_names`."""
    for name in names:
        if name not in system.param_names:
            raise InputError(
                f"unknown gradient name {name!r}; known: {', '.join(system.param_names)}"
            )
    return tuple(names)


def _system_gradients(branches, params, names, config, system, param):
    names = check_system_gradient_names(names, system)
    build = parameter_map(params, system)
    theta = {n: jnp.asarray(getattr(params, n), dtype=float) for n in names}
    out = []
    for br in branches:
        for sp in br.special_points:
            g = orbit_point_sensitivity(
                sp, build, theta, config=config, phase=br.phase, system=system, param=param
            )
            ok = g.value is not None
            out.append(
                {
                    "gradients": {n: g.value[n] if ok else None for n in names},
                    "amplitude_gradients": {
                        n: np.asarray(g.amplitude[n]).tolist() if ok else None for n in names
                    },
                    "reason": None if ok else g.reason,
                }
            )
    return out

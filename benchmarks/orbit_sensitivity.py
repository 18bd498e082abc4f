"""Cost of the gradients of a periodic-orbit fold against the alternatives.

    python benchmarks/orbit_sensitivity.py [--no-friction] [--steps-per-period N] [--repeats 5]

The fold of case A's main period-1 branch (ω ≈ 1.7171 without friction, 1.60685 with), polished
by Newton on its bordered defining system (`orbits/_defining.py`). Times, after compiling: one
call of `orbit_point_gradients` with every non-dimensional name (13 parameters: one integration
with 5 + 13 tangents and one LU solve); one Newton step of the bordered system (one integration
with 5 tangents, solve, update: the unit of cost of re-locating); central differences by
re-location (two Newton re-locations from the located point per name, each iterated to
1e-12). Medians over `--repeats`. Prints one JSON object with the CPU model, instruction set
and load (`benchmarks/_common.py`).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402

from jaxosc import case_params  # noqa: E402
from jaxosc.averaging._response import GRADIENT_NAMES  # noqa: E402
from jaxosc.continuation._branch import SpecialPoint  # noqa: E402
from jaxosc.continuation._sensitivity import FieldMap  # noqa: E402
from jaxosc.orbits._defining import (  # noqa: E402
    _linearise,
    _point_system,
    orbit_point_gradients,
    polish,
)
from jaxosc.orbits._shooting import Shooting  # noqa: E402

GUESS = {
    False: (1.7170591, (-0.78094543, 1.55919081, 0.07207576, -0.06278624)),
    True: (1.6068466, (0.74115828, -1.37269038, -0.07918877, 0.06936466)),
}


def median_time(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-friction", action="store_true")
    ap.add_argument("--steps-per-period", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    load0 = os.getloadavg()
    friction = not args.no_friction
    spp = args.steps_per_period or (6400 if friction else 400)
    params = case_params("A", friction=friction)
    cfg = Shooting(steps_per_period=spp)
    w, y = GUESS[friction]
    sp0 = SpecialPoint(kind="fold", value=w, state=np.asarray(y), eigenvalues=np.zeros(4))
    system, X0 = _point_system(sp0, cfg, 0.0)
    t = time.perf_counter()
    X, res = polish(system, X0, params)
    first_polish = time.perf_counter() - t
    sp = SpecialPoint(
        kind="fold", value=float(X[-1]), state=np.asarray(X[:-1]), eigenvalues=sp0.eigenvalues
    )
    names = GRADIENT_NAMES

    def grad():
        return orbit_point_gradients(sp, params, names, config=cfg, refine=False)

    def step():
        G, _, dG, _, _ = _linearise(system, X, FieldMap(params), {})
        return jax.block_until_ready(X - jnp.linalg.solve(dG, G))

    def fd():
        out = {}
        for n in names:
            x = float(getattr(params, n))
            h = 1e-5 * max(1.0, abs(x))
            ws = [
                float(polish(system, X, params.replace(**{n: x + s * h}))[0][-1]) for s in (1, -1)
            ]
            out[n] = (ws[0] - ws[1]) / (2 * h)
        return out

    t = time.perf_counter()
    g = grad().value
    first_grad = time.perf_counter() - t
    tg = median_time(grad, args.repeats)
    ts = median_time(step, args.repeats)
    t = time.perf_counter()
    d = fd()
    tf = time.perf_counter() - t
    err = max(abs(g[n] - d[n]) / max(abs(d[n]), 1e-2) for n in names)
    print(
        json.dumps(
            {
                "benchmark": "orbit_sensitivity",
                "case": "A",
                "friction": friction,
                "steps_per_period": spp,
                "omega_fold": float(X[-1]),
                "residual_after_polish": res,
                "names": list(names),
                "gradient_all_names_s": tg,
                "newton_step_s": ts,
                "finite_differences_s": tf,
                "fd_over_gradient": tf / tg,
                "max_relative_difference_to_fd": err,
                "first_polish_s_with_compile": first_polish,
                "first_gradient_s_with_compile": first_grad,
                "machine": machine(load0),
                "jax": jax.__version__,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()

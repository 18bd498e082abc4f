"""Steps per period needed for converged Floquet multipliers (docs/floquet.md, convergence table).

For the stable period-1 orbit of case A at omega = 1.15 (the paper's Fig. 121 frequency), with
and without the smoothed friction (alpha = 1e3), the orbit is shot with RK4 and RK8 at a range
of fixed steps per period and compared with an adaptive Dopri8 solve of state + variational
equation at rtol 1e-12 (whose step control resolves the friction layer). Prints one JSON object:
per setting the largest multiplier error, the orbit error, the spectral radius and the wall time
of the solve (compile included in the first call of each resolution).

    .venv/bin/python benchmarks/floquet_convergence.py > floquet_convergence.json
"""

import json
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxosc import case_params, find_periodic_orbit  # noqa: E402

GUESS = (0.55, 0.22, 1.1, -1.1)  # the paper's initial state at omega = 1.15 (case A)
STEPS = {"rk4": (100, 200, 400, 800, 1600, 3200, 6400, 12800, 25600),
         "rk8": (50, 100, 200, 400, 800, 1600, 3200, 6400)}  # fmt: skip


def study(friction: bool) -> dict:
    params = case_params("A", omega=1.15, friction=friction)
    seed = find_periodic_orbit(params, GUESS, settle=300, steps_per_period=800)
    t = time.perf_counter()
    ref = find_periodic_orbit(params, seed.state, method="dopri8", ode_rtol=1e-12, ode_atol=1e-13)
    out = {"reference": {"method": "dopri8", "rtol": 1e-12, "orbit": ref.state.tolist(),
                         "multipliers": [[m.real, m.imag] for m in ref.multipliers],
                         "spectral_radius": float(ref.spectral_radius),
                         "seconds": time.perf_counter() - t}, "runs": []}  # fmt: skip
    for method, steps in STEPS.items():
        for spp in steps:
            t = time.perf_counter()
            orb = find_periodic_orbit(params, ref.state, method=method, steps_per_period=spp)
            out["runs"].append({
                "method": method, "steps_per_period": spp, "converged": bool(orb.converged),
                "multiplier_error": float(np.max(np.abs(orb.multipliers - ref.multipliers))),
                "orbit_error": float(np.max(np.abs(orb.state - ref.state))),
                "spectral_radius": float(orb.spectral_radius),
                "seconds": time.perf_counter() - t,
            })  # fmt: skip
    return out


if __name__ == "__main__":
    result = {"case": "A", "omega": 1.15, "friction": study(True), "no_friction": study(False),
              "load_average": os.getloadavg()[0], "devices": len(jax.devices())}  # fmt: skip
    print(json.dumps(result))

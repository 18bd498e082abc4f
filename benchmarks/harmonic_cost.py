"""Cost of one branch: harmonic balance against shooting continuation, printed as one JSON.

The same branch — case A without friction, the main resonance branch from ω = 1.2 up to 1.4
(stable, no special point) — continued by

- harmonic balance (`continue_harmonic_balance`, H = 5, the default N = 256 AFT samples, Hill
  stability at every point), and
- shooting (`continue_periodic_orbits`, 400 RK4 steps per period, Floquet multipliers at
  every point; docs/floquet.md),

each run twice in one process: the first call includes compilation, the second is the cost of
the branch itself. Wall and process CPU seconds, points, seconds per point, and the largest
|μ| at exactly ω = 1.3 from both (each branch's nearest point corrected onto ω = 1.3: the
branches' points lie at different ω; they agree to the truncation of H = 5, 7e-5). The
machine (CPU, vector instruction set, load) comes from `benchmarks/_common.py`.

Run: `python benchmarks/harmonic_cost.py` (about two minutes on 2 shared cores).
"""

import json
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import fp_environment, machine  # noqa: E402
from harmonic_convergence import cxa_start  # noqa: E402

import jaxosc  # noqa: E402
from jaxosc import harmonic as hb  # noqa: E402

LO, HI, START = 1.2, 1.4, 1.2


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


OMEGA = 1.3  # where the two multipliers are compared


def nearest(w, omega=OMEGA):
    return int(np.argmin(np.abs(np.asarray(w) - omega)))


def main():
    load = os.getloadavg()
    params = jaxosc.case_params("A", friction=False).replace(omega=START)
    out = {"branch": f"case A, no friction, main branch, omega {LO}..{HI}"}

    prob = hb.make_problem(5, friction=False)
    # the averaged state of largest a1 at START (the main branch), corrected at START
    z0 = hb.from_cxa(cxa_start(params, START, 1.0, 1.5), 5)
    z0 = np.asarray(hb.solve_harmonic_balance(prob, z0, params).z)

    def run_hb():
        return hb.continue_harmonic_balance(prob, z0, params, lam_range=(LO, HI), direction=1)

    runs = []
    for _ in range(2):
        br, wall, cpu = timed(run_hb)
        runs.append({"wall_s": round(wall, 3), "cpu_s": round(cpu, 3)})
    n = len(br.parameter)
    out["harmonic_balance"] = {
        "H": 5,
        "N": prob.samples,
        "points": n,
        "first_call": runs[0],
        "second_call": runs[1],
        "second_call_s_per_point": round(runs[1]["wall_s"] / n, 4),
    }
    i = nearest(br.parameter)
    p13 = params.replace(omega=OMEGA)
    z13 = hb.solve_harmonic_balance(prob, br.z[i], p13).z
    out["harmonic_balance"]["max_abs_mu_at_1.3"] = float(
        np.max(np.abs(np.asarray(hb.floquet_multipliers(prob, z13, p13))))
    )

    y0 = hb.state_at(z0, 5, START)
    orb = jaxosc.find_periodic_orbit(params, y0, steps_per_period=400)

    def run_shooting():
        return jaxosc.continue_periodic_orbits(
            params, orb, omega_min=LO, omega_max=HI, direction=1, steps_per_period=400
        )

    runs = []
    for _ in range(2):
        branches, wall, cpu = timed(run_shooting)
        runs.append({"wall_s": round(wall, 3), "cpu_s": round(cpu, 3)})
    b = branches[0]
    n = len(b.parameter)
    out["shooting"] = {
        "steps_per_period": 400,
        "points": n,
        "first_call": runs[0],
        "second_call": runs[1],
        "second_call_s_per_point": round(runs[1]["wall_s"] / n, 4),
    }
    orb13 = jaxosc.find_periodic_orbit(
        params.replace(omega=OMEGA), b.state[nearest(b.parameter)], steps_per_period=400
    )
    out["shooting"]["max_abs_mu_at_1.3"] = float(orb13.spectral_radius)
    out["machine"] = machine(load)
    out["floating_point"] = fp_environment()
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

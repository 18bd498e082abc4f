"""Largest Lyapunov exponent over an (omega, q) map: jaxosc against pynamicalsys (numba).

    python benchmarks/lyapunov.py [--grid 100] [--transient 100] [--periods 1000]
                                  [--steps-per-period 200] [--reference-points 8] [--basins 200]

Both compute the same exponent of Eqs. (ndeqs), case B, from (0.99, 0.88, 1.1, 0): RK4 at the
same fixed step T/steps_per_period for state and tangent vector, `transient` periods discarded,
`periods` averaged. pynamicalsys (`ContinuousDynamicalSystem.lyapunov`, its RK4 integrator,
renormalising every step, which does not change the largest exponent) is timed on
`reference-points` points of the map in the same run and extrapolated to the whole map; its
values are compared with jaxosc's at those points. With `--basins N`, also times an N x N basin
grid (300 periods each). Prints one JSON object. Needs `pip install jaxosc[bench]`.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

import jaxosc

jaxosc.use_cpu_devices()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

IC = (0.99, 0.88, 1.1, 0.0)


def pynamicalsys_system(params):
    """Eqs. (ndeqs) and their Jacobian as numba functions (written out from the paper)."""
    from numba import njit
    from pynamicalsys import ContinuousDynamicalSystem

    P = {k: float(np.asarray(v)) for k, v in params.to_dict().items() if not isinstance(v, str)}
    mu, p, zeta1, zeta2, s1, s2, al = (P[k] for k in ("mu", "p", "zeta1", "zeta2", "sigma1",
                                                       "sigma2", "alpha"))  # fmt: skip
    k13, k15, k21, k23, k25 = (P[k] for k in ("kappa13", "kappa15", "kappa21", "kappa23",
                                               "kappa25"))  # fmt: skip
    k11 = 1.0 - p

    @njit
    def eom(t, y, par):
        omega, q = par[0], par[1]
        u1, v1, u2, v2 = y[0], y[1], y[2], y[3]
        k = p + q * math.cos(2.0 * omega * t)
        x1, x2 = al * v1, al * v2
        f1, f2 = x1 / math.sqrt(x1 * x1 + 1.0), x2 / math.sqrt(x2 * x2 + 1.0)
        a1 = -2 * zeta1 * v1 - s1 * f1 - k * (u1 - u2) - k11 * u1 - k13 * u1**3 - k15 * u1**5
        a2 = (-2 * zeta2 * v2 - s2 * f2 + mu * k * (u1 - u2) - k21 * u2 - k23 * u2**3
              - k25 * u2**5)  # fmt: skip
        return np.array([v1, a1, v2, a2])

    @njit
    def jac(t, y, par):
        omega, q = par[0], par[1]
        u1, v1, u2, v2 = y[0], y[1], y[2], y[3]
        k = p + q * math.cos(2.0 * omega * t)
        x1, x2 = al * v1, al * v2
        d1, d2 = (x1 * x1 + 1.0) ** -1.5, (x2 * x2 + 1.0) ** -1.5
        J = np.zeros((4, 4))
        J[0, 1] = 1.0
        J[1, 0] = -k - k11 - 3 * k13 * u1**2 - 5 * k15 * u1**4
        J[1, 1] = -2 * zeta1 - s1 * al * d1
        J[1, 2] = k
        J[2, 3] = 1.0
        J[3, 0] = mu * k
        J[3, 2] = -mu * k - k21 - 3 * k23 * u2**2 - 5 * k25 * u2**4
        J[3, 3] = -2 * zeta2 - s2 * al * d2
        return J

    return ContinuousDynamicalSystem(equations_of_motion=eom, jacobian=jac, system_dimension=4,
                                     number_of_parameters=2)  # fmt: skip


def pynamicalsys_lle(system, omega, q, transient, periods, spp):
    T = 2 * math.pi / omega
    system.integrator("rk4", time_step=T / spp)
    return float(system.lyapunov(np.array(IC), (transient + periods) * T,
                                 parameters=np.array([omega, q]), transient_time=transient * T,
                                 num_exponents=1, endpoint=False))  # fmt: skip


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=100)
    parser.add_argument("--transient", type=int, default=100)
    parser.add_argument("--periods", type=int, default=1000)
    parser.add_argument("--steps-per-period", type=int, default=200)
    parser.add_argument("--reference-points", type=int, default=8)
    parser.add_argument("--basins", type=int, default=0, help="also time an N x N basin grid")
    args = parser.parse_args(argv)
    n, spp = args.grid, args.steps_per_period
    params = jaxosc.case_params("B")
    axes = {"omega": np.linspace(1.0, 1.15, n), "q": np.linspace(0.1, 0.4, n)}
    kw = dict(transient=args.transient, periods=args.periods, steps_per_period=spp)

    chunk = min(5000, n * n)
    t = time.perf_counter()  # compilation included (one per chunk shape)
    jmap = jaxosc.lyapunov_map(params, IC, axes, chunk=chunk, **kw)
    t_map = time.perf_counter() - t

    rng = np.random.default_rng(0)
    picks = [(int(i), int(j)) for i, j in rng.integers(0, n, size=(args.reference_points, 2))]
    system = pynamicalsys_system(params)
    pynamicalsys_lle(system, 1.1, 0.25, 1, 2, spp)  # numba compilation
    t = time.perf_counter()
    ref = [pynamicalsys_lle(system, axes["omega"][i], axes["q"][j], args.transient,
                            args.periods, spp) for i, j in picks]  # fmt: skip
    t_ref = time.perf_counter() - t
    ours = [float(jmap.lle[i, j]) for i, j in picks]
    diff = np.abs(np.array(ours) - np.array(ref))
    per_point = t_ref / len(picks)
    result = {
        "benchmark": "lyapunov_map",
        "case": "B",
        "grid": [n, n],
        "axes": {"omega": [1.0, 1.15], "q": [0.1, 0.4]},
        "transient": args.transient,
        "periods": args.periods,
        "steps_per_period": spp,
        "devices": jax.local_device_count(),
        "cpu_count": os.cpu_count(),
        "load_average_1min_at_end": os.getloadavg()[0],
        "jaxosc": {"map_s": t_map, "per_point_s": t_map / (n * n),
                   "trajectory_steps_per_s": n * n * (args.transient + args.periods) * spp / t_map},
        "pynamicalsys": {"points": len(picks), "elapsed_s": t_ref, "per_point_s": per_point,
                         "map_s_extrapolated": per_point * n * n},
        "speedup": per_point * n * n / t_map,
        "agreement": {"points": [{"omega": float(axes["omega"][i]), "q": float(axes["q"][j]),
                                  "jaxosc": a, "pynamicalsys": b}
                                 for (i, j), a, b in zip(picks, ours, ref, strict=True)],
                      "max_abs_diff": float(diff.max()),
                      "median_abs_diff": float(np.median(diff))},
        "versions": {"jax": jax.__version__, "pynamicalsys": _version("pynamicalsys")},
    }  # fmt: skip
    if args.basins:
        g = args.basins
        p = jaxosc.case_params("B", omega=1.09)
        t = time.perf_counter()
        b = jaxosc.basins_of_attraction(p, grid=(g, g), transient=250, periods=50,
                                        steps_per_period=spp, chunk=20 * g)  # fmt: skip
        result["basins"] = {"grid": [g, g], "periods": 300, "elapsed_s": time.perf_counter() - t,
                            "attractors": len(b.attractors)}  # fmt: skip
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


def _version(name):
    import importlib.metadata

    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


if __name__ == "__main__":
    main()

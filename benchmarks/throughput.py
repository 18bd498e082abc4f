"""Batched fixed-step RK4 throughput: jaxosc against numba `prange` and a scipy loop, one run.

    python benchmarks/throughput.py [--json] [--sizes 1,64,1024,8192] [--periods 20]

Case B, omega spread over [1.0, 1.15], 200 steps per period, float64. Every implementation
integrates the identical RK4 steps from the same initial state. Prints one JSON object:
trajectory-steps per second for each N and implementation, compile time, and the ratios.
"""

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

import jaxosc

jaxosc.use_cpu_devices()  # before any JAX computation: every core a device

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

SPP = 200
Y0 = (0.99, 0.88, 1.1, 0.0)


def numba_kernels():
    import numba

    @numba.njit(inline="always")
    def rhs(u1, v1, u2, v2, c, P):
        mu, p, q, k13, k15, k21, k23, k25, z1, z2, s1, s2, al = P
        k = p + q * c
        x1, x2 = al * v1, al * v2
        f1 = x1 / math.sqrt(x1 * x1 + 1.0)
        f2 = x2 / math.sqrt(x2 * x2 + 1.0)
        du = u1 - u2
        a1 = -2 * z1 * v1 - s1 * f1 - k * du - (1 - p) * u1 - k13 * u1**3 - k15 * u1**5
        a2 = -2 * z2 * v2 - s2 * f2 + mu * k * du - k21 * u2 - k23 * u2**3 - k25 * u2**5
        return a1, a2

    @numba.njit(parallel=True, fastmath=False)
    def integrate(y0, omegas, P, n_steps, spp):
        n = omegas.shape[0]
        out = np.empty((n, 4))
        for i in numba.prange(n):
            w = omegas[i]
            h = 2 * math.pi / w / spp
            u1, v1, u2, v2 = y0[0], y0[1], y0[2], y0[3]
            for j in range(n_steps):
                t = (j % spp) * h  # clock restarted each period: 2 w T = 4 pi
                c1 = math.cos(2 * w * t)
                ch = math.cos(2 * w * (t + 0.5 * h))
                c2 = math.cos(2 * w * (t + h))
                a1, a2 = rhs(u1, v1, u2, v2, c1, P)
                k1 = (v1, a1, v2, a2)
                b1, b2 = rhs(u1 + 0.5 * h * k1[0], v1 + 0.5 * h * k1[1], u2 + 0.5 * h * k1[2],
                             v2 + 0.5 * h * k1[3], ch, P)  # fmt: skip
                k2 = (v1 + 0.5 * h * k1[1], b1, v2 + 0.5 * h * k1[3], b2)
                d1, d2 = rhs(u1 + 0.5 * h * k2[0], v1 + 0.5 * h * k2[1], u2 + 0.5 * h * k2[2],
                             v2 + 0.5 * h * k2[3], ch, P)  # fmt: skip
                k3 = (v1 + 0.5 * h * k2[1], d1, v2 + 0.5 * h * k2[3], d2)
                e1, e2 = rhs(u1 + h * k3[0], v1 + h * k3[1], u2 + h * k3[2], v2 + h * k3[3],
                             c2, P)  # fmt: skip
                k4 = (v1 + h * k3[1], e1, v2 + h * k3[3], e2)
                u1 += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                v1 += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
                u2 += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
                v2 += h / 6 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = u1, v1, u2, v2
        return out

    return integrate


def param_vector(p):
    names = ("mu", "p", "q", "kappa13", "kappa15", "kappa21", "kappa23", "kappa25", "zeta1",
             "zeta2", "sigma1", "sigma2", "alpha")  # fmt: skip
    return np.array([float(getattr(p, k)) for k in names])


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="(always JSON; kept for symmetry)")
    parser.add_argument("--sizes", default="1,64,1024,8192")
    parser.add_argument("--periods", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scipy-trajectories", type=int, default=2)
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    periods, steps = args.periods, args.periods * SPP
    params = jaxosc.case_params("B")
    P = param_vector(params)
    nb = numba_kernels()
    nb(np.array(Y0), np.array([1.0, 1.1]), P, 10, SPP)  # compile

    rows = []
    for n in sizes:
        omegas = np.linspace(1.0, 1.15, n)
        batch = params.replace(omega=jnp.asarray(omegas))
        y0 = jnp.broadcast_to(jnp.asarray(Y0), (n, 4))
        t = time.perf_counter()
        jax.block_until_ready(jaxosc.integrate(batch, y0, periods=periods, steps_per_period=SPP,
                                               strobe=False).final)  # fmt: skip
        first = time.perf_counter() - t
        jx = best_of(lambda b=batch, y=y0: jax.block_until_ready(
            jaxosc.integrate(b, y, periods=periods, steps_per_period=SPP, strobe=False).final),
            args.repeats)  # fmt: skip
        nbt = best_of(lambda o=omegas: nb(np.array(Y0), o, P, steps, SPP), args.repeats)
        jfinal = np.asarray(jaxosc.integrate(batch, y0, periods=periods, steps_per_period=SPP,
                                             strobe=False).final)  # fmt: skip
        nfinal = nb(np.array(Y0), omegas, P, steps, SPP)
        work = n * steps
        rows.append({
            "n": n,
            "jaxosc_steps_per_s": work / jx,
            "numba_prange_steps_per_s": work / nbt,
            "ratio_jaxosc_over_numba": nbt / jx,
            "jaxosc_first_call_s": first,
            "compile_s_estimate": max(first - jx, 0.0),
            "max_abs_difference_vs_numba": float(np.max(np.abs(jfinal - nfinal))),
        })  # fmt: skip

    from scipy.integrate import solve_ivp

    from jaxosc._eom import vector_field  # noqa: F401  (the scipy loop uses a NumPy field)

    def np_rhs(t, y, w):
        mu, p, q, k13, k15, k21, k23, k25, z1, z2, s1, s2, al = P
        k = p + q * math.cos(2 * w * t)
        f1 = al * y[1] / math.sqrt((al * y[1]) ** 2 + 1)
        f2 = al * y[3] / math.sqrt((al * y[3]) ** 2 + 1)
        du = y[0] - y[2]
        return [y[1], -2 * z1 * y[1] - s1 * f1 - k * du - (1 - p) * y[0] - k13 * y[0] ** 3
                - k15 * y[0] ** 5, y[3], -2 * z2 * y[3] - s2 * f2 + mu * k * du - k21 * y[2]
                - k23 * y[2] ** 3 - k25 * y[2] ** 5]  # fmt: skip

    ns = args.scipy_trajectories
    t = time.perf_counter()
    for w in np.linspace(1.0, 1.15, ns):
        solve_ivp(np_rhs, (0, periods * 2 * np.pi / w), Y0, args=(w,), method="RK45",
                  rtol=1e-8, atol=1e-10)  # fmt: skip
    scipy_per_traj = (time.perf_counter() - t) / ns
    big = [r for r in rows if r["n"] >= 1024]
    result = {
        "benchmark": "throughput",
        "case": "B",
        "steps_per_period": SPP,
        "periods": periods,
        "dtype": "float64",
        "devices": [str(d) for d in jax.local_devices()],
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        "rows": rows,
        "scipy_rk45_loop": {
            "seconds_per_trajectory": scipy_per_traj,
            "equivalent_steps_per_s": steps / scipy_per_traj,
            "rtol": 1e-8,
        },
        "min_ratio_vs_numba_n_ge_1024": min(
            (r["ratio_jaxosc_over_numba"] for r in big), default=None
        ),  # fmt: skip
        "target_ratio_vs_numba": 1.5,
    }
    json.dump(result, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()

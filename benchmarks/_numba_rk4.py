"""The numba `prange` RK4 kernels of the throughput benchmark, importable without JAX.

`numba_kernels()` returns the two plain kernels (`with_cos`: cos 2ωt at every stage and `u**5`,
as a user first writes it; `with_rotation`: the rotation, Horner and 1/sqrt, tuned like
jaxosc). Run as a script, it times the plain kernel end to end in a fresh interpreter, the way
a user runs it: importing numba, compiling, integrating `--points` trajectories over
`--steps` steps, from the parameters in `--params` (a JSON list in the order of
`throughput.param_vector`); it prints `{"import_s", "compile_s", "run_s"}` (`import_s` from
the first import on).
"""

import time

_T0 = time.perf_counter()  # before numpy and numba load

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402
from _common import ftz_begin, ftz_end  # noqa: E402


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

    @numba.njit(inline="always")
    def rk4(u1, v1, u2, v2, h, c1, ch, c2, P):
        a1, a2 = rhs(u1, v1, u2, v2, c1, P)
        k1 = (v1, a1, v2, a2)
        b1, b2 = rhs(
            u1 + 0.5 * h * k1[0],
            v1 + 0.5 * h * k1[1],
            u2 + 0.5 * h * k1[2],
            v2 + 0.5 * h * k1[3],
            ch,
            P,
        )
        k2 = (v1 + 0.5 * h * k1[1], b1, v2 + 0.5 * h * k1[3], b2)
        d1, d2 = rhs(
            u1 + 0.5 * h * k2[0],
            v1 + 0.5 * h * k2[1],
            u2 + 0.5 * h * k2[2],
            v2 + 0.5 * h * k2[3],
            ch,
            P,
        )
        k3 = (v1 + 0.5 * h * k2[1], d1, v2 + 0.5 * h * k2[3], d2)
        e1, e2 = rhs(u1 + h * k3[0], v1 + h * k3[1], u2 + h * k3[2], v2 + h * k3[3], c2, P)
        k4 = (v1 + h * k3[1], e1, v2 + h * k3[3], e2)
        return (
            u1 + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            v1 + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
            u2 + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
            v2 + h / 6 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
        )

    @numba.njit(parallel=True, fastmath=False)
    def with_cos(y0, omegas, P, n_steps, spp, ftz=True):
        n = omegas.shape[0]
        out = np.empty((n, 4))
        for i in numba.prange(n):
            saved = ftz_begin() if ftz else -1
            w = omegas[i]
            h = 2 * math.pi / w / spp
            u1, v1, u2, v2 = y0[0], y0[1], y0[2], y0[3]
            for j in range(n_steps):
                t = (j % spp) * h  # clock restarted each period: 2 w T = 4 pi
                c1 = math.cos(2 * w * t)
                ch = math.cos(2 * w * (t + 0.5 * h))
                c2 = math.cos(2 * w * (t + h))
                u1, v1, u2, v2 = rk4(u1, v1, u2, v2, h, c1, ch, c2, P)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = u1, v1, u2, v2
            ftz_end(saved)
        return out

    @numba.njit(inline="always")
    def rhs_horner(u1, v1, u2, v2, c, P):
        # The same field with the springs in Horner form and one 1/sqrt per friction term.
        mu, p, q, k13, k15, k21, k23, k25, z1, z2, s1, s2, al = P
        k = p + q * c
        x1, x2 = al * v1, al * v2
        r1, r2 = 1.0 / math.sqrt(x1 * x1 + 1.0), 1.0 / math.sqrt(x2 * x2 + 1.0)
        du = u1 - u2
        q1, q2 = u1 * u1, u2 * u2
        a1 = -2 * z1 * v1 - s1 * x1 * r1 - k * du - u1 * ((1 - p) + q1 * (k13 + q1 * k15))
        a2 = -2 * z2 * v2 - s2 * x2 * r2 + mu * k * du - u2 * (k21 + q2 * (k23 + q2 * k25))
        return a1, a2

    @numba.njit(inline="always")
    def rk4_horner(u1, v1, u2, v2, h, c1, ch, c2, P):
        a1, a2 = rhs_horner(u1, v1, u2, v2, c1, P)
        hh = 0.5 * h
        b1, b2 = rhs_horner(u1 + hh * v1, v1 + hh * a1, u2 + hh * v2, v2 + hh * a2, ch, P)
        w1, w2 = v1 + hh * a1, v2 + hh * a2
        d1, d2 = rhs_horner(u1 + hh * w1, v1 + hh * b1, u2 + hh * w2, v2 + hh * b2, ch, P)
        x1, x2 = v1 + hh * b1, v2 + hh * b2
        e1, e2 = rhs_horner(u1 + h * x1, v1 + h * d1, u2 + h * x2, v2 + h * d2, c2, P)
        z1, z2 = v1 + h * d1, v2 + h * d2
        h6 = h / 6
        return (
            u1 + h6 * (v1 + 2 * w1 + 2 * x1 + z1),
            v1 + h6 * (a1 + 2 * b1 + 2 * d1 + e1),
            u2 + h6 * (v2 + 2 * w2 + 2 * x2 + z2),
            v2 + h6 * (a2 + 2 * b2 + 2 * d2 + e2),
        )

    @numba.njit(parallel=True, fastmath=False)
    def with_rotation(y0, omegas, P, n_steps, spp, ftz=True):
        n = omegas.shape[0]
        out = np.empty((n, 4))
        for i in numba.prange(n):
            saved = ftz_begin() if ftz else -1
            w = omegas[i]
            h = 2 * math.pi / w / spp
            cr, sr = math.cos(2 * w * h), math.sin(2 * w * h)
            chr_, shr = math.cos(w * h), math.sin(w * h)
            u1, v1, u2, v2 = y0[0], y0[1], y0[2], y0[3]
            c, s = 1.0, 0.0
            for j in range(n_steps):
                if j % spp == 0:
                    c, s = 1.0, 0.0  # re-seeded each period, as in jaxosc
                ch = c * chr_ - s * shr
                c2, s2 = c * cr - s * sr, s * cr + c * sr
                u1, v1, u2, v2 = rk4_horner(u1, v1, u2, v2, h, c, ch, c2, P)
                c, s = c2, s2
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = u1, v1, u2, v2
            ftz_end(saved)
        return out

    return with_cos, with_rotation


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", required=True, help="JSON list of the 13 parameters")
    parser.add_argument("--points", type=int, required=True)
    parser.add_argument("--steps", type=int, required=True, help="steps per trajectory")
    parser.add_argument("--spp", type=int, default=200, help="steps per period")
    parser.add_argument("--omega", default="1.00,1.15", help="frequency range W0,W1")
    args = parser.parse_args()
    with_cos, _ = numba_kernels()
    t1 = time.perf_counter()
    P = np.asarray(json.loads(args.params), dtype=float)
    y0 = np.array([0.99, 0.88, 1.1, 0.0])
    lo, hi = (float(x) for x in args.omega.split(","))
    omegas = np.linspace(lo, hi, args.points)
    with_cos(y0, omegas[:2], P, 10, args.spp)  # compiles
    t2 = time.perf_counter()
    with_cos(y0, omegas, P, args.steps, args.spp)
    t3 = time.perf_counter()
    print(json.dumps({"import_s": t1 - _T0, "compile_s": t2 - t1, "run_s": t3 - t2}))


if __name__ == "__main__":
    main()

r"""A reciprocal square root that vectorises on every CPU, and a cheap way to make XLA keep a value.

XLA:CPU compiles `lax.rsqrt` to a call it vectorises only on CPUs with AVX-512 (a vector
reciprocal-square-root instruction); elsewhere (AVX2, ARM) every lane gets a scalar square root
and a scalar division. $1/\sqrt{x}$ written out vectorises (four float64 lanes per instruction
on AVX2), but XLA rewrites `1 / sqrt(x)` back into `rsqrt`; dividing by $\sqrt{x}\cdot 1$, with a
1.0 that XLA cannot see through but LLVM folds away, keeps the vector square root and division.
The values are those of `lax.rsqrt`, which XLA:CPU computes as the same division.

Both choices can be overridden by environment variables, read when a computation is traced
(set them before the first run): `JAXOSC_RSQRT` = `auto` (default), `xla`, `sqrt_div` or
`newton`, and `JAXOSC_KEEP` = `fold` (default) or `divide`. See docs/performance.md.
"""

import jax
import jax.numpy as jnp
from jax import lax

from ._settings import choice, cpu_has_avx512

RSQRT_METHODS = ("auto", "xla", "sqrt_div", "newton")
KEEP_METHODS = ("fold", "divide")
# Bit-level seeds for 1/sqrt (relative error below 3.5 %): magic - bits/2.
_MAGIC = {
    jnp.dtype(jnp.float64): (jnp.int64, 0x5FE6EB50C7B537A9),
    jnp.dtype(jnp.float32): (jnp.int32, 0x5F375A86),
}


def rsqrt_method() -> str:
    """The method `rsqrt` uses now: `JAXOSC_RSQRT` if set, else `"sqrt_div"` on CPUs without
    AVX-512 and `"xla"` (`lax.rsqrt`) on AVX-512 CPUs and on every other backend."""
    method = choice("JAXOSC_RSQRT", "auto", RSQRT_METHODS)
    if method != "auto":
        return method
    if jax.default_backend() == "cpu" and not cpu_has_avx512():
        return "sqrt_div"
    return "xla"


def one_like(x):
    """Elementwise 1.0 computed from the bits of `x`: XLA cannot fold it, LLVM does.

    `popcount(bits) >= 0` holds for every bit pattern; LLVM knows the range of a population
    count and replaces the comparison by `true`, so nothing of it is left in the machine code.
    """
    itype = jnp.int64 if x.dtype == jnp.float64 else jnp.int32
    return (lax.population_count(lax.bitcast_convert_type(x, itype)) >= 0).astype(x.dtype)


def _newton(x):
    # Bit-level seed, then two fourth-order Newton steps on h = 1 - x y^2:
    # y (1 + h/2 + 3h^2/8 + 5h^3/16); relative error 3.5e-2 -> 7e-6 -> below round-off.
    itype, magic = _MAGIC[jnp.dtype(x.dtype)]
    bits = lax.bitcast_convert_type(x, itype)
    y = lax.bitcast_convert_type(itype(magic) - lax.shift_right_logical(bits, itype(1)), x.dtype)
    for _ in range(2):
        h = 1.0 - (x * y) * y
        y = y + y * (h * (0.5 + h * (0.375 + 0.3125 * h)))
    return jnp.where(x == jnp.inf, jnp.zeros_like(y), y)


@jax.custom_jvp
def rsqrt(x):
    r"""$1/\sqrt{x}$, elementwise, by the method of `rsqrt_method()`.

    - `"xla"`: `lax.rsqrt`.
    - `"sqrt_div"`: $1/(\sqrt{x}\cdot 1)$ with the 1.0 of `one_like` (vector square root and
      division; exactly `1/np.sqrt(x)`). On non-CPU backends it is plain `1/sqrt`, which XLA
      turns into `rsqrt`.
    - `"newton"`: a bit-level seed and two fourth-order Newton steps, multiplications and
      additions only (within 1 ulp of the exact value; inputs: positive normal numbers and
      $+\infty$, not 0 or subnormals). Measured slower than `"sqrt_div"` on AVX2; for CPUs
      whose divider is slower still.

    The derivative is `lax.rsqrt`'s, $-\tfrac12 r/x$.
    """
    method = rsqrt_method()
    if method == "sqrt_div":
        s = jnp.sqrt(x)
        if jax.default_backend() == "cpu":
            s = s * one_like(s)
        return 1.0 / s
    if method == "newton":
        return _newton(x)
    return lax.rsqrt(x)


@rsqrt.defjvp
def _rsqrt_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    r = rsqrt(x)
    return r, dx * (-0.5 * (r / x))


def keep(x):
    """`x / 1.0` with the 1.0 of `one_like`: XLA treats the division as expensive and stores
    `x` instead of recomputing it in every consumer; LLVM then folds the division away."""
    return x / one_like(x)


def keeper(y0):
    """The function that makes XLA store a value: `keep`, or with `JAXOSC_KEEP=divide` a true
    division by a 1.0 computed at run time from `y0` (the previous device)."""
    if choice("JAXOSC_KEEP", "fold", KEEP_METHODS) == "fold":
        return keep
    one = one_like(y0.reshape(-1)[0])
    return lambda x: x / one

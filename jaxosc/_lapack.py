r"""Batched linear algebra that cannot deadlock XLA's CPU runtime.

On the CPU, `jnp.linalg` lowers to LAPACK custom calls. A call on a batch of matrices (a
`vmap` of `solve`, `slogdet`, `eig`, ...) whose work is large enough splits the batch into
tasks on XLA's intra-op thread pool — the pool that also runs a program's independent
operations and every CPU device's programs — and blocks its thread until those tasks are done.
When every thread of the pool is such a blocked call, the queued tasks never run: the process
sits idle for ever. Two independent batched calls in one program are enough on a 2-core
machine (the Hill exponents and the determinant of harmonic balance's trivial state did this),
and so is one batched call in a program sharded over two CPU devices.

jaxosc rules this out in two ways:

- **one call at a time per program**: a batch whose function makes independent LAPACK calls
  on large matrices is evaluated by `map_lapack` — `lax.map`, one matrix per LAPACK call,
  which runs inline on its thread and never waits for the pool; where the rest of the batch's
  work must stay vectorised, `after` orders the calls by a data dependency instead. The
  results are the same bits (LAPACK factors each matrix of a batch by itself either way), and
  on two cores `map_lapack` is as fast as the batched call (docs/performance.md, "LAPACK and
  XLA's thread pool"). `batched_lapack_calls` lists the batched calls of a compiled program,
  for tests;
- **a spare thread**: `reserve_threads` (called by `use_cpu_devices` and the commands before
  JAX's backend starts) sizes the pool at `2 * devices + 2` threads, more than the devices and
  the background computations can block, so the remaining small batched calls (4 × 4
  Jacobians of the averaged equations over a few hundred points) always find a free thread.
  The pool's size changes no result: it only decides which thread runs which task.
"""

import os
import re

from jax import lax

from ._settings import set_default

# XLA:CPU reads the size of its intra-op thread pool from this variable when its backend starts
# (default: the cores this process may run on).
POOL_VARIABLE = "NPROC"

_BATCHED = re.compile(
    r'custom_call_target="(lapack_\w+)"[^\n]*?num_batch_dims="([1-9]\d*)"', re.MULTILINE
)


def map_lapack(fn, *xs):
    """`fn` mapped over the leading axis of `xs` one element at a time (`lax.map`): each LAPACK
    call inside `fn` sees one matrix, so none of them waits on XLA's thread pool. Use it instead
    of `jax.vmap` where `fn` does linear algebra on more than a few small matrices."""
    return lax.map(lambda args: fn(*args), xs)


def after(value, *earlier):
    """`value`, made available only once `earlier` are computed (`lax.optimization_barrier`):
    a data dependency that keeps a LAPACK call on `value` from running beside the calls that
    produced `earlier`, so a vectorised batch makes one batched call at a time."""
    return lax.optimization_barrier((value, earlier))[0]


def batched_lapack_calls(hlo_text: str) -> list[str]:
    """The LAPACK custom calls of a compiled program's HLO text (`.compile().as_text()`) that
    take a batch of matrices, by target name (e.g. `["lapack_dgetrf_ffi"]`)."""
    return [m.group(1) for m in _BATCHED.finditer(hlo_text)]


def pool_threads(devices: int) -> int:
    """The intra-op pool size `reserve_threads` asks for with `devices` CPU devices."""
    cores = os.cpu_count() or 1
    return max(cores, 2 * int(devices) + 2)


def reserve_threads(devices: int) -> None:
    """Size XLA's CPU thread pool at `pool_threads(devices)`, unless the environment already
    chooses (`NPROC`). Has an effect only before JAX's backend starts."""
    set_default(POOL_VARIABLE, str(pool_threads(devices)))

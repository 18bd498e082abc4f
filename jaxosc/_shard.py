"""Running a per-trajectory batch function over all local devices (or a chosen number).

XLA's CPU backend runs one computation on one core. To use every core, expose them as host
devices *before* JAX initialises its backend — `jaxosc.use_cpu_devices()` or the environment
variable `XLA_FLAGS=--xla_force_host_platform_device_count=N` — and shard the batch axis. The
command-line tools do this by default. Every batched function in jaxosc treats trajectories
independently, so sharding needs no communication and gives the same results as one device.
"""

import os

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from ._errors import InputError


def use_cpu_devices(count: int | None = None) -> int:
    """Expose `count` CPU cores (default: all) as separate JAX devices.

    Must run before the first JAX computation; afterwards it is a no-op that returns the number
    of devices already there. Returns the number of local devices.
    """
    count = count or os.cpu_count() or 1
    try:
        jax.config.update("jax_num_cpu_devices", int(count))
    except RuntimeError:
        pass  # the backend is already initialised
    return jax.local_device_count()


def resolve_devices(devices: int | None = None):
    """The list of local devices to use: all of them (`None`) or the first `devices`."""
    local = jax.local_devices()
    if devices is None:
        return local
    if isinstance(devices, bool) or not isinstance(devices, (int, np.integer)) or devices < 1:
        raise InputError(f"devices must be a positive integer, got {devices!r}")
    if devices > len(local):
        raise InputError(f"devices={devices} but only {len(local)} local devices are available")
    return local[:devices]


def map_batch(fn, batched, *, devices=None, static=()):
    """Apply `fn(*batched, *static)` to a batch, sharded over devices along axis 0.

    **Arguments:**

    - `fn`: a function of pytrees whose leaves all have the batch axis first, treating each
      batch element independently, returning such a pytree.
    - `batched`: a tuple of pytrees with leading axis `N` on every leaf.
    - `devices`: `None` (all local devices) or how many to use.
    - `static`: extra arguments passed through unchanged (hashable).

    **Returns:** `fn`'s output, with the padding (to a multiple of the device count) removed.
    """
    devs = resolve_devices(devices)
    leaves = jax.tree_util.tree_leaves(batched)
    n = leaves[0].shape[0]
    d = len(devs)
    if d == 1:
        return _jit_plain(fn, static)(*batched)
    pad = (-n) % d

    def pad_leaf(x):
        if pad == 0:
            return x
        edge = jnp.repeat(x[-1:], pad, axis=0)  # repeat a real element: no NaNs from padding
        return jnp.concatenate([x, edge], axis=0)

    padded = jax.tree_util.tree_map(pad_leaf, batched)
    out = _jit_sharded(fn, static, tuple(devs))(*padded)
    if pad:
        out = jax.tree_util.tree_map(lambda x: x[:n], out)
    return out


_CACHE: dict = {}


def _jit_plain(fn, static):
    key = ("plain", fn, static)
    if key not in _CACHE:
        _CACHE[key] = jax.jit(lambda *args: fn(*args, *static))
    return _CACHE[key]


def _jit_sharded(fn, static, devs):
    key = ("sharded", fn, static, devs)
    if key not in _CACHE:
        mesh = Mesh(np.array(devs), ("batch",))
        spec = PartitionSpec("batch")
        mapped = jax.shard_map(
            lambda *args: fn(*args, *static),
            mesh=mesh,
            in_specs=spec,
            out_specs=spec,
            check_vma=False,
        )
        _CACHE[key] = jax.jit(mapped)
    return _CACHE[key]

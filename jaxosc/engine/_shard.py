"""Running a per-trajectory batch function over all devices: local cores, GPUs, or several hosts.

XLA's CPU backend runs one computation on one core. To use every core, expose them as host
devices *before* JAX initialises its backend — `jaxosc.use_cpu_devices()` or the environment
variable `XLA_FLAGS=--xla_force_host_platform_device_count=N` — and shard the batch axis. The
command-line tools do this by default. Every batched function in jaxosc treats trajectories
independently, so sharding needs no communication and gives the same results as one device.

Several processes (hosts) started with `jax.distributed.initialize` form one mesh of all their
devices: every process calls `map_batch` with the same full batch, computes its share, and
receives the whole result (see docs/performance.md for how to launch such a run).
"""

import os
import re
import sys

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .. import _settings
from .._errors import InputError
from .._lapack import reserve_threads
from .._stored import stored_jit

_VECTOR_FLAG = "--xla_cpu_prefer_vector_width"
# Fewest batch elements per CPU device before `map_batch` splits a batch (the lanes of the
# engine's widest vector, `engine._integrate.LANES`).
LANES_PER_DEVICE = 8
_EXTRA_FLAG = "--xla_backend_extra_options"
# XLA:CPU runs each fusion of a loop body as a separately dispatched kernel; a while loop whose
# iteration accesses fewer bytes than a threshold (default 1 KiB) is compiled into one function
# instead. Dispatch dominates small batches (a sweep of two trajectories does nanoseconds of
# work per kernel), and it is still a fifth of the step at the 1024-2048 trajectories of a cache
# block: the step loop of a block touches some 0.2-0.5 MiB, its table segments and periods a few
# MiB. At 64 MiB the step, table, period and block loops of `_integrate.run` qualify, which
# lets cache blocks be sized for L1 (`_integrate.DEFAULT_BLOCK`; the measurements are in
# docs/performance.md, "What makes the step fast"); a loop compiled into one function gives up XLA's
# splitting of one large fusion over threads, which the commands do not use (they run one
# device per core). The results move by round-off only.
SMALL_LOOP_BYTES = 1 << 26
# XLA options of the batch programs of more than `LANES_PER_DEVICE` trajectories on CPU (padded
# to whole vectors by the engine): LLVM's -O1 instead of -O2 and XLA's classic loop emitters
# instead of its newer fusion emitters. Their step loops come out the same (the same results to
# the bit, the same speed) and compile faster: the brute-force diagram's program 7-25 % (docs/
# performance.md, "Compiling the batch programs"). Smaller batches keep XLA's defaults: there
# the options saved nothing measurable and moved results by round-off; so do the functions
# `map_batch(..., manual=False)` partitions (the optimistix solves of `identify`).
BATCH_COMPILER_OPTIONS = {
    "xla_backend_optimization_level": 1,
    "xla_cpu_use_fusion_emitters": False,
}
XLA_OPTION_CHOICES = ("batch", "default")


def _compiler_options(n: int) -> tuple:
    """The XLA options a batch function of `n` trajectories compiles with: the pairs of
    `BATCH_COMPILER_OPTIONS` for more than `LANES_PER_DEVICE` on CPU, else none (XLA's own).
    `JAXOSC_XLA_OPTIONS=default` keeps XLA's own everywhere, for comparison."""
    choice = _settings.choice("JAXOSC_XLA_OPTIONS", "batch", XLA_OPTION_CHOICES)
    if jax.default_backend() != "cpu" or choice == "default" or n <= LANES_PER_DEVICE:
        return ()
    return tuple(BATCH_COMPILER_OPTIONS.items())


def jit_with_compiler_options(fn, options: tuple = (), **jit_kwargs):
    """`jax.jit(fn, **jit_kwargs)`, compiled with the XLA `options` (pairs `(name, value)`) if
    any (the callers decide on which backend to give them)."""
    if options:
        jit_kwargs["compiler_options"] = dict(options)
    return jax.jit(fn, **jit_kwargs)


def small_loops_active() -> bool:
    """Whether XLA was asked (through `XLA_FLAGS`, as `use_cpu_devices` does) to compile loops
    of up to `SMALL_LOOP_BYTES` into single functions; the cache blocks are sized for it."""
    found = re.findall(r"xla_cpu_small_while_loop_byte_threshold=(\d+)", _settings.xla_flags())
    return bool(found) and int(found[-1]) >= SMALL_LOOP_BYTES


# The XLA flags `expose_cpu_devices` may add (known to parse: `cli._devices.check_xla_flags`
# tries only the others).
WIDE_VECTOR_FLAG = f"{_VECTOR_FLAG}=512"
SMALL_LOOP_FLAG = f"{_EXTRA_FLAG}=xla_cpu_small_while_loop_byte_threshold={SMALL_LOOP_BYTES}"
OWN_XLA_FLAGS = frozenset({WIDE_VECTOR_FLAG, SMALL_LOOP_FLAG})


def use_cpu_devices(
    count: int | None = None, *, vector_width: bool = True, small_loops: bool = True
) -> int:
    """Expose `count` CPU cores (default: all) as separate JAX devices.

    With `vector_width` (default) on a CPU with AVX-512, also let XLA emit 512-bit vector code
    (`--xla_cpu_prefer_vector_width=512`, about 20% faster integration than XLA's default of
    256 bits) unless `XLA_FLAGS` already chooses a width. With `small_loops` (default), also
    let XLA compile the step loops of small batches into single functions (see
    `SMALL_LOOP_BYTES`; `--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold`)
    unless `XLA_FLAGS` already sets backend options. Must run before the first JAX
    computation; afterwards it is a no-op that returns the number of devices already there.
    Returns the number of local devices (which starts JAX's backend: to join a multi-process
    run, use `expose_cpu_devices` and then `join_processes`).
    """
    expose_cpu_devices(count, vector_width=vector_width, small_loops=small_loops)
    return jax.local_device_count()


def expose_cpu_devices(
    count: int | None = None, *, vector_width: bool = True, small_loops: bool = True
) -> None:
    """`use_cpu_devices` without starting the backend (which also sizes XLA's CPU thread pool
    for `count` devices: `jaxosc._lapack.reserve_threads`)."""
    count = count or os.cpu_count() or 1
    reserve_threads(count)
    flags = _settings.xla_flags()
    try:
        new = flags
        if vector_width and _VECTOR_FLAG not in flags and _settings.cpu_has_avx512():
            new = f"{new} {WIDE_VECTOR_FLAG}"
        if small_loops and _EXTRA_FLAG not in flags:
            new = f"{new} {SMALL_LOOP_FLAG}"
        if new != flags:
            _settings.set_xla_flags(new.strip())
        jax.config.update("jax_num_cpu_devices", int(count))
    except RuntimeError:
        _settings.set_xla_flags(flags)  # the backend is already initialised


def enable_compilation_cache(path: str | None = None) -> str | None:
    """Keep compiled programs on disk, so a command run again skips XLA's compile (seconds).

    `path` defaults to `JAXOSC_CACHE_DIR`, else `~/.cache/jaxosc/xla`; an empty
    `JAXOSC_CACHE_DIR` turns the cache off. Returns the directory used (or `None`).
    """
    path = _settings.cache_directory() if path is None else path
    if not path:
        return None
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except (OSError, AttributeError, ValueError):
        return None
    return path


_JOINED: list = []


def join_processes(
    coordinator: str, num_processes: int, process_id: int, *, timeout: int | None = None
) -> None:
    """Join a multi-process (multi-host) run through `jax.distributed`.

    Must run before the first JAX computation, in every process, with the same `coordinator`
    (`"host:port"` of process 0) and `num_processes`, and this process's `process_id`
    (0 … `num_processes` − 1). Afterwards `map_batch` shards over the devices of all processes.
    On CPU the processes exchange results through gloo collectives. `timeout`: seconds to
    wait for the others (default `JAXOSC_JOIN_TIMEOUT`, else 300).
    """
    host, sep, port = str(coordinator).rpartition(":")
    if not sep or not host or not port.isdigit():
        raise InputError(f"coordinator must be HOST:PORT, got {coordinator!r}")
    if not 1 <= int(port) <= 65535:
        raise InputError(f"coordinator port must be 1..65535, got {port} in {coordinator!r}")
    for name, value, low in (("num_processes", num_processes, 1), ("process_id", process_id, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
    if process_id >= num_processes:
        raise InputError(
            f"process_id must be below num_processes={num_processes}, got {process_id}"
        )
    if _JOINED:
        if _JOINED[0] != (coordinator, num_processes, process_id):
            raise InputError("this process already joined another multi-process run")
        return
    try:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except (AttributeError, ValueError):  # an older jaxlib without the option
        pass
    timeout = _settings.join_timeout() if timeout is None else int(timeout)
    if num_processes > 1:  # the peers may take a while: say what this process waits for
        print(
            f"jaxosc: process {process_id} of {num_processes} joining the run at {coordinator} "
            f"(waiting up to {timeout} s for the others; JAXOSC_JOIN_TIMEOUT sets it)",
            file=sys.stderr,
            flush=True,
        )
    if num_processes > 1:  # meet first: XLA would end a process whose peers never come with
        _rendezvous(host, int(port), num_processes, process_id, timeout, coordinator)
    try:
        jax.distributed.initialize(
            coordinator_address=coordinator,
            num_processes=int(num_processes),
            process_id=int(process_id),
            initialization_timeout=timeout,
        )
    except Exception as err:  # noqa: BLE001 - peers that never came, an address in use, ...
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(
            f"could not join the multi-process run at {coordinator} within {timeout} s "
            f"({num_processes} processes): {first[:200]}"
        ) from None
    _JOINED.append((coordinator, num_processes, process_id))


def _rendezvous(host, port, count, index, timeout, coordinator) -> None:
    """Before `jax.distributed.initialize`: process 0 listens on the coordinator's port until
    the other `count - 1` processes have connected and said their index; each of them connects
    (retrying) and says it. Either side ends with one-line `InputError` after `timeout`
    seconds; XLA's own timeout ends a process with a fatal error and a stack trace instead."""
    import socket
    import time

    end = time.monotonic() + timeout
    if index > 0:
        while True:
            try:
                with socket.create_connection((host, port), timeout=1.0) as conn:
                    conn.sendall(f"{index}\n".encode())
                    conn.shutdown(socket.SHUT_WR)
                    conn.recv(1)  # process 0 closes once it has read the index
                return
            except OSError as err:
                if time.monotonic() >= end:
                    raise InputError(
                        f"no coordinator at {coordinator} after {timeout} s "
                        f"({err.strerror or err}); start process 0 there first, or raise "
                        "JAXOSC_JOIN_TIMEOUT"
                    ) from None
                time.sleep(0.25)
    seen: set[int] = set()
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((host, port))
        except OSError as err:
            raise InputError(f"cannot listen at {coordinator}: {err.strerror or err}") from None
        server.listen(count)
        while len(seen) < count - 1:
            left = end - time.monotonic()
            if left <= 0:
                raise InputError(
                    f"only {len(seen)} of the {count - 1} other processes joined at "
                    f"{coordinator} within {timeout} s (raise JAXOSC_JOIN_TIMEOUT)"
                )
            server.settimeout(min(left, 1.0))
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            with conn:
                conn.settimeout(5.0)
                try:
                    text = conn.recv(32).decode(errors="replace").strip()
                except OSError:
                    continue
                if text.isdigit() and 0 < int(text) < count:
                    seen.add(int(text))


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


def _mesh_devices(local) -> list:
    """The devices of the mesh: `local`, or in a multi-process run as many from every process."""
    if jax.process_count() == 1:
        return list(local)
    per = len(local)
    out = []
    for p in range(jax.process_count()):
        mine = sorted((d for d in jax.devices() if d.process_index == p), key=lambda d: d.id)
        if len(mine) < per:
            raise InputError(f"process {p} has only {len(mine)} devices, {per} requested")
        out.extend(mine[:per])
    return out


def bucket(n: int, multiple: int = 1) -> int:
    """Padded batch size: the next power of two (at least `multiple`, and a multiple of it), so
    batches of similar sizes share one compiled function."""
    size = max(1 << max(n - 1, 0).bit_length(), multiple)
    return -(-size // multiple) * multiple


def map_batch(fn, batched, *, devices=None, static=(), manual: bool = True):
    """Apply `fn(*batched, *static)` to a batch, sharded over devices along axis 0.

    **Arguments:**

    - `fn`: a function of pytrees whose leaves have the batch axis first, treating each batch
      element independently, returning such a pytree.
    - `batched`: a tuple of pytrees with leading axis `N` on every leaf, except 0-d leaves
      (e.g. parameters shared by the whole batch), which every device receives as they are.
    - `devices`: `None` (all local devices) or how many local devices to use. In a
      multi-process run (`jax.distributed`) as many devices of every process are used. On
      CPU, in one process, a batch is split only into shares of at least `LANES_PER_DEVICE`
      elements (a smaller one runs on fewer devices).
    - `static`: extra arguments passed through unchanged (hashable).
    - `manual`: shard with `shard_map` (default). `False`: let jit partition inputs sharded
      along the batch axis instead, with the batch padded to `bucket(n)` so that few sizes
      are ever compiled (local devices only). Functions that run optimistix need this: lineax,
      inside its Newton solver, cannot yet compare the manual-axis shapes `shard_map` makes.

    **Returns:** `fn`'s output, with the padding (to a multiple of the device count) removed.
    """
    if not manual:
        return _map_auto(fn, batched, resolve_devices(devices), static)
    devs = _mesh_devices(resolve_devices(devices))
    leaves, treedef = jax.tree_util.tree_flatten(batched)
    ranks = tuple(jnp.ndim(x) > 0 for x in leaves)
    if not any(ranks):
        raise InputError("map_batch needs at least one leaf with a batch axis")
    n = next(x for x, r in zip(leaves, ranks, strict=True) if r).shape[0]
    d = len(devs)
    if jax.process_count() == 1 and devs[0].platform == "cpu":
        # At least a vector's worth of elements per device (`LANES_PER_DEVICE`): a small batch
        # is not worth splitting, and the engine pads each device's share to whole vectors,
        # so one device and several compute every element alike.
        d = max(1, min(d, n // LANES_PER_DEVICE))
        devs = devs[:d]
    if d == 1:
        return _jit_plain(fn, static, _compiler_options(n))(*batched)
    pad = (-n) % d

    def pad_leaf(x):
        if pad == 0 or jnp.ndim(x) == 0:
            return x
        edge = jnp.repeat(x[-1:], pad, axis=0)  # repeat a real element: no NaNs from padding
        return jnp.concatenate([x, edge], axis=0)

    padded = [pad_leaf(x) for x in leaves]
    run = _jit_sharded(fn, static, tuple(devs), treedef, ranks, _compiler_options(n))
    if jax.process_count() == 1:
        out = run(*jax.tree_util.tree_unflatten(treedef, padded))
    else:
        out = _run_multiprocess(run, padded, treedef, ranks, devs)
    if pad:
        out = jax.tree_util.tree_map(lambda x: x[:n], out)
    return out


def _run_multiprocess(run, leaves, treedef, ranks, devs):
    # Every process holds the full batch; each device takes its slice of it, and the result is
    # gathered back to every process.
    from jax.experimental import multihost_utils

    mesh = Mesh(np.array(devs), ("batch",))
    arrays = []
    for x, r in zip(leaves, ranks, strict=True):
        host = np.asarray(x)
        sharding = NamedSharding(mesh, PartitionSpec("batch") if r else PartitionSpec())
        arrays.append(jax.make_array_from_callback(host.shape, sharding, lambda i, a=host: a[i]))
    out = run(*jax.tree_util.tree_unflatten(treedef, arrays))
    out = multihost_utils.process_allgather(out, tiled=True)
    return jax.tree_util.tree_map(jnp.asarray, out)


_CACHE: dict = {}


def _jit_plain(fn, static, options):
    key = ("plain", fn, static, options)
    if key not in _CACHE:
        _CACHE[key] = stored_jit(
            lambda *args: fn(*args, *static), options, identity=("map_batch", fn, static)
        )
    return _CACHE[key]


def _jit_sharded(fn, static, devs, treedef, ranks, options):
    key = ("sharded", fn, static, devs, treedef, ranks, options)
    if key not in _CACHE:
        mesh = Mesh(np.array(devs), ("batch",))
        specs = [PartitionSpec("batch") if r else PartitionSpec() for r in ranks]
        in_specs = jax.tree_util.tree_unflatten(treedef, specs)
        mapped = jax.shard_map(
            lambda *args: fn(*args, *static),
            mesh=mesh,
            in_specs=tuple(in_specs),
            out_specs=PartitionSpec("batch"),
            check_vma=False,
        )
        identity = ("map_batch_sharded", fn, static, tuple(d.id for d in devs), ranks)
        shardings = [NamedSharding(mesh, spec) for spec in specs]
        _CACHE[key] = stored_jit(
            mapped, options, identity=identity, mesh=mesh, in_shardings=shardings
        )
    return _CACHE[key]


def _map_auto(fn, batched, devs, static):
    leaves, treedef = jax.tree_util.tree_flatten(batched)
    n = leaves[0].shape[0]
    key = ("auto", fn, static, tuple(devs), treedef)
    if key not in _CACHE:
        run = lambda *a: fn(*a, *static)  # noqa: E731
        identity = ("map_batch_auto", fn, static, tuple(d.id for d in devs))
        if len(devs) == 1:
            _CACHE[key] = stored_jit(run, identity=identity)
        else:  # every leaf split along the batch axis, as `place` puts it
            mesh = Mesh(np.array(devs), ("batch",))
            shardings = [NamedSharding(mesh, PartitionSpec("batch"))] * len(leaves)
            _CACHE[key] = stored_jit(run, identity=identity, mesh=mesh, in_shardings=shardings)
    pad = bucket(n, len(devs)) - n

    def place(x):
        x = jnp.asarray(x)
        if pad:
            x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)], axis=0)
        if len(devs) == 1:
            return x
        return jax.device_put(
            x, NamedSharding(Mesh(np.array(devs), ("batch",)), PartitionSpec("batch"))
        )

    out = _CACHE[key](*jax.tree_util.tree_map(place, batched))
    return jax.tree_util.tree_map(lambda x: x[:n], out)

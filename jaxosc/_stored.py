r"""Programs traced once per machine: `jax.export`ed programs kept beside the compilation cache.

The persistent compilation cache spares a command XLA's compile, not the tracing and lowering
in Python before it, which cost the commands seconds on every run (the multistart Newton solve
of the averaged equations alone traces for a second). `stored_jit(fn, ...)` is `jax.jit(fn)`
that, when the compilation cache is on, also keeps each program it traces in
`<cache>/programs/` as a serialized `jax.export.Exported` (StableHLO) with a template of its
outputs; a later process with the same call loads it instead of tracing `fn`. Beside it, the
program's executable (`serialize_executable`, native code for this processor) is kept in a
`.jaxexe` entry keyed by the program's key and the processor (model and instruction-set
flags), with the devices it runs on: a warm run loads that too — a file read — and neither
lowers nor looks up the compilation cache. Only an executable XLA has just compiled is kept
(one taken from the compilation cache cannot be serialized again), and none that calls the host
(a callback). The results are the same bits: it is the same StableHLO, compiled with the same
XLA options.

**The key** of an entry is a SHA-256 of everything the program depends on: the function's
module and name; the source of every jaxosc module (any edit of the package is a new key); the
jax, jaxlib and Python versions, the backend, the devices, `XLA_FLAGS`, float64 on or off, the
XLA options, the variables read while tracing (`TRACE_VARIABLES`) and whether the CPU has
AVX-512 (which chooses the vector code of $1/\sqrt{x}$); the static arguments, described
structurally (`_describe`: numbers, strings, tuples, jaxosc's and equinox's modules field by
field, functions by module and name); and the structure, shapes, dtypes and shardings of the
array arguments. The classes and functions of a module loaded as a `--system` spec
(`model.load_system`) are described by the SHA-256 of its code — its file and every module of
the user's that loading it imported, as its checkpoints are keyed — so an edited system file
never runs an old program. A static argument that cannot be described so (a lambda, a
closure, an object of another class defined outside jaxosc, equinox and the standard library,
such as a System made in a script) makes the call an ordinary `jax.jit`, never a stored one.

**An entry is used only if it is the right one**: its file holds the key, a SHA-256 of its
contents and the input shapes it was exported for; a file that is unreadable, truncated,
altered, of another key or another version of the format is rebuilt with one warning, as the
checkpoints' chunks are. An empty `JAXOSC_CACHE_DIR` turns the compilation cache, and with it
this store, off; `JAXOSC_STORED=0` turns the store alone off.

Entries are pickled (the output template), so the store directory is trusted as the
compilation cache is (which holds native code): it lives in the user's own cache directory.
"""

import dataclasses
import functools
import hashlib
import inspect
import pickle
import platform
import sys
import threading
import time
import types
import warnings
import weakref
from pathlib import Path

import jax
import numpy as np

from . import _settings

FORMAT = 1
SUFFIX = ".jaxprog"
EXECUTABLE_SUFFIX = ".jaxexe"
_PACKAGE = Path(__file__).resolve().parent
# Modules whose objects may be described structurally (their code is pinned by the versions).
_KNOWN_ROOTS = ("jaxosc", "equinox", "builtins", "numpy", "jax", "jaxlib", "functools")
# A call whose program cannot be exported (or its outputs pickled): the plain `jax.jit`.
_PLAIN = object()


class _Undescribable(Exception):
    """A static argument whose identity across processes cannot be pinned down."""


@functools.cache
def package_digest() -> str:
    """SHA-256 of the source of every module of the jaxosc package."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _root(module: str | None) -> str:
    return (module or "").partition(".")[0]


def _user_source(obj) -> str | None:
    """The digest of the `--system` code that defined `obj`, if a loaded spec did."""
    from .model._system import user_source

    return user_source(obj)


def _describe(obj, depth: int = 0):
    """A structural description of `obj` that is the same in every process for the same value
    (`_Undescribable` when there is none)."""
    if depth > 40:
        raise _Undescribable("too deep")
    if obj is None or isinstance(obj, (bool, int, str, bytes)):
        return (type(obj).__name__, obj)
    if isinstance(obj, float):
        return ("float", obj.hex())
    if isinstance(obj, (tuple, list)):
        return (type(obj).__name__, tuple(_describe(v, depth + 1) for v in obj))
    if isinstance(obj, dict):
        return ("dict", tuple(sorted((repr(k), _describe(v, depth + 1)) for k, v in obj.items())))
    if isinstance(obj, (np.generic, np.ndarray)):
        arr = np.asarray(obj)
        return ("array", arr.dtype.str, arr.shape, hashlib.sha256(arr.tobytes()).hexdigest())
    if isinstance(obj, np.dtype):
        return ("dtype", obj.str)
    if isinstance(obj, functools.partial):
        return (
            "partial",
            _describe(obj.func, depth + 1),
            _describe(obj.args, depth + 1),
            _describe(obj.keywords, depth + 1),
        )
    if isinstance(obj, (types.FunctionType, types.BuiltinFunctionType, type)):
        name = getattr(obj, "__qualname__", "")
        module = getattr(obj, "__module__", None)
        closure = getattr(obj, "__closure__", None)
        source = _user_source(obj)
        if source is not None and "<" not in name and not closure:
            return ("user", source, name)  # a `--system` module's, by the digest of its code
        if "<" in name or closure or _root(module) not in _KNOWN_ROOTS:
            raise _Undescribable(f"{module}.{name}")
        return ("named", module, name)
    if isinstance(obj, types.MethodType):
        return ("method", _describe(obj.__func__, depth + 1), _describe(obj.__self__, depth + 1))
    cls = type(obj)
    source = _user_source(cls)
    if source is None and _root(cls.__module__) not in _KNOWN_ROOTS:
        raise _Undescribable(f"{cls.__module__}.{cls.__qualname__}")
    if dataclasses.is_dataclass(obj):  # equinox modules are dataclasses
        fields = tuple(
            (f.name, _describe(getattr(obj, f.name), depth + 1))
            for f in dataclasses.fields(obj)
            if hasattr(obj, f.name)
        )
        module = cls.__module__ if source is None else ("user", source)
        return ("object", module, cls.__qualname__, fields)
    if source is not None:  # a user's object that is not a dataclass: no structure to describe
        raise _Undescribable(f"{cls.__module__}.{cls.__qualname__}")
    if hasattr(obj, "_asdict"):  # named tuples
        return ("tuple", cls.__module__, cls.__qualname__, _describe(tuple(obj), depth + 1))
    text = repr(obj)  # a sentinel or a small value object of a known library
    if " at 0x" in text or len(text) > 200:
        raise _Undescribable(f"{cls.__module__}.{cls.__qualname__}")
    return ("repr", cls.__module__, cls.__qualname__, text)


def _treedef_description(treedef, depth: int = 0):
    if depth > 60:
        raise _Undescribable("too deep")
    data = treedef.node_data()
    children = tuple(_treedef_description(c, depth + 1) for c in treedef.children())
    if data is None:
        return ("leaf",) if treedef.num_nodes == 1 else ("none",)
    kind, aux = data
    return (_describe(kind), _describe(aux), children)


def store_dir() -> Path | None:
    """`<compilation cache>/programs`, or `None` when the compilation cache or the store is
    off."""
    if not _settings.stored_programs():
        return None
    cache = jax.config.jax_compilation_cache_dir
    return Path(cache) / "programs" if cache else None


@functools.cache
def host_identity() -> str:
    """The processor an executable is compiled for: its model and instruction-set flags (native
    code built on one CPU may use instructions another lacks)."""
    fields = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                name, _, value = line.partition(":")
                name = name.strip()
                if name in ("model name", "flags", "Features", "CPU part") and name not in fields:
                    fields[name] = value.strip()
    except OSError:
        pass
    text = repr((platform.machine(), platform.processor(), sorted(fields.items())))
    return hashlib.sha256(text.encode()).hexdigest()


@functools.cache
def _prepare_kernels() -> None:
    """Make the LAPACK kernels that executables call ready, as lowering a linear-algebra
    operation does (a loaded executable is not lowered, and its calls would find none)."""
    try:
        from jax._src.lax.linalg import initialize_lapack

        initialize_lapack()
    except Exception:  # noqa: BLE001 - the public route: lower one linear solve
        jax.jit(jax.numpy.linalg.solve).lower(np.eye(2), np.ones(2))


# Custom calls an executable may hold and still be kept (LAPACK kernels, sharding markers);
# anything else (a host callback) stays with the jit.
_KEPT_CALLS = ("lapack_", "Sharding", "SPMDFullToShardShape", "SPMDShardToFullShape")


def _custom_calls(text: str) -> set:
    import re

    return set(re.findall(r'custom_call_target="([^"]+)"', text))


_HITS = threading.local()


def _on_event(event, **kwargs):
    if event == "/jax/compilation_cache/cache_hits":
        _HITS.hit = True


@functools.cache
def _listen() -> None:
    jax.monitoring.register_event_listener(_on_event)


def _compile_fresh(call, leaves):
    """`call` compiled for `leaves`, and whether XLA compiled it now (`False`: it came from the
    persistent compilation cache; such an executable cannot be serialized again)."""
    _listen()
    _HITS.hit = False
    compiled = call.lower(*leaves).compile()
    return compiled, not _HITS.hit


# Every `StoredJit`, so that `forget_programs` can drop what they hold.
_INSTANCES: "weakref.WeakSet[StoredJit]" = weakref.WeakSet()


def forget_programs() -> None:
    """Drop the programs and executables every `StoredJit` holds in this process (as
    `jax.clear_caches` does for `jax.jit`); the next call loads them again from the store."""
    for instance in list(_INSTANCES):
        instance._programs.clear()


# Environment variables read while a program is traced (they choose how it is written).
TRACE_VARIABLES = _settings.TRACE_VARIABLES


def _environment() -> tuple:
    return (
        FORMAT,
        _settings.trace_values(),
        _settings.cpu_has_avx512(),  # the vector code chosen at trace time
        package_digest(),
        jax.__version__,
        getattr(jax.lib, "__version__", ""),
        sys.version,
        jax.default_backend(),
        tuple(str(d.device_kind) for d in jax.devices()),
        _settings.xla_flags(),
        bool(jax.config.jax_enable_x64),
    )


def _aval(x) -> tuple:
    """Shape, dtype and weak type of an argument, as `jax.jit` keys its programs."""
    aval = jax.typeof(x)
    return (tuple(aval.shape), np.dtype(aval.dtype).str, bool(aval.weak_type))


def _sharding(x) -> str:
    """How `x` is laid out over several devices ("" on one device, as `jax.jit` sees it: a
    NumPy array and an array on the default device give the same program)."""
    sharding = getattr(x, "sharding", None)
    devices = getattr(sharding, "device_set", ())
    if sharding is None or len(devices) <= 1:
        return ""
    return f"{type(sharding).__name__}:{getattr(sharding, 'spec', '')}:" + ",".join(
        str(d.id) for d in sorted(devices, key=lambda d: d.id)
    )


class StoredProgramWarning(UserWarning):
    """A stored program or executable that could not be used (it is rebuilt)."""


def _warn(message: str) -> None:
    # not a RuntimeWarning: the commands silence those (the overflow of a diverging trajectory)
    warnings.warn(message, StoredProgramWarning, stacklevel=3)


class StoredJit:
    """`jax.jit(fn, static_argnames=..., static_argnums=...)` with the stored-program path of
    the module docstring; `lower` is the plain `jax.jit`'s.

    For a `fn` made on the fly (a lambda around a function and its arguments), `identity`
    names what it computes (a describable value: the function, its static arguments, ...); a
    program sharded over several devices needs the `mesh` it runs on and the shardings of its
    array arguments (`in_shardings`, one per leaf). `fallback`: what runs a call that cannot be
    stored (default `jax.jit(fn)`; e.g. `eqx.filter_jit(fn)` where arguments may hold
    non-arrays)."""

    def __init__(
        self,
        fn,
        options: tuple = (),
        *,
        static_argnames=(),
        static_argnums=(),
        identity=None,
        mesh=None,
        in_shardings=None,
        fallback=None,
    ):
        self.fn = fn
        self.identity, self.mesh, self.in_shardings = identity, mesh, in_shardings
        self.options = tuple(options)
        self.static_argnames = tuple(static_argnames)
        self.static_argnums = tuple(static_argnums)
        # static arguments named but passed by position, as `jax.jit` finds them
        try:
            names = list(inspect.signature(fn).parameters.values())
        except (TypeError, ValueError):
            names = []
        self._named_positions = tuple(
            i
            for i, prm in enumerate(names)
            if prm.name in self.static_argnames
            and prm.kind in (prm.POSITIONAL_ONLY, prm.POSITIONAL_OR_KEYWORD)
        )
        # only the kinds given: `jax.jit` infers the positions of named static arguments only
        # when no `static_argnums` are passed, and the reverse
        kwargs = {}
        if self.static_argnames:
            kwargs["static_argnames"] = self.static_argnames
        if self.static_argnums:
            kwargs["static_argnums"] = self.static_argnums
        # the XLA options, for every `jax.jit` here: the plain one, the export, the stored call
        self._options = {"compiler_options": dict(self.options)} if self.options else {}
        self.jitted = jax.jit(fn, **kwargs, **self._options) if fallback is None else fallback
        self.lower = self.jitted.lower
        self._programs: dict[str, tuple] = {}
        functools.update_wrapper(self, fn)
        _INSTANCES.add(self)

    # -- the call ------------------------------------------------------------------------------

    def __call__(self, *args, **kwargs):
        folder = store_dir()
        if folder is None:
            return self.jitted(*args, **kwargs)
        n = len(args)
        static_pos = {i % n for i in self.static_argnums if -n <= i < n}
        static_pos |= {i for i in self._named_positions if i < n}
        static = (
            tuple((i, args[i]) for i in sorted(static_pos)),
            tuple(sorted((k, v) for k, v in kwargs.items() if k in self.static_argnames)),
        )
        dynamic_args = tuple(a for i, a in enumerate(args) if i not in static_pos)
        dynamic_kwargs = {k: v for k, v in kwargs.items() if k not in self.static_argnames}
        leaves, treedef = jax.tree_util.tree_flatten((dynamic_args, dynamic_kwargs))
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return self.jitted(*args, **kwargs)  # inside another trace: part of its program
        try:  # what `jax.jit` keys its programs by: the static values, structure and avals
            avals = tuple(_aval(x) for x in leaves)
            layout = tuple(_sharding(x) for x in leaves)
            signature = (static, treedef, avals, layout, folder)
            program = self._programs.get(signature)
        except TypeError:  # a leaf that is not an array, or an unhashable static argument
            return self.jitted(*args, **kwargs)
        if program is None:  # the first call of this signature in this process
            try:
                key = self._key(static, treedef, avals, layout)
            except _Undescribable:
                program = _PLAIN
            else:
                program = self._load(folder, key, avals) or self._build(
                    folder, key, args, kwargs, static_pos, treedef, leaves
                )
                if program is not _PLAIN:
                    program = self._executable(folder, key, program, leaves)
            self._programs[signature] = program
        if program is _PLAIN:
            return self.jitted(*args, **kwargs)
        call, out_tree = program
        return jax.tree_util.tree_unflatten(out_tree, call(*leaves))

    def _key(self, static, treedef, avals, layout) -> str:
        if self.identity is not None:
            program = _describe(self.identity)
        else:
            module, name = self.fn.__module__, getattr(self.fn, "__qualname__", "<?>")
            if "<" in name or _root(module) != "jaxosc":
                raise _Undescribable(name)
            program = (module, name)
        material = (
            _environment(),
            program,
            _describe(self.options),
            _describe(static),
            _treedef_description(treedef),
            avals,
            layout,
        )
        return hashlib.sha256(repr(material).encode()).hexdigest()

    def _path(self, folder: Path, key: str) -> Path:
        name = getattr(self.fn, "__qualname__", "program").replace(".", "-")
        return folder / f"{name}-{key[:32]}{SUFFIX}"

    def _name(self) -> str:
        return getattr(self.fn, "__name__", "program")

    def _compiled_call(self, exported):
        def stored(*leaves):
            return tuple(exported.call(*leaves))

        stored.__name__ = stored.__qualname__ = f"{self._name()} (stored)"  # `--timings`
        kwargs = dict(self._options)
        if exported.nr_devices > 1:  # placed on the devices of the mesh it was exported for
            if self.mesh is None or self.mesh.size != exported.nr_devices:
                raise ValueError(f"was exported for {exported.nr_devices} devices")
            kwargs["in_shardings"] = exported.in_shardings_jax(self.mesh)
            kwargs["out_shardings"] = exported.out_shardings_jax(self.mesh)
        return jax.jit(stored, **kwargs)

    # -- the store -----------------------------------------------------------------------------

    def _load(self, folder: Path, key: str, avals):
        path = self._path(folder, key)
        if not path.is_file():
            return None
        try:
            blob = path.read_bytes()
            digest, body = blob[:64], blob[64:]
            if hashlib.sha256(body).hexdigest().encode() != digest:
                raise ValueError("fails its checksum (altered or damaged)")
            entry = pickle.loads(body)
            if entry.get("format") != FORMAT or entry.get("key") != key:
                raise ValueError("belongs to another program or version")
            exported = jax.export.deserialize(bytearray(entry["exported"]))
            expected = tuple((tuple(a.shape), np.dtype(a.dtype).str) for a in exported.in_avals)
            if expected != tuple(a[:2] for a in avals):
                raise ValueError("was exported for other input shapes")
            template = entry["template"]
            if len(jax.tree_util.tree_leaves(template)) != len(exported.out_avals):
                raise ValueError("has an output template that does not match its program")
        except Exception as err:  # noqa: BLE001 - any bad entry is rebuilt
            _warn(f"stored program '{path}' {str(err).splitlines()[0]}; tracing it again")
            return None
        return self._compiled_call(exported), jax.tree_util.tree_structure(template)

    def _build(self, folder, key, args, kwargs, static_pos, treedef, leaves):
        box = {}
        static_args = {i: args[i] for i in static_pos}
        static_kwargs = {k: v for k, v in kwargs.items() if k in self.static_argnames}
        count = len(args)

        def flat(*values):
            dyn_args, dyn_kwargs = jax.tree_util.tree_unflatten(treedef, values)
            it = iter(dyn_args)
            full = [static_args[i] if i in static_args else next(it) for i in range(count)]
            out = self.fn(*full, **dyn_kwargs, **static_kwargs)
            out_leaves, out_tree = jax.tree_util.tree_flatten(out)
            box["template"] = jax.tree_util.tree_unflatten(out_tree, list(range(len(out_leaves))))
            return out_leaves

        flat.__name__ = flat.__qualname__ = self._name()
        kwargs_jit = dict(self._options)
        if self.in_shardings is not None:
            kwargs_jit["in_shardings"] = tuple(self.in_shardings)
        try:
            exported = jax.export.export(jax.jit(flat, **kwargs_jit))(*leaves)
            body = pickle.dumps(
                {
                    "format": FORMAT,
                    "key": key,
                    "exported": bytes(exported.serialize()),
                    "template": box["template"],
                }
            )
        except Exception as err:  # noqa: BLE001 - not exportable or not picklable: a plain jit
            if _settings.debug():
                _warn(f"{self._name()} is not stored: {type(err).__name__}: {err}"[:300])
            return _PLAIN
        try:
            call = self._compiled_call(exported)
        except ValueError:
            return _PLAIN
        self._write(self._path(folder, key), hashlib.sha256(body).hexdigest().encode() + body)
        return call, jax.tree_util.tree_structure(box["template"])

    # -- executables ---------------------------------------------------------------------------

    def _executable(self, folder: Path, key: str, program, leaves):
        """`program` with its call replaced by the stored executable (loaded, or compiled now
        and stored); `program` itself where executables cannot be kept (the jit then compiles
        through the persistent cache as usual)."""
        from jax.experimental import serialize_executable

        call, out_tree = program
        ekey = hashlib.sha256(repr((key, host_identity())).encode()).hexdigest()
        path = folder / f"{self._path(folder, key).stem}-{ekey[:16]}{EXECUTABLE_SUFFIX}"
        compiled = self._load_executable(path, ekey, len(leaves)) if path.is_file() else None
        if compiled is None:
            try:
                compiled, fresh = _compile_fresh(call, leaves)
                if not fresh:
                    path.unlink(missing_ok=True)  # a bad entry, or one the cache replaces
                    raise ValueError("it came from the compilation cache")
                calls = _custom_calls(compiled.as_text())
                if any(not c.startswith(_KEPT_CALLS) for c in calls):
                    raise ValueError(f"it calls {sorted(calls)}")
                payload, in_tree, exe_tree = serialize_executable.serialize(compiled)
                devices = [d.id for d in _devices_of(compiled)]
                body = pickle.dumps(
                    {
                        "format": FORMAT,
                        "key": ekey,
                        "devices": devices,
                        "payload": bytes(payload),
                        "trees": (in_tree, exe_tree),
                        "leaves": len(leaves),
                    }
                )
            except Exception as err:  # noqa: BLE001 - not serializable: the jit as before
                if _settings.debug():
                    _warn(f"{self._name()}'s executable is not stored: {err}"[:300])
                return program if compiled is None else (_Guarded(compiled, call), out_tree)
            self._write(path, hashlib.sha256(body).hexdigest().encode() + body)
            _used(path)
        return _Guarded(compiled, call), out_tree

    def _load_executable(self, path: Path, ekey: str, count: int):
        from ._timings import TIMINGS

        start = time.perf_counter()
        try:
            entry, compiled = _take_prefetched(path)
            if entry is None:
                entry, compiled = _read_executable(path)
            if entry.get("key") != ekey:  # (its format checked as it was read)
                raise ValueError("belongs to another program or version")
            if entry.get("leaves") != count:
                raise ValueError("was compiled for other arguments")
        except Exception as err:  # noqa: BLE001 - any bad entry is rebuilt
            _warn(f"stored executable '{path}' {str(err).splitlines()[0]}; compiling it again")
            return None
        TIMINGS.loaded(f"{self._name()} (stored)", time.perf_counter() - start)
        _used(path)
        return compiled

    @staticmethod
    def _write(path: Path, blob: bytes) -> None:
        from .io._results import atomic_path

        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                tmp.write_bytes(blob)
        except OSError:  # a read-only or full cache: the program still runs
            pass


# -- executables read ahead ---------------------------------------------------------------------
#
# A warm command spends most of its start-up loading executables, one after the other as its
# programs are first called. Loading is native work that releases the interpreter, so the
# executables the last run of the same command used (`recent-<name>.txt` in the store, written
# by `remember`) are read on two threads while the command imports, parses and computes
# (`read_ahead`); a program then takes its executable from there. Every check of
# `_load_executable` still applies to it: a listed entry that is gone, damaged or of another
# program is only read in vain.

_READ_AHEAD: dict = {}
_USED: dict = {}  # executables loaded or stored by this process, in order of first use
_LOCK = threading.Lock()


def _read_executable(path: Path):
    """`(entry, compiled)` of the stored executable at `path` (its checksum and devices
    checked); raises `ValueError` or `OSError` for an entry that cannot be used."""
    from jax.experimental import serialize_executable

    blob = path.read_bytes()
    digest, body = blob[:64], blob[64:]
    if hashlib.sha256(body).hexdigest().encode() != digest:
        raise ValueError("fails its checksum (altered or damaged)")
    entry = pickle.loads(body)
    if entry.get("format") != FORMAT:
        raise ValueError("belongs to another program or version")
    by_id = {d.id: d for d in jax.devices()}
    if any(i not in by_id for i in entry["devices"]):
        raise ValueError("was compiled for devices this process does not have")
    in_tree, exe_tree = entry["trees"]
    with _LOCK:
        _prepare_kernels()
    compiled = serialize_executable.deserialize_and_load(
        entry["payload"],
        in_tree,
        exe_tree,
        execution_devices=[by_id[i] for i in entry["devices"]],
    )
    return entry, compiled


def _take_prefetched(path: Path):
    """`(entry, compiled)` read ahead for `path`, `(None, None)` if it was not; re-raises what
    reading it raised."""
    with _LOCK:
        future = _READ_AHEAD.pop(path, None)
    return (None, None) if future is None else future.result()


def _used(path: Path) -> None:
    with _LOCK:
        _USED.setdefault(path.name, None)


def _recent_list(folder: Path, name: str) -> Path:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return folder / f"recent-{safe}.txt"


def read_ahead(*names: str) -> int:
    """Start reading, on two background threads, the executables the last run of the first of
    `names` that has a list used (e.g. the command line, then the command); returns how many.
    Nothing happens when the store is off."""
    from concurrent.futures import ThreadPoolExecutor

    folder = store_dir()
    with _LOCK:
        _USED.clear()  # a new command: the list it leaves starts here
    if folder is None:
        return 0
    for name in names:
        try:
            listed = _recent_list(folder, name).read_text(encoding="utf-8").split()
            break
        except (OSError, UnicodeError):
            continue
    else:
        return 0
    paths = [folder / n for n in listed if n.endswith(EXECUTABLE_SUFFIX) and "/" not in n]
    paths = [p for p in paths if p.is_file()]
    if not paths:
        return 0
    pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="jaxosc-read-ahead")
    with _LOCK:
        for p in paths:
            _READ_AHEAD.setdefault(p, pool.submit(_read_executable, p))
    pool.shutdown(wait=False)
    return len(paths)


def remember(*names: str) -> None:
    """List the executables this process used as those of the next run of each of `names`
    (`read_ahead`)."""
    folder = store_dir()
    with _LOCK:
        used = list(_USED)
        pending = list(_READ_AHEAD.values())
        _READ_AHEAD.clear()
    for future in pending:  # read ahead but not used: those not started are dropped
        future.cancel()
    if folder is None or not used:
        return
    for name in names:
        StoredJit._write(_recent_list(folder, name), ("\n".join(used) + "\n").encode())


def _devices_of(compiled) -> list:
    """The devices a compiled program runs on, in the order of its device assignment."""
    shardings = jax.tree_util.tree_leaves(compiled.input_shardings)
    sharding = max(shardings, key=lambda s: len(s.device_set))
    mesh = getattr(sharding, "mesh", None)
    if mesh is not None and hasattr(mesh, "devices"):
        return list(np.asarray(mesh.devices).flat)
    return sorted(sharding.device_set, key=lambda d: d.id)


class _Guarded:
    """A loaded executable that, should its first call refuse the arguments (placed on other
    devices than it was compiled for), gives way to the jit for good."""

    def __init__(self, compiled, call):
        self.compiled, self.call, self.checked = compiled, call, False

    def __call__(self, *leaves):
        if self.checked:
            return self.compiled(*leaves)
        try:
            out = self.compiled(*leaves)
        except (ValueError, TypeError, jax.errors.JaxRuntimeError):
            self.compiled = self.call
            out = self.call(*leaves)
        self.checked = True
        return out


# The functional name of `StoredJit`: `stored_jit(fn, options, static_argnames=..., ...)`.
stored_jit = StoredJit


def stored(*, static_argnames=(), static_argnums=()):
    """Decorator form of `StoredJit`: `@stored(static_argnames=("problem",))` in place of
    `@functools.partial(jax.jit, static_argnames=("problem",))`."""
    return functools.partial(
        StoredJit, static_argnames=static_argnames, static_argnums=static_argnums
    )

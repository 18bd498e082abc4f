r"""`System`: what the engine needs to know about a periodically forced model.

A model is data for the engine, not code inside it. A `System` is an `eqx.Module` without
array fields (hashable, so it is a static argument of every compiled function); its
parameters are a separate PyTree passed as an argument everywhere, as in diffrax's terms.

The engine works on the structure-of-arrays state: a tuple of `dim` arrays of shape `(N,)`.
The forcing enters as the pair $(\cos\theta, \sin\theta)$ of the system's forcing angle
$\theta = \nu t$ ($\nu$ = `forcing_rate(params)`): the fixed-step kernel advances that pair by
an exact rotation once per step and never evaluates a cosine on the hot path, so $\nu T$ must
be a whole multiple of $2\pi$ (the rotation is re-seeded exactly at every forcing period $T$).

A derivative that *is* a state component (a velocity as the derivative of a position: return
the input array itself, `y[1]`) is recognised and neither stored again nor recomputed; its
tangent is the tangent's component.
"""

import abc
import contextlib
import dataclasses
import functools
import math
import os
import sys
import weakref
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError


def _hashable(value):
    """Lists and arrays as tuples of numbers (a `Symmetry` is a static, hashable value)."""
    if value is None or isinstance(value, (int, float)):
        return value
    return tuple(np.asarray(value).tolist())


class Symmetry(eqx.Module):
    r"""A symmetry of a forced system: whenever $y(t)$ is a solution, so is
    $R\,y(t + sT)$, $T$ the forcing period.

    $R$ is a signed permutation of the state, $(Ry)_i = \sigma_i\,y_{\pi(i)}$, and an
    involution ($R^2 = I$); the time shift $s$ is 0 or ½. Examples: $y \mapsto -y$ half a
    period later (`Symmetry(shift=0.5)`: an odd restoring force under $\cos\omega t$), the
    exchange of two identical oscillators (`Symmetry(permutation=(2, 3, 0, 1), signs=1.0)`).
    Equivalently $R\,f(t, y) = f(t + sT, Ry)$ for every $t$ and $y$, which `check_symmetry`
    tests numerically.

    **Fields:** `permutation` ($\pi$; default none), `signs` ($\sigma_i$: one number for
    every component, or one per component; default $-1$), `shift` ($s$, 0 or 0.5).
    """

    permutation: tuple | None = eqx.field(static=True, default=None, converter=_hashable)
    signs: float | tuple = eqx.field(static=True, default=-1.0, converter=_hashable)
    shift: float = eqx.field(static=True, default=0.0, converter=float)

    def matrix(self, n: int) -> np.ndarray:
        """$R$ as an `(n, n)` array."""
        perm = tuple(range(n)) if self.permutation is None else tuple(self.permutation)
        signs = np.broadcast_to(np.asarray(self.signs, float), (n,))
        R = np.zeros((n, n))
        R[np.arange(n), perm] = signs
        return R

    def validate(self, n: int, label: str = "symmetry") -> "Symmetry":
        """`InputError` unless $R$ is a signed permutation of `n` components with $R^2 = I$ and
        the shift is 0 or ½."""
        perm = tuple(range(n)) if self.permutation is None else tuple(self.permutation)
        if sorted(perm) != list(range(n)):
            raise InputError(f"{label}: permutation must reorder 0..{n - 1}, got {perm!r}")
        signs = np.asarray(self.signs, float)
        if signs.shape not in ((), (n,)) or not np.all(np.abs(signs) == 1.0):
            raise InputError(f"{label}: signs must be +1 or -1 (one, or one per component)")
        R = self.matrix(n)
        if not np.array_equal(R @ R, np.eye(n)):
            raise InputError(f"{label}: R must be an involution (R R = I)")
        if self.shift not in (0.0, 0.5):
            raise InputError(f"{label}: shift must be 0 or 0.5 (of the period), got {self.shift!r}")
        return self


class ParamLens(eqx.Module):
    """`params.<name>`: the lens of one named parameter (hashable, one per name, so compiled
    functions keyed on it are reused)."""

    name: str = eqx.field(static=True)

    def __call__(self, params):
        return getattr(params, self.name)


class System(eqx.Module):
    r"""A periodically forced ODE $y' = f(y, \cos\nu t, \sin\nu t; p)$ for the engine.

    Subclasses set the class attributes and implement `vector_field`, `period`,
    `forcing_rate` and `default_params`; everything else has a default.

    **Class attributes:**

    - `names`: the state components' names, e.g. `("x", "v")`; `dim` is their number.
    - `bounded`: indices of the components whose modulus is checked against the divergence
      bound (default: all).
    - `maxima`: the components whose local maxima are recorded, as `(component, companion)`
      pairs, at most two; the companion's value at each maximum is kept too (or `None`). A
      component with maxima must have a state component as its derivative (a position).
      These fill `Maxima.u1`, `u2_at_u1` (first pair) and `u2` (second pair).
    - `bound`: the default divergence bound.
    - `frequency`: the name of the parameter that sets the forcing frequency (swept by
      default, the continuation parameter of periodic orbits).
    - `param_names`: the parameters `--set NAME=VALUE` may change.
    - `symmetry`: optional `Symmetry` (or a tuple of them) the equations have; checked
      numerically when the system is loaded and wherever it is used (periodic orbits: a
      branch closed by the image of its start, gradients of symmetry-breaking branch points).
    - `label`: optional name for figures and summaries (default the class name);
      `units`: optional `{name: unit}` of states, parameters and `"t"` (time) for figures.
    - `frequency_range`: optional default `(lo, hi)` of the `frequency` parameter (sweeps,
      continuation windows); `initial_state`: optional default state (`--ic`).
    """

    names: ClassVar[tuple[str, ...]] = ()
    bounded: ClassVar[tuple[int, ...] | None] = None
    maxima: ClassVar[tuple[tuple[int, int | None], ...]] = ()
    bound: ClassVar[float] = 100.0
    frequency: ClassVar[str] = "omega"
    param_names: ClassVar[tuple[str, ...]] = ()
    symmetry: ClassVar = None
    label: ClassVar[str | None] = None
    units: ClassVar[dict] = {}
    frequency_range: ClassVar[tuple[float, float] | None] = None
    initial_state: ClassVar[tuple[float, ...] | None] = None

    @property
    def dim(self) -> int:
        """The state dimension."""
        return len(self.names)

    @property
    def title(self) -> str:
        """`label`, or the class name."""
        return self.label or type(self).__name__

    @property
    def symmetries(self) -> tuple:
        """`symmetry` as a tuple (empty when there is none)."""
        sym = self.symmetry
        if sym is None:
            return ()
        return tuple(sym) if isinstance(sym, (tuple, list)) else (sym,)

    def unit(self, name: str) -> str:
        """The unit of a state component, parameter or `"t"` (`units`), or `""`."""
        return str(self.units.get(name, "")) if self.units else ""

    @property
    def bounded_components(self) -> tuple[int, ...]:
        return tuple(range(self.dim)) if self.bounded is None else tuple(self.bounded)

    # -- the equations ---------------------------------------------------------------------

    @abc.abstractmethod
    def vector_field(self, params, y: tuple, forcing: tuple) -> tuple:
        r"""$dy/dt$ on the SoA state `y` (a tuple of `dim` arrays), given `forcing` =
        $(\cos\nu t, \sin\nu t)$; returns a tuple of `dim` arrays."""

    def tangent(self, params, y: tuple, forcing: tuple, tangents: list) -> tuple:
        r"""$dy/dt$ and $J\,\delta$ for each tangent vector $\delta$ (tuples like `y`).

        **Returns:** `(dy, [J δ for δ in tangents], trace)` with `trace` the trace of $J$ or
        `None`. The default linearises `vector_field` once (`jax.linearize`) and applies it to
        each tangent; a system may override it with a cheaper hand-written form.
        """
        dy, lin = jax.linearize(lambda z: self.vector_field(params, z, forcing), tuple(y))
        return dy, [lin(tuple(t)) for t in tangents], self.trace(params, y, forcing)

    def trace(self, params, y: tuple, forcing: tuple):
        """The trace of the Jacobian $\\partial f/\\partial y$ (whose time average is the sum of
        the Lyapunov exponents), or `None` where the system does not provide it."""
        return None

    @abc.abstractmethod
    def period(self, params):
        """The forcing period $T$ (what transients, periods and steps per period count)."""

    @abc.abstractmethod
    def forcing_rate(self, params):
        r"""The angular rate $\nu$ of the forcing angle $\theta = \nu t$
        ($\nu T \in 2\pi\mathbb{N}$)."""

    # -- parameters ------------------------------------------------------------------------

    @abc.abstractmethod
    def default_params(self):
        """The default parameter PyTree."""

    def apply_overrides(self, params, overrides: dict[str, float]):
        """`params` with the fields in `overrides` changed (names from `param_names`)."""
        for name in overrides:
            if name not in self.param_names:
                raise InputError(
                    f"unknown parameter name {name!r}; known: " + ", ".join(self.param_names)
                )
        if not overrides:
            return params
        if hasattr(params, "replace"):
            return params.replace(**overrides)
        return dataclasses.replace(params, **overrides)

    def check(self, params):
        """Validated parameters (`InputError` on bad values); default: every leaf finite and
        a positive finite forcing period."""
        if hasattr(params, "check"):
            return params.check()
        leaves = jax.tree_util.tree_leaves(params)
        if not any(isinstance(x, jax.core.Tracer) for x in leaves):
            for name in self.param_names:
                value = np.asarray(getattr(params, name, 0.0), dtype=float)
                if not np.all(np.isfinite(value)):
                    raise InputError(f"parameter {name} must be finite, got {value.ravel()[:4]}")
            T = np.asarray(self.period(params), dtype=float)
            if not np.all(np.isfinite(T) & (T > 0)):
                raise InputError(
                    f"the forcing period must be positive and finite, got {T.ravel()[:4]}"
                )
        return params

    def params_dict(self, params) -> dict:
        """Plain-Python view of the parameters (for JSON and data files)."""
        if hasattr(params, "to_dict"):
            return params.to_dict()
        return {name: np.asarray(getattr(params, name)).tolist() for name in self.param_names}

    def frequency_of(self, params):
        """The forcing-frequency parameter (`frequency`) of `params`."""
        return getattr(params, self.frequency)

    # -- array forms (diffrax, shooting) ---------------------------------------------------

    def field(self, t, y, params):
        """`vector_field` as $f(t, y, p)$ on arrays `y` of shape `(..., dim)` (diffrax form)."""
        y = jnp.asarray(y)
        theta = self.forcing_rate(params) * t
        dy = self.vector_field(
            params, tuple(y[..., i] for i in range(self.dim)), (jnp.cos(theta), jnp.sin(theta))
        )
        return jnp.stack(jnp.broadcast_arrays(*dy), axis=-1)

    def check_state(self, y0, name: str = "initial state") -> np.ndarray:
        """Validate states: shape `(dim,)` or `(..., dim)`, finite. Returns a NumPy array."""
        n, comps = self.dim, ", ".join(self.names)
        try:
            arr = np.asarray(y0, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be numbers ({comps}), got {y0!r}") from None
        if arr.ndim == 0 or arr.shape[-1] != n:
            raise InputError(f"{name} must have {n} components ({comps}), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} must be finite, got {arr.ravel()[:8].tolist()}")
        return arr


def derivative_sources(system: System, params, y: tuple, forcing: tuple) -> tuple:
    """Where each derivative comes from (static, found at trace time): `("y", j)` where
    `vector_field` returned state component `j` itself, else `("a", m)`, the `m`-th derivative
    the engine evaluates and stores."""
    dy = system.vector_field(params, y, forcing)
    if len(dy) != len(y):
        raise InputError(
            f"{type(system).__name__}.vector_field returned {len(dy)} components, expected {len(y)}"
        )
    out, m = [], 0
    for d in dy:
        j = next((j for j, yj in enumerate(y) if d is yj), None)
        if j is None:
            out.append(("a", m))
            m += 1
        else:
            out.append(("y", j))
    return tuple(out)


@functools.cache
def velocity_components(system: System) -> tuple[int, ...]:
    """The components that are the derivative of another one (velocities; `(1, 3)` for the
    oscillator), found by evaluating the vector field once at the default parameters."""
    y = tuple(jnp.zeros((1,)) for _ in range(system.dim))
    forcing = (jnp.ones((1,)), jnp.zeros((1,)))
    src = derivative_sources(system, system.default_params(), y, forcing)
    return tuple(j for kind, j in src if kind == "y")


# The source files each loaded `--system` spec ran (`load_system`), for checkpoint keys.
_SOURCES: dict[str, tuple[str, ...]] = {}
# The classes and functions a loaded spec's module defines, each with the digest of the code it
# was loaded from (`user_source`: stored programs describe them by it).
_USER_CODE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def user_source(obj) -> str | None:
    """The digest of the source a `--system` module defined `obj` (a class or a function)
    from, or None if no loaded spec defined it."""
    try:
        return _USER_CODE.get(obj)
    except TypeError:  # not weakly referable
        return None


def _files_digest(files) -> tuple[str, bool]:
    """SHA-256 of the `files`' paths and contents, and whether every one could be read."""
    import hashlib

    h, readable = hashlib.sha256(), True
    for path in files:
        h.update(path.encode() + b"\0")
        try:
            with open(path, "rb") as fh:
                h.update(fh.read())
        except OSError:
            h.update(b"<unreadable>")
            readable = False
    return h.hexdigest(), readable


def _register_user_code(module, files) -> None:
    digest, readable = _files_digest(files)
    if not readable:
        return  # unreadable source: nothing of it is described
    for value in vars(module).values():
        if getattr(value, "__module__", None) == module.__name__:
            with contextlib.suppress(TypeError):
                _USER_CODE[value] = digest


def _library_dirs() -> list[str]:
    import site
    import sysconfig

    dirs = {sys.prefix, sys.base_prefix, sys.exec_prefix, sysconfig.get_paths()["stdlib"]}
    dirs.update(site.getsitepackages() if hasattr(site, "getsitepackages") else ())
    dirs.add(site.getusersitepackages())
    dirs.add(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # jaxosc itself
    return [os.path.abspath(d) + os.sep for d in dirs if d]


def _user_files(module, imported) -> tuple[str, ...]:
    """The source of `module` and of the `imported` modules (names) that are not Python's,
    an installed package's or jaxosc's own."""
    library = _library_dirs()
    files = {getattr(module, "__file__", None)}
    files.update(getattr(sys.modules.get(name), "__file__", None) for name in imported)
    files = {os.path.abspath(f) for f in files if f}
    return tuple(sorted(f for f in files if not any(f.startswith(d) for d in library)))


def system_source_digest(spec: str) -> str:
    """SHA-256 of every source file the `--system` `spec` runs: its file or module and each
    module outside the standard library, site-packages and jaxosc that loading it imported (a
    checkpoint made with other code is then never resumed)."""
    if str(spec) not in _SOURCES:
        load_system(spec)
    return _files_digest(_SOURCES[str(spec)])[0]


def load_system(spec: str) -> System:
    """A `System` from `"FILE.py:NAME"` or `"package.module:NAME"` (a class or an instance).

    Checks that it is a `System` whose vector field returns `dim` finite arrays of the state's
    shape at the default parameters; `InputError` (one line) otherwise.
    """
    import importlib
    import importlib.util
    import os

    target, sep, name = str(spec).rpartition(":")
    if not sep or not target or not name:
        raise InputError(f"system {spec!r}: expected FILE.py:NAME or package.module:NAME")
    before = set(sys.modules)
    try:
        if target.endswith(".py") or os.sep in target:
            if not os.path.isfile(target):
                raise InputError(f"system {spec!r}: no such file {target!r}")
            mod_name = "_jaxosc_system_" + os.path.splitext(os.path.basename(target))[0]
            loader = importlib.util.spec_from_file_location(mod_name, target)
            module = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(module)
        else:
            module = importlib.import_module(target)
    except InputError:
        raise
    except SyntaxError as err:
        raise InputError(
            f"system {spec!r}: syntax error in {target!r} line {err.lineno}: {err.msg}"
        ) from None
    except Exception as err:  # an import that fails for any reason is bad input here
        raise InputError(
            f"system {spec!r}: cannot load {target!r}: {type(err).__name__}: "
            f"{str(err).splitlines()[0] if str(err) else ''}"
        ) from None
    _SOURCES[str(spec)] = _user_files(module, set(sys.modules) - before)
    _register_user_code(module, _SOURCES[str(spec)])
    if not hasattr(module, name):
        raise InputError(f"system {spec!r}: {target!r} defines no {name!r}")
    obj = getattr(module, name)
    try:
        system = obj() if isinstance(obj, type) else obj
    except Exception as err:
        raise InputError(f"system {spec!r}: cannot instantiate {name}: {err}") from None
    if not isinstance(system, System):
        raise InputError(f"system {spec!r}: {name} is not a jaxosc System")
    return validate_system(system)


def _probe(system, params):
    """The vector field and one tangent on a batch of 3 states, the period and the forcing
    rate, as `validate_system` checks them."""
    y = tuple(jnp.full((3,), 0.1 * (i + 1)) for i in range(system.dim))
    forcing = (jnp.full((3,), 0.6), jnp.full((3,), 0.8))
    dy = system.vector_field(params, y, forcing)
    _, dts, _ = system.tangent(params, y, forcing, [tuple(jnp.ones((3,)) for _ in y)])
    return dy, dts, system.period(params), system.forcing_rate(params)


_PROBE = eqx.filter_jit(_probe)  # the System static (no array fields): one trace per System


def validate_system(system: System) -> System:
    """Evaluate `system` once at its default parameters on a small batch; `InputError` if the
    vector field, period or tangent does not have the right shapes or is not finite."""
    label = type(system).__name__
    try:
        n = system.dim
        if n < 1 or len(set(system.names)) != n:
            raise InputError(f"{label}: names must be {n or 'some'} distinct component names")
        params = system.check(system.default_params())
        # one compiled probe (each eager operation on the user's field would be a program)
        dy, dts, T, nu = (
            np.asarray(a) if hasattr(a, "shape") else a for a in _PROBE(system, params)
        )
        if not isinstance(dy, (tuple, list)) or len(dy) != n:
            raise InputError(f"{label}.vector_field must return a tuple of {n} arrays")
        dy = [np.asarray(d) for d in dy]
        if any(jnp.broadcast_shapes(d.shape, (3,)) != (3,) for d in dy):
            raise InputError(f"{label}.vector_field must return arrays of the state's shape")
        if not all(bool(np.all(np.isfinite(d))) for d in dy):
            raise InputError(f"{label}.vector_field is not finite at the default parameters")
        if len(dts) != 1 or len(dts[0]) != n:
            raise InputError(f"{label}.tangent must return one tuple of {n} arrays per tangent")
        T, nu = float(T), float(nu)
        if not (math.isfinite(T) and T > 0 and math.isfinite(nu)):
            raise InputError(f"{label}: the forcing period must be positive and finite")
        cycles = nu * T / (2 * math.pi)
        if abs(cycles - round(cycles)) > 1e-9 * max(1.0, abs(cycles)):
            raise InputError(f"{label}: forcing_rate * period must be a multiple of 2 pi")
        for c, comp in system.maxima:
            if not 0 <= c < n or (comp is not None and not 0 <= comp < n):
                raise InputError(f"{label}: maxima names a component outside 0..{n - 1}")
        if system.initial_state is not None:
            system.check_state(system.initial_state, f"{label}.initial_state")
        if system.frequency_range is not None:
            lo, hi = (float(v) for v in system.frequency_range)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(f"{label}.frequency_range must be finite with lo < hi")
        for sym in system.symmetries:
            if not isinstance(sym, Symmetry):
                raise InputError(f"{label}.symmetry must be a jaxosc Symmetry (or a tuple)")
            sym.validate(n, f"{label}.symmetry")
            err = symmetry_error(system, params, sym)
            if not err <= 1e-9:
                raise InputError(
                    f"{label}.symmetry does not hold at the default parameters: "
                    f"R f(t, y) - f(t + sT, R y) = {err:.3g}"
                )
    except InputError:
        raise
    except Exception as err:
        msg = str(err).splitlines()[0] if str(err) else ""
        raise InputError(
            f"{label} fails at its default parameters: {type(err).__name__}: {msg}"
        ) from None
    return system


def symmetry_error(system: System, params, sym: Symmetry, samples: int = 8) -> float:
    r"""$\max|R f(t, y) - f(t + sT, Ry)|$ relative to $\max|f|$ over a few states and times:
    0 (to round-off) where `sym` is a symmetry of `system` at `params` (unbatched)."""
    n = system.dim
    R = sym.matrix(n)
    rng = np.random.default_rng(7)
    y = rng.uniform(-1.5, 1.5, (samples, n))
    T = float(system.period(params))
    t = rng.uniform(0.0, T, samples)
    f = np.asarray(system.field(jnp.asarray(t), jnp.asarray(y), params))
    g = np.asarray(system.field(jnp.asarray(t + sym.shift * T), jnp.asarray(y @ R.T), params))
    scale = max(1.0, float(np.max(np.abs(f))))
    err = float(np.max(np.abs(f @ R.T - g))) / scale
    return err if math.isfinite(err) else math.inf


def symmetries_at(system: System, params, tol: float = 1e-9) -> tuple:
    """The symmetries of `system` that hold at `params` (unbatched)."""
    return tuple(s for s in system.symmetries if symmetry_error(system, params, s) <= tol)

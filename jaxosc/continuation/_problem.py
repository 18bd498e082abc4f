r"""The problem protocol of the continuation core.

A problem is a curve of roots $R(x, v; p) = 0$, $x \in \mathbb{R}^n$, of one swept parameter
$v$ (the *value*, chosen by a lens `where=lambda p: p.omega`). The core
(`continue_branch`) sees the unknowns $X = (x, v)$ and asks the problem only for:

- `residual(x, value, params)` → `(n,)`;
- `correct(Xp, normal, params)` → `(X, ok, iterations, J)`: Newton on
  $\{R(X) = 0,\ n\cdot(X - X_p) = 0\}$; the default is optimistix Newton on `residual` with
  its `jax.jacfwd` Jacobian. `J` is the problem's *linearisation* at the corrected point,
  whatever it needs later (equilibria: $DF$ `(n, n+1)`; orbits: the monodromy with its
  parameter column $[M, \partial_v\varphi]$);
- `extended(J)` → $DR = [\partial_x R,\ \partial_v R]$ `(n, n+1)` (tangent, branch switching);
- `stable(J)` (bool), `spectrum(J)` (eigenvalues / multipliers, host), `test_functions(J, t)`
  `(m,)` with `test_kinds` naming them, and `special_point(j, X, t, J, ta, tb, index)`, which
  turns a located zero of test `j` into a `SpecialPoint` (its kind, condition residual) or
  rejects it (a neutral saddle, say).

`compiled = True` says `residual`, `stable` and `test_functions` are traceable: the core
then runs its attempts as a compiled `lax.scan` (equilibria of the CxA slow flow). A problem
whose stability needs host eigenvalues (periodic orbits: Floquet multipliers) sets it False and
runs the core's host loop; both share the step control (`Settings`), the one root search
(`_special.illinois`) and the special-point type. A compiled problem's `compiler_options`
(pairs `(name, value)`, default none) are the XLA options of its compiled steps on CPU
(`problem_jit`): `SMALL_STATE_OPTIONS` for a handful of unknowns, where compiling costs far
more than running.

Two problems are here: `EquilibriumProblem` (steady states of $z' = F(z; v)$, e.g. the CxA
slow flow of `averaging/`) and the periodic-orbit problem of `orbits/_continuation.py`
(residual $\varphi_{kT}(y_0) - y_0$, the monodromy as Jacobian, Floquet multipliers as
stability). A later problem plugs in the same way: harmonic balance is an `EquilibriumProblem`-
like residual in Fourier coefficients whose `stable`/`spectrum` are Hill's; a two-parameter
curve of special points is a problem whose `residual` is an augmented system (e.g.
$\{F = 0,\ DF\,\phi = 0,\ \ell\cdot\phi = 1\}$ for folds) with the second parameter as value.
"""

import contextlib
import dataclasses
import functools
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ._branch import SpecialPoint
from ._stability import characteristic_polynomial, eigenvalues, hurwitz_minors

# XLA options for the compiled steps of problems with a few unknowns (the CxA slow flow: 4
# amplitudes and ω). Without the CPU fusion emitters and at LLVM -O0 their programs compile in
# a third of the time; they run up to twice as long, milliseconds per call for a handful of
# unknowns. Generated as one LLVM module (no split for parallel code generation, whose cloning
# costs more than it saves on programs this small), they compile in 10 % less time and 8 % less
# CPU time. The results agree to round-off (docs/performance.md).
SMALL_STATE_OPTIONS = (
    ("xla_cpu_use_fusion_emitters", False),
    ("xla_backend_optimization_level", 0),
    ("xla_cpu_parallel_codegen_split_count", 1),
)


def where_omega(p):
    """The default lens: continuation in the forcing frequency ω."""
    return p.omega


def with_value(params, where, value):
    """`params` with the leaf selected by `where` set to `value` (float64 when enabled)."""
    return eqx.tree_at(where, params, jnp.asarray(value, dtype=jnp.result_type(float)))


class AbstractProblem(eqx.Module):
    """The protocol (see the module docstring). Subclasses give `where` (a field: the lens of
    the swept parameter), `residual`, `stable`, `spectrum`, `test_functions` with
    `test_kinds`, `special_point`, and for host problems `end`; the rest has defaults."""

    compiled: ClassVar[bool] = True
    test_kinds: ClassVar[tuple] = ()
    # test functions whose sign flips when the tangent is reversed (None: none)
    odd_tests: ClassVar[tuple | None] = None
    # kinds located by the problem's own extended system (`_special.locate_branch_point`)
    singular_kinds: ClassVar[tuple] = ()
    amplitude_map = None  # optional: states -> amplitudes (`Branch.amplitude`)
    # points per batched linearisation when a branch is finished (large residuals: fewer)
    jacobian_batch: ClassVar[int] = 512
    # XLA options `(name, value)` of the problem's compiled steps (on CPU), e.g.
    # `SMALL_STATE_OPTIONS`; () for XLA's defaults
    compiler_options = ()

    def residual(self, x, value, params):
        """$R(x, v)$, `(n,)`."""
        raise NotImplementedError

    def stable(self, J):
        """Whether the point with linearisation `J` is stable (traceable if `compiled`)."""
        raise NotImplementedError

    def spectrum(self, J):
        """Eigenvalues or multipliers at `J` (host NumPy; `J` may carry batch axes)."""
        raise NotImplementedError

    def test_functions(self, J, t):
        """The test functions `(m,)` at `J` with tangent `t` (traceable if `compiled`)."""
        raise NotImplementedError

    def special_point(self, j, X, t, J, ta, tb, index, period=1):
        """A located zero of test `j` at `X` as a `SpecialPoint`, or None (not one)."""
        raise NotImplementedError

    def end(self, previous, new, start, h, count):
        """Host problems: why a side ends after accepting `new`, or None to go on."""
        raise NotImplementedError

    def H(self, X, params):
        """The residual as a function of $X = (x, v)$."""
        return self.residual(X[:-1], X[-1], params)

    def linearise(self, X, params):
        """$J$ at `X` (default: $DR$ by `jax.jacfwd`)."""
        return jax.jacfwd(self.H)(X, params)

    def extended(self, J):
        return J

    def correct(self, Xp, normal, params, settings):
        """Newton on $\\{R(X) = 0, n\\cdot(X - X_p) = 0\\}$; `(X, ok, iterations, J)`."""
        # a module-level residual with the plane as arguments: every compiled step that
        # corrects (`_project`, the attempts of `_chunk`) reuses one traced Newton solve
        solver = optx.Newton(rtol=settings.rtol, atol=settings.atol, linear_solver=lx.LU())
        sol = optx.root_find(
            _Corrector(self),
            solver,
            Xp,
            (params, normal, Xp),
            max_steps=settings.max_newton,
            throw=False,
        )
        X = sol.value
        ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(X))
        return X, ok, sol.stats["num_steps"], self.linearise(X, params)


class EquilibriumProblem(AbstractProblem):
    r"""Equilibria of $z' = F(z; v)$: residual $F$, stability and test functions of
    $\partial F/\partial z$ (traceable: the compiled path).

    Test functions: fold $t_v$ (the value component of the tangent); branch point
    $\det\begin{pmatrix}DF\\ t^T\end{pmatrix}$ (vanishes where the null space of $DF$ is
    two-dimensional, not at folds); Hopf $\Delta_{n-1}$ of the Hurwitz matrix (two eigenvalues
    with zero sum; kept only for a pair $\pm i\beta$, not a neutral saddle $\pm r$). Branch
    points are located by Newton on Moore's extended system (`_special.locate_branch_point`).

    **Fields:** `flow` $F(z, \text{params})$ (hashable: a static argument of the compiled
    steps); `where` (the lens of the swept parameter); `amplitude_map` (optional: states →
    amplitudes, e.g. the CxA $a_j = 2|A_j|$); `compiler_options` (XLA options of the compiled
    steps on CPU, pairs `(name, value)`: `SMALL_STATE_OPTIONS` for a few unknowns).
    """

    flow: Callable = eqx.field(static=True)
    where: Callable = eqx.field(static=True, default=where_omega)
    amplitude_map: Callable | None = eqx.field(static=True, default=None)
    compiler_options: tuple = eqx.field(static=True, default=())

    compiled: ClassVar[bool] = True
    test_kinds: ClassVar[tuple] = ("fold", "branch_point", "hopf")
    # test functions whose sign flips when the tangent is reversed
    odd_tests: ClassVar[tuple] = (True, True, False)
    singular_kinds: ClassVar[tuple] = ("branch_point",)

    def residual(self, x, value, params):
        return self.flow(x, with_value(params, self.where, value))

    def linearise(self, X, params):
        """$DF$ `(n, n+1)` by `jax.jacfwd`, traced once for all compiled steps (`_jacobian`)."""
        return _jacobian(self, X, params)

    def stable(self, J):
        n = J.shape[-2]
        return jnp.all(hurwitz_minors(characteristic_polynomial(J[..., :n])) > 0, axis=-1)

    def test_functions(self, J, t):
        n = J.shape[0]
        minors = hurwitz_minors(characteristic_polynomial(J[:, :n]))
        bp = jnp.linalg.det(jnp.concatenate([J, t[None, :]], axis=0))
        return jnp.stack([t[-1], bp, minors[-2]])

    def spectrum(self, J):
        J = np.asarray(J)
        return eigenvalues(J[..., : J.shape[-2]])

    def special_point(self, j, X, t, J, ta, tb, index, period=1):
        kind = self.test_kinds[j]
        J = np.asarray(J)
        Jz = J[:, : J.shape[0]]
        ev = eigenvalues(Jz)
        beta = np.nan
        if kind == "hopf":
            l1, l2 = hopf_pair(ev)
            if min(abs(l1.imag), abs(l2.imag)) < 1e-8 * (1 + np.max(np.abs(ev))):
                return None  # neutral saddle
            check, beta = float(max(abs(l1.real), abs(l2.real))), float(abs(l1.imag))
        else:
            check = singular_ratio(Jz)
        return SpecialPoint(
            kind=kind,
            value=float(X[-1]),
            state=X[:-1],
            tangent=t,
            eigenvalues=ev,
            check=check,
            beta=beta,
            index=index,
            jacobian=J,
            amplitude_of=self.amplitude_map,
        )


def keep_compiled():
    """A context in which every program compiled is written to the persistent compilation
    cache (when one is enabled), however fast it compiled.

    With `SMALL_STATE_OPTIONS` the compiled steps of a small problem take 0.1–0.5 s each to
    compile, below the cache's usual threshold, but only milliseconds to load.
    """
    try:
        from jax._src.config import persistent_cache_min_compile_time_secs
    except ImportError:  # pragma: no cover - another JAX layout: the cache's own threshold
        return contextlib.nullcontext()
    return persistent_cache_min_compile_time_secs(0.0)


@functools.cache
def _jitted(fn, options: tuple, backend: str, static_argnames: tuple, static_argnums: tuple):
    from .._stored import stored_jit

    return stored_jit(
        fn,
        options if backend == "cpu" else (),
        static_argnames=static_argnames,
        static_argnums=static_argnums,
    )


def jit_with_options(fn, options: tuple = (), *, static_argnames=(), static_argnums=()):
    """`jax.jit(fn)` compiled with the XLA `options` (pairs `(name, value)`) on CPU, cached per
    function and options; with options, its programs are kept on disk however fast they
    compile (`keep_compiled`)."""
    jitted = _jitted(
        fn, tuple(options), jax.default_backend(), tuple(static_argnames), tuple(static_argnums)
    )
    if not options:
        return jitted

    @functools.wraps(fn)
    def call(*args, **kwargs):
        with keep_compiled():
            return jitted(*args, **kwargs)

    call.lower = jitted.lower
    return call


def problem_jit(*static_argnames):
    """`jax.jit` of a function of a keyword argument `problem` (static, with `static_argnames`),
    compiled with the problem's `compiler_options` on CPU: one compiled function per set of
    options, so problems with and without options share the code and neither retraces."""
    names = ("problem", *static_argnames)

    def wrap(fn):
        def jitted(problem):
            options = tuple(getattr(problem, "compiler_options", ()))
            return jit_with_options(fn, options, static_argnames=names)

        @functools.wraps(fn)
        def call(*args, problem, **kwargs):
            return jitted(problem)(*args, problem=problem, **kwargs)

        call.lower = lambda *args, problem, **kwargs: jitted(problem).lower(
            *args, problem=problem, **kwargs
        )
        return call

    return wrap


class _Corrector(eqx.Module):
    r"""$\{R(X) = 0,\ n\cdot(X - X_p) = 0\}$ with `args = (params, n, X_p)`."""

    problem: AbstractProblem = eqx.field(static=True)

    def __call__(self, X, args):
        params, normal, Xp = args
        return jnp.concatenate([self.problem.H(X, params), jnp.dot(normal, X - Xp)[None]])


@functools.partial(jax.jit, static_argnums=0)
def _jacobian(problem, X, params):
    """`jax.jacfwd` of the residual; nested in the compiled steps, its trace is shared."""
    return jax.jacfwd(problem.H)(X, params)


def hopf_pair(ev):
    """The pair of eigenvalues `ev` with the smallest |sum|."""
    n = len(ev)
    _, i, j = min((abs(ev[i] + ev[j]), i, j) for i in range(n) for j in range(i + 1, n))
    return ev[i], ev[j]


def singular_ratio(J) -> float:
    sv = np.linalg.svd(J, compute_uv=False)
    return float(sv[-1] / sv[0])


def as_problem(problem, where=None) -> AbstractProblem:
    """A problem as given, or a flow $F(z, \\text{params})$ as an `EquilibriumProblem`."""
    if isinstance(problem, AbstractProblem):
        return problem if where is None else dataclasses.replace(problem, where=where)
    return EquilibriumProblem(flow=problem, where=where_omega if where is None else where)

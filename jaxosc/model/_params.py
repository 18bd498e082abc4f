"""Dimensional (Table 1) and non-dimensional (Table 2, Eq. pr0) parameters of the oscillator."""

import dataclasses
import math
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._errors import InputError

FrictionLaw = Literal["smooth", "tanh", "none"]
SpringLaw = Literal["poly", "rational"]
FRICTION_LAWS = ("smooth", "tanh", "none")
SPRING_LAWS = ("poly", "rational")

# Names a user may override with `--set NAME=VALUE` (the numeric fields of `Params`).
PARAM_NAMES = (
    "omega",
    "mu",
    "p",
    "q",
    "kappa13",
    "kappa15",
    "kappa21",
    "kappa23",
    "kappa25",
    "zeta1",
    "zeta2",
    "sigma1",
    "sigma2",
    "alpha",
)
CASES = ("A", "B")


def _f(x: ArrayLike) -> Array:
    # Strongly typed float leaves: weak types would recompile on every new Python scalar.
    if isinstance(x, jax.core.Tracer):
        return jnp.asarray(x, dtype=float)
    if np.iscomplexobj(x) or isinstance(x, (str, bytes)):
        raise InputError(f"parameters must be real numbers, got {_plain(x)}")
    try:  # through the host: a conversion on the device would be one more compiled program
        return jax.device_put(np.asarray(x, dtype=jax.dtypes.canonicalize_dtype(float)))
    except (TypeError, ValueError):
        raise InputError(f"parameters must be real numbers, got {_plain(x)}") from None


def _plain(x) -> str:
    text = repr(x.tolist() if isinstance(x, np.ndarray) else x)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_concrete(tree) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


class _Replaceable(eqx.Module):
    def replace(self, **changes):
        """Return a copy with some fields changed (converters and checks applied)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise InputError(
                f"unknown parameter name {unknown[0]!r}; known: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)


class Params(_Replaceable):
    r"""Non-dimensional parameters of Eqs. (ndeqs), plus the forcing frequency $\omega$.

    $$u_1'' + 2\zeta_1 u_1' + \sigma_1 f(\alpha u_1') + (p + q\cos 2\omega\tau)(u_1 - u_2)
      + (1-p)u_1 + \kappa_{13}u_1^3 + \kappa_{15}u_1^5 = 0,$$
    $$u_2'' + 2\zeta_2 u_2' + \sigma_2 f(\alpha u_2') + \mu(p + q\cos 2\omega\tau)(u_2 - u_1)
      + \kappa_{21}u_2 + \kappa_{23}u_2^3 + \kappa_{25}u_2^5 = 0.$$

    Every numeric field is an array leaf, so a `Params` whose leaves have a leading batch axis
    describes a batch of systems (`vmap`, `grad` and the batched integrators accept it).

    **Fields:**

    - `omega`: forcing frequency $\omega = \Omega/\omega_n$; excitation period $T = 2\pi/\omega$.
    - `mu`: mass ratio $m_1/m_2$.
    - `p`, `q`: mean and modulation of the beam stiffness (Eq. pr0); $\kappa_{11} = 1 - p$.
    - `kappa13`, `kappa15`, `kappa21`, `kappa23`, `kappa25`: magnetic spring coefficients.
    - `zeta1`, `zeta2`: viscous damping ratios.
    - `sigma1`, `sigma2`: dry-friction levels.
    - `alpha`: smoothing constant of the friction law (paper: $10^3$).
    - `magnet_f1`, `magnet_f2`, `magnet_d`: the rational magnet model (Eq. 3.2b) in
      non-dimensional form, used when `spring="rational"`: $g_i(u) = F_i[(1 + D(1-u))^{-4}
      - (1 + D(1+u))^{-4}]$ with $F_i = F_{M0}/(m_i\omega_n^2\delta_1)$, $D = d\,\delta_1$.
    - `friction`: friction law, `"smooth"` ($x/\sqrt{x^2+1}$, the paper's), `"tanh"` or `"none"`.
    - `spring`: `"poly"` (Eq. 3.2a, the paper's) or `"rational"` (Eq. 3.2b).
    """

    omega: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.0)
    mu: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.0)
    p: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    q: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    kappa13: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    kappa15: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    kappa21: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.0)
    kappa23: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    kappa25: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    zeta1: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    zeta2: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    sigma1: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    sigma2: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    alpha: Float[Array, "*batch"] = eqx.field(converter=_f, default=1e3)
    magnet_f1: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    magnet_f2: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.0)
    magnet_d: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.0)
    friction: FrictionLaw = eqx.field(static=True, default="smooth")
    spring: SpringLaw = eqx.field(static=True, default="poly")

    def __check_init__(self):
        if self.friction not in FRICTION_LAWS:
            raise InputError(
                f"unknown friction law {self.friction!r}; choose one of {FRICTION_LAWS}"
            )
        if self.spring not in SPRING_LAWS:
            raise InputError(f"unknown spring law {self.spring!r}; choose one of {SPRING_LAWS}")

    @property
    def kappa11(self) -> Array:
        """Linear magnetic stiffness of cart 1, $\\kappa_{11} = 1 - p$ (by the choice of ωn)."""
        return 1.0 - self.p

    def without_friction(self) -> "Params":
        """The same system with $\\sigma_1 = \\sigma_2 = 0$."""
        return self.replace(sigma1=jnp.zeros_like(self.sigma1), sigma2=jnp.zeros_like(self.sigma2))

    def check(self) -> "Params":
        """Validate physical sense: finite; $\\mu, \\omega, \\alpha > 0$; $\\zeta, \\sigma \\ge 0$.

        Returns `self`; raises `InputError` naming the first bad field. Skipped under tracing.
        """
        if not _is_concrete(self):
            return self
        for name in PARAM_NAMES + ("magnet_f1", "magnet_f2", "magnet_d"):
            value = np.asarray(getattr(self, name))
            if not np.all(np.isfinite(value)):
                raise InputError(f"parameter {name} must be finite, got {_show(value)}")
        for name in ("mu", "omega", "alpha"):
            value = np.asarray(getattr(self, name))
            if np.any(value <= 0):
                raise InputError(f"parameter {name} must be positive, got {_show(value)}")
        for name in ("zeta1", "zeta2", "sigma1", "sigma2"):
            value = np.asarray(getattr(self, name))
            if np.any(value < 0):
                raise InputError(f"parameter {name} must be non-negative, got {_show(value)}")
        if self.spring == "rational" and np.any(np.asarray(self.magnet_d) <= 0):
            raise InputError("parameter magnet_d must be positive for the rational spring law")
        return self

    def to_dict(self) -> dict:
        """Plain-Python view (floats or lists) of every field, for JSON and data files."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value if isinstance(value, str) else np.asarray(value).tolist()
        out["kappa11"] = (1.0 - np.asarray(self.p)).tolist()  # kappa11, on the host
        return out


class PhysicalParams(_Replaceable):
    r"""Dimensional parameters of Eq. (equ1) in SI units (the paper's Table 1).

    **Fields:** `m1`, `m2` (kg); `k_xi`, `k_eta` (N/m, the beam's two principal stiffnesses);
    `delta1` (m, magnet gap); `F_MO` (N), `d` (1/m; the paper prints m⁻⁴) of the rational magnet
    model; `k11`, `k13`, `k15`, `k21`, `k23`, `k25` (N/m, N/m³, N/m⁵); `c1`, `c2` (N·s/m);
    `T1`, `T2` (N, Coulomb friction levels); `alpha` (friction smoothing, applied to the
    non-dimensional velocity as in the paper).
    """

    m1: Float[Array, "*batch"] = eqx.field(converter=_f)
    m2: Float[Array, "*batch"] = eqx.field(converter=_f)
    k_xi: Float[Array, "*batch"] = eqx.field(converter=_f, default=4336.0)
    k_eta: Float[Array, "*batch"] = eqx.field(converter=_f, default=271.0)
    delta1: Float[Array, "*batch"] = eqx.field(converter=_f, default=0.02)
    F_MO: Float[Array, "*batch"] = eqx.field(converter=_f, default=401.0)
    d: Float[Array, "*batch"] = eqx.field(converter=_f, default=46.63)
    k11: Float[Array, "*batch"] = eqx.field(converter=_f, default=6.0e3)
    k13: Float[Array, "*batch"] = eqx.field(converter=_f, default=7.12e6)
    k15: Float[Array, "*batch"] = eqx.field(converter=_f, default=6.70e10)
    k21: Float[Array, "*batch"] = eqx.field(converter=_f, default=6.0e3)
    k23: Float[Array, "*batch"] = eqx.field(converter=_f, default=7.12e6)
    k25: Float[Array, "*batch"] = eqx.field(converter=_f, default=6.70e10)
    c1: Float[Array, "*batch"] = eqx.field(converter=_f, default=16.48)
    c2: Float[Array, "*batch"] = eqx.field(converter=_f, default=16.48)
    T1: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.512)
    T2: Float[Array, "*batch"] = eqx.field(converter=_f, default=1.512)
    alpha: Float[Array, "*batch"] = eqx.field(converter=_f, default=1e3)

    # Table 1 ties these symbols across the two carts (k13 = k23, ...); `set_tied` uses this.
    TIED = {
        "k11": ("k11", "k21"),
        "k13": ("k13", "k23"),
        "k15": ("k15", "k25"),
        "c": ("c1", "c2"),
        "T": ("T1", "T2"),
    }

    def set_tied(self, **changes) -> "PhysicalParams":
        """Like `replace`, but the Table 1 names `k11, k13, k15, c, T` set both carts at once."""
        expanded = {}
        for name, value in changes.items():
            for field_name in self.TIED.get(name, (name,)):
                expanded[field_name] = value
        return self.replace(**expanded)

    @property
    def omega_n(self) -> Array:
        r"""$\omega_n = \sqrt{((k_\xi + k_\eta)/2 + k_{11})/m_1}$ in rad/s (Eq. 3.2aa)."""
        return _natural_frequency(self.k_xi, self.k_eta, self.k11, self.m1, jnp.sqrt)

    def check(self) -> "PhysicalParams":
        """Validate physical sense; returns `self` or raises `InputError`. Skipped under tracing."""
        if not _is_concrete(self):
            return self
        for f in dataclasses.fields(self):
            value = np.asarray(getattr(self, f.name))
            if not np.all(np.isfinite(value)):
                raise InputError(f"physical parameter {f.name} must be finite, got {_show(value)}")
        for name in ("m1", "m2", "delta1", "d", "alpha"):
            value = np.asarray(getattr(self, name))
            if np.any(value <= 0):
                raise InputError(f"physical parameter {name} must be positive, got {_show(value)}")
        for name in ("k_xi", "k_eta", "F_MO", "c1", "c2", "T1", "T2"):
            value = np.asarray(getattr(self, name))
            if np.any(value < 0):
                raise InputError(
                    f"physical parameter {name} must be non-negative, got {_show(value)}"
                )
        if np.any(np.asarray(0.5 * (self.k_xi + self.k_eta) + self.k11) <= 0):
            raise InputError("(k_xi + k_eta)/2 + k11 must be positive (it defines omega_n)")
        return self

    def to_dict(self) -> dict:
        return {
            f.name: np.asarray(getattr(self, f.name)).tolist() for f in dataclasses.fields(self)
        }


def _show(value) -> str:
    value = np.asarray(value)
    return repr(float(value)) if value.ndim == 0 else f"array with values {value.ravel()[:4]}"


def _check_case(case: str) -> str:
    key = str(case).strip().upper()
    if key not in CASES:
        raise InputError(f"unknown case {case!r}; choose A or B")
    return key


def physical_case(case: str = "A") -> PhysicalParams:
    """The printed Table 1 parameters of case A ($m_1$ = 4.55 kg) or B ($m_1 = m_2$ = 8.72 kg)."""
    key = _check_case(case)
    return PhysicalParams(m1=4.55 if key == "A" else 8.72, m2=8.72)


def to_nondimensional(
    phys: PhysicalParams,
    omega: ArrayLike = 1.0,
    friction: FrictionLaw = "smooth",
    spring: SpringLaw = "poly",
) -> Params:
    r"""Non-dimensional parameters from dimensional ones (Eq. pr0).

    $\zeta_i = c_i/(2m_i\omega_n)$, $\sigma_i = T_i/(m_i\omega_n^2\delta_1)$,
    $p = (k_\xi + k_\eta)/(2m_1\omega_n^2)$, $q = (k_\xi - k_\eta)/(2m_1\omega_n^2)$,
    $\kappa_{ij} = \delta_1^{j-1}k_{ij}/(m_i\omega_n^2)$, $\mu = m_1/m_2$.

    **Arguments:** `phys` (SI), `omega` ($\Omega/\omega_n$), the friction and spring laws.

    **Returns:** a `Params`. Differentiable in `phys`.
    """
    if not isinstance(phys, PhysicalParams):
        raise InputError(
            f"to_nondimensional needs a PhysicalParams (e.g. jaxosc.physical_case('A')), got "
            f"{type(phys).__name__}"
        )
    if _is_concrete(phys):
        # A handful of scalars: host arithmetic, the same IEEE operations without compiling a
        # program for each of them.
        values = {f.name: np.asarray(getattr(phys, f.name)) for f in dataclasses.fields(phys)}
        sqrt = np.sqrt
    else:
        values = {f.name: getattr(phys, f.name) for f in dataclasses.fields(phys)}
        sqrt = jnp.sqrt
    return Params(
        omega=omega,
        **_nondimensional(values, sqrt),
        friction=friction,
        spring=spring,
    )


def _natural_frequency(k_xi, k_eta, k11, m1, sqrt):
    r"""$\omega_n = \sqrt{((k_\xi + k_\eta)/2 + k_{11})/m_1}$ (Eq. 3.2aa)."""
    return sqrt((0.5 * (k_xi + k_eta) + k11) / m1)


def _nondimensional(ph: dict, sqrt) -> dict:
    """The fields of Eq. (pr0) from the dimensional values `ph` (NumPy or JAX, with `sqrt`)."""
    wn = _natural_frequency(ph["k_xi"], ph["k_eta"], ph["k11"], ph["m1"], sqrt)
    wn2 = wn * wn
    m1w, m2w = ph["m1"] * wn2, ph["m2"] * wn2
    dl = ph["delta1"]
    dl2 = dl * dl
    dl4 = dl2 * dl2
    return dict(
        mu=ph["m1"] / ph["m2"],
        p=0.5 * (ph["k_xi"] + ph["k_eta"]) / m1w,
        q=0.5 * (ph["k_xi"] - ph["k_eta"]) / m1w,
        kappa13=dl2 * ph["k13"] / m1w,
        kappa15=dl4 * ph["k15"] / m1w,
        kappa21=ph["k21"] / m2w,
        kappa23=dl2 * ph["k23"] / m2w,
        kappa25=dl4 * ph["k25"] / m2w,
        zeta1=ph["c1"] / (2 * ph["m1"] * wn),
        zeta2=ph["c2"] / (2 * ph["m2"] * wn),
        sigma1=ph["T1"] / (m1w * dl),
        sigma2=ph["T2"] / (m2w * dl),
        alpha=ph["alpha"],
        magnet_f1=ph["F_MO"] / (m1w * dl),
        magnet_f2=ph["F_MO"] / (m2w * dl),
        magnet_d=ph["d"] * dl,
    )


def case_params(
    case: str = "A",
    omega: float = 1.0,
    friction: bool = True,
    spring: SpringLaw = "poly",
    friction_law: FrictionLaw = "smooth",
) -> Params:
    """Non-dimensional parameters of the paper's case A or B (from the printed Table 1).

    **Arguments:**

    - `case`: `"A"` ($m_1$ = 4.55 kg, $m_2$ = 8.72 kg) or `"B"` ($m_1 = m_2$ = 8.72 kg).
    - `omega`: forcing frequency $\\omega$.
    - `friction`: `False` sets $\\sigma_1 = \\sigma_2 = 0$.
    - `spring`: `"poly"` (fitted quintic, the paper's) or `"rational"` (the magnet model itself).
    - `friction_law`: `"smooth"` (paper), `"tanh"` or `"none"`.

    **Returns:** a validated `Params`.
    """
    params = to_nondimensional(physical_case(case), omega, friction=friction_law, spring=spring)
    if not friction:
        params = params.without_friction()
    return params.check()


def apply_overrides(params: Params, overrides: dict[str, float]) -> Params:
    """Apply `{name: value}` overrides of the non-dimensional parameters, validated."""
    for name in overrides:
        if name not in PARAM_NAMES:
            raise InputError(f"unknown parameter name {name!r}; known: {', '.join(PARAM_NAMES)}")
    for name, value in overrides.items():
        if not math.isfinite(float(value)):
            raise InputError(f"parameter {name} must be finite, got {value!r}")
    return params.replace(**{k: float(v) for k, v in overrides.items()}).check()

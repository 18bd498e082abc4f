"""The System and its parameters from the command line: `--system`, `--case`, `--set`, `--ic`
and the oscillator-only flags, turned into a `System` and `Params`, and the texts and defaults
that depend on which System runs."""

import numpy as np

from .._errors import InputError
from ..model._cases import CASE_STATE
from ._parsing import parse_assignments, parse_float, parse_set


def parse_ic(text, default=None, system=None) -> np.ndarray:
    """`"u1,v1,u2,v2"` → a finite array of 4 floats (or `default` when `text` is None); with a
    foreign `system` its `dim` components, default zeros (`default` is the oscillator's)."""
    names = ("u1", "v1", "u2", "v2") if system is None else system.names
    if system is not None and not _is_oscillator(system) and text is None:
        if system.initial_state is not None:
            return np.asarray(system.initial_state, dtype=float)
        return np.zeros(len(names))
    if text is None:
        return None if default is None else np.asarray(default, dtype=float)
    parts = [p for p in str(text).replace(" ", "").split(",")]
    if len(parts) != len(names) or any(p == "" for p in parts):
        raise InputError(
            f"--ic expects {len(names)} comma-separated numbers {','.join(names)}, got {text!r}"
        )
    return np.array([parse_float(p, "--ic component") for p in parts])


def _is_oscillator(system) -> bool:
    from ..model._oscillator import OSCILLATOR

    return system == OSCILLATOR


def system_from_args(args):
    """The `System` named by `--system` (loaded once), or the paper's oscillator."""
    from ..model._oscillator import OSCILLATOR
    from ..model._system import load_system

    spec = getattr(args, "system", None)
    if spec is None:
        return OSCILLATOR
    if not hasattr(args, "_system"):
        try:
            args._system = load_system(spec)
        except InputError as err:  # the library names the spec; the command names its flag
            text, prefix = str(err), f"system {spec!r}: "
            if not text.startswith(prefix):
                raise
            raise InputError(f"--system: {text[len(prefix) :]}") from None
    return args._system


def foreign_system(args, refuse=()):
    """The `--system` given (or `None`): the oscillator-only flags (`--case`, `--no-friction`,
    `--spring`, `--friction-law`, and the command's own `refuse` pairs `(flag, given)`) are
    refused with exit 2 for it."""
    system = system_from_args(args)
    if _is_oscillator(system):
        return None
    checks = (
        ("--case", args.case.upper() != "A"),
        ("--no-friction", args.no_friction),
        ("--spring", args.spring != "poly"),
        ("--friction-law", args.friction_law != "smooth"),
        *refuse,
    )
    for flag, given in checks:
        if given:
            raise InputError(
                f"{flag} applies to the paper's oscillator, not to --system {args.system}"
            )
    return system


def context(system, case, value) -> str:
    """`"case A, omega = 1.15"` for the oscillator, `"<label>, <frequency> = value"` for a
    System of the user's (summaries and titles)."""
    if system is None or _is_oscillator(system):
        return f"case {case}, omega = {value:g}"
    return f"{system.title}, {system.frequency} = {value:g}"


def time_unit(system) -> str:
    """What exponents are per: `"tau"` (the oscillator's time), else the System's time unit
    (`units["t"]`) or `"time"`."""
    if system is None or _is_oscillator(system):
        return "tau"
    return system.unit("t") or "time"


def system_defaults(system) -> dict:
    """The defaults of a System of the user's, as the commands take the paper's
    (`PAPER_DEFAULTS`): `omega_start` its default frequency (inside `frequency_range` when
    given), `omega_down`/`omega_up` its `frequency_range` (None when it gives none) and `ic`
    its `initial_state` (None: zeros)."""
    f = float(system.frequency_of(system.default_params()))
    ic = None if system.initial_state is None else np.asarray(system.initial_state, float)
    if system.frequency_range is None:
        return {"omega_start": f, "omega_down": None, "omega_up": None, "ic": ic}
    lo, hi = (float(v) for v in system.frequency_range)
    return {"omega_start": min(max(f, lo), hi), "omega_down": lo, "omega_up": hi, "ic": ic}


def needs_range(system, flag: str):
    """The one-line error of a command that needs a frequency range the System does not give."""
    return InputError(
        f"{type(system).__name__} gives no frequency_range: give {flag} (the range of "
        f"{system.frequency})"
    )


def wants_plot(args, system=None) -> bool:
    """Whether to draw the figures (not with `--no-plot`). A `system` of the user's gets the
    figures of `plots/_system.py` (labels from its names), the oscillator the paper's."""
    return not args.no_plot


def params_from_args(args, omega: float | None = None):
    """`Params` from `--case`, `--no-friction`, `--spring`, `--friction-law`, `--set` (and ω).

    With `--system`: that system's default parameters, its frequency set to `omega` only when
    the command's `--omega` was given, then `--set` (its `param_names`)."""
    from ..model._params import apply_overrides, case_params

    system = foreign_system(args)
    if system is not None:
        params = system.default_params()
        changes = parse_set(args.set, system.param_names)
        if omega is not None and getattr(args, "omega", None) is not None:
            changes = {system.frequency: omega, **changes}
        return system.check(system.apply_overrides(params, changes))

    params = case_params(
        args.case,
        omega=1.0 if omega is None else omega,
        friction=not args.no_friction,
        spring=args.spring,
        friction_law=args.friction_law,
    )
    overrides = parse_set(args.set)
    if "omega" in overrides and omega is not None:
        # The command sets omega itself (--omega, its range or its default) and names its files
        # after it: a second, silent source of omega would mislabel the results.
        raise InputError(
            f"--set omega={overrides['omega']:g} conflicts with the frequency this "
            f"command takes from its own flags (omega = {omega:g}); use those"
        )
    return apply_overrides(params, overrides)


def name_suffix(args) -> str:
    """What an output file name adds to `<command>_<case>...` so that variants do not overwrite
    each other: `_nofr` with `--no-friction` (the paper's default, with friction, adds nothing)."""
    return "_nofr" if getattr(args, "no_friction", False) else ""


def figure_context(case: str, params, system=None) -> str:
    """What a figure's title says first: `case A, with friction` (or `no friction` where
    sigma1 = sigma2 = 0) for the paper's oscillator, the system's name for another System."""
    if system is not None and not _is_oscillator(system):
        return getattr(system, "title", None) or type(system).__name__
    sigma = (float(np.asarray(params.sigma1)), float(np.asarray(params.sigma2)))
    return f"case {case}, " + ("no friction" if sigma == (0.0, 0.0) else "with friction")


ORBIT_DEFAULT_IC = CASE_STATE


def physical_from_args(args):
    """`PhysicalParams` of `--case` with `--set-physical` overrides (Table 1 names tie carts)."""
    from ..model._params import _check_case, physical_case

    phys = physical_case(_check_case(args.case))
    changes = parse_assignments(args.set_physical, "--set-physical")
    if changes:
        phys = phys.set_tied(**changes)
    return phys.check()


def gradient_request(args, case, system=None):
    """`(names, physical)` of `--gradients NAME[,NAME...]` (None, None without it): names
    checked (non-dimensional `--set` names and physical Table 1 names), and the map that
    builds the command's `Params` from the physical ones (`--set` applied after it). For a
    `system` other than the oscillator (where the command supports it): its `param_names`,
    no physical map."""
    if args.gradients is None:
        return None, None
    from ..averaging._response import PhysicalMap, check_gradient_names
    from ..model._params import physical_case

    if foreign_system(args) is not None:
        if system is None or _is_oscillator(system):
            raise InputError("--gradients works with the paper's oscillator, not --system")
        from ..orbits._gradients import check_system_gradient_names

        names = [n.strip() for n in args.gradients.split(",") if n.strip()]
        if not names:
            raise InputError(
                "--gradients expects NAME[,NAME...]; known: " + ", ".join(system.param_names)
            )
        return check_system_gradient_names(names, system), None
    names = [n.strip() for n in args.gradients.split(",") if n.strip()]
    if not names:
        from ..averaging._response import GRADIENT_NAMES, PHYSICAL_NAMES

        raise InputError(
            "--gradients expects NAME[,NAME...]; known: "
            + ", ".join(GRADIENT_NAMES + PHYSICAL_NAMES)
        )
    names = check_gradient_names(names)
    physical = PhysicalMap(
        physical_case(case),
        parse_set(args.set),
        friction=not args.no_friction,
        friction_law=args.friction_law,
        spring=args.spring,
    )
    return names, physical

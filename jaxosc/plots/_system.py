"""Figures for any `System`: every label from the System (its state `names`, parameter names,
optional `label` and `units`), nothing of the paper's oscillator (u1, v1, u2, v2, tau).

One figure per time-domain command: an orbit, the running largest Lyapunov exponent and
Lyapunov maps, one periodic orbit with its multipliers and continued branches, bifurcation
diagrams, basins of attraction, and a fit of parameters to a record.
"""

import re

import numpy as np

from ._common import BACKWARD, FORWARD, plt_module, stability_runs

_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "eps", "zeta", "eta", "theta", "kappa",
    "lambda", "lam", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "phi", "chi", "psi",
    "omega", "Omega", "Gamma", "Delta",
}  # fmt: skip
_ALIAS = {"eps": "varepsilon", "lam": "lambda"}


def tex(name: str) -> str:
    """`"x1"` → `$x_{1}$`, `"omega"` → `$\\omega$`, `"gamma2"` → `$\\gamma_{2}$`; other names
    as they are."""
    m = re.fullmatch(r"([A-Za-z]+)_?(\d*)", str(name))
    if not m:
        return str(name)
    base, index = m.groups()
    if base in _GREEK:
        base = "\\" + _ALIAS.get(base, base)
    elif len(base) > 1:
        return str(name)
    return f"${base}_{{{index}}}$" if index else f"${base}$"


def _unit(system, name):
    unit = system.unit(name)
    return f" [{unit}]" if unit else ""


def state_label(system, i: int) -> str:
    """The axis label of state component `i` (with its unit)."""
    name = system.names[i]
    return tex(name) + _unit(system, name)


def param_label(system, name: str) -> str:
    """The axis label of parameter `name` (with its unit)."""
    return tex(name) + _unit(system, name)


def time_label(system) -> str:
    return "$t$" + _unit(system, "t")


def rate_unit(system, per_period: bool = False) -> str:
    """The unit of a Lyapunov exponent: per forcing period, or per unit time."""
    if per_period:
        return "1/period"
    unit = system.unit("t")
    return f"1/{unit}" if unit else "1/time unit"


def positions(system) -> list[int]:
    """The components drawn against time: those with maxima (positions), else the first."""
    comps = [c for c, _ in system.maxima]
    return comps or [0]


def derivative_of(system) -> dict:
    """`{position: velocity}`: the component that is each component's derivative."""
    import jax.numpy as jnp

    from ..model._system import derivative_sources

    n = system.dim
    y = tuple(jnp.zeros((1,)) for _ in range(n))
    src = derivative_sources(system, system.default_params(), y, (jnp.ones((1,)), jnp.zeros((1,))))
    return {i: j for i, (kind, j) in enumerate(src) if kind == "y"}


def _portraits(system):
    """Pairs `(i, j)` of phase portraits: each position with its velocity (else 0 and 1)."""
    d = derivative_of(system)
    pairs = [(i, d[i]) for i in positions(system) if i in d]
    if not pairs and system.dim > 1:
        pairs = [(0, 1)]
    return pairs


def _title(system, text):
    return f"{system.title}: {text}" if text else system.title


def plot_system_orbit(orb, system, title: str | None = None):
    """One trajectory (an `Orbit` of `analyse_orbit`): the positions against time, phase
    portraits with the stroboscopic points, and two positions against each other when there
    are two."""
    plt = plt_module()
    pos, pairs = positions(system), _portraits(system)
    cross = len(pos) > 1
    cols = max(len(pos), len(pairs) + int(cross))
    fig, axes = plt.subplots(2, cols, figsize=(4.2 * cols, 7), squeeze=False)
    ts, ys = np.asarray(orb.ts), np.asarray(orb.ys)
    for k, i in enumerate(pos):
        ax = axes[0, k]
        ax.plot(ts, ys[:, i], lw=0.8, color="k")
        ax.set(xlabel=time_label(system), ylabel=state_label(system, i))
    for k, (i, j) in enumerate(pairs):
        ax = axes[1, k]
        ax.plot(ys[:, i], ys[:, j], lw=0.6, color="0.45")
        strobe = np.asarray(orb.strobe)
        if strobe.size:
            ax.plot(strobe[:, i], strobe[:, j], "x", color="tab:red", ms=4, label="stroboscopic")
            ax.legend(fontsize=7, loc="upper right")
        ax.set(xlabel=state_label(system, i), ylabel=state_label(system, j))
    if cross:
        ax = axes[1, len(pairs)]
        ax.plot(ys[:, pos[1]], ys[:, pos[0]], lw=0.6, color="k")
        ax.set(xlabel=state_label(system, pos[1]), ylabel=state_label(system, pos[0]))
    for ax in axes.ravel():
        if not ax.has_data():
            ax.set_visible(False)
    motion = orb.motion + (f" (period {orb.motion_period})" if orb.motion_period else "")
    lle = "" if np.isnan(orb.lle) else f", $\\lambda_1$ = {orb.lle:.4g} {rate_unit(system)}"
    freq = f"{tex(system.frequency)} = {orb.omega:g}"
    fig.suptitle(title or _title(system, f"{freq}: {motion}{lle}"))
    fig.tight_layout()
    return fig


def plot_system_lyapunov(res, system, per_period: bool = False, title: str | None = None):
    """The running largest Lyapunov exponent of one trajectory against the number of forcing
    periods."""
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    running = np.asarray(res.running).reshape(-1, np.shape(res.running)[-1])[:, 0]
    scale = float(np.asarray(res.period).ravel()[0]) if per_period else 1.0
    n = np.arange(1, running.size + 1)
    ax.plot(n, running * scale, lw=1.2, color="k")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set(
        xlabel="number of forcing periods $n$",
        ylabel=f"$\\lambda_1$ [{rate_unit(system, per_period)}]",
    )
    if np.isfinite(running).any():
        ax.set_xscale("log")
    else:
        ax.text(0.5, 0.5, "no finite exponent (trajectory diverged)", ha="center",
                transform=ax.transAxes)  # fmt: skip
    ax.grid(alpha=0.3)
    ax.set_title(title or system.title)
    fig.tight_layout()
    return fig


def plot_system_lyapunov_map(result, system, per_period: bool = False, title=None):
    """The largest exponent over two of the System's parameters (a `LyapunovMap`)."""
    plt = plt_module()
    from matplotlib.colors import TwoSlopeNorm

    lle = np.asarray(result.lle) * (np.asarray(result.period) if per_period else 1.0)
    y, x = (np.asarray(a) for a in result.axes)
    fig, ax = plt.subplots(figsize=(7, 5))
    finite = lle[np.isfinite(lle)]
    lo = min(float(finite.min()), -1e-6) if finite.size else -1.0
    hi = max(float(finite.max()), 1e-6) if finite.size else 1.0
    ax.set_facecolor("0.6")
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(lle), shading="nearest", cmap="RdBu_r",
                         norm=TwoSlopeNorm(0.0, lo, hi), rasterized=True)  # fmt: skip
    fig.colorbar(mesh, ax=ax, label=f"$\\lambda_1$ [{rate_unit(system, per_period)}]")
    ax.set(xlabel=param_label(system, result.names[1]), ylabel=param_label(system, result.names[0]))
    ax.set_title(title or system.title)
    fig.tight_layout()
    return fig


def plot_system_bifurcation(diagram, system, title: str | None = None, point_size=1.5):
    """A bifurcation diagram of any System: the maxima of each recorded component (and the
    companion component at them) against the swept parameter, and $\\lambda_1$ when it was
    computed."""
    plt = plt_module()
    parts = [
        (diagram.forward, FORWARD, "forward"),
        (diagram.backward, BACKWARD, "backward"),
        (diagram.brute, "k", "brute force"),
    ]
    parts = [p for p in parts if p[0] is not None]
    panels = []
    for slot, (c, comp) in enumerate(system.maxima[:2]):
        kind = "u1" if slot == 0 else "u2"
        panels.append((kind, c, f"{tex(system.names[c])} at its maxima"))
        if slot == 0 and comp is not None:
            panels.append(("u2_at_u1", comp, f"{tex(system.names[comp])} at those maxima"))
    with_lle = any(r.lle is not None for r, _, _ in parts)
    rows = len(panels) + int(with_lle)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (kind, c, ylabel) in zip(axes, panels, strict=False):
        for result, color, _ in parts:
            x, y = result.points(kind)
            ax.plot(x, y, ".", color=color, ms=point_size, rasterized=True)
        ax.set_ylabel(ylabel + _unit(system, system.names[c]))
        ax.grid(alpha=0.3)
    for _, color, label in parts:
        axes[0].plot([], [], ".", color=color, ms=8, label=label)
    axes[0].legend(fontsize=8, loc="best")
    if with_lle:
        ax = axes[-1]
        for result, color, label in parts:
            if result.lle is not None:
                ax.plot(np.asarray(result.value), np.asarray(result.lle), ".-", color=color,
                        ms=2.5, lw=0.6, label=label)  # fmt: skip
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_ylabel(f"$\\lambda_1$ [{rate_unit(system)}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(param_label(system, getattr(diagram, "param", system.frequency)))
    fig.suptitle(title or system.title)
    fig.tight_layout()
    return fig


def plot_system_floquet_orbit(orbit, ts, ys, system, title: str | None = None):
    """One periodic orbit of a System: its positions over the orbit period, phase portraits
    with the sampled state, and the Floquet multipliers against the unit circle."""
    plt = plt_module()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    colors = ["k", "tab:red", "tab:blue", "tab:green"]
    for k, i in enumerate(positions(system)):
        axes[0].plot(ts, ys[:, i], lw=1, color=colors[k % 4], label=tex(system.names[i]))
    axes[0].set(xlabel=time_label(system))
    axes[0].legend(fontsize=8)
    for k, (i, j) in enumerate(_portraits(system)):
        axes[1].plot(ys[:, i], ys[:, j], lw=1, color=colors[k % 4],
                     label=f"({tex(system.names[i])}, {tex(system.names[j])})")  # fmt: skip
        axes[1].plot(orbit.state[i], orbit.state[j], "o", color="tab:blue", ms=5)
    axes[1].legend(fontsize=8)
    phi = np.linspace(0, 2 * np.pi, 361)
    axes[2].plot(np.cos(phi), np.sin(phi), color="0.5", lw=0.8)
    mult = np.asarray(orbit.multipliers)
    axes[2].plot(mult.real, mult.imag, "x", color="tab:blue", ms=8, mew=2)
    axes[2].set(xlabel=r"Re $\mu$", ylabel=r"Im $\mu$", title="Floquet multipliers",
                aspect="equal")  # fmt: skip
    axes[2].grid(alpha=0.3)
    word = "stable" if bool(orbit.stable) else "unstable"
    freq = f"{tex(system.frequency)} = {float(orbit.parameter):g}"
    fig.suptitle(
        title
        or _title(
            system,
            f"{freq}, period {orbit.period}: {word}, "
            f"$|\\mu|_{{max}}$ = {float(orbit.spectral_radius):.4f}",
        )  # fmt: skip
    )
    fig.tight_layout()
    return fig


_PERIOD_COLORS = {1: "tab:blue", 2: "tab:orange", 4: "tab:green", 8: "tab:purple"}
_SPECIAL = {
    "fold": ("o", "fold"),
    "branch_point": ("s", "branch point"),
    "period_doubling": ("D", "period doubling"),
    "neimark_sacker": ("^", "Neimark–Sacker"),
}


def plot_system_branches(branches, amplitudes, system, param: str, title: str | None = None):
    """Continued branches of periodic orbits of a System: the first-harmonic amplitude of each
    recorded component against the continued parameter; solid stable, dashed unstable,
    colour by period, special points marked.

    `amplitudes`: one `(M, m)` array per branch (`orbit_amplitudes`' `"harmonic"`)."""
    plt = plt_module()
    comps = [c for c, _ in system.maxima] or [0]
    m = min(len(comps), np.shape(amplitudes[0])[1] if amplitudes else 1)
    fig, axes = plt.subplots(1, m, figsize=(6 * m, 4.2), squeeze=False)
    axes = axes[0]
    seen = set()
    for br, amp in zip(branches, amplitudes, strict=True):
        color = _PERIOD_COLORS.get(br.period, "tab:brown")
        amp = np.asarray(amp)
        for j, ax in enumerate(axes):
            for x, y, stable in stability_runs(br.value, amp[:, j], br.stable):
                key = (br.period, stable)
                text = f"period {br.period}, " + ("stable" if stable else "unstable")
                ax.plot(x, y, "-" if stable else "--", color=color, lw=1.6,
                        label=text if j == 0 and key not in seen else None)  # fmt: skip
                if j == 0:
                    seen.add(key)
            for sp in br.special_points:
                marker, _ = _SPECIAL.get(sp.kind, ("*", sp.kind))
                k = int(np.argmin(np.abs(np.asarray(br.value) - sp.value)))
                ax.plot(sp.value, amp[k, j], marker, mfc="white", mec="k", ms=6)
    kinds = dict.fromkeys(sp.kind for br in branches for sp in br.special_points)
    for kind in kinds:
        marker, name = _SPECIAL.get(kind, ("*", kind))
        axes[0].plot([], [], marker, mfc="white", mec="k", ms=6, label=name)
    for j, ax in enumerate(axes):
        name = system.names[comps[j]]
        ax.set(xlabel=param_label(system, param),
               ylabel=f"first-harmonic amplitude of {tex(name)}{_unit(system, name)}")  # fmt: skip
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title or _title(system, f"periodic orbits continued in {tex(param)}"))
    fig.tight_layout()
    return fig


def plot_system_basins(basins, system, title: str | None = None):
    """The labelled basin map of a System (a `Basins`) on a plane of its state components."""
    plt = plt_module()
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    palette = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
               "tab:pink", "tab:olive", "0.35"]  # fmt: skip
    special = {"rest": "0.85", "diverged": "k", "chaotic": "gold", "quasi-periodic": "tab:cyan"}
    colors = []
    for a in basins.attractors:
        colors.append(special.get(a.motion) or palette[len(colors) % len(palette)])
    cmap = ListedColormap(colors or ["0.85"])
    # (no attractor at all, e.g. every cell unclassified: one colour, two boundaries)
    norm = BoundaryNorm(np.arange(max(len(colors), 1) + 1) - 0.5, cmap.N)
    x, y = (np.asarray(a) for a in basins.axes)
    fig, ax = plt.subplots(figsize=(7.5, 6))
    ax.pcolormesh(x, y, basins.labels, cmap=cmap, norm=norm, shading="nearest", rasterized=True)
    ix, iy = (system.names.index(n) for n in basins.plane)
    handles = []
    for a, color in zip(basins.attractors, colors, strict=True):
        desc = a.motion + (f" (period {a.period})" if a.period else "")
        amp = ", ".join(f"{v:.3f}" for v in np.asarray(a.amplitude))
        handles.append(
            Patch(color=color, label=f"{a.label}: {desc}, a = ({amp}), {100 * a.fraction:.1f}%")
        )
        if a.cycle.size:
            ax.plot(a.cycle[:, ix], a.cycle[:, iy], "x", color="k", ms=7, mew=1.5)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set(
        xlabel=state_label(system, ix) + " (initial)", ylabel=state_label(system, iy) + " (initial)"
    )
    ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12),
              ncol=2, frameon=False)  # fmt: skip
    ax.set_title(title or _title(system, f"{tex(system.frequency)} = {basins.omega:g}"))
    fig.tight_layout()
    return fig


def plot_state_fit(fit, system, title: str | None = None):
    """A fit of a System's parameters to a record (a `StateFit`): each measured component,
    data and model, and the residuals below."""
    plt = plt_module()
    m = len(fit.measured)
    fig, axes = plt.subplots(2, m, figsize=(6 * m, 6), squeeze=False, sharex=True)
    for j, name in enumerate(fit.measured):
        i = system.names.index(name)
        ax = axes[0, j]
        ax.plot(fit.t, fit.data[:, j], ".", color="0.5", ms=2.5, label="data")
        ax.plot(fit.t, fit.prediction[:, j], "-", color="tab:red", lw=1.0, label="model")
        ax.set(ylabel=state_label(system, i))
        ax.legend(fontsize=8)
        ax = axes[1, j]
        ax.plot(fit.t, fit.data[:, j] - fit.prediction[:, j], ".", color="k", ms=2)
        ax.axhline(0.0, color="0.4", lw=0.8)
        ax.set(xlabel=time_label(system), ylabel=f"residual of {tex(name)}")
    est = ", ".join(
        f"{tex(n)} = {fit.estimates[n]:.5g} ± {fit.std_errors[n]:.2g}" for n in fit.names
    )
    fig.suptitle(title or _title(system, est))
    fig.tight_layout()
    return fig


def plot_system_sweep(up=None, down=None, system=None, param=None, title: str | None = None):
    """√2·RMS amplitudes of each recorded component against the swept parameter, an up
    (blue) and a down (red) sweep."""
    plt = plt_module()
    comps = [c for c, _ in system.maxima] or [0]
    fig, axes = plt.subplots(1, len(comps), figsize=(5.5 * len(comps), 4), squeeze=False)
    axes = axes[0]
    for result, color, label, marker in ((up, FORWARD, "sweep up", "^"),
                                          (down, BACKWARD, "sweep down", "v")):  # fmt: skip
        if result is None:
            continue
        amp = np.asarray(result.amplitude)
        for j, ax in enumerate(axes):
            ax.plot(np.asarray(result.value), amp[:, j], marker, color=color, ms=3.5, lw=0.8,
                    ls="-", label=label)  # fmt: skip
    for j, ax in enumerate(axes):
        name = system.names[comps[j]]
        ax.set(xlabel=param_label(system, param or system.frequency),
               ylabel=f"$\\sqrt{{2}}$ RMS of {tex(name)}{_unit(system, name)}")  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or system.title)
    fig.tight_layout()
    return fig


def plot_system_harmonic(response, system, param: str, title: str | None = None):
    """Harmonic-balance branches of a System (`HarmonicResponse` of a `SystemBalance`): the
    first-harmonic amplitude of each recorded component (those with maxima, else the first)
    against the continued parameter, one colour per branch; solid stable, dashed unstable
    (Hill's method), special points marked."""
    plt = plt_module()
    comps = positions(system)
    fig, axes = plt.subplots(1, len(comps), figsize=(6 * len(comps), 4.2), squeeze=False)
    axes = axes[0]
    for i, br in enumerate(response.branches):
        amp = np.asarray(br.amplitudes)
        for j, ax in enumerate(axes):
            for x, y, stable in stability_runs(br.parameter, amp[:, comps[j]], br.stable):
                ax.plot(x, y, "-" if stable else "--", color=f"C{i % 10}", lw=1.5)
    axes[0].plot([], [], "-", color="k", lw=1.5, label="stable")
    axes[0].plot([], [], "--", color="k", lw=1.5, label="unstable")
    from ..harmonic._basis import first_harmonic

    kinds = {}
    for _, sp in response.special_points():
        marker, name = _SPECIAL.get(sp.kind, ("*", sp.kind))
        kinds[sp.kind] = (marker, name)
        a = first_harmonic(sp.z, response.problem.harmonics)
        for j, ax in enumerate(axes):
            ax.plot(sp.parameter, a[comps[j]], marker, mfc="white", mec="k", ms=6, zorder=5)
    for marker, name in kinds.values():
        axes[0].plot([], [], marker, mfc="white", mec="k", ms=6, label=name)
    for j, ax in enumerate(axes):
        name = system.names[comps[j]]
        ax.set(xlabel=param_label(system, param),
               ylabel=f"first-harmonic amplitude of {tex(name)}{_unit(system, name)}")  # fmt: skip
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    H = response.problem.harmonics
    fig.suptitle(title or _title(system, f"harmonic balance, H = {H}, continued in {tex(param)}"))
    fig.tight_layout()
    return fig

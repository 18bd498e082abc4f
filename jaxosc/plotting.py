"""Figures from result objects (matplotlib, imported lazily; no computation beyond reshaping).

Each function takes a result object and returns a `matplotlib.figure.Figure`.
Colours follow the paper: forward sweeps blue, backward red, stable solid, unstable dashed.
"""

import numpy as np

FORWARD, BACKWARD = "tab:blue", "tab:red"


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "cairo"):
        try:
            matplotlib.use("Agg")
        except Exception:  # noqa: BLE001
            pass
    import matplotlib.pyplot as plt

    return plt


def plot_orbit(orb, title: str | None = None):
    """The paper's orbit figure (Figs 6–8, 12, 121): $u_1(\\tau)$, $u_2(\\tau)$, both phase
    portraits with Poincaré points, and the $u_1$–$u_2$ plane."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, 6, hspace=0.35, wspace=0.9)
    ax1 = fig.add_subplot(grid[0, 0:3])
    ax2 = fig.add_subplot(grid[0, 3:6])
    ax3 = fig.add_subplot(grid[1, 0:2])
    ax4 = fig.add_subplot(grid[1, 2:4])
    ax5 = fig.add_subplot(grid[1, 4:6])
    ts, ys = orb.ts, orb.ys
    ax1.plot(ts, ys[:, 0], lw=0.8, color="k")
    ax1.set(xlabel=r"$\tau$", ylabel=r"$u_1$", title="(a)")
    ax2.plot(ts, ys[:, 2], lw=0.8, color="k")
    ax2.set(xlabel=r"$\tau$", ylabel=r"$u_2$", title="(b)")
    ax3.plot(ys[:, 0], ys[:, 1], lw=0.6, color="0.45")
    ax3.plot(orb.at_u2_max[:, 0], orb.at_u2_max[:, 1], ".", color="k", ms=5,
             label="at $u_2$ maxima")  # fmt: skip
    ax3.plot(orb.strobe[:, 0], orb.strobe[:, 1], "x", color="tab:red", ms=4, label="stroboscopic")
    ax3.set(xlabel=r"$u_1$", ylabel=r"$u_1'$", title="(c)")
    ax3.legend(fontsize=7, loc="upper right")
    ax4.plot(ys[:, 2], ys[:, 3], lw=0.6, color="0.45")
    ax4.plot(orb.at_u1_max[:, 2], orb.at_u1_max[:, 3], ".", color="k", ms=5,
             label="at $u_1$ maxima")  # fmt: skip
    ax4.plot(orb.strobe[:, 2], orb.strobe[:, 3], "x", color="tab:red", ms=4, label="stroboscopic")
    ax4.set(xlabel=r"$u_2$", ylabel=r"$u_2'$", title="(d)")
    ax4.legend(fontsize=7, loc="upper right")
    ax5.plot(ys[:, 2], ys[:, 0], lw=0.6, color="k")
    ax5.set(xlabel=r"$u_2$", ylabel=r"$u_1$", title="(e)")
    motion = orb.motion + (f" (period {orb.motion_period})" if orb.motion_period else "")
    lle = "" if np.isnan(orb.lle) else f", $\\lambda_1$ = {orb.lle:.4g}"
    fig.suptitle(title or f"$\\omega$ = {orb.omega:g}: {motion}{lle}")
    return fig


def plot_magnet(fits, x_model=None, f_model=None):
    """Paper Fig. mag1: the rational magnet force and its polynomial fits, one panel per fit."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(fits), figsize=(5.5 * len(fits), 4), squeeze=False)
    for ax, fit in zip(axes[0], fits, strict=True):
        x = fit.x if x_model is None else x_model
        f = fit.force if f_model is None else f_model
        ax.plot(1e3 * x, f, color="k", lw=2, label="model (3.2b)")
        ax.plot(1e3 * x, fit(x), "--", color="tab:orange", lw=1.5,
                label=f"degree {fit.degree} fit")  # fmt: skip
        ax.set(
            xlabel="x [mm]",
            ylabel="F [N]",
            title=f"degree {fit.degree}: rms {fit.rms_error:.3g} N, max {fit.max_error:.3g} N",
        )
        ax.legend()
        ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------------
# Sweeps and bifurcation diagrams.


def plot_sweep(up=None, down=None, title: str | None = None):
    """√2·RMS amplitudes $a_1$, $a_2$ against $\\omega$ of an up (blue) and a down (red) sweep
    (the paper's "RK sweep" comparisons). `up`, `down`: single-sweep `SweepResult`s or `None`."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for result, color, label, marker in ((up, FORWARD, "sweep up", "^"),
                                          (down, BACKWARD, "sweep down", "v")):  # fmt: skip
        if result is None:
            continue
        omega = np.asarray(result.value)
        amp = np.asarray(result.amplitude)
        for j, ax in enumerate(axes):
            ax.plot(omega, amp[:, j], marker, color=color, ms=3.5, lw=0.8, ls="-", label=label)
    for j, ax in enumerate(axes):
        ylabel = f"$a_{j + 1}$" + r" ($\sqrt{2}\,$RMS of " + f"$u_{j + 1}$)"
        ax.set(xlabel=r"$\omega$", ylabel=ylabel, title="(a)" if j == 0 else "(b)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def plot_bifurcation(diagram, title: str | None = None, point_size: float = 1.5, cxa=None):
    """Paper Figs bif4 / bif2: (a) maxima of $u_1$, (b) $u_2$ at those maxima, (c) maxima of
    $u_2$, (d) the largest Lyapunov exponent $\\lambda_1$, against $\\omega$.

    `diagram`: a `BifurcationDiagram` (forward sweep blue, backward red, brute force black).
    Panel (d) is drawn only when $\\lambda_1$ was computed. `cxa`: an optional
    `FrequencyResponse` whose first-harmonic amplitudes $a_1$, $a_2$ are drawn in grey on panels
    (a) and (c) (solid stable, dashed unstable; for a nearly harmonic motion the maxima are close
    to them). The vertical range follows the simulated points, so averaged branches that the
    sweeps never visit may leave the frame.
    """
    plt = _plt()
    parts = [(diagram.forward, FORWARD, "forward"), (diagram.backward, BACKWARD, "backward"),
             (diagram.brute, "k", "brute force")]  # fmt: skip
    parts = [p for p in parts if p[0] is not None]
    with_lle = any(r.lle is not None for r, _, _ in parts)
    rows = 4 if with_lle else 3
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True)
    panels = (("u1", r"$u_1$ at $u_1' = 0^-$", "(a)"),
              ("u2_at_u1", r"$u_2$ at $u_1' = 0^-$", "(b)"),
              ("u2", r"$u_2$ at $u_2' = 0^-$", "(c)"))  # fmt: skip
    for ax, (kind, ylabel, tag) in zip(axes, panels, strict=False):
        for result, color, _ in parts:
            x, y = result.points(kind)
            # Steps with no local maximum in the record (rest) are drawn at their final state;
            # diverged / non-finite steps (status 1, 2) are not drawn.
            counts = np.asarray(result.maxima.n2 if kind == "u2" else result.maxima.n1)
            failed = np.isin(np.asarray(result.status), (1, 2))
            none = (np.sum(counts, axis=-1) == 0) & ~failed
            state = np.asarray(result.final)[..., 0 if kind == "u1" else 2]
            x = np.concatenate([x, np.asarray(result.value)[none]])
            y = np.concatenate([y, state[none]])
            ax.plot(x, y, ".", color=color, ms=point_size, rasterized=True)
        ax.set_ylabel(ylabel)
        ax.set_title(tag, loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    if cxa is not None:
        limits = [(ax.get_xlim(), ax.get_ylim()) for ax in axes[:3]]
        _draw_response([axes[0], axes[2]], cxa, "0.45", "CxA", lw=1.0)
        for kind in dict.fromkeys(sp.kind for _, sp in cxa.special_points()):
            marker, name = _MARKERS[kind]
            axes[0].plot([], [], marker, mfc="white", mec="0.45", ms=5.5, label=f"CxA {name}")
        for ax, (xlim, (y0, y1)) in zip(axes[:3], limits, strict=True):
            pad = 0.08 * (y1 - y0)
            ax.set(xlim=xlim, ylim=(y0 - pad, y1 + pad))
    for _, color, label in parts:  # legend markers larger than the points
        axes[0].plot([], [], ".", color=color, ms=8, label=label)
    axes[0].legend(fontsize=8, loc="best")
    if with_lle:
        ax = axes[3]
        for result, color, label in parts:
            if result.lle is not None:
                ax.plot(np.asarray(result.value), np.asarray(result.lle), ".-", color=color,
                        ms=2.5, lw=0.6, label=label)  # fmt: skip
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_ylabel(r"$\lambda_1$ [1/$\tau$]")
        ax.set_title("(d)", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$\omega$")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------------------------
# Lyapunov exponents and basins of attraction.


def plot_lyapunov_convergence(results, labels=None, per_period: bool = False,
                              title: str | None = None):  # fmt: skip
    """Paper Figs larg1–larg5: the running largest exponent $\\lambda_1$ against the number of
    forcing periods $n$, one curve per `Lyapunov` result (single trajectories)."""
    plt = _plt()
    if not isinstance(results, (list, tuple)):
        results = [results]
    labels = labels or [None] * len(results)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for res, label in zip(results, labels, strict=True):
        running = np.asarray(res.running).reshape(-1, np.shape(res.running)[-1])[:, 0]
        scale = float(np.asarray(res.period).ravel()[0]) if per_period else 1.0
        n = np.arange(1, running.size + 1)
        ax.plot(n, running * scale, lw=1.2, label=label)
    ax.axhline(0.0, color="0.3", lw=0.8)
    unit = r"[1/period]" if per_period else r"[1/$\tau$]"
    ax.set(xlabel="number of forcing periods $n$", ylabel=r"$\lambda_1$ " + unit)
    if any(np.isfinite(line.get_ydata()).any() for line in ax.get_lines()[:-1]):
        ax.set_xscale("log")
    else:  # a diverged trajectory has no exponent: say so instead of failing on the log axis
        ax.text(0.5, 0.5, "no finite exponent (trajectory diverged)", ha="center",
                transform=ax.transAxes)  # fmt: skip
    ax.grid(alpha=0.3)
    if any(label is not None for label in labels):
        ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_lyapunov_map(result, per_period: bool = False, title: str | None = None):
    """The largest exponent over two parameters (a `LyapunovMap`), diverging colours centred
    at $\\lambda_1 = 0$ (blue periodic, white quasi-periodic, red chaotic); diverged cells
    grey."""
    plt = _plt()
    from matplotlib.colors import TwoSlopeNorm

    lle = np.asarray(result.lle) * (np.asarray(result.period) if per_period else 1.0)
    y, x = (np.asarray(a) for a in result.axes)  # rows = first axis
    fig, ax = plt.subplots(figsize=(7, 5))
    finite = lle[np.isfinite(lle)]
    lo = min(float(finite.min()), -1e-6) if finite.size else -1.0
    hi = max(float(finite.max()), 1e-6) if finite.size else 1.0
    ax.set_facecolor("0.6")
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(lle), shading="nearest", cmap="RdBu_r",
                         norm=TwoSlopeNorm(0.0, lo, hi), rasterized=True)  # fmt: skip
    fig.colorbar(mesh, ax=ax, label=r"$\lambda_1$ [1/period]" if per_period
                 else r"$\lambda_1$ [1/$\tau$]")  # fmt: skip
    names = {"omega": r"$\omega$", "q": "$q$", "mu": r"$\mu$", "p": "$p$", "sigma1": r"$\sigma_1$",
             "sigma2": r"$\sigma_2$", "zeta1": r"$\zeta_1$", "zeta2": r"$\zeta_2$"}  # fmt: skip
    ax.set(xlabel=names.get(result.names[1], result.names[1]),
           ylabel=names.get(result.names[0], result.names[0]))  # fmt: skip
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_basins(basins, title: str | None = None):
    """The labelled basin map (a `Basins`): one colour per attractor, legend with motion,
    period, amplitudes and basin fraction; the stroboscopic points of periodic attractors are
    marked when they lie in the plane's range."""
    plt = _plt()
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    atts = basins.attractors
    palette = ["0.85", "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
               "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "0.35"]  # fmt: skip
    colors = []
    for a in atts:
        if a.motion == "rest":
            colors.append("0.85")
        elif a.motion == "diverged":
            colors.append("k")
        elif a.motion == "chaotic":
            colors.append("gold")
        elif a.motion == "quasi-periodic":
            colors.append("tab:cyan")
        else:
            colors.append(palette[1 + (len(colors) % (len(palette) - 2))])
    cmap = ListedColormap(colors or ["0.85"])
    norm = BoundaryNorm(np.arange(len(colors) + 1) - 0.5, cmap.N)
    x, y = (np.asarray(a) for a in basins.axes)
    fig, ax = plt.subplots(figsize=(7.5, 6))
    ax.pcolormesh(x, y, basins.labels, cmap=cmap, norm=norm, shading="nearest",
                  rasterized=True)  # fmt: skip
    from ._basins import STATE_NAMES

    ix, iy = (STATE_NAMES.index(name) for name in basins.plane)
    handles = []
    for a, color in zip(atts, colors, strict=True):
        desc = a.motion + (f" (period {a.period})" if a.period else "")
        amp = ", ".join(f"{v:.3f}" for v in np.asarray(a.amplitude))
        handles.append(Patch(color=color, label=f"{a.label}: {desc}, a = ({amp}), "
                             f"{100 * a.fraction:.1f}%"))  # fmt: skip
        if a.cycle.size:
            ax.plot(a.cycle[:, ix], a.cycle[:, iy], "x", color="k", ms=7, mew=1.5)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    pretty = {"u1": "$u_1$", "v1": "$u_1'$", "u2": "$u_2$", "v2": "$u_2'$"}
    ax.set(xlabel=pretty[basins.plane[0]] + " (initial)",
           ylabel=pretty[basins.plane[1]] + " (initial)")  # fmt: skip
    ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12),
              ncol=2, frameon=False)  # fmt: skip
    ax.set_title(title or f"$\\omega$ = {basins.omega:g}")
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------------------------
# CxA frequency response (averaged steady states by continuation).

_MARKERS = {"fold": ("o", "fold"), "branch_point": ("s", "branch point"), "hopf": ("^", "Hopf")}


def _labelled_runs(x, y, stable):
    """Consecutive runs of one stability label, each run sharing its end point with the next
    so the plotted curve has no gaps."""
    runs, start = [], 0
    for k in range(1, len(x) + 1):
        if k == len(x) or stable[k] != stable[start]:
            stop = min(k + 1, len(x))
            runs.append((x[start:stop], y[start:stop], bool(stable[start])))
            start = k
    return runs


def _draw_response(axes, response, color, label, lw=1.4, trivial_z=1.5):
    for br in response.branches:
        amp = 2.0 * np.hypot(br.z[:, 0::2], br.z[:, 1::2])
        for j, ax in enumerate(axes):
            for x, y, st in _labelled_runs(br.lam, amp[:, j], br.stable):
                ax.plot(x, y, "-" if st else "--", color=color, lw=lw if st else 0.9 * lw)
    tr = response.trivial
    for ax in axes:
        for x, y, st in _labelled_runs(tr.lam, np.zeros_like(tr.lam), tr.stable):
            ax.plot(x, y, "-" if st else "--", color=color, lw=lw if st else 0.9 * lw,
                    zorder=trivial_z)  # fmt: skip
    for _, sp in response.special_points():
        marker = _MARKERS[sp.kind][0]
        amp = 2.0 * np.hypot(sp.z[0::2], sp.z[1::2])
        for j, ax in enumerate(axes):
            ax.plot(sp.lam, amp[j], marker, mfc="white", mec=color, ms=5.5, mew=1.2, zorder=5)
    axes[0].plot([], [], "-", color=color, lw=lw, label=f"{label} stable")
    axes[0].plot([], [], "--", color=color, lw=0.9 * lw, label=f"{label} unstable")


def plot_frequency_response(response, *, other=None, sweep=None, zoom=None,
                            labels=("CxA", "CxA (other)"), title: str | None = None):  # fmt: skip
    """CxA frequency response $a_1(\\omega)$, $a_2(\\omega)$: solid stable, dashed unstable,
    special points marked (paper Figs diff_mass_analytical, same_mass_analytical).

    **Arguments:**

    - `response`: a `FrequencyResponse` (drawn in black).
    - `other`: optional second `FrequencyResponse` overlaid in orange (e.g. without friction).
    - `sweep`: optional `{"up": SweepResult, "down": SweepResult}` of the time-domain sweep,
      drawn as √2·RMS points (up blue, down red; the paper's comparison figures).
    - `zoom`: optional `(omega_lo, omega_hi)`: a second row of panels over that range.
    - `labels`: legend names of `response` and `other`.
    """
    plt = _plt()
    rows = 2 if zoom is not None else 1
    fig, axes = plt.subplots(rows, 2, figsize=(11, 4.2 * rows), squeeze=False)
    for r in range(rows):
        row = axes[r]
        if other is not None:
            # the other trivial state on top: its unstable part (a tongue) stays visible
            _draw_response(row, other, "tab:orange", labels[1], lw=1.2, trivial_z=2.5)
        _draw_response(row, response, "k", labels[0])
        if sweep is not None:
            for key, color, name in (("up", FORWARD, "RK sweep up"),
                                     ("down", BACKWARD, "RK sweep down")):  # fmt: skip
                res = sweep.get(key)
                if res is None:
                    continue
                amp = np.asarray(res.amplitude)
                for j, ax in enumerate(row):
                    ax.plot(res.omega, amp[:, j], "o" if key == "up" else "x", color=color,
                            ms=3.5, mew=1.0, label=name if j == 0 else None)  # fmt: skip
        for j, ax in enumerate(row):
            ax.set(xlabel=r"$\omega$", ylabel=f"$a_{j + 1}$")
            ax.grid(alpha=0.3)
            if r == 1:
                lo, hi = zoom
                ax.set_xlim(lo, hi)
                ax.autoscale(axis="y")
                ax.set_title(f"({'cd'[j]}) zoom, cart {j + 1}")
                _fit_ylim(ax, lo, hi)
            else:
                ax.set_xlim(*response.omega_range)
                ax.set_title(f"({'ab'[j]}) cart {j + 1}")
    for marker, name in _MARKERS.values():
        axes[0, 0].plot([], [], marker, mfc="white", mec="k", ms=5.5, label=name)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _fit_ylim(ax, lo, hi):
    top = 0.0
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        keep = (x >= lo) & (x <= hi) & np.isfinite(y)
        if keep.any():
            top = max(top, float(np.max(y[keep])))
    ax.set_ylim(-0.03 * max(top, 1e-3), 1.08 * max(top, 1e-3))


# --------------------------------------------------------------------------------------------
# Periodic orbits of the full equations (shooting, Floquet multipliers, continuation).

_PERIOD_COLORS = {1: "tab:blue", 2: "tab:orange", 4: "tab:green", 8: "tab:purple"}
_SPECIAL_MARKERS = {"fold": ("o", "fold"), "branch_point": ("s", "branch point"),
                    "period_doubling": ("D", "period doubling"),
                    "neimark_sacker": ("^", "Neimark–Sacker")}  # fmt: skip


def _stability_runs(x, y, stable):
    """Contiguous pieces of a branch of one stability, each overlapping its neighbour by a
    point so the curve stays connected."""
    x, y, stable = np.asarray(x), np.asarray(y), np.asarray(stable, bool)
    cuts = np.flatnonzero(np.diff(stable.astype(int))) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(x)]])
    return [(x[a : min(b + 1, len(x))], y[a : min(b + 1, len(x))], bool(stable[a]))
            for a, b in zip(starts, ends, strict=True) if b > a]  # fmt: skip


def plot_floquet_orbit(orbit, ts, ys, title: str | None = None):
    """One periodic orbit: (a) $u_1, u_2$ over the orbit period, (b) phase portraits with the
    sampled state, (c) Floquet multipliers against the unit circle.

    `orbit`: an unbatched `PeriodicOrbit`; `ts`, `ys`: its trajectory (`orbit_trajectory`).
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax = axes[0]
    ax.plot(ts, ys[:, 0], color="k", lw=1, label="$u_1$")
    ax.plot(ts, ys[:, 2], color="tab:red", lw=1, label="$u_2$")
    ax.set(xlabel=r"$\tau$", ylabel="$u$", title="(a)")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(ys[:, 0], ys[:, 1], color="k", lw=1, label="$(u_1, u_1')$")
    ax.plot(ys[:, 2], ys[:, 3], color="tab:red", lw=1, label="$(u_2, u_2')$")
    ax.plot(orbit.state[[0, 2]], orbit.state[[1, 3]], "o", color="tab:blue", ms=5,
            label="sampled state")  # fmt: skip
    ax.set(xlabel="$u$", ylabel="$u'$", title="(b)")
    ax.legend(fontsize=8)
    ax = axes[2]
    phi = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(phi), np.sin(phi), color="0.5", lw=0.8)
    mult = np.asarray(orbit.multipliers)
    ax.plot(mult.real, mult.imag, "x", color="tab:blue", ms=8, mew=2)
    ax.set(xlabel=r"Re $\mu$", ylabel=r"Im $\mu$", title="(c) Floquet multipliers", aspect="equal")
    ax.grid(alpha=0.3)
    word = "stable" if bool(orbit.stable) else "unstable"
    fig.suptitle(title or f"$\\omega$ = {float(orbit.parameter):g}, period {orbit.period}: {word}, "
                 f"$|\\mu|_{{max}}$ = {float(orbit.spectral_radius):.4f}")  # fmt: skip
    fig.tight_layout()
    return fig


def _draw_orbit_branches(axes, branches, amplitudes, lw=1.6, label=True):
    seen = set()
    for br, amp in zip(branches, amplitudes, strict=True):
        color = _PERIOD_COLORS.get(br.period, "tab:brown")
        for j, ax in enumerate(axes):
            for x, y, stable in _stability_runs(br.parameter, amp[:, j], br.stable):
                key = (br.period, stable)
                text = f"period {br.period}, " + ("stable" if stable else "unstable")
                ax.plot(x, y, "-" if stable else "--", color=color, lw=lw,
                        label=text if label and j == 0 and key not in seen else None)  # fmt: skip
                if j == 0:
                    seen.add(key)


def plot_orbit_branches(branches, amplitudes, title: str | None = None):
    """Continued branches of periodic orbits: first-harmonic amplitudes $a_1$, $a_2$ against
    $\\omega$; solid stable, dashed unstable (Floquet), colour by period; special points marked.

    `branches`: `OrbitBranch`es; `amplitudes`: one `(M, 2)` array per branch (e.g. the
    `"harmonic"` entry of `orbit_amplitudes`).
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    _draw_orbit_branches(axes, branches, amplitudes)
    done = set()
    for br, amp in zip(branches, amplitudes, strict=True):
        for sp in br.special_points:
            marker, name = _SPECIAL_MARKERS[sp.kind]
            i = min(sp.index + 1, len(br.parameter) - 1)
            for j, ax in enumerate(axes):
                ax.plot(
                    sp.parameter,
                    0.5 * (amp[sp.index, j] + amp[i, j]),
                    marker,
                    mfc="white",
                    mec="k",
                    ms=6,
                    label=name if j == 0 and sp.kind not in done else None,
                )
            done.add(sp.kind)
    for j, ax in enumerate(axes):
        ax.set(xlabel=r"$\omega$", ylabel=f"$a_{j + 1}$ (first harmonic)",
               title=f"({'ab'[j]}) cart {j + 1}")  # fmt: skip
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_floquet_comparison(comparison, title: str | None = None):
    """Full-equation periodic orbits (Floquet stability) over the averaged CxA branches.

    (a), (b): first-harmonic amplitudes $a_1$, $a_2$: CxA in grey (solid stable, dashed
    unstable), continued orbit branches in colour (solid stable, dashed unstable, colour by
    period), CxA points whose label the Floquet multipliers contradict as red crosses, and the
    disagreement intervals shaded; (c) the largest multiplier modulus along the orbit branches;
    (d) the largest real part of the slow-flow eigenvalues along the CxA branches ((c), (d):
    thick where stable, thin where unstable).

    `comparison`: a `CxaComparison`.
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12.5, 8), sharex=True)
    response = comparison.response
    for br in response.branches:
        amp = 2.0 * np.hypot(br.z[:, 0::2], br.z[:, 1::2])
        for j in range(2):
            for x, y, stable in _stability_runs(br.lam, amp[:, j], br.stable):
                axes[0, j].plot(x, y, "-" if stable else "--", color="0.55", lw=2.6, alpha=0.6,
                                label=None)  # fmt: skip
        lead = np.max(np.real(br.eigenvalues), axis=1)
        for x, y, stable in _stability_runs(br.lam, lead, br.stable):
            axes[1, 1].plot(x, y, "-", color="k" if stable else "0.6", lw=1.8 if stable else 1)
    for j in range(2):
        axes[0, j].plot([], [], "-", color="0.55", lw=2.6, alpha=0.6, label="CxA stable")
        axes[0, j].plot([], [], "--", color="0.55", lw=2.6, alpha=0.6, label="CxA unstable")
    _draw_orbit_branches(axes[0], comparison.branches, comparison.amplitudes, lw=1.3)
    for br in comparison.branches:
        color = _PERIOD_COLORS.get(br.period, "tab:brown")
        radius = np.abs(br.multipliers[:, 0])
        for x, y, stable in _stability_runs(br.parameter, radius, br.stable):
            axes[1, 0].plot(x, y, "-", color=color, lw=1.8 if stable else 0.9,
                            alpha=1.0 if stable else 0.6)  # fmt: skip
    labelled = False
    for seed in comparison.seeds:
        bad = seed["matched"] & (seed["cxa_stable"] != seed["floquet_stable"])
        if not bad.any():
            continue
        for j in range(2):
            axes[0, j].plot(
                seed["omega"][bad],
                seed["cxa_amplitude"][bad, j],
                "x",
                color="red",
                ms=6,
                mew=1.5,
                label=None if labelled else "labels disagree",
            )
        labelled = True
    for d in comparison.disagreements:
        for ax in axes.ravel():
            ax.axvspan(d["omega_min"], d["omega_max"], color="red", alpha=0.08, lw=0)
    axes[1, 0].axhline(1.0, color="k", lw=0.8)
    axes[1, 1].axhline(0.0, color="k", lw=0.8)
    axes[1, 0].set(ylabel=r"$\max|\mu|$ (Floquet)", title="(c) full equations", xlabel=r"$\omega$")
    axes[1, 1].set(ylabel=r"$\max\,\mathrm{Re}\,\lambda$ (slow flow)", title="(d) CxA",
                   xlabel=r"$\omega$")  # fmt: skip
    for j in range(2):
        axes[0, j].set(ylabel=f"$a_{j + 1}$ (first harmonic)", title=f"({'ab'[j]}) cart {j + 1}")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.set_xlim(*comparison.omega_range)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    a = comparison.agreement()
    fig.suptitle(title or f"Floquet vs CxA ({response.friction} friction averaging): "
                 f"{a['agree']}/{a['compared']} matched CxA points agree")  # fmt: skip
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------------------------
# Identification (`python -m jaxosc.identify`): fit against data, residuals.


def _fit_title(fit) -> str:
    parts = [f"{n} = {fit.estimates[n]:.4g} ± {fit.errors[n]:.2g}" for n in fit.names]
    return ",  ".join(parts)


def _sweep_panels(ax, curves, cart, residual=False):
    for direction, color in (("up", FORWARD), ("down", BACKWARD)):
        sel = curves["direction"] == direction
        if not np.any(sel):
            continue
        w = curves["omega"][sel]
        data, fit = 1e3 * curves["data"][sel, cart], 1e3 * curves["fit"][sel, cart]
        if residual:
            ax.plot(w, fit - data, "o-", color=color, ms=3, lw=0.8, label=direction)
        else:
            ax.plot(w, data, "o", color=color, ms=4, label=f"measured {direction}")
            ax.plot(w, fit, "-", color=color, lw=1.2, label=f"fitted {direction}")
    ax.set(xlabel=r"$\Omega$ [rad/s]")


def plot_fit(fit, title: str | None = None):
    """Measured against fitted displacements $x_1(t)$, $x_2(t)$ (and sweep amplitudes), with
    the multiple-shooting segment boundaries as faint lines."""
    plt = _plt()
    rows = (2 if fit.t.size else 0) + len(fit.sweep)
    fig, axes = plt.subplots(max(rows, 1), 1, figsize=(10, 2.6 * max(rows, 1)), squeeze=False)
    axes = axes[:, 0]
    i = 0
    if fit.t.size:
        bounds = np.asarray(fit.segment_starts)[1:]
        for cart in range(2):
            ax = axes[i]
            ax.plot(fit.t, 1e3 * fit.x_data[:, cart], ".", ms=2.5, color="0.55", label="measured")
            ax.plot(fit.t, 1e3 * fit.x_fit[:, cart], "-", lw=1.0, color="k", label="fitted model")
            if bounds.size:
                for b in bounds:
                    ax.axvline(b, color="tab:blue", lw=0.4, alpha=0.3)
            ax.set(ylabel=f"$x_{cart + 1}$ [mm]")
            ax.legend(fontsize=7, loc="upper right")
            i += 1
        axes[i - 1].set(xlabel="t [s]")
    for curves in fit.sweep.values():
        ax = axes[i]
        for cart, marker in ((0, "o"), (1, "s")):
            for direction, color in (("up", FORWARD), ("down", BACKWARD)):
                sel = curves["direction"] == direction
                if np.any(sel):
                    w = curves["omega"][sel]
                    ax.plot(w, 1e3 * curves["data"][sel, cart], marker, color=color, ms=4,
                            mfc="none" if cart else color,
                            label=f"measured $a_{cart + 1}$ {direction}")  # fmt: skip
                    ax.plot(w, 1e3 * curves["fit"][sel, cart], "-", color=color, lw=1.0)
        ax.set(xlabel=r"$\Omega$ [rad/s]", ylabel="amplitude [mm]")
        ax.legend(fontsize=7)
        i += 1
    fig.suptitle(title or _fit_title(fit), fontsize=10)
    fig.tight_layout()
    return fig


def plot_residuals(fit, title: str | None = None):
    """Residuals (fitted − measured) against time for each cart, their histograms against the
    Gaussian of the estimated noise level, and sweep residuals against beam speed."""
    plt = _plt()
    rows = (2 if fit.t.size else 0) + len(fit.sweep)
    fig, axes = plt.subplots(max(rows, 1), 2, figsize=(11, 2.4 * max(rows, 1)), squeeze=False,
                             gridspec_kw={"width_ratios": [3, 1]})  # fmt: skip
    i = 0
    if fit.t.size:
        res = 1e3 * (fit.x_fit - fit.x_data)
        for cart in range(2):
            ax, hx = axes[i]
            ax.plot(fit.t, res[:, cart], lw=0.6, color="k")
            ax.axhline(0.0, color="0.6", lw=0.5)
            ax.set(ylabel=f"$x_{cart + 1}$ residual [mm]")
            s = 1e3 * fit.noise_std[cart]
            hx.hist(res[:, cart], bins=30, density=True, color="0.7")
            grid = np.linspace(-4 * s, 4 * s, 200)
            hx.plot(grid, np.exp(-0.5 * (grid / s) ** 2) / (s * np.sqrt(2 * np.pi)), "k-", lw=1)
            hx.set(xlabel="mm", title=f"rms {s:.3g} mm", yticks=[])
            i += 1
        axes[i - 1, 0].set(xlabel="t [s]")
    for curves in fit.sweep.values():
        ax, hx = axes[i]
        for cart in range(2):
            _sweep_panels(ax, curves, cart, residual=True)
        ax.set(ylabel="amplitude residual [mm]")
        hx.axis("off")
        i += 1
    fig.suptitle(title or "residuals: fitted model − measured", fontsize=10)
    fig.tight_layout()
    return fig

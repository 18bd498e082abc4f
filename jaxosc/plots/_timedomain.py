"""Time-domain figures: one orbit (paper Figs 6-8, 12), sweeps, and bifurcation diagrams (Figs
bif4, bif2)."""

import numpy as np

from ._common import BACKWARD, FORWARD, MARKERS, plt_module
from ._response import draw_response


def plot_orbit(orb, title: str | None = None, context: str | None = None):
    """The paper's orbit figure (Figs 6–8, 12, 121): $u_1(\\tau)$, $u_2(\\tau)$, both phase
    portraits with Poincaré points, and the $u_1$–$u_2$ plane. `title` replaces the default
    title (frequency, motion, $\\lambda_1$); `context` (case and friction) goes before it."""
    plt = plt_module()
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
    ax3.plot(
        orb.at_u2_max[:, 0], orb.at_u2_max[:, 1], ".", color="k", ms=5, label="at $u_2$ maxima"
    )
    ax3.plot(orb.strobe[:, 0], orb.strobe[:, 1], "x", color="tab:red", ms=4, label="stroboscopic")
    ax3.set(xlabel=r"$u_1$", ylabel=r"$u_1'$", title="(c)")
    ax3.legend(fontsize=7, loc="upper right")
    ax4.plot(ys[:, 2], ys[:, 3], lw=0.6, color="0.45")
    ax4.plot(
        orb.at_u1_max[:, 2], orb.at_u1_max[:, 3], ".", color="k", ms=5, label="at $u_1$ maxima"
    )
    ax4.plot(orb.strobe[:, 2], orb.strobe[:, 3], "x", color="tab:red", ms=4, label="stroboscopic")
    ax4.set(xlabel=r"$u_2$", ylabel=r"$u_2'$", title="(d)")
    ax4.legend(fontsize=7, loc="upper right")
    ax5.plot(ys[:, 2], ys[:, 0], lw=0.6, color="k")
    ax5.set(xlabel=r"$u_2$", ylabel=r"$u_1$", title="(e)")
    motion = orb.motion + (f" (period {orb.motion_period})" if orb.motion_period else "")
    lle = "" if np.isnan(orb.lle) else f", $\\lambda_1$ = {orb.lle:.4g}"
    head = f"{context}: " if context else ""
    fig.suptitle(title or f"{head}$\\omega$ = {orb.omega:g}: {motion}{lle}")
    return fig


def _no_roundoff_scale(ax, values, floor: float = 1e-3, signed: bool = False) -> None:
    """Values that are all below `floor` in magnitude (rest, round-off of 1e-13) are drawn on a
    0..0.1 axis (-0.1..0.1 when `signed`) with a note, not autoscaled to a x1e-13 axis that
    makes noise look like motion."""
    data = np.concatenate([np.ravel(np.asarray(v, float)) for v in values]) if values else []
    data = np.asarray(data)[np.isfinite(data)]
    if data.size and np.max(np.abs(data)) < floor:
        ax.set_ylim(-0.1 if signed else -0.005, 0.1)
        what = "|u|" if signed else "every amplitude"
        ax.text(
            0.5,
            0.75,
            f"at rest: {what} < {floor:g}",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.4",
        )


def plot_sweep(up=None, down=None, title: str | None = None):
    """√2·RMS amplitudes $a_1$, $a_2$ against $\\omega$ of an up (blue) and a down (red) sweep
    (the paper's "RK sweep" comparisons). `up`, `down`: single-sweep `SweepResult`s or `None`."""
    plt = plt_module()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for result, color, label, marker in (
        (up, FORWARD, "sweep up", "^"),
        (down, BACKWARD, "sweep down", "v"),
    ):
        if result is None:
            continue
        omega = np.asarray(result.value)
        amp = np.asarray(result.amplitude)
        for j, ax in enumerate(axes):
            ax.plot(omega, amp[:, j], marker, color=color, ms=3.5, lw=0.8, ls="-", label=label)
    for j, ax in enumerate(axes):
        ylabel = f"$a_{j + 1}$" + r" ($\sqrt{2}\,$RMS of " + f"$u_{j + 1}$)"
        ax.set(xlabel=r"$\omega$", ylabel=ylabel, title="(a)" if j == 0 else "(b)")
        _no_roundoff_scale(ax, [r.amplitude[:, j] for r in (up, down) if r is not None])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def plot_bifurcation(
    diagram,
    title: str | None = None,
    point_size: float = 1.5,
    cxa=None,
    lle_resolution: str | None = None,
    hb=None,
):
    """Paper Figs bif4 / bif2: (a) maxima of $u_1$, (b) $u_2$ at those maxima, (c) maxima of
    $u_2$, (d) the largest Lyapunov exponent $\\lambda_1$, against $\\omega$.

    `diagram`: a `BifurcationDiagram` (forward sweep blue, backward red, brute force black).
    Panel (d) is drawn only when $\\lambda_1$ was computed. `cxa`: an optional
    `FrequencyResponse` whose first-harmonic amplitudes $a_1$, $a_2$ are drawn in grey on panels
    (a) and (c) (solid stable, dashed unstable; for a nearly harmonic motion the maxima are close
    to them). The vertical range follows the simulated points, so averaged branches that the
    sweeps never visit may leave the frame. `hb`: an optional `HarmonicResponse` drawn the same
    way in green (its first-harmonic amplitudes, Hill stability). `lle_resolution` (e.g.
    "rk4, 200 steps per period, 50 periods") is written on panel (d): at the sweeps'
    resolution $\\lambda_1$ carries a ripple that converged exponents (docs/lyapunov.md: 800
    steps per period) do not.
    """
    plt = plt_module()
    parts = [
        (diagram.forward, FORWARD, "forward"),
        (diagram.backward, BACKWARD, "backward"),
        (diagram.brute, "k", "brute force"),
    ]
    parts = [p for p in parts if p[0] is not None]
    with_lle = any(r.lle is not None for r, _, _ in parts)
    rows = 4 if with_lle else 3
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True)
    panels = (
        # the maxima are sampled where u' changes sign from + to - (a local maximum of u)
        ("u1", r"maxima of $u_1$", "(a)"),
        ("u2_at_u1", r"$u_2$ at the maxima of $u_1$", "(b)"),
        ("u2", r"maxima of $u_2$", "(c)"),
    )
    for ax, (kind, ylabel, tag) in zip(axes, panels, strict=False):
        drawn = []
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
            drawn.append(y)
        _no_roundoff_scale(ax, drawn, signed=True)
        ax.set_ylabel(ylabel)
        ax.set_title(tag, loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    if cxa is not None or hb is not None:
        limits = [(ax.get_xlim(), ax.get_ylim()) for ax in axes[:3]]
        if cxa is not None:
            draw_response([axes[0], axes[2]], cxa, "0.45", "CxA", lw=1.0)
            for kind in dict.fromkeys(sp.kind for _, sp in cxa.special_points()):
                marker, name = MARKERS[kind]
                axes[0].plot([], [], marker, mfc="white", mec="0.45", ms=5.5, label=f"CxA {name}")
        if hb is not None:
            from ._harmonic import HB_COLOR, HB_MARKERS, draw_harmonic

            draw_harmonic([axes[0], axes[2]], hb, lw=1.0)
            for kind in dict.fromkeys(sp.kind for _, sp in hb.special_points()):
                marker, name = HB_MARKERS[kind]
                axes[0].plot([], [], marker, mfc="white", mec=HB_COLOR, ms=5.5, label=f"HB {name}")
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
                ax.plot(
                    np.asarray(result.value),
                    np.asarray(result.lle),
                    ".-",
                    color=color,
                    ms=2.5,
                    lw=0.6,
                    label=label,
                )
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_ylabel(r"$\lambda_1$ [1/$\tau$]")
        ax.set_title("(d)", loc="left", fontsize=10)
        if lle_resolution:
            ax.set_title(
                f"$\\lambda_1$ from {lle_resolution} (converged values need more: "
                "docs/lyapunov.md)",
                loc="right",
                fontsize=8,
                color="0.35",
            )
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"$\omega$")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig

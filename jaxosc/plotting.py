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

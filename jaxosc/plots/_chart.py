"""The stability chart: curves of special points in a parameter plane, over the LLE map."""

import numpy as np

from ._common import plt_module

COLOURS = {
    "tongue_edge": "black",
    "fold": "tab:blue",
    "branch_point": "tab:green",
    "hopf": "tab:orange",
    "torus": "tab:purple",
    "period_doubling": "tab:red",
}
LABELS = {
    "tongue_edge": "tongue edge",
    "fold": "fold",
    "branch_point": "branch point",
    "hopf": "Hopf",
    "torus": "torus (Neimark-Sacker)",
    "period_doubling": "period doubling",
}
SOURCES = {"floquet": "full eqs", "cxa": "CxA"}
MARK = {"cusp": "*", "bogdanov_takens": "D", "curves_meet": "o"}
AXIS = {"omega": r"$\omega$", "q": "$q$", "zeta1": r"$\zeta_1$", "zeta2": r"$\zeta_2$"}


def plot_stability_chart(chart, title: str | None = None):
    r"""Curves of a `StabilityChart` (CxA dashed, full equations solid; one colour per curve
    type, one legend entry per type and source) over its LLE map when it has one;
    codimension-two points marked; the ends where a curve stopped at its point cap inside the
    window marked ✕ ("stopped at max_points": the curve goes on), those on the window's edge
    not."""
    plt = plt_module()
    if chart.lle is not None:
        from ._maps import plot_lyapunov_map

        fig = plot_lyapunov_map(chart.lle)
        ax = fig.axes[0]
    else:
        fig, ax = plt.subplots(figsize=(7, 5))
    seen = set()
    for c in chart.curves:
        P = np.asarray(c.points).reshape(-1, 2)
        key = (c.kind, c.source)
        label = None if key in seen else f"{LABELS[c.kind]} ({SOURCES[c.source]})"
        seen.add(key)
        ax.plot(
            P[:, 0],
            P[:, 1],
            ls="--" if c.source == "cxa" else "-",
            color=COLOURS[c.kind],
            lw=1.4,
            label=label,
        )
    marked = set()
    for p in chart.codim2:
        if p.kind not in MARK:
            continue
        label = None if p.kind in marked else p.kind.replace("_", "-")
        marked.add(p.kind)
        ax.plot(*np.asarray(p.point), MARK[p.kind], color="k", ms=6, mfc="none", label=label)
    for e in getattr(chart, "ends", ()):
        if e.reason != "max_points":
            continue
        label = None if "max_points" in marked else "curve stopped at max_points"
        marked.add("max_points")
        ax.plot(
            *np.asarray(e.point), "x", color=COLOURS.get(e.curve, "k"), ms=7, mew=1.6, label=label
        )
    x0, x1, y0, y1 = chart.box
    ax.set(
        xlim=(x0, x1),
        ylim=(y0, y1),
        xlabel=AXIS.get(chart.plane[0], chart.plane[0]),
        ylabel=AXIS.get(chart.plane[1], chart.plane[1]),
    )
    if seen or marked:
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig

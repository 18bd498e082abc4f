"""Attractors over a parameter: stacked basin fractions and the erosion profile."""

import numpy as np

from ._common import plt_module

_NAMES = {"omega": r"$\omega$", "q": "$q$", "mu": r"$\mu$", "p": "$p$", "alpha": r"$\alpha$"}
_FIXED = {"rest": "0.8", "divergent": "k", "chaotic": "gold", "quasi-periodic": "tab:cyan"}
_CYCLE = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
_CYCLE += ["tab:pink", "tab:olive", "0.35"]


def _label(a) -> str:
    text = f"{a.id}: {a.kind}" + (f" {a.period}" if a.period else "")
    return text + (f" (twin of {a.twin_of})" if a.twin_of is not None else "")


def _colours(attractors) -> list:
    """Rest grey, divergent black, the first chaotic and quasi-periodic ones gold and cyan, the
    others (periodic, later chaotic or quasi-periodic ones) from a cycle."""
    out, n, used = [], 0, set()
    for a in attractors:
        if a.kind in _FIXED and (a.kind in ("rest", "divergent") or a.kind not in used):
            out.append(_FIXED[a.kind])
            used.add(a.kind)
        else:
            out.append(_CYCLE[n % len(_CYCLE)])
            n += 1
    return out


def plot_attractors(result, title: str | None = None, attractor: int | None = None):
    """Basin fractions stacked against the parameter and the integrity factor against it (the
    erosion profile), births (▲) and deaths (▼) marked, from an `AttractorContinuation`; for
    two parameters the map of one attractor's fraction (`attractor`, an id) and of its
    integrity factor."""
    plt = plt_module()
    atts = result.attractors
    colours = _colours(atts)
    if len(result.names) == 2:
        return _plot_map(plt, result, title, attractor, colours)
    x = np.asarray(result.axes[0])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    stack = [np.nan_to_num(a.fractions) for a in atts] + [np.asarray(result.unclassified)]
    top.stackplot(
        x,
        *stack,
        colors=colours + ["white"],
        labels=[_label(a) for a in atts] + ["unclassified"],
        edgecolor="0.3",
        linewidth=0.3,
    )
    top.set(ylabel="basin fraction", ylim=(0, 1), xlim=(x[0], x[-1]))
    for a, colour in zip(atts, colours, strict=True):
        r = np.asarray(a.integrity_factor)
        bottom.plot(x, r, "-o", ms=2.5, color=colour, lw=1.2)
        for value, marker in ((a.born, "^"), (a.dies, "v")):
            if value is not None:
                i = int(np.argmin(np.abs(x - value)))
                y = r[i] if np.isfinite(r[i]) else 0.0
                bottom.plot([value], [y], marker, color=colour, ms=8, mec="k", mew=0.6)
                top.axvline(value, color=colour, ls=":", lw=0.8)
    bottom.set(
        xlabel=_NAMES.get(result.names[0], result.names[0]),
        ylabel=f"integrity factor (grid spacing {max(result.resolution):.3g})",
        ylim=(0, None),
    )
    bottom.grid(alpha=0.3)
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    if title:
        top.set_title(title)
    fig.tight_layout()
    return fig


def _plot_map(plt, result, title, attractor, colours):
    y, x = (np.asarray(a) for a in result.axes)  # rows = first parameter
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    chosen = next((a for a in result.attractors if a.id == attractor), None)
    for ax, key, label in (
        (axes[0], "fractions", "basin fraction"),
        (axes[1], "integrity_factor", "integrity factor"),
    ):
        ax.set_facecolor("0.6")  # absent: grey
        if chosen is not None:
            z = np.asarray(getattr(chosen, key)).reshape(y.size, x.size)
            mesh = ax.pcolormesh(
                x, y, np.ma.masked_invalid(z), shading="nearest", cmap="viridis", rasterized=True
            )
            fig.colorbar(mesh, ax=ax, label=label)
        ax.set(
            xlabel=_NAMES.get(result.names[1], result.names[1]),
            ylabel=_NAMES.get(result.names[0], result.names[0]),
        )
    if chosen is not None:
        fig.suptitle(((title + ": ") if title else "") + f"attractor {_label(chosen)}")
    elif title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig

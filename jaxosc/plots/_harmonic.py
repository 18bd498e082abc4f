"""Harmonic-balance frequency responses: branches by Hill stability, special points marked."""

import numpy as np

from ._common import plt_module, stability_runs

# Markers of the special points of HB branches (as the orbit figures of docs/floquet.md).
HB_MARKERS = {
    "fold": ("o", "fold"),
    "branch_point": ("s", "branch point"),
    "neimark_sacker": ("^", "Neimark–Sacker"),
    "period_doubling": ("D", "period doubling"),
}


# Colour of harmonic-balance branches overlaid on other figures (frequency_response,
# bifurcation: `--hb H`).
HB_COLOR = "tab:green"


def draw_harmonic(axes, response, color=HB_COLOR, label=None, lw=1.3, markers=True):
    """Draw the branches of a `HarmonicResponse` on `axes` = (a1 panel, a2 panel): solid stable,
    dashed unstable (Hill), the trivial state and the special points in `color`, and one
    legend entry "HB, H = …" (stable / unstable) on the first panel."""
    for br in response.branches:
        for j, ax in enumerate(axes):
            for x, y, st in stability_runs(br.parameter, br.amplitudes[:, j], br.stable):
                ax.plot(x, y, "-" if st else "--", color=color, lw=lw if st else 0.9 * lw)
    if markers:
        for _, sp in response.special_points():
            for j, ax in enumerate(axes):
                ax.plot(
                    sp.parameter,
                    (sp.a1, sp.a2)[j],
                    HB_MARKERS[sp.kind][0],
                    mfc="white",
                    mec=color,
                    ms=5.5,
                    mew=1.2,
                    zorder=5,
                )
    label = label or f"HB, H = {response.problem.harmonics}"
    axes[0].plot([], [], "-", color=color, lw=lw, label=f"{label} stable")
    axes[0].plot([], [], "--", color=color, lw=0.9 * lw, label=f"{label} unstable")


def plot_harmonic_response(response, *, cxa=None, sub=None, title: str | None = None):
    """HB frequency response $a_1(\\omega)$, $a_2(\\omega)$ (first harmonics): solid stable,
    dashed unstable (Hill's method), special points marked.

    **Arguments:** `response`, a `HarmonicResponse` (drawn in black); `cxa`, an optional CxA
    `FrequencyResponse` overlaid in grey; `sub`, an optional `HarmonicResponse` of period 2T
    (`subharmonic_response`) in purple, its amplitudes those of the ω/2 harmonic; `title`.
    """
    plt = plt_module()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    if cxa is not None:
        for br in cxa.branches:
            amp = 2.0 * np.hypot(br.z[:, 0::2], br.z[:, 1::2])
            for j, ax in enumerate(axes):
                for x, y, st in stability_runs(br.lam, amp[:, j], br.stable):
                    ax.plot(x, y, "-" if st else "--", color="0.65", lw=1.0)
        axes[0].plot([], [], "-", color="0.65", label="CxA")
    for br in response.branches:
        for j, ax in enumerate(axes):
            for x, y, st in stability_runs(br.parameter, br.amplitudes[:, j], br.stable):
                ax.plot(x, y, "-" if st else "--", color="k", lw=1.4 if st else 1.2)
    if sub is not None:
        draw_harmonic(
            axes,
            sub,
            color="tab:purple",
            label=f"HB, period {sub.problem.period}T, H = {sub.problem.harmonics} (of ω/2),",
        )
    tl = np.asarray(response.trivial_parameter)
    for ax in axes:
        for x, y, st in stability_runs(tl, np.zeros_like(tl), response.trivial_stable):
            ax.plot(x, y, "-" if st else "--", color="k", lw=1.4 if st else 1.2)
    for _, sp in response.special_points():
        marker = HB_MARKERS[sp.kind][0]
        for j, ax in enumerate(axes):
            ax.plot(
                sp.parameter,
                (sp.a1, sp.a2)[j],
                marker,
                mfc="white",
                mec="tab:red",
                ms=5.5,
                mew=1.2,
                zorder=5,
            )
    H = response.problem.harmonics
    axes[0].plot([], [], "-", color="k", label=f"HB, H = {H}, stable")
    axes[0].plot([], [], "--", color="k", label=f"HB, H = {H}, unstable")
    # the legend names only the kinds of special point drawn
    drawn = {sp.kind for _, sp in response.special_points()}
    if sub is not None:
        drawn |= {sp.kind for _, sp in sub.special_points()}
    for kind, (marker, name) in HB_MARKERS.items():
        if kind in drawn:
            axes[0].plot([], [], marker, mfc="white", mec="tab:red", ms=5.5, label=name)
    for j, ax in enumerate(axes):
        ax.set(xlabel=r"$\omega$", ylabel=f"$a_{j + 1}$ (first harmonic)")
        ax.set_xlim(*response.lam_range)
        ax.grid(alpha=0.3)
        ax.set_title(f"({'ab'[j]}) cart {j + 1}")
    axes[0].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig

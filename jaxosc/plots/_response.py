"""CxA frequency responses (paper Figs diff_mass_analytical, same_mass_analytical)."""

import numpy as np

from ._common import BACKWARD, FORWARD, MARKERS, fit_ylim, plt_module, stability_runs


def draw_response(axes, response, color, label, lw=1.4, trivial_z=1.5):
    for br in response.branches:
        amp = br.amplitude
        for j, ax in enumerate(axes):
            for x, y, st in stability_runs(br.value, amp[:, j], br.stable):
                ax.plot(x, y, "-" if st else "--", color=color, lw=lw if st else 0.9 * lw)
    tr = response.trivial
    for ax in axes:
        for x, y, st in stability_runs(tr.value, np.zeros_like(tr.value), tr.stable):
            ax.plot(
                x, y, "-" if st else "--", color=color, lw=lw if st else 0.9 * lw, zorder=trivial_z
            )
    for _, sp in response.special_points():
        marker = MARKERS[sp.kind][0]
        amp = sp.amplitude
        for j, ax in enumerate(axes):
            ax.plot(sp.value, amp[j], marker, mfc="white", mec=color, ms=5.5, mew=1.2, zorder=5)
    axes[0].plot([], [], "-", color=color, lw=lw, label=f"{label} stable")
    axes[0].plot([], [], "--", color=color, lw=0.9 * lw, label=f"{label} unstable")


def _annotate_gradients(axes, response, gradients) -> list[str]:
    """Number the special points that have gradients on `axes`; return one line per point,
    `n: kind at ω: dω/dname = value, ...`, for the figure's footer."""
    lines = []
    points = sorted(
        zip(response.special_points(), gradients, strict=True), key=lambda t: t[0][1].value
    )
    for (_, sp), entry in points:
        grads = {k: v for k, v in (entry.get("gradients") or {}).items() if v is not None}
        if not grads:
            continue
        n = len(lines) + 1
        for ax in axes:
            ax.annotate(
                str(n),
                (sp.value, sp.amplitude[0]),
                xytext=(3, 3),
                textcoords="offset points",
                fontsize=7,
                color="0.2",
            )
        text = ", ".join(f"dω/d{name} = {value:.3g}" for name, value in grads.items())
        lines.append(f"{n}: {sp.kind.replace('_', ' ')} at ω = {sp.value:.4f}: {text}")
    return lines


def plot_frequency_response(
    response,
    *,
    other=None,
    sweep=None,
    zoom=None,
    labels=("CxA", "CxA (other)"),
    title: str | None = None,
    hb=None,
    gradients=None,
):
    """CxA frequency response $a_1(\\omega)$, $a_2(\\omega)$: solid stable, dashed unstable,
    special points marked (paper Figs diff_mass_analytical, same_mass_analytical).

    **Arguments:**

    - `response`: a `FrequencyResponse` (drawn in black).
    - `other`: optional second `FrequencyResponse` overlaid in orange (e.g. without friction).
    - `sweep`: optional `{"up": SweepResult, "down": SweepResult}` of the time-domain sweep,
      drawn as √2·RMS points (up blue, down red; the paper's comparison figures).
    - `zoom`: optional `(omega_lo, omega_hi)`: a second row of panels over that range.
    - `labels`: legend names of `response` and `other`.
    - `hb`: optional `HarmonicResponse` overlaid in green (first-harmonic amplitudes, Hill
      stability; legend "HB, H = …").
    - `gradients`: optional per special point of `response` (its `special_points()` order)
      the `{"gradients": {name: dω/dname}}` of `special_point_gradients`; written beside each
      point on the $a_1$ panels.
    """
    from ._harmonic import HB_MARKERS, draw_harmonic

    plt = plt_module()
    rows = 2 if zoom is not None else 1
    fig, axes = plt.subplots(rows, 2, figsize=(11, 4.2 * rows), squeeze=False)
    for r in range(rows):
        row = axes[r]
        if other is not None:
            # the other trivial state on top: its unstable part (a tongue) stays visible
            draw_response(row, other, "tab:orange", labels[1], lw=1.2, trivial_z=2.5)
        draw_response(row, response, "k", labels[0])
        if hb is not None:
            draw_harmonic(row, hb)
        if sweep is not None:
            for key, color, name in (
                ("up", FORWARD, "RK sweep up"),
                ("down", BACKWARD, "RK sweep down"),
            ):
                res = sweep.get(key)
                if res is None:
                    continue
                amp = np.asarray(res.amplitude)
                for j, ax in enumerate(row):
                    ax.plot(
                        res.omega,
                        amp[:, j],
                        "o" if key == "up" else "x",
                        color=color,
                        ms=3.5,
                        mew=1.0,
                        label=name if j == 0 else None,
                    )
        for j, ax in enumerate(row):
            ax.set(xlabel=r"$\omega$", ylabel=f"$a_{j + 1}$")
            ax.grid(alpha=0.3)
            if r == 1:
                lo, hi = zoom
                ax.set_xlim(lo, hi)
                ax.autoscale(axis="y")
                ax.set_title(f"({'cd'[j]}) zoom, cart {j + 1}")
                fit_ylim(ax, lo, hi)
            else:
                ax.set_xlim(*response.omega_range)
                ax.set_title(f"({'ab'[j]}) cart {j + 1}")
    footer = []
    if gradients is not None:
        footer = _annotate_gradients(axes[:, 0], response, gradients)
    # the legend names only the kinds of special point drawn
    shown = []
    for res, table in ((response, MARKERS), (other, MARKERS), (hb, HB_MARKERS)):
        if res is not None:
            for _, sp in res.special_points():
                if table[sp.kind] not in shown:
                    shown.append(table[sp.kind])
    for marker, name in shown:
        axes[0, 0].plot([], [], marker, mfc="white", mec="k", ms=5.5, label=name)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    if footer:
        # two columns of "n: kind at omega: gradients" under the panels
        half = (len(footer) + 1) // 2
        height = 0.03 * half * 4.2 / fig.get_figheight() + 0.02
        for col, part in enumerate((footer[:half], footer[half:])):
            fig.text(0.01 + 0.5 * col, 0.01, "\n".join(part), fontsize=7, va="bottom")
        fig.tight_layout(rect=(0, height, 1, 1))
    else:
        fig.tight_layout()
    return fig

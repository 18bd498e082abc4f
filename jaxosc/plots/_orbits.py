"""Periodic orbits of the full equations: one orbit with its multipliers, branches, and the
comparison with CxA."""

import numpy as np

from ._common import plt_module, stability_runs

_PERIOD_COLORS = {1: "tab:blue", 2: "tab:orange", 4: "tab:green", 8: "tab:purple"}
_SPECIAL_MARKERS = {
    "fold": ("o", "fold"),
    "branch_point": ("s", "branch point"),
    "period_doubling": ("D", "period doubling"),
    "neimark_sacker": ("^", "Neimark–Sacker"),
}


def plot_floquet_orbit(orbit, ts, ys, title: str | None = None, context: str | None = None):
    """One periodic orbit: (a) $u_1, u_2$ over the orbit period, (b) phase portraits with the
    sampled state, (c) Floquet multipliers against the unit circle.

    `orbit`: an unbatched `PeriodicOrbit`; `ts`, `ys`: its trajectory (`orbit_trajectory`);
    `title` replaces the default title, `context` (case and friction) goes before it.
    """
    plt = plt_module()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    ax = axes[0]
    ax.plot(ts, ys[:, 0], color="k", lw=1, label="$u_1$")
    ax.plot(ts, ys[:, 2], color="tab:red", lw=1, label="$u_2$")
    ax.set(xlabel=r"$\tau$", ylabel="$u$", title="(a)")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(ys[:, 0], ys[:, 1], color="k", lw=1, label="$(u_1, u_1')$")
    ax.plot(ys[:, 2], ys[:, 3], color="tab:red", lw=1, label="$(u_2, u_2')$")
    ax.plot(
        orbit.state[[0, 2]], orbit.state[[1, 3]], "o", color="tab:blue", ms=5, label="sampled state"
    )
    ax.set(xlabel="$u$", ylabel="$u'$", title="(b)")
    ax.legend(fontsize=8)
    ax = axes[2]
    phi = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(phi), np.sin(phi), color="0.5", lw=0.8)
    mult = np.asarray(orbit.multipliers)
    ax.plot(mult.real, mult.imag, "x", color="tab:blue", ms=8, mew=2)
    ax.set(xlabel=r"Re $\mu$", ylabel=r"Im $\mu$", title="(c) Floquet multipliers", aspect="equal")
    ax.grid(alpha=0.3)
    if bool(orbit.converged):
        word = ("stable" if bool(orbit.stable) else "unstable") + (
            f", $|\\mu|_{{max}}$ = {float(orbit.spectral_radius):.4f}"
        )
    else:
        word = "not converged, stability undetermined (last Newton iterate)"
    head = f"{context}: " if context else ""
    fig.suptitle(
        title or f"{head}$\\omega$ = {float(orbit.parameter):g}, period {orbit.period}: {word}"
    )
    fig.tight_layout()
    return fig


def _draw_orbit_branches(axes, branches, amplitudes, lw=1.6, label=True):
    seen = set()
    for br, amp in zip(branches, amplitudes, strict=True):
        color = _PERIOD_COLORS.get(br.period, "tab:brown")
        value, stable_at = np.asarray(br.value), np.asarray(br.stable)
        amp = np.asarray(amp)
        if getattr(br, "termination", None) == "closed" and len(value) > 1:
            # a closed loop ends a step short of its start: draw the closing step too
            value, amp = np.append(value, value[0]), np.vstack([amp, amp[:1]])
            stable_at = np.append(stable_at, stable_at[0])
        for j, ax in enumerate(axes):
            for x, y, stable in stability_runs(value, amp[:, j], stable_at):
                key = (br.period, stable)
                text = f"period {br.period}, " + ("stable" if stable else "unstable")
                ax.plot(
                    x,
                    y,
                    "-" if stable else "--",
                    color=color,
                    lw=lw,
                    label=text if label and j == 0 and key not in seen else None,
                )
                if j == 0:
                    seen.add(key)


def plot_orbit_branches(branches, amplitudes, title: str | None = None):
    """Continued branches of periodic orbits: first-harmonic amplitudes $a_1$, $a_2$ against
    $\\omega$; solid stable, dashed unstable (Floquet), colour by period; special points marked.

    `branches`: orbit `Branch`es; `amplitudes`: one `(M, 2)` array per branch (e.g. the
    `"harmonic"` entry of `orbit_amplitudes`).
    """
    plt = plt_module()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    _draw_orbit_branches(axes, branches, amplitudes)
    done = set()
    for br, amp in zip(branches, amplitudes, strict=True):
        for sp in br.special_points:
            marker, name = _SPECIAL_MARKERS[sp.kind]
            i = min(sp.index + 1, len(br.value) - 1)
            for j, ax in enumerate(axes):
                ax.plot(
                    sp.value,
                    0.5 * (amp[sp.index, j] + amp[i, j]),
                    marker,
                    mfc="white",
                    mec="k",
                    ms=6,
                    label=name if j == 0 and sp.kind not in done else None,
                )
            done.add(sp.kind)
    for j, ax in enumerate(axes):
        ax.set(
            xlabel=r"$\omega$",
            ylabel=f"$a_{j + 1}$ (first harmonic)",
            title=f"({'ab'[j]}) cart {j + 1}",
        )
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_floquet_comparison(comparison, title: str | None = None, context: str | None = None):
    """Full-equation periodic orbits (Floquet stability) over the averaged CxA branches.

    (a), (b): first-harmonic amplitudes $a_1$, $a_2$: CxA in grey (solid stable, dashed
    unstable), continued orbit branches in colour (solid stable, dashed unstable, colour by
    period), CxA points whose label the Floquet multipliers contradict as red crosses, and the
    disagreement intervals shaded; (c) the largest multiplier modulus along the orbit branches;
    (d) the largest real part of the slow-flow eigenvalues along the CxA branches ((c), (d):
    thick where stable, thin where unstable).

    `comparison`: a `CxaComparison`; `context` (case and friction) goes before the title.
    """
    plt = plt_module()
    fig, axes = plt.subplots(2, 2, figsize=(12.5, 8), sharex=True)
    response = comparison.response
    for br in response.branches:
        amp = br.amplitude
        for j in range(2):
            for x, y, stable in stability_runs(br.value, amp[:, j], br.stable):
                axes[0, j].plot(
                    x, y, "-" if stable else "--", color="0.55", lw=2.6, alpha=0.6, label=None
                )
        lead = np.max(np.real(br.eigenvalues), axis=1)
        for x, y, stable in stability_runs(br.value, lead, br.stable):
            axes[1, 1].plot(x, y, "-", color="k" if stable else "0.6", lw=1.8 if stable else 1)
    for j in range(2):
        axes[0, j].plot([], [], "-", color="0.55", lw=2.6, alpha=0.6, label="CxA stable")
        axes[0, j].plot([], [], "--", color="0.55", lw=2.6, alpha=0.6, label="CxA unstable")
    _draw_orbit_branches(axes[0], comparison.branches, comparison.amplitudes, lw=1.3)
    for br in comparison.branches:
        color = _PERIOD_COLORS.get(br.period, "tab:brown")
        radius = np.abs(br.eigenvalues[:, 0])
        for x, y, stable in stability_runs(br.value, radius, br.stable):
            axes[1, 0].plot(
                x, y, "-", color=color, lw=1.8 if stable else 0.9, alpha=1.0 if stable else 0.6
            )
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
    axes[1, 1].set(
        ylabel=r"$\max\,\mathrm{Re}\,\lambda$ (slow flow)", title="(d) CxA", xlabel=r"$\omega$"
    )
    for j in range(2):
        axes[0, j].set(ylabel=f"$a_{j + 1}$ (first harmonic)", title=f"({'ab'[j]}) cart {j + 1}")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.set_xlim(*comparison.omega_range)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    a = comparison.agreement()
    head = f"{context}: " if context else ""
    fig.suptitle(
        title
        or f"{head}Floquet vs CxA ({response.friction} friction averaging): "
        f"{a['agree']}/{a['compared']} matched CxA points agree"
    )
    fig.tight_layout()
    return fig

r"""`stability_chart`: every piece of the chart, each a checkpointed chunk."""

import numpy as np

from ..io._checkpoint import run_chunks
from ..model._oscillator import OSCILLATOR
from ._chart import StabilityChart, chart_points, clean, curves_from_arrays, curves_to_arrays

PIECE_OFFSET = 100_000  # chunk indices of the pieces (the LLE map's chunks come first)


def stability_chart(
    params,
    plane,
    box,
    *,
    system=OSCILLATOR,
    cxa: bool = True,
    friction: str = "sign",
    orbit_curves=None,
    checkpoint=None,
    progress=None,
    notes=(),
) -> StabilityChart:
    r"""The stability chart of `system` in the plane `plane` over the window `box`.

    **Arguments:**

    - `params`: the system's parameters (the plane's two fields are varied).
    - `plane`: two parameter names `(x, y)`; `box`: `(x0, x1, y0, y1)`.
    - `system`: a `System` with the rest state $y = 0$ (tongue edges); the CxA curves are the
      oscillator's (`cxa`, with the friction averaging `friction`; the plane must contain
      `"omega"`).
    - `orbit_curves`: a callable `() -> (curves, codim2)` or `() -> (curves, codim2, notes)`
      for the periodic-orbit curves of the full equations, or None; its notes (crossings of
      curves that are different orbits, seeds left out) join the chart's.
    - `checkpoint`: a `Checkpoint` (each finished piece is kept and resumed); `progress(done,
      total)` per piece; `notes`: notes to keep with the chart.

    **Returns:** a `StabilityChart` (without an LLE map): its `codim2` the pieces' own
    codimension-two points and the meetings of one model's curves, its `ends` every other end
    of a curve (`chart_points`).
    """
    from ._cxa import cxa_curves
    from ._rest import rest_state_edges

    plane, box = tuple(plane), tuple(float(v) for v in box)
    notes = list(notes)
    pieces = [lambda: (rest_state_edges(system, params, plane, box), ())]
    if cxa and system == OSCILLATOR:
        if "omega" in plane:
            pieces.append(lambda: cxa_curves(params, plane, box, friction=friction))
        else:
            notes.append("CxA curves need omega in the plane: not computed")
    if orbit_curves is not None:
        pieces.append(orbit_curves)

    def compute(i, carry):
        curves, codim2, *said = pieces[i]()
        arrays = curves_to_arrays(clean(curves), codim2)
        arrays["piece_notes"] = np.array([str(n) for n in (said[0] if said else ())], dtype=str)
        return arrays, None

    parts = run_chunks(
        compute, len(pieces), checkpoint=checkpoint, progress=progress, offset=PIECE_OFFSET
    )
    curves, codim2 = [], []
    for arrays in parts:
        c, p = curves_from_arrays(arrays)
        curves += c
        codim2 += p
        notes += [str(n) for n in arrays.get("piece_notes", ())]
    if any(c.flagged for c in curves):
        notes.append("some curves had non-finite points: removed (flagged)")
    # the pieces' own "end" points are replaced by the ends read off all curves together
    codim2 = [p for p in codim2 if p.kind != "end"]
    meets, ends = chart_points(curves, box)
    capped = [e for e in ends if e.reason == "max_points"]
    if capped:
        names = ", ".join(dict.fromkeys(f"{e.curve} ({e.source})" for e in capped))
        notes.append(
            f"{len(capped)} curve side(s) stopped at max_points inside the window: {names}"
        )
    return StabilityChart(
        plane=plane,
        box=box,
        curves=tuple(curves),
        codim2=tuple(codim2) + meets,
        notes=tuple(notes),
        ends=ends,
    )

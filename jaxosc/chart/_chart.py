r"""The stability chart in two parameters: curves of special points from every source, the
codimension-two points on them, and their conversion to arrays and JSON.

Pieces: the rest state's tongue edges (`_rest.rest_state_edges`, source `"floquet"`), the
CxA curves (`_cxa.cxa_curves`, source `"cxa"`), and the periodic-orbit curves of the full
equations (source `"floquet"`, computed in `orbits/`), each a tuple of `Curve` with a tuple of
`Codim2Point`; `chart_codim2` adds the ends and meeting points of all curves together.
"""

import dataclasses

import numpy as np

from ..continuation._core import segment_distance
from ..continuation._curves import Codim2Point, Curve

# an end "on the window edge" within this fraction of the window's size
EDGE_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class StabilityChart:
    """Curves of special points in a parameter plane.

    **Fields:** `plane` (the two parameter names, x then y); `box` `(x0, x1, y0, y1)`;
    `curves` (tuple of `Curve`); `codim2` (tuple of `Codim2Point`); `notes` (tuple of str:
    what was not computed and why); `lle` (a `LyapunovMap` with rows the plane's second
    parameter, or None)."""

    plane: tuple
    box: tuple
    curves: tuple
    codim2: tuple
    notes: tuple = ()
    lle: object = None

    def to_json(self) -> dict:
        return {
            "plane": list(self.plane),
            "range": [float(v) for v in self.box],
            "curves": [c.to_json() for c in self.curves],
            "codim2_points": [p.to_json() for p in self.codim2],
            "notes": list(self.notes),
        }


def clean(curves) -> tuple:
    """Curves without non-finite points (flagged), empty ones dropped."""
    out = []
    for c in curves:
        c = c.cleaned()
        if len(np.asarray(c.points).reshape(-1, 2)):
            out.append(c)
    return tuple(out)


def _on_edge(point, box) -> bool:
    x0, x1, y0, y1 = box
    tol = EDGE_TOL * max(x1 - x0, y1 - y0) + 1e-12
    x, y = point
    return min(abs(x - x0), abs(x - x1), abs(y - y0), abs(y - y1)) <= tol


def _distance(point, curve) -> float:
    P = np.asarray(curve.points).reshape(-1, 2)
    if len(P) == 1:
        return float(np.linalg.norm(P[0] - point))
    return min(segment_distance(point, P[k], P[k + 1]) for k in range(len(P) - 1))


def chart_codim2(curves, box, *, meet_tol: float = 5e-3, known=()) -> tuple:
    """Ends of curves as codimension-two points: on the window edge (`"end"`), or inside it
    where another curve passes within `meet_tol` of the window's size (`"curves_meet"`; a side
    that stopped at its point cap, `"max_points"`, is an `"end"` wherever it is). An end that
    a curve's source already reported (a point of `known` from the same source at that end) is
    not reported again."""
    scale = max(box[1] - box[0], box[3] - box[2])
    reported = [(k.source, np.asarray(k.point, dtype=float)) for k in known]
    out = []
    for i, c in enumerate(curves):
        P = np.asarray(c.points).reshape(-1, 2)
        if len(P) == 0 or tuple(c.status) == ("closed", "closed"):
            continue
        for end, why in ((P[0], c.status[0]), (P[-1], c.status[-1])):
            if why == "bogdanov_takens":
                continue  # reported by the curve's source
            if any(
                src == c.source and np.linalg.norm(pt - end) <= 1e-9 * scale for src, pt in reported
            ):
                continue
            if _on_edge(end, box):
                out.append(Codim2Point("end", end.copy(), c.source, f"{c.kind} at the window edge"))
                continue
            near = [
                (d.kind, d.source)
                for j, d in enumerate(curves)
                if j != i and _distance(end, d) < meet_tol * scale
            ]
            if near and why != "max_points":  # a side cut short meets nothing
                kinds = ", ".join(f"{k} ({s})" for k, s in dict.fromkeys(near))
                detail = f"{c.kind} ({c.source}) ends on {kinds}"
                out.append(Codim2Point("curves_meet", end.copy(), c.source, detail))
            else:
                out.append(Codim2Point("end", end.copy(), c.source, f"{c.kind}: {why}"))
    return tuple(out)


def curves_to_arrays(curves, codim2, prefix: str = "") -> dict:
    """Flat arrays of curves and points (a data file, a checkpoint chunk)."""
    pts = [np.asarray(c.points, float).reshape(-1, 2) for c in curves]
    offsets = np.cumsum([0] + [len(p) for p in pts])
    out = {
        prefix + "points": np.concatenate(pts) if pts else np.zeros((0, 2)),
        prefix + "offsets": offsets.astype(np.int64),
        prefix + "kind": np.array([c.kind for c in curves], dtype="U16"),
        prefix + "source": np.array([c.source for c in curves], dtype="U8"),
        prefix + "status": np.array([list(c.status) for c in curves], dtype="U24").reshape(-1, 2),
        prefix + "detail": np.array([c.detail for c in curves], dtype="U64"),
        prefix + "flagged": np.array([c.flagged for c in curves], dtype=bool),
        prefix + "codim2_kind": np.array([p.kind for p in codim2], dtype="U24"),
        prefix + "codim2_point": np.array([np.asarray(p.point, float) for p in codim2]).reshape(
            -1, 2
        ),
        prefix + "codim2_source": np.array([p.source for p in codim2], dtype="U8"),
        prefix + "codim2_detail": np.array([p.detail for p in codim2], dtype="U96"),
    }
    return out


def curves_from_arrays(arrays, prefix: str = "") -> tuple:
    """`(curves, codim2)` back from `curves_to_arrays` (states are not kept)."""
    a = {k: np.asarray(v) for k, v in arrays.items()}
    off = a[prefix + "offsets"]
    curves = tuple(
        Curve(
            kind=str(a[prefix + "kind"][i]),
            source=str(a[prefix + "source"][i]),
            points=a[prefix + "points"][off[i] : off[i + 1]],
            status=tuple(str(s) for s in a[prefix + "status"][i]),
            detail=str(a[prefix + "detail"][i]),
            flagged=bool(a[prefix + "flagged"][i]),
        )
        for i in range(len(off) - 1)
    )
    codim2 = tuple(
        Codim2Point(
            str(a[prefix + "codim2_kind"][i]),
            a[prefix + "codim2_point"][i],
            str(a[prefix + "codim2_source"][i]),
            str(a[prefix + "codim2_detail"][i]),
        )
        for i in range(len(a[prefix + "codim2_kind"]))
    )
    return curves, codim2

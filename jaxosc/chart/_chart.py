r"""The stability chart in two parameters: curves of special points from every source, the
codimension-two points on them, and their conversion to arrays and JSON.

Pieces: the rest state's tongue edges (`_rest.rest_state_edges`, source `"floquet"`), the
CxA curves (`_cxa.cxa_curves`, source `"cxa"`), and the periodic-orbit curves of the full
equations (source `"floquet"`, computed in `orbits/`), each a tuple of `Curve` with a tuple of
`Codim2Point`; `chart_points` sorts the ends of all curves together into meetings of one
model's curves (codimension-two points) and plain ends (`CurveEnd`: the window's edge, the
point cap, ...).
"""

import dataclasses

import numpy as np

from ..continuation._core import segment_distance
from ..continuation._curves import Codim2Point, Curve

# an end "on the window edge" within this fraction of the window's size
EDGE_TOL = 1e-9
# ends at a point that the curve's source reports as a codimension-two point itself
SOURCE_REPORTED = ("bogdanov_takens", "resonance")


@dataclasses.dataclass(frozen=True)
class CurveEnd:
    """Where one side of a curve stops without a codimension-two point there.

    **Fields:** `point` `(2,)`; `source` (the curve's); `curve` (its kind); `reason` (the
    curve's status at that end: `"range"` for the window's edge, `"max_points"` where the
    side ran out of points, `"min_step"`, ...); `detail` (one line saying so)."""

    point: np.ndarray
    source: str
    curve: str
    reason: str
    detail: str

    def to_json(self) -> dict:
        return {
            "point": [float(v) for v in np.asarray(self.point)],
            "source": self.source,
            "curve": self.curve,
            "reason": self.reason,
            "detail": self.detail,
        }


@dataclasses.dataclass(frozen=True)
class StabilityChart:
    """Curves of special points in a parameter plane.

    **Fields:** `plane` (the two parameter names, x then y); `box` `(x0, x1, y0, y1)`;
    `curves` (tuple of `Curve`); `codim2` (tuple of `Codim2Point`: where curves of one
    model meet or a codimension-two condition holds); `ends` (tuple of `CurveEnd`: the other
    ends of the curves, at the window's edge, at the point cap, ...); `notes` (tuple of str:
    what was not computed and why); `lle` (a `LyapunovMap` with rows the plane's second
    parameter, or None)."""

    plane: tuple
    box: tuple
    curves: tuple
    codim2: tuple
    notes: tuple = ()
    lle: object = None
    ends: tuple = ()

    def to_json(self) -> dict:
        return {
            "plane": list(self.plane),
            "range": [float(v) for v in self.box],
            "curves": [c.to_json() for c in self.curves],
            "codim2_points": [p.to_json() for p in self.codim2],
            "ends": [e.to_json() for e in self.ends],
            "notes": list(self.notes),
        }

    def capped(self) -> tuple:
        """The ends where a side stopped at its point cap (`"max_points"`)."""
        return tuple(e for e in self.ends if e.reason == "max_points")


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


def chart_points(curves, box, *, meet_tol: float = 5e-3) -> tuple:
    """`(codim2, ends)` of the curves' ends.

    An end inside the window that stopped on its own (not at the point cap) within `meet_tol`
    of the window's size of another curve *of the same source* is a codimension-two point
    (`"curves_meet"`): the curves of one model meet there. Every other end is a `CurveEnd`:
    on the window's edge (`"range"`), at the point cap (`"max_points"`: the curve goes on),
    or where the side stopped for another reason (the detail names curves of the other
    model passing there: two models' curves crossing is no point of either). Ends that the
    source reports as codimension-two points itself (`SOURCE_REPORTED`), sides that came
    back to their start (`"closed"`: a closed curve, or one that retraced its mirror image in
    the plane) give nothing, and a curve whose two ends coincide in the plane gives one."""
    scale = max(box[1] - box[0], box[3] - box[2])
    codim2, ends = [], []
    for i, c in enumerate(curves):
        P = np.asarray(c.points).reshape(-1, 2)
        if len(P) == 0 or tuple(c.status) == ("closed", "closed"):
            continue
        name = f"{c.kind} ({c.source})"
        sides = [(P[0], c.status[0]), (P[-1], c.status[-1])]
        if np.linalg.norm(P[0] - P[-1]) <= 1e-9 * scale:
            sides = sides[:1]  # a curve that retraced its mirror image: one end in the plane
        for end, why in sides:
            if why in SOURCE_REPORTED or why == "closed":
                continue  # a side back at its start ends nowhere in the plane
            if why == "range" or _on_edge(end, box):
                ends.append(
                    CurveEnd(end.copy(), c.source, c.kind, "range", f"{name} at the window edge")
                )
                continue
            if why == "max_points":
                detail = f"{name} stopped at max_points (the curve goes on)"
                ends.append(CurveEnd(end.copy(), c.source, c.kind, why, detail))
                continue
            near = [
                (d.kind, d.source)
                for j, d in enumerate(curves)
                if j != i and _distance(end, d) < meet_tol * scale
            ]
            same = [f"{k} ({s})" for k, s in dict.fromkeys(near) if s == c.source]
            other = [f"{k} ({s})" for k, s in dict.fromkeys(near) if s != c.source]
            if same:
                detail = f"{name} ends on {', '.join(same)}"
                codim2.append(Codim2Point("curves_meet", end.copy(), c.source, detail))
                continue
            detail = f"{name}: {why}"
            if other:
                detail += f" (near {', '.join(other)}: another model's curve, no meeting)"
            ends.append(CurveEnd(end.copy(), c.source, c.kind, str(why), detail))
    return tuple(codim2), tuple(ends)


def chart_codim2(curves, box, *, meet_tol: float = 5e-3) -> tuple:
    """The codimension-two points of `chart_points` (meetings of one model's curves)."""
    return chart_points(curves, box, meet_tol=meet_tol)[0]


def ends_to_arrays(ends, prefix: str = "") -> dict:
    """Flat arrays of `CurveEnd`s (the data file)."""
    return {
        prefix + "end_point": np.array([np.asarray(e.point, float) for e in ends]).reshape(-1, 2),
        prefix + "end_source": np.array([e.source for e in ends], dtype="U8"),
        prefix + "end_curve": np.array([e.curve for e in ends], dtype="U16"),
        prefix + "end_reason": np.array([e.reason for e in ends], dtype="U24"),
        prefix + "end_detail": np.array([e.detail for e in ends], dtype="U128"),
    }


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

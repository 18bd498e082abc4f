r"""Curves of special points in two parameters (stability charts): one `Curve` type and one
`Codim2Point` type for every source (rest-state tongues, periodic orbits of the full
equations, the CxA slow flow)."""

import dataclasses

import numpy as np

CURVE_TYPES = ("tongue_edge", "fold", "branch_point", "hopf", "torus", "period_doubling")
CURVE_SOURCES = ("floquet", "cxa")


@dataclasses.dataclass(frozen=True)
class Codim2Point:
    r"""A point where a curve of codimension-one points degenerates or ends.

    **Fields:** `kind` (e.g. `"cusp"`, `"bogdanov_takens"`, `"fold_hopf"`, `"resonance_1:2"`,
    `"curves_meet"`, `"end"`); `point` `(2,)` in the plane's two parameters; `source`
    (`"floquet"` or `"cxa"`); `detail` (free text, e.g. which curves meet)."""

    kind: str
    point: np.ndarray
    source: str = "floquet"
    detail: str = ""

    def to_json(self) -> dict:
        out = {"type": self.kind, "point": [float(v) for v in np.asarray(self.point)]}
        out["source"] = self.source
        if self.detail:
            out["detail"] = self.detail
        return out


@dataclasses.dataclass(frozen=True)
class Curve:
    r"""One continued curve of codimension-one points in a parameter plane.

    **Fields:** `kind` (one of `CURVE_TYPES`); `source` (one of `CURVE_SOURCES`); `points`
    `(N, 2)`, ordered along the curve, in the plane's two parameters (e.g. ω, q); `states`
    `(N, n)` the problem's state at each point (None where not kept); `codim2` (a tuple of
    `Codim2Point` found on this curve); `status` (why each end stopped, as for `Branch`);
    `detail` (free text, e.g. which multiplier crosses); `flagged` (True where non-finite
    points were removed from the curve)."""

    kind: str
    source: str
    points: np.ndarray
    states: np.ndarray | None = None
    codim2: tuple = ()
    status: tuple = ("start", "start")
    detail: str = ""
    flagged: bool = False

    def __post_init__(self):
        if self.kind not in CURVE_TYPES:
            raise ValueError(f"unknown curve type {self.kind!r}; one of {CURVE_TYPES}")
        if self.source not in CURVE_SOURCES:
            raise ValueError(f"unknown curve source {self.source!r}; one of {CURVE_SOURCES}")

    def to_json(self) -> dict:
        pts = np.asarray(self.points, dtype=float).reshape(-1, 2)
        return {
            "type": self.kind,
            "source": self.source,
            "points": [[float(x), float(y)] for x, y in pts],
            "status": list(self.status),
            **({"detail": self.detail} if self.detail else {}),
            **({"flagged": True} if self.flagged else {}),
        }

    def cleaned(self) -> "Curve":
        """The curve without its non-finite points (`flagged` when some were removed)."""
        pts = np.asarray(self.points, dtype=float).reshape(-1, 2)
        keep = np.all(np.isfinite(pts), axis=1)
        if keep.all():
            return self
        states = None if self.states is None else np.asarray(self.states)[keep]
        return dataclasses.replace(self, points=pts[keep], states=states, flagged=True)

"""Stability charts in two parameters: tongue edges of the rest state, curves of special points
of the CxA slow flow and of periodic orbits, and their codimension-two points."""

from ._chart import (
    CurveEnd as CurveEnd,
    StabilityChart as StabilityChart,
    chart_codim2 as chart_codim2,
    chart_points as chart_points,
    curves_from_arrays as curves_from_arrays,
    curves_to_arrays as curves_to_arrays,
    ends_to_arrays as ends_to_arrays,
)
from ._cxa import cxa_curves as cxa_curves
from ._rest import rest_monodromy as rest_monodromy, rest_state_edges as rest_state_edges
from ._run import stability_chart as stability_chart

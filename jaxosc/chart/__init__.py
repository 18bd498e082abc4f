"""Stability charts in two parameters: tongue edges of the rest state, curves of special points
of the CxA slow flow and of periodic orbits, and their codimension-two points."""

from ._chart import (
    StabilityChart as StabilityChart,
    chart_codim2 as chart_codim2,
    curves_from_arrays as curves_from_arrays,
    curves_to_arrays as curves_to_arrays,
)
from ._cxa import cxa_curves as cxa_curves
from ._rest import rest_monodromy as rest_monodromy, rest_state_edges as rest_state_edges
from ._run import stability_chart as stability_chart

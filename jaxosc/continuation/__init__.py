"""Pseudo-arclength continuation of a problem's curve of roots: predictor/corrector, step
control, test functions, special points located by one root search, branch switching."""

from ._branch import Branch as Branch, SpecialPoint as SpecialPoint
from ._core import (
    ContinuationSettings as ContinuationSettings,
    Settings as Settings,
    continue_branch as continue_branch,
)
from ._curves import (
    CURVE_SOURCES as CURVE_SOURCES,
    CURVE_TYPES as CURVE_TYPES,
    Codim2Point as Codim2Point,
    Curve as Curve,
)
from ._problem import (
    AbstractProblem as AbstractProblem,
    EquilibriumProblem as EquilibriumProblem,
)
from ._sensitivity import (
    PointGradients as PointGradients,
    point_gradients as point_gradients,
    point_sensitivity as point_sensitivity,
    refine_point as refine_point,
)
from ._special import (
    branch_switch_starts as branch_switch_starts,
    illinois as illinois,
    locate_special_points as locate_special_points,
)

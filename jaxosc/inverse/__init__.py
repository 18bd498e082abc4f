"""Measurements, synthetic data and parameter identification."""

from ._design import (
    DESIGN_PARAMETERS as DESIGN_PARAMETERS,
    Design as Design,
    design_jumps as design_jumps,
    magnet_coefficients as magnet_coefficients,
)
from ._identify import (
    Fit as Fit,
    fit_joint as fit_joint,
    fit_jumps as fit_jumps,
    fit_sweep as fit_sweep,
    fit_time_series as fit_time_series,
    identify_parameters as identify_parameters,
)
from ._jumps import (
    JumpPoints as JumpPoints,
    jump_values as jump_values,
    locate_jumps as locate_jumps,
)
from ._measurements import (
    JumpMeasurements as JumpMeasurements,
    SweepCurves as SweepCurves,
    TimeSeries as TimeSeries,
    read_jumps as read_jumps,
    read_measurements as read_measurements,
    read_sweep as read_sweep,
    read_time_series as read_time_series,
    write_jumps as write_jumps,
    write_sweep as write_sweep,
    write_time_series as write_time_series,
)
from ._synthetic import (
    simulate_jump_measurements as simulate_jump_measurements,
    simulate_measurements as simulate_measurements,
    simulate_sweep_measurements as simulate_sweep_measurements,
    sweep_jumps as sweep_jumps,
)

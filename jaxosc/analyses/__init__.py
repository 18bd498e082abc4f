"""Passes over the engine: frequency sweeps, bifurcation diagrams, single orbits, Lyapunov
exponents and maps, basins, motion classification."""

from ._basins import (
    Attractor as Attractor,
    Basins as Basins,
    basins_of_attraction as basins_of_attraction,
    identify_attractors as identify_attractors,
)
from ._bifurcation import (
    BifurcationDiagram as BifurcationDiagram,
    bifurcation_diagram as bifurcation_diagram,
    brute_force_diagram as brute_force_diagram,
    step_motions as step_motions,
    summarize_sweep as summarize_sweep,
)
from ._classify import (
    MOTIONS as MOTIONS,
    classify_motion as classify_motion,
    classify_motions as classify_motions,
    detect_period as detect_period,
    lle_batch_error as lle_batch_error,
    lle_converged as lle_converged,
    on_closed_curve as on_closed_curve,
    strobe_dimension as strobe_dimension,
)
from ._lyapunov import (
    Lyapunov as Lyapunov,
    LyapunovMap as LyapunovMap,
    kaplan_yorke_dimension as kaplan_yorke_dimension,
    lyapunov_exponents as lyapunov_exponents,
    lyapunov_map as lyapunov_map,
    tangent_lyapunov as tangent_lyapunov,
)
from ._orbit import Orbit as Orbit, analyse_orbit as analyse_orbit
from ._sweep import (
    SweepResult as SweepResult,
    frequency_sweep as frequency_sweep,
    scan_sweep as scan_sweep,
    sweep_parameter as sweep_parameter,
)

"""jaxosc: nonlinear dynamics of a parametrically excited 2-DOF magnetic oscillator in JAX.

Float64 is not switched on behind your back: call `jax.config.update("jax_enable_x64", True)`
before creating arrays (the command-line tools and tests do). To use every CPU core, call
`jaxosc.use_cpu_devices()` before the first JAX computation.

Package-level names never shadow the command modules (`python -m jaxosc.sweep`, ...): the
library function behind a command has a verb for a name (`integrate`, `analyse_orbit`, ...).
"""

import importlib.metadata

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
    detect_period as detect_period,
    strobe_dimension as strobe_dimension,
)
from ._continuation import (
    Branch as Branch,
    ContinuationSettings as ContinuationSettings,
    SpecialPoint as SpecialPoint,
    continue_branch as continue_branch,
)
from ._cxa import (
    averaged_friction as averaged_friction,
    cxa_from_state as cxa_from_state,
    cxa_residual as cxa_residual,
    slow_flow as slow_flow,
    slow_flow_jacobian as slow_flow_jacobian,
    state_from_cxa as state_from_cxa,
)
from ._cxa_check import (
    SimulationCheck as SimulationCheck,
    check_by_simulation as check_by_simulation,
)
from ._eom import (
    accelerations as accelerations,
    divergence as divergence,
    energy as energy,
    jacobian as jacobian,
    physical_vector_field as physical_vector_field,
    vector_field as vector_field,
)
from ._errors import InputError as InputError, Status as Status, status_counts as status_counts
from ._floquet import (
    PeriodicOrbit as PeriodicOrbit,
    Shooting as Shooting,
    find_periodic_orbit as find_periodic_orbit,
    floquet_multipliers as floquet_multipliers,
    monodromy_matrix as monodromy_matrix,
    orbit_amplitudes as orbit_amplitudes,
    orbit_trajectory as orbit_trajectory,
    shoot_periodic_orbit as shoot_periodic_orbit,
)
from ._identify import (
    Fit as Fit,
    fit_joint as fit_joint,
    fit_sweep as fit_sweep,
    fit_time_series as fit_time_series,
    identify_parameters as identify_parameters,
)
from ._integrate import (
    METHODS as METHODS,
    Config as Config,
    Maxima as Maxima,
    Solution as Solution,
    run as run,
)
from ._lyapunov import (
    Lyapunov as Lyapunov,
    LyapunovMap as LyapunovMap,
    kaplan_yorke_dimension as kaplan_yorke_dimension,
    lyapunov_exponents as lyapunov_exponents,
    lyapunov_map as lyapunov_map,
    tangent_lyapunov as tangent_lyapunov,
)
from ._magnet import MagnetFit as MagnetFit, fit_magnet as fit_magnet, magnet_force as magnet_force
from ._measurements import (
    SweepCurves as SweepCurves,
    TimeSeries as TimeSeries,
    read_measurements as read_measurements,
    read_sweep as read_sweep,
    read_time_series as read_time_series,
    write_sweep as write_sweep,
    write_time_series as write_time_series,
)
from ._orbit import Orbit as Orbit, analyse_orbit as analyse_orbit
from ._params import (
    PARAM_NAMES as PARAM_NAMES,
    Params as Params,
    PhysicalParams as PhysicalParams,
    apply_overrides as apply_overrides,
    case_params as case_params,
    physical_case as physical_case,
    to_nondimensional as to_nondimensional,
)
from ._po_compare import CxaComparison as CxaComparison, compare_with_cxa as compare_with_cxa
from ._po_continuation import (
    OrbitBranch as OrbitBranch,
    OrbitContinuation as OrbitContinuation,
    OrbitSpecialPoint as OrbitSpecialPoint,
    continue_orbits as continue_orbits,
    continue_periodic_orbits as continue_periodic_orbits,
)
from ._poincare import (
    maxima_of_samples as maxima_of_samples,
    rms_amplitude as rms_amplitude,
    step_maximum as step_maximum,
)
from ._response import (
    FrequencyResponse as FrequencyResponse,
    frequency_response_branches as frequency_response_branches,
    summarize_response as summarize_response,
    trivial_branch_points as trivial_branch_points,
)
from ._results import load_data as load_data
from ._shard import (
    join_processes as join_processes,
    map_batch as map_batch,
    use_cpu_devices as use_cpu_devices,
)
from ._simulate import integrate as integrate
from ._special import (
    branch_switch_starts as branch_switch_starts,
    locate_special_points as locate_special_points,
)
from ._steady import (
    SteadyState as SteadyState,
    hurwitz_stable as hurwitz_stable,
    steady_state as steady_state,
    steady_states as steady_states,
)
from ._sweep import (
    SweepResult as SweepResult,
    frequency_sweep as frequency_sweep,
    scan_sweep as scan_sweep,
    sweep_parameter as sweep_parameter,
)
from ._synthetic import (
    simulate_measurements as simulate_measurements,
    simulate_sweep_measurements as simulate_sweep_measurements,
)

try:
    __version__ = importlib.metadata.version("jaxosc")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"

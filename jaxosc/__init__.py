"""jaxosc: nonlinear dynamics of a parametrically excited 2-DOF magnetic oscillator in JAX.

Float64 is not switched on behind your back: call `jax.config.update("jax_enable_x64", True)`
before creating arrays (the command-line tools and tests do). To use every CPU core, call
`jaxosc.use_cpu_devices()` before the first JAX computation.

Package-level names never shadow the command modules (`python -m jaxosc.sweep`, ...): the
library function behind a command has a verb for a name (`integrate`, `analyse_orbit`, ...).
"""

import importlib
from typing import TYPE_CHECKING

from ._errors import InputError as InputError, Status as Status, status_counts as status_counts

# The public names, each loaded from its subpackage on first use (PEP 562): a command imports
# only what it runs, and `import jaxosc` does not load JAX.
_LAZY = {
    # the version from the package metadata (importlib.metadata takes a tenth of a second)
    "__version__": "._version",
    "system_info": "._info",
    "MOTIONS": ".analyses",
    "Attractor": ".analyses",
    "AttractorContinuation": ".integrity",
    "ContinuedAttractor": ".integrity",
    "Basins": ".analyses",
    "BifurcationDiagram": ".analyses",
    "Lyapunov": ".analyses",
    "LyapunovMap": ".analyses",
    "Orbit": ".analyses",
    "SweepResult": ".analyses",
    "analyse_orbit": ".analyses",
    "basins_of_attraction": ".analyses",
    "bifurcation_diagram": ".analyses",
    "brute_force_diagram": ".analyses",
    "classify_motion": ".analyses",
    "classify_motions": ".analyses",
    "continue_attractors": ".integrity",
    "detect_period": ".analyses",
    "frequency_sweep": ".analyses",
    "identify_attractors": ".analyses",
    "integrity_factor": ".integrity",
    "local_integrity": ".integrity",
    "kaplan_yorke_dimension": ".analyses",
    "lle_batch_error": ".analyses",
    "lle_converged": ".analyses",
    "lyapunov_exponents": ".analyses",
    "lyapunov_map": ".analyses",
    "on_closed_curve": ".analyses",
    "scan_sweep": ".analyses",
    "step_motions": ".analyses",
    "strobe_dimension": ".analyses",
    "summarize_sweep": ".analyses",
    "sweep_parameter": ".analyses",
    "tangent_lyapunov": ".analyses",
    "FrequencyResponse": ".averaging",
    "SimulationCheck": ".averaging",
    "SteadyState": ".averaging",
    "averaged_friction": ".averaging",
    "check_by_simulation": ".averaging",
    "cxa_from_state": ".averaging",
    "cxa_residual": ".averaging",
    "frequency_response_branches": ".averaging",
    "hurwitz_stable": ".averaging",
    "slow_flow": ".averaging",
    "slow_flow_jacobian": ".averaging",
    "state_from_cxa": ".averaging",
    "steady_state": ".averaging",
    "steady_states": ".averaging",
    "summarize_response": ".averaging",
    "trivial_branch_points": ".averaging",
    "Branch": ".continuation",
    "ContinuationSettings": ".continuation",
    "SpecialPoint": ".continuation",
    "branch_switch_starts": ".continuation",
    "continue_branch": ".continuation",
    "locate_special_points": ".continuation",
    "METHODS": ".engine",
    "Config": ".engine",
    "Maxima": ".engine",
    "Solution": ".engine",
    "integrate": ".engine",
    "join_processes": ".engine",
    "map_batch": ".engine",
    "maxima_of_samples": ".engine",
    "rms_amplitude": ".engine",
    "run": ".engine",
    "step_maximum": ".engine",
    "use_cpu_devices": ".engine",
    "HarmonicBalance": ".harmonic",
    "HarmonicBranch": ".harmonic",
    "HarmonicResponse": ".harmonic",
    "HarmonicSolution": ".harmonic",
    "HarmonicSpecialPoint": ".harmonic",
    "continue_harmonic_balance": ".harmonic",
    "harmonic_response": ".harmonic",
    "hill_stability": ".harmonic",
    "solve_harmonic_balance": ".harmonic",
    "Design": ".inverse",
    "Fit": ".inverse",
    "JumpMeasurements": ".inverse",
    "JumpPoints": ".inverse",
    "SweepCurves": ".inverse",
    "TimeSeries": ".inverse",
    "design_jumps": ".inverse",
    "fit_joint": ".inverse",
    "fit_jumps": ".inverse",
    "fit_sweep": ".inverse",
    "fit_time_series": ".inverse",
    "identify_parameters": ".inverse",
    "locate_jumps": ".inverse",
    "read_jumps": ".inverse",
    "read_measurements": ".inverse",
    "read_sweep": ".inverse",
    "read_time_series": ".inverse",
    "simulate_jump_measurements": ".inverse",
    "simulate_measurements": ".inverse",
    "simulate_sweep_measurements": ".inverse",
    "write_jumps": ".inverse",
    "write_sweep": ".inverse",
    "write_time_series": ".inverse",
    "load_data": ".io",
    "OSCILLATOR": ".model",
    "PARAM_NAMES": ".model",
    "MagnetFit": ".model",
    "Oscillator": ".model",
    "Params": ".model",
    "PhysicalParams": ".model",
    "Symmetry": ".model",
    "System": ".model",
    "accelerations": ".model",
    "apply_overrides": ".model",
    "case_params": ".model",
    "divergence": ".model",
    "energy": ".model",
    "fit_magnet": ".model",
    "jacobian": ".model",
    "load_system": ".model",
    "magnet_force": ".model",
    "physical_case": ".model",
    "physical_vector_field": ".model",
    "to_nondimensional": ".model",
    "vector_field": ".model",
    "CxaComparison": ".orbits",
    "OrbitBranch": ".orbits",
    "OrbitContinuation": ".orbits",
    "OrbitSpecialPoint": ".orbits",
    "PeriodicOrbit": ".orbits",
    "Shooting": ".orbits",
    "compare_with_cxa": ".orbits",
    "continue_orbits": ".orbits",
    "continue_periodic_orbits": ".orbits",
    "find_periodic_orbit": ".orbits",
    "floquet_multipliers": ".orbits",
    "monodromy_matrix": ".orbits",
    "orbit_amplitudes": ".orbits",
    "orbit_trajectory": ".orbits",
    "shoot_periodic_orbit": ".orbits",
}


_SUBPACKAGES = frozenset(
    ("analyses", "averaging", "chart", "cli", "continuation", "engine", "harmonic", "inverse")
    + ("io", "model", "orbits", "plots")
)


# The public names (`from jaxosc import *`): every lazily imported one, the version among them.
__all__ = sorted(_LAZY)


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        if name in _SUBPACKAGES:  # `jaxosc.model` after `import jaxosc`, as before
            return importlib.import_module(f".{name}", __name__)
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | _SUBPACKAGES)


if TYPE_CHECKING:  # the same names, for type checkers and editors
    from ._info import system_info as system_info
    from ._version import __version__ as __version__
    from .analyses import (
        MOTIONS as MOTIONS,
        Attractor as Attractor,
        Basins as Basins,
        BifurcationDiagram as BifurcationDiagram,
        Lyapunov as Lyapunov,
        LyapunovMap as LyapunovMap,
        Orbit as Orbit,
        SweepResult as SweepResult,
        analyse_orbit as analyse_orbit,
        basins_of_attraction as basins_of_attraction,
        bifurcation_diagram as bifurcation_diagram,
        brute_force_diagram as brute_force_diagram,
        classify_motion as classify_motion,
        classify_motions as classify_motions,
        detect_period as detect_period,
        frequency_sweep as frequency_sweep,
        identify_attractors as identify_attractors,
        kaplan_yorke_dimension as kaplan_yorke_dimension,
        lle_batch_error as lle_batch_error,
        lle_converged as lle_converged,
        lyapunov_exponents as lyapunov_exponents,
        lyapunov_map as lyapunov_map,
        on_closed_curve as on_closed_curve,
        scan_sweep as scan_sweep,
        step_motions as step_motions,
        strobe_dimension as strobe_dimension,
        summarize_sweep as summarize_sweep,
        sweep_parameter as sweep_parameter,
        tangent_lyapunov as tangent_lyapunov,
    )
    from .averaging import (
        FrequencyResponse as FrequencyResponse,
        SimulationCheck as SimulationCheck,
        SteadyState as SteadyState,
        averaged_friction as averaged_friction,
        check_by_simulation as check_by_simulation,
        cxa_from_state as cxa_from_state,
        cxa_residual as cxa_residual,
        frequency_response_branches as frequency_response_branches,
        hurwitz_stable as hurwitz_stable,
        slow_flow as slow_flow,
        slow_flow_jacobian as slow_flow_jacobian,
        state_from_cxa as state_from_cxa,
        steady_state as steady_state,
        steady_states as steady_states,
        summarize_response as summarize_response,
        trivial_branch_points as trivial_branch_points,
    )
    from .continuation import (
        Branch as Branch,
        ContinuationSettings as ContinuationSettings,
        SpecialPoint as SpecialPoint,
        branch_switch_starts as branch_switch_starts,
        continue_branch as continue_branch,
        locate_special_points as locate_special_points,
    )
    from .engine import (
        METHODS as METHODS,
        Config as Config,
        Maxima as Maxima,
        Solution as Solution,
        integrate as integrate,
        join_processes as join_processes,
        map_batch as map_batch,
        maxima_of_samples as maxima_of_samples,
        rms_amplitude as rms_amplitude,
        run as run,
        step_maximum as step_maximum,
        use_cpu_devices as use_cpu_devices,
    )
    from .harmonic import (
        HarmonicBalance as HarmonicBalance,
        HarmonicBranch as HarmonicBranch,
        HarmonicResponse as HarmonicResponse,
        HarmonicSolution as HarmonicSolution,
        HarmonicSpecialPoint as HarmonicSpecialPoint,
        continue_harmonic_balance as continue_harmonic_balance,
        harmonic_response as harmonic_response,
        hill_stability as hill_stability,
        solve_harmonic_balance as solve_harmonic_balance,
    )
    from .integrity import (
        AttractorContinuation as AttractorContinuation,
        ContinuedAttractor as ContinuedAttractor,
        continue_attractors as continue_attractors,
        integrity_factor as integrity_factor,
        local_integrity as local_integrity,
    )
    from .inverse import (
        Design as Design,
        Fit as Fit,
        JumpMeasurements as JumpMeasurements,
        JumpPoints as JumpPoints,
        SweepCurves as SweepCurves,
        TimeSeries as TimeSeries,
        design_jumps as design_jumps,
        fit_joint as fit_joint,
        fit_jumps as fit_jumps,
        fit_sweep as fit_sweep,
        fit_time_series as fit_time_series,
        identify_parameters as identify_parameters,
        locate_jumps as locate_jumps,
        read_jumps as read_jumps,
        read_measurements as read_measurements,
        read_sweep as read_sweep,
        read_time_series as read_time_series,
        simulate_jump_measurements as simulate_jump_measurements,
        simulate_measurements as simulate_measurements,
        simulate_sweep_measurements as simulate_sweep_measurements,
        write_jumps as write_jumps,
        write_sweep as write_sweep,
        write_time_series as write_time_series,
    )
    from .io import load_data as load_data
    from .model import (
        OSCILLATOR as OSCILLATOR,
        PARAM_NAMES as PARAM_NAMES,
        MagnetFit as MagnetFit,
        Oscillator as Oscillator,
        Params as Params,
        PhysicalParams as PhysicalParams,
        Symmetry as Symmetry,
        System as System,
        accelerations as accelerations,
        apply_overrides as apply_overrides,
        case_params as case_params,
        divergence as divergence,
        energy as energy,
        fit_magnet as fit_magnet,
        jacobian as jacobian,
        load_system as load_system,
        magnet_force as magnet_force,
        physical_case as physical_case,
        physical_vector_field as physical_vector_field,
        to_nondimensional as to_nondimensional,
        vector_field as vector_field,
    )
    from .orbits import (
        CxaComparison as CxaComparison,
        OrbitBranch as OrbitBranch,
        OrbitContinuation as OrbitContinuation,
        OrbitSpecialPoint as OrbitSpecialPoint,
        PeriodicOrbit as PeriodicOrbit,
        Shooting as Shooting,
        compare_with_cxa as compare_with_cxa,
        continue_orbits as continue_orbits,
        continue_periodic_orbits as continue_periodic_orbits,
        find_periodic_orbit as find_periodic_orbit,
        floquet_multipliers as floquet_multipliers,
        monodromy_matrix as monodromy_matrix,
        orbit_amplitudes as orbit_amplitudes,
        orbit_trajectory as orbit_trajectory,
        shoot_periodic_orbit as shoot_periodic_orbit,
    )

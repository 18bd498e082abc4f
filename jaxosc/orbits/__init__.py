"""Periodic orbits of the full equations: shooting, monodromy, Floquet multipliers, continuation,
comparison with CxA."""

from ._compare import CxaComparison as CxaComparison, compare_with_cxa as compare_with_cxa
from ._continuation import (
    OrbitBranch as OrbitBranch,
    OrbitContinuation as OrbitContinuation,
    OrbitSpecialPoint as OrbitSpecialPoint,
    continue_orbits as continue_orbits,
    continue_periodic_orbits as continue_periodic_orbits,
)
from ._curves import CURVE_KINDS as CURVE_KINDS, orbit_curves as orbit_curves
from ._defining import (
    OrbitPointSystem as OrbitPointSystem,
    orbit_defining_system as orbit_defining_system,
    orbit_point_gradients as orbit_point_gradients,
    orbit_point_sensitivity as orbit_point_sensitivity,
    refine_orbit_point as refine_orbit_point,
)
from ._floquet import (
    PeriodicOrbit as PeriodicOrbit,
    ResolvedOrbit as ResolvedOrbit,
    Shooting as Shooting,
    find_periodic_orbit as find_periodic_orbit,
    floquet_multipliers as floquet_multipliers,
    monodromy_matrix as monodromy_matrix,
    orbit_amplitudes as orbit_amplitudes,
    orbit_trajectory as orbit_trajectory,
    resolve_multipliers as resolve_multipliers,
    shoot_periodic_orbit as shoot_periodic_orbit,
)
from ._gradients import orbit_special_point_gradients as orbit_special_point_gradients

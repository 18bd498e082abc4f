"""The model: parameters (Table 1 -> Table 2), cases A/B, the magnet law and the paper's equations
of motion, and the `System` protocol through which the engine sees a model."""

from ._cases import (
    CASE_STATE as CASE_STATE,
    ORBIT_OMEGA as ORBIT_OMEGA,
    PERIODIC_B_OMEGA as PERIODIC_B_OMEGA,
    PERIODIC_B_STATE as PERIODIC_B_STATE,
)
from ._magnet import MagnetFit as MagnetFit, fit_magnet as fit_magnet, magnet_force as magnet_force
from ._oscillator import (
    OSCILLATOR as OSCILLATOR,
    Oscillator as Oscillator,
    accelerations as accelerations,
    divergence as divergence,
    energy as energy,
    jacobian as jacobian,
    physical_vector_field as physical_vector_field,
    vector_field as vector_field,
)
from ._params import (
    PARAM_NAMES as PARAM_NAMES,
    Params as Params,
    PhysicalParams as PhysicalParams,
    apply_overrides as apply_overrides,
    case_params as case_params,
    physical_case as physical_case,
    to_nondimensional as to_nondimensional,
)
from ._system import (
    Symmetry as Symmetry,
    System as System,
    load_system as load_system,
    validate_system as validate_system,
)

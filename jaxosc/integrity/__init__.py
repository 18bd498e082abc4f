"""Global stability over a parameter: attractors continued across parameter values, their
basin fractions and integrity measures, births and deaths at the known special points of a
continuation (above the analyses, the averaged equations, the orbits and the charts it
draws on)."""

from ._attractors import (
    AttractorContinuation as AttractorContinuation,
    ContinuedAttractor as ContinuedAttractor,
    continue_attractors as continue_attractors,
    integrity_factor as integrity_factor,
    local_integrity as local_integrity,
)

"""Figures from result objects, split by domain; matplotlib is imported lazily.

Each function takes a result object and returns a `matplotlib.figure.Figure`. Colours follow
the paper: forward sweeps blue, backward red, stable solid, unstable dashed.
"""

from ._attractors import plot_attractors as plot_attractors
from ._chart import plot_stability_chart as plot_stability_chart
from ._harmonic import plot_harmonic_response as plot_harmonic_response
from ._identify import (
    plot_fit as plot_fit,
    plot_magnet as plot_magnet,
    plot_residuals as plot_residuals,
)
from ._maps import (
    plot_basins as plot_basins,
    plot_lyapunov_convergence as plot_lyapunov_convergence,
    plot_lyapunov_map as plot_lyapunov_map,
)
from ._orbits import (
    plot_floquet_comparison as plot_floquet_comparison,
    plot_floquet_orbit as plot_floquet_orbit,
    plot_orbit_branches as plot_orbit_branches,
)
from ._response import (
    plot_frequency_response as plot_frequency_response,
)
from ._system import (
    plot_state_fit as plot_state_fit,
    plot_system_basins as plot_system_basins,
    plot_system_bifurcation as plot_system_bifurcation,
    plot_system_branches as plot_system_branches,
    plot_system_floquet_orbit as plot_system_floquet_orbit,
    plot_system_harmonic as plot_system_harmonic,
    plot_system_lyapunov as plot_system_lyapunov,
    plot_system_lyapunov_map as plot_system_lyapunov_map,
    plot_system_orbit as plot_system_orbit,
    plot_system_sweep as plot_system_sweep,
)
from ._timedomain import (
    plot_bifurcation as plot_bifurcation,
    plot_orbit as plot_orbit,
    plot_sweep as plot_sweep,
)

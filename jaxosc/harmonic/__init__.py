"""Multi-harmonic balance (HB) of the full equations of motion, with Hill stability.

Harmonic balance solves Eqs. (ndeqs) for periodic responses directly in the frequency domain:
$H$ harmonics of the response frequency, the nonlinear forces (quintic or rational springs,
the smoothed friction law) by alternating frequency–time (AFT, by FFT), the analytic AFT
Jacobian, stability by Hill's method, continuation in ω or any parameter, and subharmonic
branches of period 2kT from period doublings and tongue edges. Unlike
first-order averaging (CxA, `averaging/`), it converges to the periodic orbits of the full
equations as $H$ grows (docs/harmonic.md). `SystemBalance` is the same for any `System`, from
its first-order vector field (`_system.py`).
"""

from ._basis import (
    coefficients_from_samples as coefficients_from_samples,
    first_harmonic as first_harmonic,
    from_cxa as from_cxa,
    harmonic_amplitudes as harmonic_amplitudes,
    state_at as state_at,
)
from ._batch import (
    hill_stability_batch as hill_stability_batch,
    residual_batch as residual_batch,
    solve_batch as solve_batch,
)
from ._branch import (
    HarmonicBranch as HarmonicBranch,
    HarmonicSpecialPoint as HarmonicSpecialPoint,
    continue_harmonic_balance as continue_harmonic_balance,
)
from ._hill import (
    floquet_exponents as floquet_exponents,
    floquet_multipliers as floquet_multipliers,
    hill_matrix as hill_matrix,
    hill_stability as hill_stability,
)
from ._problem import (
    HarmonicBalance as HarmonicBalance,
    default_samples as default_samples,
    make_problem as make_problem,
)
from ._response import HarmonicResponse as HarmonicResponse, harmonic_response as harmonic_response
from ._solve import (
    HarmonicSolution as HarmonicSolution,
    solve_harmonic_balance as solve_harmonic_balance,
)
from ._subharmonic import (
    doubled as doubled,
    embed as embed,
    subharmonic_response as subharmonic_response,
    subharmonic_starts as subharmonic_starts,
)
from ._system import (
    SystemBalance as SystemBalance,
    make_system_problem as make_system_problem,
    time_seed as time_seed,
)

r"""Motion classification from stroboscopic (once-per-period) points and the largest exponent.

Rules, in order (thresholds are arguments, defaults in brackets):

1. **rest**: every recorded velocity sample is below `rest_tol` [1e-3] in magnitude;
2. **periodic, period k**: the smallest $k \le$ `max_period` [8] with
   $\max_j \|x_{j+k} - x_j\|_\infty \le$ `periodic_tol` [1e-4] $\cdot \max(1, \|x\|_\infty)$;
3. otherwise **chaotic** if the largest Lyapunov exponent (per unit τ) is known and exceeds
   `chaos_tol` [5e-3], else **quasi-periodic**.

The largest exponent, when given, also vetoes rule 2: a strobe sequence that repeats while
$\lambda_1 > $ `chaos_tol` is not periodic.
"""

import numpy as np

MOTIONS = ("rest", "periodic", "quasi-periodic", "chaotic")


def classify_motion(
    strobe,
    lle=None,
    *,
    rest_tol: float = 1e-3,
    periodic_tol: float = 1e-4,
    max_period: int = 8,
    chaos_tol: float = 5e-3,
):
    """Label one trajectory's motion from its stroboscopic points.

    **Arguments:**

    - `strobe`: `(P, 4)` states once per excitation period (after the transient).
    - `lle`: the largest Lyapunov exponent per unit τ, or `None`.
    - thresholds as in the module docstring.

    **Returns:** `(motion, period)`: one of `"rest"`, `"periodic"`, `"quasi-periodic"`,
    `"chaotic"`, and the period `k` (number of excitation periods) for periodic motion, else
    `None`. Non-finite input gives `("diverged", None)`.
    """
    x = np.asarray(strobe, dtype=float)
    if x.ndim != 2 or x.shape[1] != 4 or x.shape[0] < 2:
        raise ValueError(f"strobe must have shape (P >= 2, 4), got {x.shape}")
    if not np.all(np.isfinite(x)):
        return "diverged", None
    if np.max(np.abs(x[:, 1::2])) < rest_tol and (lle is None or lle <= chaos_tol):
        return "rest", None
    chaotic = lle is not None and np.isfinite(lle) and lle > chaos_tol
    scale = max(1.0, float(np.max(np.abs(x))))
    if not chaotic:
        for k in range(1, min(max_period, x.shape[0] - 1) + 1):
            if np.max(np.abs(x[k:] - x[:-k])) <= periodic_tol * scale:
                return "periodic", k
    return ("chaotic" if chaotic else "quasi-periodic"), None

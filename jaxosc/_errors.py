"""Errors raised for bad input, and the per-trajectory status codes of batched results."""

import enum


class InputError(ValueError):
    """Raised for input that makes no physical or numerical sense.

    The message is one line naming the offending argument; the command-line tools print it and
    exit with status 2.
    """


class Status(enum.IntEnum):
    """Per-trajectory health code carried by every batched result.

    - `OK`: finite and within the divergence bound for the whole run.
    - `DIVERGED`: some $|u_i|$ (in general some component in `System.bounded`) exceeded the
      divergence bound; the state is frozen at the last healthy excitation period.
    - `NONFINITE`: a NaN or infinity appeared; the state is frozen at the last healthy period.
    - `OVERFLOW`: an observable buffer (local maxima per period) was too small; values beyond its
      size were dropped, the trajectory itself is fine.
    """

    OK = 0
    DIVERGED = 1
    NONFINITE = 2
    OVERFLOW = 3


def status_counts(status) -> dict[str, int]:
    """Count the trajectories of a status array by name (`{"ok": n0, "diverged": n1, ...}`)."""
    import numpy as np

    status = np.asarray(status).ravel()
    return {s.name.lower(): int(np.sum(status == s.value)) for s in Status}


def as_float_array(value, what: str):
    """`np.asarray(value, dtype=float)`, or an `InputError` naming `what` if it is not numbers."""
    import numpy as np

    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        text = repr(value)
        text = text if len(text) <= 60 else text[:57] + "..."
        raise InputError(f"{what} must be an array of numbers, got {text}") from None

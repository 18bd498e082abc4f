"""The work budget: runs estimated above `--max-work` integration steps or above a fraction of
the free memory are refused before any work (docs/long-runs.md)."""

import os

from .._errors import InputError
from ._parsing import parse_float

# Limits checked before any work (docs/long-runs.md): integration steps (one step of one
# trajectory, tangent vectors counted as trajectories) and memory, a fraction of what is free.
DEFAULT_MAX_WORK = 1e11


MEMORY_FRACTION = 0.5


def available_memory() -> int:
    """Bytes of memory available now (`MemAvailable` of /proc/meminfo, else free pages)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 2**63


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.3g} bytes"


def check_budget(
    args,
    *,
    steps: float = 0.0,
    memory: float = 0.0,
    hint: str = "use fewer points, periods or steps, or smaller chunks",
) -> None:
    """Refuse (`InputError`, exit 2) a run whose estimated integration `steps` exceed
    `--max-work` (default `DEFAULT_MAX_WORK`) or whose estimated `memory` (bytes) exceeds
    `MEMORY_FRACTION` of the memory available; one line with the estimate and the limit."""
    text = getattr(args, "max_work", None)
    limit = DEFAULT_MAX_WORK if text is None else parse_float(text, "--max-work", positive=True)
    if steps > limit:
        raise InputError(
            f"this run needs about {float(steps):.3g} integration steps, above the "
            f"limit of {limit:.3g} (raise it with --max-work)"
        )
    free = available_memory()
    if memory > MEMORY_FRACTION * free:
        raise InputError(
            f"this run needs about {_bytes(memory)} of memory, above the limit of "
            f"{_bytes(MEMORY_FRACTION * free)} ({MEMORY_FRACTION:.0%} of the "
            f"{_bytes(free)} available); {hint}"
        )

"""Data files with provenance and checkpoints of long runs."""

from ._checkpoint import (
    Checkpoint as Checkpoint,
    CheckpointWarning as CheckpointWarning,
    run_chunks as run_chunks,
    run_ranges as run_ranges,
)
from ._results import (
    DataWriter as DataWriter,
    Outputs as Outputs,
    load_data as load_data,
    write_data as write_data,
)

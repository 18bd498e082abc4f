"""The command-line machinery every command imports, in one place: re-exported from the modules
of cli/ that hold it, one concern each.

- `_parsing`: the parser (`_Parser`) and the checked conversions of flag values;
- `_flags`: the flag sets commands share (`make_parser`, `--timings`, classification thresholds);
- `_budget`: the work budget (`check_budget`, `--max-work`);
- `_params_args`: the `System` and its `Params` from `--system`, `--case`, `--set`, `--ic`;
- `_devices`: JAX and device setup (`setup_jax`, `setup_devices`, `--devices`);
- `_run`: what one run of a command owns (`Run`, `current_run`, `open_checkpoint`);
- `_output`: logging, the result on stdout (`say`, `emit_json`) and staged result files;
- `_lifecycle`: `cli_main` (exit statuses, Ctrl-C, a closed stdout) and `Background`;
- `_dispatch`: the list of commands and the `jaxosc` console script.

Every `python -m jaxosc.<name>` module builds its parser with `make_parser`, turns the flags
into `Params` with `params_from_args`, and runs under `cli_main`, which maps bad input
(`InputError`) to one line on stderr and exit status 2, and anything unexpected to exit 1.
"""

from ._budget import DEFAULT_MAX_WORK, MEMORY_FRACTION, available_memory, check_budget
from ._devices import add_devices_flag, check_xla_flags, setup_devices, setup_jax
from ._dispatch import COMMANDS, TOOLS, describe, main, usage
from ._flags import add_classify_flags, add_timings_flag, classify_options_from_args, make_parser
from ._lifecycle import FLAG_VARIABLES, Background, cli_main
from ._output import (
    ProgressBar,
    data_writer,
    emit_json,
    failed_note,
    gradient_text,
    log,
    output_dir,
    progress,
    save_figure,
    say,
    write_data,
)
from ._params_args import (
    ORBIT_DEFAULT_IC,
    _is_oscillator,
    context,
    figure_context,
    foreign_system,
    gradient_request,
    name_suffix,
    needs_range,
    params_from_args,
    parse_ic,
    physical_from_args,
    system_defaults,
    system_from_args,
    time_unit,
    wants_plot,
)
from ._parsing import _Parser, check_positive_int, parse_assignments, parse_float, parse_set
from ._run import CLOSED_STDOUT_STATUS, Run, StdoutClosed, current_run, open_checkpoint, outputs

__all__ = (
    "CLOSED_STDOUT_STATUS",
    "COMMANDS",
    "DEFAULT_MAX_WORK",
    "FLAG_VARIABLES",
    "MEMORY_FRACTION",
    "ORBIT_DEFAULT_IC",
    "TOOLS",
    "Background",
    "ProgressBar",
    "Run",
    "StdoutClosed",
    "_Parser",
    "_is_oscillator",
    "add_classify_flags",
    "add_devices_flag",
    "add_timings_flag",
    "available_memory",
    "check_budget",
    "check_positive_int",
    "check_xla_flags",
    "classify_options_from_args",
    "cli_main",
    "context",
    "current_run",
    "data_writer",
    "describe",
    "emit_json",
    "failed_note",
    "figure_context",
    "foreign_system",
    "gradient_request",
    "gradient_text",
    "log",
    "main",
    "make_parser",
    "name_suffix",
    "needs_range",
    "open_checkpoint",
    "output_dir",
    "outputs",
    "params_from_args",
    "parse_assignments",
    "parse_float",
    "parse_ic",
    "parse_set",
    "physical_from_args",
    "progress",
    "save_figure",
    "say",
    "setup_devices",
    "setup_jax",
    "system_defaults",
    "system_from_args",
    "time_unit",
    "usage",
    "wants_plot",
    "write_data",
)

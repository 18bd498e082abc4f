"""What a run of jaxosc is running on: version, devices, instruction set, CPU, XLA settings.

Timings depend on the machine (an AVX-512 CPU runs the kernel about 20 % faster with 512-bit
vectors), so the benchmarks and `python -m jaxosc info` report these together with a timing.
"""

import os
import platform
import sys

from ._settings import xla_flags
from ._version import __version__


def _cpuinfo() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return f.read(1 << 16)
    except OSError:
        return ""


def cpu_model() -> str:
    """The CPU's model name (`/proc/cpuinfo`, else `platform.processor()`), or `"unknown"`."""
    for line in _cpuinfo().splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("model name", "Model", "Hardware") and value.strip():
            return value.strip()
    if sys.platform == "darwin":
        import subprocess

        try:
            out = subprocess.run(
                ["sysctl", "-n", "machdep.cpu.brand_string"],
                capture_output=True,
                text=True,
                timeout=5,
            )
            if out.stdout.strip():
                return out.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor() or "unknown"


def instruction_set() -> str:
    """The widest vector instruction set: `"AVX-512"`, `"AVX2"`, `"AVX"`, `"SSE"`, `"NEON"`
    (`"SVE"` where present), from the CPU flags in `/proc/cpuinfo` or the platform."""
    flags = set()
    for line in _cpuinfo().splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("flags", "Features"):
            flags = set(value.split())
            break
    for flag, name in (
        ("avx512f", "AVX-512"),
        ("avx2", "AVX2"),
        ("avx", "AVX"),
        ("sve", "SVE"),
        ("asimd", "NEON"),
        ("neon", "NEON"),
        ("sse2", "SSE"),
    ):
        if flag in flags:
            return name
    machine = platform.machine().lower()
    if machine in ("arm64", "aarch64"):
        return "NEON"
    return machine or "unknown"


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def machine_summary() -> str:
    """One line naming the machine, as the docs write it beside a timing:
    `"AMD EPYC (AVX2), 2 cores"`."""
    return f"{cpu_model()} ({instruction_set()}), {usable_cores()} cores"


def system_info(*, devices: bool = True) -> dict:
    """What jaxosc runs on, as a JSON-ready dict.

    **Arguments:**

    - `devices`: also list JAX's devices (this starts JAX's backend, after which the number of
      CPU devices can no longer be changed: call `jaxosc.use_cpu_devices()` first if wanted).

    **Returns:** a dict with `version`, `python`, `jax`, `jaxlib`, `platform` (OS and
    machine), `cpu_model`, `instruction_set`, `cores` (usable by this process), `cpu_count`,
    `load_average` (1, 5, 15 min, or `None`), `x64` (whether float64 is on), `backend`,
    `devices` (e.g. `["TFRT_CPU_0", "TFRT_CPU_1"]`) and `device_count` (with `devices`),
    `xla_flags` (the `XLA_FLAGS` environment variable), `cache_dir` (the persistent
    compilation cache in effect, or `None`) and `machine` (`machine_summary()`).
    """
    import jax
    import jaxlib

    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        load = None
    info = {
        "version": __version__,
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": getattr(jaxlib, "__version__", jax.__version__),
        "platform": f"{platform.system()} {platform.machine()}",
        "cpu_model": cpu_model(),
        "instruction_set": instruction_set(),
        "cores": usable_cores(),
        "cpu_count": os.cpu_count(),
        "load_average": load,
        "x64": bool(jax.config.jax_enable_x64),
    }
    if devices:
        found = jax.devices()
        info["backend"] = jax.default_backend()
        info["devices"] = [str(d) for d in found]
        info["device_count"] = len(found)
    info["xla_flags"] = xla_flags()
    info["cache_dir"] = jax.config.jax_compilation_cache_dir or None
    info["machine"] = machine_summary()
    return info

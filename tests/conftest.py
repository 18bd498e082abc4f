"""Test configuration: float64 everywhere, two host devices so sharding is exercised on CPU."""

import ctypes
import gc
import os
import tempfile

import jax
import pytest

from jaxosc._stored import forget_programs
from jaxosc.engine._shard import enable_compilation_cache, expose_cpu_devices

jax.config.update("jax_enable_x64", True)
# The XLA options the commands use (512-bit vectors, small loops compiled as one function), so
# the tests run the programs users get; a no-op when a plugin already started the backend.
expose_cpu_devices(int(os.environ.get("JAXOSC_TEST_DEVICES", "2")))
os.environ.setdefault("MPLBACKEND", "Agg")
# One compilation cache and program store for the run, shared by both workers, every test module
# and the commands the tests start (not the user's own cache): a program that several modules
# run is traced and compiled once. `JAXOSC_CACHE_DIR=` (empty) runs the suite without it.
os.environ.setdefault(
    "JAXOSC_CACHE_DIR", os.path.join(tempfile.gettempdir(), f"jaxosc-tests-{os.getuid()}")
)
enable_compilation_cache()


def _release_freed_memory():
    # glibc keeps freed heap pages; hand them back so the suite's peak is what it uses
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


@pytest.fixture(autouse=True, scope="module")
def _drop_compiled_programs():
    """Free the programs a test module compiled once it is done: they are rarely shared between
    modules, and a process running the whole suite would otherwise keep them all (over 3 GB)."""
    yield
    jax.clear_caches()
    forget_programs()
    gc.collect()
    _release_freed_memory()

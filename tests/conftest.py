"""Test configuration: float64 everywhere, two host devices so sharding is exercised on CPU."""

import os

import jax

jax.config.update("jax_enable_x64", True)
try:
    jax.config.update("jax_num_cpu_devices", int(os.environ.get("JAXOSC_TEST_DEVICES", "2")))
except RuntimeError:  # backend already initialised by a plugin
    pass
os.environ.setdefault("MPLBACKEND", "Agg")

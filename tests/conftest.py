"""Test configuration: float64 everywhere, strict dtype promotion, one persistent
compilation cache per test run, and the commands' XLA flags."""

import os
import shutil
import tempfile

import pytest

from jaxtether.runtime import enable_compilation_cache, request_xla_flags

# The suite's time is mostly XLA compiling solves (each test builds its own small
# programs): the test processes take the commands' XLA flags
# (jaxtether.runtime.request_xla_flags: about 40 % less compile time, and every program
# on one core, so that the two pytest-xdist workers do not contend for the two cores;
# the same float64 arithmetic), before JAX starts, so the workers and the commands the
# tests start inherit them.
request_xla_flags()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

_CACHE_VARIABLE = "JAXTETHER_CACHE_DIR"


def pytest_configure(config):
    # One JAX compilation cache for the whole run, in a fresh temporary folder: the
    # controller makes it before pytest-xdist starts its workers, which inherit the
    # environment, and so do the commands the tests start as subprocesses. A program
    # compiled by one worker (or one test module) is then read back by the others
    # instead of compiled again; nothing is read from or left in the user's cache.
    if not hasattr(config, "workerinput") and _CACHE_VARIABLE not in os.environ:
        directory = tempfile.mkdtemp(prefix="jaxtether-tests-jax-cache-")
        os.environ[_CACHE_VARIABLE] = directory
        config._jaxtether_cache = directory
    enable_compilation_cache(os.environ[_CACHE_VARIABLE])


def pytest_unconfigure(config):
    directory = getattr(config, "_jaxtether_cache", None)
    if directory is not None:
        shutil.rmtree(directory, ignore_errors=True)
        del os.environ[_CACHE_VARIABLE]


@pytest.fixture(autouse=True)
def _strict_promotion():
    # Implicit promotion hides float32 leaks into the physics; fail loudly instead.
    with jax.numpy_dtype_promotion("strict"):
        yield

"""Test configuration: float64 everywhere and strict dtype promotion."""

import jax
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture(autouse=True)
def _strict_promotion():
    # Implicit promotion hides float32 leaks into the physics; fail loudly instead.
    with jax.numpy_dtype_promotion("strict"):
        yield

"""A tether of constant length (station-keeping, and the fixed-length checks)."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from .base import AbstractDeploymentLaw, LengthHistory


class FixedLength(AbstractDeploymentLaw):
    """$L(t) = L_i$: the reel is locked.

    **Fields:**

    - `initial_length`: $L_i$ (m).
    """

    initial_length: Float[Array, ""]

    def __init__(self, initial_length: ArrayLike):
        self.initial_length = jnp.asarray(initial_length, dtype=float)

    def __check_init__(self):
        _validation.require_positive("initial_length", self.initial_length, "m")

    def __repr__(self):
        return _validation.describe(self, {"initial_length": "m"})

    @property
    def switch_times(self) -> Float[Array, " 0"]:
        return jnp.zeros((0,))

    def __call__(self, t: ArrayLike) -> LengthHistory:
        t = jnp.asarray(t, dtype=float)
        length = self.initial_length + jnp.zeros_like(t)
        return LengthHistory(length, jnp.zeros_like(length), jnp.zeros_like(length))

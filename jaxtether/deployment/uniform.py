"""Uniform deployment law, paper eq. (12a) and (14a)."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from ._checks import check_rate_and_lengths
from .base import AbstractDeploymentLaw, LengthHistory


class UniformLaw(AbstractDeploymentLaw):
    """$\\dot L = c L_i$, so $L = L_i (1 + c t)$ (eq. 12a), until $L = L_f$.

    The reel stops at `final_length`; $\\dot L$ jumps to zero there, and that time is
    the law's switch time.

    **Fields:**

    - `initial_length`: $L_i$ (m).
    - `rate`: $c$ (1/s); positive to deploy, negative to retrieve.
    - `final_length`: $L_f$ (m).
    """

    initial_length: Float[Array, ""]
    rate: Float[Array, ""]
    final_length: Float[Array, ""]

    def __init__(self, initial_length: ArrayLike, rate: ArrayLike, final_length: ArrayLike):
        self.initial_length = jnp.asarray(initial_length, dtype=float)
        self.rate = jnp.asarray(rate, dtype=float)
        self.final_length = jnp.asarray(final_length, dtype=float)

    def __check_init__(self):
        check_rate_and_lengths(self.rate, self.initial_length, self.final_length)

    def __repr__(self):
        units = {"initial_length": "m", "rate": "1/s", "final_length": "m"}
        return _validation.describe(self, units)

    @classmethod
    def from_orbits(
        cls,
        initial_length: ArrayLike,
        final_length: ArrayLike,
        num_orbits: ArrayLike,
        mean_motion: ArrayLike,
    ) -> "UniformLaw":
        """The law that takes `num_orbits` orbits from $L_i$ to $L_f$ (eq. 14a).

        $c / \\Omega = (L_f / L_i - 1) / (2 \\pi n)$; `mean_motion` $\\Omega$ in rad/s.
        """
        rate = (
            mean_motion
            * (jnp.asarray(final_length, float) / initial_length - 1.0)
            / (2.0 * jnp.pi * jnp.asarray(num_orbits, float))
        )
        return cls(initial_length, rate, final_length)

    @property
    def switch_times(self) -> Float[Array, " 1"]:
        end = (self.final_length / self.initial_length - 1.0) / self.rate
        return jnp.reshape(end, (1,))

    def __call__(self, t: ArrayLike) -> LengthHistory:
        end = self.switch_times[0]
        moving = t < end
        elapsed = jnp.minimum(t, end)
        length = self.initial_length * (1.0 + self.rate * elapsed)
        rate = jnp.where(moving, self.rate * self.initial_length, 0.0)
        return LengthHistory(length, rate, jnp.zeros_like(length))

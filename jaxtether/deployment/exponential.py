"""Exponential deployment law, paper eq. (12b) and (14b)."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .. import _validation
from ._checks import check_rate_and_lengths
from .base import AbstractDeploymentLaw, LengthHistory


class ExponentialLaw(AbstractDeploymentLaw):
    """$\\dot L = c L$, so $L = L_i e^{c t}$ (eq. 12b), until $L = L_f$.

    The reel stops at `final_length` (the law's switch time).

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
    ) -> "ExponentialLaw":
        """The law that takes `num_orbits` orbits from $L_i$ to $L_f$ (eq. 14b).

        $c / \\Omega = \\ln(L_f / L_i) / (2 \\pi n)$; `mean_motion` $\\Omega$ in rad/s.
        """
        rate = (
            mean_motion
            * jnp.log(jnp.asarray(final_length, float) / initial_length)
            / (2.0 * jnp.pi * jnp.asarray(num_orbits, float))
        )
        return cls(initial_length, rate, final_length)

    @property
    def switch_times(self) -> Float[Array, " 1"]:
        end = jnp.log(self.final_length / self.initial_length) / self.rate
        return jnp.reshape(end, (1,))

    def __call__(self, t: ArrayLike) -> LengthHistory:
        end = self.switch_times[0]
        moving = t < end
        length = self.initial_length * jnp.exp(self.rate * jnp.minimum(t, end))
        rate = jnp.where(moving, self.rate * length, 0.0)
        acceleration = jnp.where(moving, self.rate**2 * length, 0.0)
        return LengthHistory(length, rate, acceleration)
